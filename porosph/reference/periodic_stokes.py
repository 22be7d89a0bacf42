"""Stokes drag on a periodic array of spheres from the periodic fundamental solution.

This is the reference solver for the SC, BCC and FCC lattices, computed here because the BCC
and FCC columns of Zick & Homsy (1982) could not be read. It uses their idea, not their code:
the velocity field of a Bravais lattice of fixed spheres in creeping flow is a sum of periodic
Stokeslets (Hasimoto 1959), and the drag follows from the no-slip condition on the sphere.
Zick & Homsy (1982, J. Fluid Mech. 115, 13-26) distribute the Stokeslets over the sphere surface
(a boundary integral equation); here they sit on a concentric sphere inside the grain and the
no-slip condition is imposed in the least-squares sense at points on the surface (the method of
fundamental solutions, Fairweather & Karageorghis 1998, Adv. Comput. Math. 9, 69-95). The
result is checked against Zick & Homsy's SC column, the Sangani & Acrivos (1982) series and the
dilute limit of Hasimoto (1959) (tests/test_periodic_stokes.py; docs/validation/stokes_reference.md).

The periodic Stokeslet. For a force f on the fluid at each lattice point, balanced by the mean
pressure gradient f / V, the velocity is u(x) = U + G(x) f with
    G(x) = 1 / (mu V) sum_{k != 0} (I - k k / k^2) / k^2 exp(i k.x)          (Hasimoto 1959)
over the reciprocal lattice; it has zero mean over the cell, so U is the mean of u over the
cell. Ewald splitting with the screening function phi(k) = (1 + s + s^2 / 2) exp(-s),
s = k^2 / (4 xi^2), (the screening of Beenakker 1986, J. Chem. Phys. 85, 1581, for the Oseen part) gives a rapidly
converging real-space sum, with x = xi r,
    G_R(r) = 1 / (8 pi mu) [ (erfc(x) + x (x^2 - 3) exp(-x^2) / sqrt(pi)) I / r
                           + (erfc(x) + x (2 - x^2) exp(-x^2) / sqrt(pi)) r r / r^3 ],
the Oseen tensor less the inverse transform of phi(k) (I - k k / k^2) / k^2 (derived here:
G = (d_i d_j - delta_ij lap) H with H the transform of 1 / k^4; checked by quadrature of the
transform and by the independence of the total from xi, tests/test_periodic_stokes.py)
over the lattice images, plus the reciprocal part 1 / (mu V) sum_{k != 0} phi(k) (I - k k / k^2)
/ k^2 cos(k.x). The total does not depend on xi (tested).

Why U is the superficial velocity: inside the sphere the represented field is divergence free
(the Stokeslet is solenoidal) and vanishes on the surface, so its integral over the sphere,
the surface integral of x (u.n), is zero: the cell mean U is the mean of the fluid velocity
over the whole cell with the solid counted as zero. With the force per cell F = sum f_j the
drag coefficient is K = -F.e / (6 pi mu a U) and k = V / (6 pi a K) = 2 a^2 / (9 c K).

Valid for spheres that do not overlap (up to touching, where the no-slip residual and the
convergence in the number of points say how far to trust it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erfc

#: Primitive lattice vectors of the cubic lattices with a cubic cell of edge 1 (one sphere per
#: primitive cell; Kittel, Introduction to Solid State Physics, ch. 1).
PRIMITIVE = {
    "sc": np.eye(3),
    "bcc": 0.5 * np.array([[-1.0, 1, 1], [1, -1, 1], [1, 1, -1]]),
    "fcc": 0.5 * np.array([[0.0, 1, 1], [1, 0, 1], [1, 1, 0]]),
}
#: Spheres per cubic cell.
PER_CELL = {"sc": 1, "bcc": 2, "fcc": 4}
#: Nearest-neighbour distance in units of the cubic cell edge (touching at 2 a = this).
NEAREST = {"sc": 1.0, "bcc": math.sqrt(3) / 2, "fcc": math.sqrt(2) / 2}


def radius_of(lattice: str, c: float) -> float:
    """Sphere radius (cubic cell edge 1) at solid fraction c."""
    return (3 * c / (4 * math.pi * PER_CELL[lattice])) ** (1 / 3)


def _lattice_points(basis: np.ndarray, rmax: float) -> np.ndarray:
    """All points n1 a1 + n2 a2 + n3 a3 within rmax of the origin."""
    # the number of steps along each basis vector that can reach rmax: rmax |b_i| / (2 pi)
    recip = 2 * math.pi * np.linalg.inv(basis).T
    m = [int(math.ceil(rmax * np.linalg.norm(recip[i]) / (2 * math.pi))) + 1 for i in range(3)]
    n = np.stack(np.meshgrid(*[np.arange(-mi, mi + 1) for mi in m], indexing="ij"), -1)
    pts = n.reshape(-1, 3) @ basis
    return pts[np.einsum("ij,ij->i", pts, pts) <= rmax * rmax]


class PeriodicStokeslet:
    """The Ewald-summed periodic Stokeslet of a Bravais lattice, mu = 1."""

    def __init__(self, basis: np.ndarray, xi: float | None = None, tol: float = 1e-13):
        self.basis = np.asarray(basis, float)
        self.volume = abs(np.linalg.det(self.basis))
        # twice the balanced splitting parameter (Beenakker 1986): fewer real-space images,
        # more reciprocal vectors, which are cheap matrix products
        self.xi = xi if xi is not None else 2 * math.sqrt(math.pi) / self.volume ** (1 / 3)
        q = math.sqrt(-math.log(tol))            # exp(-q^2) = tol
        # displacements between points of one sphere (not overlapping) are at most the
        # nearest-neighbour distance
        pts = _lattice_points(self.basis, 2 * np.linalg.norm(self.basis, axis=1).max())
        n2 = np.einsum("ij,ij->i", pts, pts)
        self.reach = math.sqrt(n2[n2 > 0].min())
        self.images = _lattice_points(self.basis, q / self.xi + self.reach)
        recip = 2 * math.pi * np.linalg.inv(self.basis).T
        k = _lattice_points(recip, 2 * self.xi * q)
        k = k[np.einsum("ij,ij->i", k, k) > 0]
        # keep one of each +-k pair: the sum is over cos(k.x), even in k
        first = np.argmax(np.abs(k) > 1e-12 * np.abs(k).max(), axis=1)
        k = k[k[np.arange(len(k)), first] > 0]
        k2 = np.einsum("ij,ij->i", k, k)
        s = k2 / (4 * self.xi**2)
        self.k = k
        self.k_weight = 2 * (1 + s + s * s / 2) * np.exp(-s) / (k2 * self.volume)  # 2: the -k partner
        self.k_hat = k / np.sqrt(k2)[:, None]

    def real(self, d: np.ndarray) -> np.ndarray:
        """Real-space part for displacements d (M, 3): (M, 3, 3)."""
        xi = self.xi
        out = np.zeros((len(d), 3, 3))
        for n in self.images:
            r = d - n
            rr = np.sqrt(np.einsum("ij,ij->i", r, r))
            x = xi * rr
            e = x * np.exp(-x * x) / math.sqrt(math.pi)
            ec = erfc(x)
            a = (ec + e * (x * x - 3)) / rr
            b = (ec + e * (2 - x * x)) / rr**3
            out += a[:, None, None] * np.eye(3) + b[:, None, None] * r[:, :, None] * r[:, None, :]
        return out / (8 * math.pi)

    def matrix(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The (3 len(x), 3 len(y)) matrix of G(x_i - y_j)."""
        nx, ny = len(x), len(y)
        d = (x[:, None, :] - y[None, :, :]).reshape(-1, 3)
        g = np.empty((nx * ny, 3, 3))
        chunk = 20000
        for s in range(0, len(d), chunk):
            g[s:s + chunk] = self.real(d[s:s + chunk])
        g = g.reshape(nx, ny, 3, 3)
        # reciprocal part: cos(k.(x - y)) = cos kx cos ky + sin kx sin ky, a matrix product
        kx, ky = x @ self.k.T, y @ self.k.T
        cx, sx, cy, sy = np.cos(kx), np.sin(kx), np.cos(ky), np.sin(ky)
        for a in range(3):
            for b in range(a, 3):
                w = self.k_weight * ((a == b) - self.k_hat[:, a] * self.k_hat[:, b])
                m = (cx * w) @ cy.T + (sx * w) @ sy.T
                g[:, :, a, b] += m
                if b != a:
                    g[:, :, b, a] += m
        return g.transpose(0, 2, 1, 3).reshape(3 * nx, 3 * ny)

    def __call__(self, d: np.ndarray) -> np.ndarray:
        """G at displacements d (M, 3), as (M, 3, 3)."""
        d = np.atleast_2d(np.asarray(d, float))
        return np.stack([self.matrix(p[None, :], np.zeros((1, 3))).reshape(3, 3) for p in d])


