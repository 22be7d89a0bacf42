"""Boundary models: how a fluid particle a and a solid (wall) particle B form the velocity
difference of the viscous term, written as the model's own terms of the generated pass.

A model is a :class:`BoundarySpec`. Its :class:`BoundaryTerms` are Python source that the engine
pastes into the fused pass unchanged (docs/plugins.md lists the names in scope):

- ``solid_velocity`` sets ``w0, w1, w2``, the velocity difference v_a - v_B of the pair;
- ``damping`` sets ``beta``, the factor of the pair's share of the viscous diagonal (which
  bounds the time step);
- ``solid_pass`` (optional) runs once per evaluation over the solid particles before the fluid
  loop, e.g. to form ghost velocities ``vsol`` from the fluid;
- ``functions`` names the top-level jitted helpers the snippets call.

``wall_distance`` says which wall distance the engine computes for the fluid particle:
``"geometry"`` (``dwall`` and the unit normal ``n0, n1, n2`` interpolated from the distance
field), ``"kernel_sum"`` (``dwall`` = kappa h (2 chi - 1) from kernel sums, and ``ds[j]`` the
solid particle's depth) or ``"none"``; models that need no distance never pay for one.
``static_data`` fixes per-solid-particle data once per run (``ds``, ``vsol``, the CSR operator
``g_ptr, g_idx, g_w`` over fluid particles).

The factor models of Morris, Fox & Zhu (1997, sec. 2.4), ``v_aB = beta v_a`` with
``beta = factor(d_a, d_B, params)`` (d_a the fluid particle's distance to the wall, d_B the
solid particle's depth behind the tangent plane at the wall point nearest to a), need only the
jitted ``factor``: :func:`factor_terms` writes their terms.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BoundaryTerms:
    """The source a boundary model contributes to the generated pass."""
    solid_velocity: str                # sets w0, w1, w2 = v_a - v_B for solid partner j
    damping: str                       # sets beta, the viscous-diagonal factor of the pair
    solid_pass: str = ""               # once per evaluation, before the fluid loop
    functions: dict = field(default_factory=dict)   # name in the snippets -> jitted function


# d_B of each wall-distance source: the depth of j behind the tangent plane at the wall point
# nearest to i (geometry), the solid particle's own depth (kernel sums), none.
_DEPTH = {"geometry": "r0 * n0 + r1 * n1 + r2 * n2 - dwall",
          "kernel_sum": "ds[j]", "none": None}


def factor_terms(factor, wall_distance: str) -> BoundaryTerms:
    """Terms of a factor model: v_aB = beta v_a, beta = factor(d_a, d_B, params)."""
    depth = _DEPTH[wall_distance]
    beta = (f"beta = wall_factor(dwall, {depth}, P.bnd)" if depth
            else "beta = wall_factor(0.0, 0.0, P.bnd)")
    return BoundaryTerms(
        solid_velocity=f"{beta}\nw0 = beta * vi0\nw1 = beta * vi1\nw2 = beta * vi2",
        damping=beta, functions={"wall_factor": factor})


@dataclass(frozen=True)
class BoundarySpec:
    name: str
    factor: object                 # jitted factor(d_fluid, d_solid, params) -> beta, or None
                                   # for a model that gives its own terms
    wall_distance: str             # "none", "geometry" (signed distance) or "kernel_sum"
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
    terms: BoundaryTerms | None = None   # None: factor_terms(factor, wall_distance)

    @property
    def pass_terms(self) -> BoundaryTerms:
        return self.terms if self.terms is not None else factor_terms(self.factor,
                                                                      self.wall_distance)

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
