"""Periodic lattices of equal spheres: simple cubic (SC), body-centred (BCC) and face-centred
cubic (FCC), non-overlapping or consolidated (overlapping, Larson & Higdon 1989) down to the
radius where the pore space closes.

Porosity from radius is exact to quadrature precision (1e-12), not voxel counting: each sphere
owns its Voronoi cell (equal radii), and the solid in a cell is the ball cut by the cell's faces,
    V = sum_faces  int over the face's polar angle  g(theta_max(alpha)) d alpha,
with the polar integral g in closed form (see ``_ball_in_cone``). The pore space closes when the
spheres cover every Voronoi edge at its point nearest the centre (then only isolated pockets
remain at the Voronoi vertices): SC R/L = 1/sqrt(2) (porosity 0.0349), as in
../shared/refdata/consolidated_geometry.csv.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from porosph.schema import LENGTH, ConfigError, Field, in_range
from porosph.geometry import Domain, FlowScales, Geometry, GeometrySpec
from porosph.hookspec import hookimpl

BASIS = {
    "sc": [(0.0, 0.0, 0.0)],
    "bcc": [(0.0, 0.0, 0.0), (0.5, 0.5, 0.5)],
    "fcc": [(0.0, 0.0, 0.0), (0.5, 0.5, 0.0), (0.5, 0.0, 0.5), (0.0, 0.5, 0.5)],
}
# radius of touching spheres in units of the cubic cell edge
TOUCHING = {"sc": 0.5, "bcc": math.sqrt(3) / 4, "fcc": math.sqrt(2) / 4}
MIN_SOLID_FRACTION = 1e-9         # the least solid fraction a lattice may have


@lru_cache(maxsize=None)
def voronoi_faces(lattice: str):
    """Faces of the Voronoi cell of the sphere at the origin (unit cell edge): a list of
    (unit normal, distance h, polygon vertices (k, 3) in order)."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection
    basis = np.array(BASIS[lattice])
    pts = []
    for i in range(-2, 3):
        for j in range(-2, 3):
            for k in range(-2, 3):
                for b in basis:
                    p = b + (i, j, k)
                    if 0 < np.linalg.norm(p) < 1.8:
                        pts.append(p)
    pts = np.array(pts)
    # half-spaces n . x <= |p| / 2 written as A x + b <= 0
    n = pts / np.linalg.norm(pts, axis=1)[:, None]
    hs = np.hstack([n, -0.5 * np.linalg.norm(pts, axis=1)[:, None]])
    verts = HalfspaceIntersection(hs, np.zeros(3)).intersections
    verts = np.unique(np.round(verts, 12), axis=0)
    hull = ConvexHull(verts)
    faces = {}
    for eq, simplex in zip(hull.equations, hull.simplices):
        key = tuple(np.round(eq, 9))
        faces.setdefault(key, set()).update(simplex.tolist())
    out = []
    for key, idx in faces.items():
        normal = np.array(key[:3])
        h = -key[3]
        P = verts[sorted(idx)]
        centre = P.mean(axis=0)
        u = P[0] - centre
        u /= np.linalg.norm(u)
        w = np.cross(normal, u)
        ang = np.arctan2((P - centre) @ w, (P - centre) @ u)
        out.append((normal, h, P[np.argsort(ang)]))
    return out


def _ball_in_cone(R, h, theta_max):
    """int_0^theta_max min(R, h / cos t)^3 / 3 sin t dt: the volume per unit polar angle of the
    ball of radius R inside the cone over a face at distance h, out to polar angle theta_max."""
    if R <= h:
        return R**3 / 3 * (1 - math.cos(theta_max))
    tc = math.acos(h / R)
    if theta_max <= tc:
        return h**3 / 6 * (1 / math.cos(theta_max) ** 2 - 1)
    return h**3 / 6 * (1 / math.cos(tc) ** 2 - 1) + R**3 / 3 * (math.cos(tc) - math.cos(theta_max))


def solid_volume_in_cell(lattice: str, R: float) -> float:
    """Volume of the ball of radius R (unit cell edge) inside its Voronoi cell."""
    if R <= TOUCHING[lattice]:
        return 4.0 / 3.0 * math.pi * R**3       # the whole ball: no quadrature needed
    return solid_volume_quadrature(lattice, R)