def fibonacci_sphere(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (the golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    t = math.pi * (1 + math.sqrt(5)) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(t), r * np.sin(t), z], -1)


@dataclass
class DragResult:
    lattice: str
    solid_fraction: float
    K: float                  # F / (6 pi mu a U)
    k_over_d2: float          # permeability / diameter^2
    n_sources: int
    residual: float           # rms no-slip residual on check points / U


def sphere_lattice_drag(lattice: str, c: float, n_sources: int = 600,
                        source_radius: float = 0.7, oversample: int = 2) -> DragResult:
    """Dimensionless drag K and k/d^2 of a SC, BCC or FCC array of spheres at solid fraction
    c (not overlapping), by the method of fundamental solutions described above."""
    if lattice not in PRIMITIVE:
        raise ValueError(f"lattice {lattice!r}: one of {sorted(PRIMITIVE)}")
    a = radius_of(lattice, c)
    if 2 * a > NEAREST[lattice] * (1 + 1e-9):
        raise ValueError(f"{lattice} at solid fraction {c}: the spheres overlap (touching at "
                         f"c = {PER_CELL[lattice] * 4 / 3 * math.pi * (NEAREST[lattice] / 2)**3:.6f})")
    G = PeriodicStokeslet(PRIMITIVE[lattice])
    ys = source_radius * a * fibonacci_sphere(n_sources)
    xc = a * fibonacci_sphere(oversample * n_sources)
    A = G.matrix(xc, ys)
    U = np.array([1.0, 0.0, 0.0])
    rhs = -np.tile(U, len(xc))
    f, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    F = f.reshape(-1, 3).sum(0)
    K = -F[0] / (6 * math.pi * a)
    # check points between the collocation points
    xk = a * fibonacci_sphere(oversample * n_sources + 7)
    res = (G.matrix(xk, ys) @ f).reshape(-1, 3) + U
    resid = float(np.sqrt(np.mean(np.einsum("ij,ij->i", res, res))))
    k = G.volume / (6 * math.pi * a * K)
    return DragResult(lattice, c, float(K), float(k / (2 * a) ** 2), n_sources, resid)
