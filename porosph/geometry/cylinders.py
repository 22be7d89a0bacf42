"""Periodic 2D arrays of cylinders (transverse flow): square or hexagonal arrangement.

Square: cell L x L, one cylinder at the centre, solid fraction c = pi a^2 / L^2 (touching at
c = pi/4). Hexagonal: nearest-neighbour distance L, rectangular periodic cell L x sqrt(3) L with
two cylinders, c = 2 pi a^2 / (sqrt(3) L^2) (touching at c = pi / (2 sqrt(3))). On a particle
lattice the hexagonal cell height is rounded to a whole number of spacings (a stretch below
0.5 / (sqrt(3) N)) at the same solid fraction; the FEM reference uses the same cell.
"""
from __future__ import annotations

import math

import numpy as np

from porosph.schema import LENGTH, ConfigError, Field, in_range
from porosph.geometry import Domain, FlowScales, Geometry, GeometrySpec
from porosph.hookspec import hookimpl

C_MAX = {"square": math.pi / 4, "hexagonal": math.pi / (2 * math.sqrt(3))}
MIN_SOLID_FRACTION = 1e-9


class Cylinders(Geometry):
    name = "cylinders"

    def __init__(self, dim, cell_size, arrangement="square", solid_fraction=None, radius=None,
                 height=None):
        super().__init__(dim)
        self.L = float(cell_size)
        self.arrangement = arrangement
        self.Ly = float(height) if height is not None else (
            self.L if arrangement == "square" else math.sqrt(3) * self.L)
        ncyl = 1 if arrangement == "square" else 2
        area = self.L * self.Ly
        if radius is not None:
            self.a = float(radius)
        else:
            self.a = math.sqrt(solid_fraction * area / (ncyl * math.pi))
        if arrangement == "square":
            self.centres = np.array([[self.L / 2, self.Ly / 2]])
        else:
            self.centres = np.array([[self.L / 4, self.Ly / 4], [3 * self.L / 4, 3 * self.Ly / 4]])
        self.solid_fraction = ncyl * math.pi * self.a**2 / area
        dmin = min(self.L, math.hypot(self.L / 2, self.Ly / 2)) if ncyl == 2 else min(self.L, self.Ly)
        if 2 * self.a >= dmin:
            raise ConfigError(f"geometry: cylinders of radius {self.a:.4g} m overlap at cell size "
                              f"{self.L:.4g} m (solid fraction {self.solid_fraction:.4g}; "
                              f"allowed below {C_MAX[arrangement]:.4f}, touching)")

    @classmethod
    def check_config(cls, cfg, src):
        where = f"{src}: " if src else ""
        g = cfg["geometry"]
        if cfg["dimension"] != 2:
            raise ConfigError(f"{where}dimension = {cfg['dimension']}: cylinder arrays are 2D")
        if (g["solid_fraction"] is None) == (g["radius"] is None):
            raise ConfigError(f"{where}geometry: give exactly one of solid_fraction and radius")
        c = g["solid_fraction"]
        if c is not None and not 0 < c < C_MAX[g["arrangement"]]:
            raise ConfigError(f"{where}geometry.solid_fraction = {c}: must be in (0, "
                              f"{C_MAX[g['arrangement']]:.4f}) for a {g['arrangement']} array")
        try:
            geo = Cylinders.from_config(cfg)      # radius and cell: do the cylinders overlap?
        except ConfigError as e:
            raise ConfigError(f"{where}{e}") from None
        if geo.solid_fraction < MIN_SOLID_FRACTION:
            key = "solid_fraction" if c is not None else "radius"
            raise ConfigError(f"{where}geometry.{key} = {g[key]}: gives the solid fraction "
                              f"{geo.solid_fraction:.3g}; allowed from {MIN_SOLID_FRACTION:g} "
                              "(the a-priori permeability of thinner cylinders is not "
                              "representable)")

    def fitted(self, dx):
        """The same array on a cell that is a whole number of spacings dx."""
        ny = round(self.Ly / dx)
        if abs(ny * dx - self.Ly) < 1e-9 * self.Ly:
            return self
        # keep the solid fraction (the porosity the user asked for); the radius follows
        return Cylinders(self.dim, self.L, self.arrangement,
                         solid_fraction=self.solid_fraction, height=ny * dx)

    @property
    def reference_length(self):
        return self.L

    def domain(self, dx, margin):
        lo, L = np.zeros(2), np.array([self.L, self.Ly])
        return Domain(lo, L, np.ones(2, dtype=bool), lo, lo + L)

    def signed_distance(self, points):
        pts = np.asarray(points, dtype=float)
        best = np.full(pts.shape[0], np.inf)
        for cx, cy in self.centres:
            dxp = pts[:, 0] - cx
            dyp = pts[:, 1] - cy
            dxp -= self.L * np.round(dxp / self.L)
            dyp -= self.Ly * np.round(dyp / self.Ly)
            best = np.minimum(best, np.hypot(dxp, dyp))
        return best - self.a

    @property
    def porosity(self):
        return 1.0 - self.solid_fraction


    def permeability_estimate(self):
        """A-priori k (for the velocity scale and a target Reynolds number): the dilute series
        of Sangani & Acrivos (1982, eq. 36 for square arrays; used for both) where it holds,
        else the lubrication form of Gebart (1992, eq. 20) for the arrangement."""
        c = self.solid_fraction
        a = self.a
        dilute = a * a / (8 * c) * (-math.log(c) - 1.47633597 + 2 * c - 1.77428264 * c * c
                                    + 4.07770444 * c**3 - 4.84227402 * c**4)
        # Gebart (1992) eq. 20: k = C (sqrt(c_max / c) - 1)^(5/2) a^2, C = 16 / (9 pi sqrt 2)
        # for square and 16 / (9 pi sqrt 6) for hexagonal arrays
        pre = 16 / (9 * math.pi * math.sqrt(2 if self.arrangement == "square" else 6))
        gebart = pre * (math.sqrt(C_MAX[self.arrangement] / c) - 1) ** 2.5 * a * a
        return dilute if c < 0.3 and dilute > 0 else gebart

    def flow_scales(self):
        # the peak pore speed about three times the intrinsic mean U / phi
        return FlowScales(2 * self.a, "superficial", 3.0 / self.porosity,
                          "Re = U d / nu (U superficial, d = 2a)")

    def describe(self):
        # the height too: a hexagonal cell fitted to a lattice has its own (rounded) height
        return {"type": self.name, "cell_size": self.L, "arrangement": self.arrangement,
                "radius": self.a, "solid_fraction": None, "height": self.Ly}


@hookimpl
def porosph_geometries():
    return [GeometrySpec("cylinders", Cylinders, params={
        "cell_size": Field(float, **in_range(*LENGTH, "edge of the square cell / "
                                                      "nearest-neighbour distance, m")),
        "arrangement": Field(str, "square", choices=("square", "hexagonal")),
        "solid_fraction": Field((float, type(None)), None, check=lambda v: 0 < v < 1,
                                allowed="in (0, 1)", doc="area fraction of solid"),
        "radius": Field((float, type(None)), None, **in_range(
            *LENGTH, "cylinder radius, m (instead of solid_fraction)")),
        "height": Field((float, type(None)), None, **in_range(
            *LENGTH, "cell height, m (set by fitting to the lattice; normally null)")),
    }, description="periodic square or hexagonal array of cylinders, exact signed distance",
        example={"dimension": 2, "geometry": {"type": "cylinders", "arrangement": "hexagonal",
                                              "cell_size": 1e-3, "solid_fraction": 0.3},
                 "resolution": 16})]
