"""Two parallel plates: wetted surfaces at y = 0 and y = gap, periodic along x (and z)."""
from __future__ import annotations

import math

import numpy as np

from porosph.schema import LENGTH, ConfigError, Field, in_range
from porosph.geometry import Domain, FlowScales, Geometry, GeometrySpec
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

    def _n_along(self, dx, margin):
        # Periodic axes need at least 3 margins (the engine's cell list) plus a spacing.
        n_min = math.ceil(3.0 * margin / dx) + 1
        if self.length is None:
            return max(n_min, 8)
        n = round(self.length / dx)
        if n < n_min:
            raise ConfigError(f"geometry.length = {self.length}: must be at least "
                              f"{n_min * dx:.4g} m (3 kernel supports) at this resolution")
        return n

    def domain(self, dx, margin):
        """Periodic along the plates; along y the gap and ``margin`` of solid (whole
        spacings) behind each wall; the Darcy cell is the gap."""
        layers = math.ceil(margin / dx - 1e-9)
        t = layers * dx
        n = self._n_along(dx, margin)
        lo = np.zeros(self.dim)
        L = np.full(self.dim, n * dx)
        lo[1] = -t
        L[1] = self.gap + 2 * t
        periodic = np.ones(self.dim, dtype=bool)
        periodic[1] = False
        clo, chi = lo.copy(), lo + L
        clo[1], chi[1] = 0.0, self.gap
        return Domain(lo, L, periodic, clo, chi)

    def signed_distance(self, points):
        y = np.asarray(points)[:, 1]
        return np.minimum(y, self.gap - y)

    @property
    def porosity(self):
        return 1.0     # the cell is the gap

    def flow_scales(self):
        # plane Poiseuille flow: u_max = 1.5 U
        return FlowScales(self.gap, "peak", 1.5, "Re = u_max gap / nu (Morris et al. 1997)")

    def describe(self):
        return {"type": self.name, "gap": self.gap}

    def permeability_estimate(self):
        return self.exact_permeability()

    # --- reference solution -------------------------------------------------------------
    def exact_permeability(self):
        """k = gap^2 / 12 for plane Poiseuille flow, superficial over the gap."""
        return self.gap**2 / 12.0


@hookimpl
def porosph_geometries():
    return [GeometrySpec(
        "plates", Plates,
        params={
            "gap": Field(float, **in_range(*LENGTH, "distance between the wetted plate "
                                                     "surfaces, m")),
            "length": Field((float, type(None)), None, **in_range(
                *LENGTH, "periodic length along the plates, m; null: the minimum")),
        },
        description="two parallel plates normal to y, wetted surfaces at y = 0 and y = gap",
        example={"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 12})]
