"""Boundary models: how a fluid particle a and a solid (wall) particle B form the velocity
difference of the viscous term.

For a static wall the engine uses ``v_aB = beta * v_a`` with ``beta = factor(d_a, d_B, params)``,
``d_a`` the fluid particle's distance to the wall and ``d_B`` the solid particle's distance to
the wall's tangent plane at the wall point nearest to ``a`` (Morris, Fox & Zhu 1997, sec. 2.4).
``wall_distance`` says where the distances come from: ``"geometry"`` (the geometry's signed
distance, interpolated at the fluid particle, and the tangent plane there), ``"kernel_sum"``
(d = kappa h (2 chi - 1) from the particles' kernel sums) or ``"none"``; models that need no
distances never pay for computing them. ``"mirror"`` replaces beta v_a by v_a - v_B with the
ghost velocity v_B of porosph.boundaries.mirror (the factor then only bounds the time step).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BoundarySpec:
    name: str
    factor: object                 # jitted factor(d_fluid, d_solid, params) -> beta
    wall_distance: str             # "none", "geometry" (signed distance), "kernel_sum" or
                                   # "mirror" (ghost velocities, porosph.boundaries.mirror)
    description: str = ""
    reference: str = ""
    params: dict = field(default_factory=dict)
    # static_data(engine, scene) -> Params: what the model fixes for the whole run from the
    # prepared engine (porosph.engine.prepare), e.g. ghost weights; None: nothing
    static_data: object = None
    # instability_hint(engine, particles) -> str: what the model adds to the diagnosis of a
    # run that went unstable ("" for nothing)
    instability_hint: object = None
    # the model interpolates at fixed images: it runs in the fixed-particle modes only
    needs_fixed_particles: bool = False

    @property
    def needs_wall_distance(self) -> bool:
        return self.wall_distance != "none"

    def make_params(self, options: dict) -> np.ndarray:
        vals = []
        for k, fld in self.params.items():
            if fld.type is str:          # structural options are compile-time, not numbers
                continue
            v = options[k]
            vals.append(np.inf if v is None else float(v))
        return np.array(vals or [0.0], dtype=np.float64)
