"""A periodic box of fluid with no solid: for speed benchmarks and invariant tests."""
from __future__ import annotations

import numpy as np

from porosph.schema import LENGTH, Field, in_range
from porosph.geometry import Domain, FlowScales, Geometry, GeometrySpec
from porosph.hookspec import hookimpl


class Box(Geometry):
    name = "box"

    def __init__(self, dim: int, size: float):
        super().__init__(dim)
        self.size = float(size)

    @property
    def reference_length(self):
        return self.size

    def domain(self, dx, margin):
        lo, L = np.zeros(self.dim), np.full(self.dim, self.size)
        return Domain(lo, L, np.ones(self.dim, dtype=bool), lo, lo + L)

    def signed_distance(self, points):
        # No wall anywhere: a large positive distance.
        return np.full(np.asarray(points).shape[0], 1.0e3 * self.size)

    @property
    def porosity(self):
        return 1.0

    def permeability_estimate(self):
        return None                      # no solid: no permeability

    def flow_scales(self):
        # the scale of a slit as wide as the box: u_max = f size^2 / (8 nu)
        return FlowScales(self.size, "peak", 1.5, "Re = u_max l / nu")

    def describe(self):
        return {"type": self.name, "size": self.size}


@hookimpl
def porosph_geometries():
    return [GeometrySpec("box", Box, params={
        "size": Field(float, **in_range(*LENGTH, "edge of the cube, m"))},
        description="periodic box of fluid, no solid (benchmarks, invariants)",
        example={"dimension": 2, "geometry": {"type": "box", "size": 1e-3}, "resolution": 12})]