def solid_volume_quadrature(lattice: str, R: float) -> float:
    """The same by quadrature over the Voronoi faces, for any R (tested against the closed
    forms: whole balls, the SC overlap formula, Monte Carlo)."""
    from scipy.integrate import quad
    total = 0.0
    for normal, h, P in voronoi_faces(lattice):
        foot = normal * h
        # in-plane frame
        e1 = P[0] - foot
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(normal, e1)
        Q = np.stack([(P - foot) @ e1, (P - foot) @ e2], axis=1)
        for a, b in zip(Q, np.roll(Q, -1, axis=0)):
            aa, ab = math.atan2(a[1], a[0]), math.atan2(b[1], b[0])
            if ab < aa:
                ab += 2 * math.pi
            edge = b - a
            nrm = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
            d = float(abs(nrm @ a))                  # distance from the foot to the edge line
            phi_n = math.atan2(*(np.sign(nrm @ a) * nrm)[::-1])

            def f(alpha, d=d, phi_n=phi_n, h=h):
                s = d / math.cos(alpha - phi_n)
                return _ball_in_cone(R, h, math.atan2(s, h))
            # kinks where the face point at polar distance s leaves the ball (s^2 + h^2 = R^2)
            pts = []
            if R > h and math.sqrt(R * R - h * h) > d:
                da = math.acos(d / math.sqrt(R * R - h * h))
                for base in (phi_n - 2 * math.pi, phi_n, phi_n + 2 * math.pi):
                    for k in (base - da, base + da):
                        if aa < k < ab:
                            pts.append(k)
            total += quad(f, aa, ab, points=sorted(pts) or None, limit=200, epsabs=1e-15,
                          epsrel=1e-13)[0]
    return total


def porosity_of(lattice: str, radius_over_cell: float) -> float:
    """Exact porosity of the lattice at sphere radius R / L (cell edge L)."""
    ns = len(BASIS[lattice])
    return 1.0 - ns * solid_volume_in_cell(lattice, radius_over_cell)


def centres_around_cell(lattice: str) -> np.ndarray:
    """Sphere centres of the cubic cell (edge 1) and of its 26 neighbour cells."""
    basis = np.asarray(BASIS[lattice], float)
    shifts = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return (basis[None, :, :] + shifts[:, None, :]).reshape(-1, 3)


def golden_spiral(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (the golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    t = math.pi * (1 + math.sqrt(5)) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(t), r * np.sin(t), z], -1)


def exposed_surface_points(lattice: str, radius_over_cell: float, n: int) -> np.ndarray:
    """The points of an n-point golden spiral on the sphere at the origin (radius R / L, cell
    edge 1) that no neighbouring sphere covers: its wetted surface."""
    R = radius_over_cell
    x = R * golden_spiral(n)
    cen = centres_around_cell(lattice)
    dist = np.linalg.norm(cen, axis=1)
    for c in cen[(dist > 1e-12) & (dist < 2 * R)]:
        x = x[((x - c) ** 2).sum(1) > R * R * (1 + 1e-9)]
    return x


@lru_cache(maxsize=256)
def surface_area_in_cell(lattice: str, radius_over_cell: float, points: int = 200000) -> float:
    """Solid-fluid interface area per cubic cell (edge 1): the part of each sphere outside its
    neighbours, 4 pi R^2 times the fraction of a golden-spiral point set on the sphere that no
    neighbour covers (accurate to about 1e-5; exact 4 pi R^2 per sphere up to touching)."""
    R = radius_over_cell
    exposed = len(exposed_surface_points(lattice, R, points)) / points
    return len(BASIS[lattice]) * 4 * math.pi * R * R * exposed


