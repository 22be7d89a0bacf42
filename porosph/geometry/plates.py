"""Two parallel plates: wetted surfaces at y = 0 and y = gap, periodic along x (and z)."""
from __future__ import annotations

import math

import numpy as np

from porosph.schema import ConfigError, Field
from porosph.geometry import Geometry, GeometrySpec
from porosph.hookspec import hookimpl


class Plates(Geometry):
    name = "plates"
    profile_axis = 1          # the velocity profile is a function of y

    def __init__(self, dim: int, gap: float, length: float | None = None):
        super().__init__(dim)
        self.gap = float(gap)
        self.length = None if length is None else float(length)

    @classmethod
    def check_config(cls, cfg, src):
        bf = cfg["fluid"]["body_force"]
        if bf[1] != 0.0:
            where = f"{src}: " if src else ""
            raise ConfigError(f"{where}fluid.body_force = {bf!r}: plates are normal to y, "
                              "so the force must be parallel to them (y component 0)")

    @property
    def reference_length(self):
        return self.gap

    def _n_along(self, dx, support_radius):
        # Periodic axes need at least 3 cells of the support radius (cell list) plus a margin.
        n_min = math.ceil(3.0 * support_radius / dx) + 1
        if self.length is None:
            return max(n_min, 8)
        n = round(self.length / dx)
        if n < n_min:
            raise ConfigError(f"geometry.length = {self.length}: must be at least "
                              f"{n_min * dx:.4g} m (3 kernel supports) at this resolution")
        return n

    def box(self, dx, support_radius):
        layers = math.ceil(support_radius / dx - 1e-9)
        t = layers * dx
        n = self._n_along(dx, support_radius)
        lo = np.zeros(self.dim)
        L = np.full(self.dim, n * dx)
        lo[1] = -t
        L[1] = self.gap + 2 * t
        periodic = np.ones(self.dim, dtype=bool)
        periodic[1] = False
        return lo, L, periodic

    def cell(self, dx, support_radius):
        lo, L, _ = self.box(dx, support_radius)
        clo = lo.copy()
        chi = lo + L
        clo[1] = 0.0
        chi[1] = self.gap
        return clo, chi

    def signed_distance(self, points):
        y = np.asarray(points)[:, 1]
        return np.minimum(y, self.gap - y)

    @property
    def porosity(self):
        return 1.0     # the cell is the gap

    def velocity_scale(self, nu, force):
        return force * self.gap**2 / (8.0 * nu)   # u_max of plane Poiseuille flow

    def reynolds(self, u_along, superficial, nu):
        u = float(np.max(np.abs(u_along))) if u_along.size else 0.0
        return u * self.gap / nu, "Re = u_max gap / nu (Morris et al. 1997)"

    def describe(self):
        return {"type": self.name, "gap": self.gap}

    def permeability_estimate(self):
        return self.exact_permeability()

    def force_for_reynolds(self, reynolds, nu):
        # Re = u_max gap / nu with u_max = F gap^2 / (8 nu)
        return 8.0 * reynolds * nu * nu / self.gap**3

    # --- reference solution -------------------------------------------------------------
    def exact_permeability(self):
        """k = gap^2 / 12 for plane Poiseuille flow, superficial over the gap."""
        return self.gap**2 / 12.0


@hookimpl
def porosph_geometries():
    return [GeometrySpec(
        "plates", Plates,
        params={
            "gap": Field(float, check=lambda v: v > 0, allowed="> 0",
                         doc="distance between the wetted plate surfaces, m"),
            "length": Field((float, type(None)), None, check=lambda v: v > 0, allowed="> 0",
                            doc="periodic length along the plates, m; null: the minimum"),
        },
        description="two parallel plates normal to y, wetted surfaces at y = 0 and y = gap")]