@lru_cache(maxsize=None)
def closing_radius(lattice: str) -> float:
    """R / L at which the spheres cover every Voronoi edge at its point nearest the centre:
    beyond it the pore space is isolated pockets (no flow)."""
    dmax = 0.0
    for normal, h, P in voronoi_faces(lattice):
        for a, b in zip(P, np.roll(P, -1, axis=0)):
            t = np.clip(-(a @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
            dmax = max(dmax, float(np.linalg.norm(a + t * (b - a))))
    return dmax


@lru_cache(maxsize=256)
def radius_for_porosity(lattice: str, porosity: float) -> float:
    ns = len(BASIS[lattice])
    if 0 < 1 - porosity <= ns * 4 / 3 * math.pi * TOUCHING[lattice] ** 3 * (1 + 1e-12):
        # separate spheres: closed form (and no quadrature or scipy import on this path)
        return (3 * (1 - porosity) / (4 * math.pi * ns)) ** (1 / 3)
    lo, hi = porosity_range(lattice)
    if not lo < porosity < hi:
        raise ConfigError(f"geometry.porosity = {porosity}: a {lattice.upper()} lattice reaches "
                          f"porosities in ({lo:.6f}, {hi}) (pore space closes at the lower end)")
    from scipy.optimize import brentq
    return brentq(lambda r: porosity_of(lattice, r) - porosity, 1e-9,
                  closing_radius(lattice), xtol=1e-15, rtol=1e-15)


@lru_cache(maxsize=None)
def porosity_range(lattice: str):
    return porosity_of(lattice, closing_radius(lattice)), 1.0


class Lattice(Geometry):
    name = "lattice"

    def __init__(self, dim, lattice, cell_size, porosity=None, radius=None,
                 radius_over_cell=None, offset=(0.5, 0.5, 0.5)):
        super().__init__(dim)
        self.lattice = lattice
        self.L = float(cell_size)
        if radius is not None:
            radius_over_cell = radius / self.L
        if radius_over_cell is not None:
            self.x = float(radius_over_cell)
            if not 0 < self.x < closing_radius(lattice):
                raise ConfigError(f"geometry: sphere radius {self.x:.6g} L: a {lattice.upper()} "
                                  f"lattice's pore space closes at {closing_radius(lattice):.6f} L")
            self.phi = porosity_of(lattice, self.x)
        else:
            self.phi = float(porosity)
            self.x = radius_for_porosity(lattice, self.phi)
        self.R = self.x * self.L
        self.offset = np.asarray(offset, float)
        self.centres = (np.array(BASIS[lattice]) + self.offset) % 1.0 * self.L

    @classmethod
    def check_config(cls, cfg, src):
        where = f"{src}: " if src else ""
        g = cfg["geometry"]
        if cfg["dimension"] != 3:
            raise ConfigError(f"{where}dimension = {cfg['dimension']}: sphere lattices are 3D")
        given = [k for k in ("porosity", "radius", "radius_over_cell") if g[k] is not None]
        if len(given) != 1:
            raise ConfigError(f"{where}geometry: give exactly one of porosity, radius, "
                              f"radius_over_cell (got {', '.join(given) or 'none'})")
        try:
            geo = Lattice.from_config(cfg)
        except ConfigError as e:
            raise ConfigError(f"{where}{e}") from None
        if geo.solid_fraction < MIN_SOLID_FRACTION:
            key = given[0]
            raise ConfigError(f"{where}geometry.{key} = {g[key]}: gives the porosity "
                              f"{geo.phi!r}; allowed up to 1 - {MIN_SOLID_FRACTION:g} "
                              "(radius_over_cell from "
                              f"{radius_for_porosity(geo.lattice, 1 - MIN_SOLID_FRACTION):.3g}"
                              " for this lattice): the a-priori permeability of smaller "
                              "spheres is not representable")

    @property
    def reference_length(self):
        return self.L

    @property
    def diameter(self):
        return 2 * self.R

    @property
    def solid_fraction(self):
        return 1 - self.phi

    @property
    def overlapping(self):
        return self.x > TOUCHING[self.lattice] + 1e-12

    def domain(self, dx, margin):
        lo, L = np.zeros(3), np.full(3, self.L)
        return Domain(lo, L, np.ones(3, dtype=bool), lo, lo + L)

    def signed_distance(self, points):
        """Distance to the nearest wall point of the union of balls, negative inside; exact
        inside fused grains too (porosph.geometry.balls), not the per-ball lower bound."""
        return self.nearest_wall(points)[0]

    def nearest_wall(self, points):
        """Exact signed distance and unit normal (into the pore space) of the nearest wall
        point: the nearest sphere outside, the free sphere patch or neck circle inside
        (porosph.geometry.balls)."""
        from porosph.geometry.balls import periodic_images, union_nearest
        if getattr(self, "_images", None) is None:
            self._images = periodic_images(self.centres, self.L, self.R)
        pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
        d = np.empty(pts.shape[0])
        n = np.empty((pts.shape[0], 3))
        union_nearest(pts, self._images, self.R, self.L, d, n)
        return d, n

    @property
    def porosity(self):
        return self.phi


    def permeability_estimate(self):
        """Kozeny-Carman, k = d^2 phi^3 / (180 (1 - phi)^2) (Carman 1937, as in Bear 1972), as
        the a-priori estimate."""
        d = self.diameter
        return d * d * self.phi**3 / (180 * (1 - self.phi) ** 2)

    def flow_scales(self):
        # the peak pore speed about three times the intrinsic mean U / phi
        return FlowScales(self.diameter, "superficial", 3.0 / self.phi,
                          "Re = U d / nu (U superficial, d = 2R)")

    def describe(self):
        return {"type": self.name, "lattice": self.lattice, "cell_size": self.L,
                "radius_over_cell": self.x, "porosity": None, "radius": None,
                "offset": [float(v) for v in self.offset]}


@hookimpl
def porosph_geometries():
    return [GeometrySpec("lattice", Lattice, params={
        "lattice": Field(str, choices=("sc", "bcc", "fcc"), doc="sphere packing"),
        "cell_size": Field(float, **in_range(*LENGTH, "edge of the cubic cell, m")),
        "porosity": Field((float, type(None)), None, check=lambda v: 0 < v < 1,
                          allowed="in (0, 1)", doc="porosity (the radius follows exactly)"),
        "radius": Field((float, type(None)), None, **in_range(*LENGTH, "sphere radius, m")),
        "radius_over_cell": Field((float, type(None)), None, check=lambda v: v > 0,
                                  allowed="> 0", doc="sphere radius in units of the cell edge"),
        "offset": Field(list, [0.5, 0.5, 0.5], length=3,
                        doc="position of the first sphere in units of the cell edge"),
    }, description="SC/BCC/FCC sphere lattices, consolidated below touching, exact porosity",
        example={"dimension": 3, "geometry": {"type": "lattice", "lattice": "bcc",
                                              "cell_size": 1e-3, "porosity": 0.15},
                 "resolution": 12})]
