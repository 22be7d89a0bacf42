"""Navier slip walls: the tangential fluid velocity at the wall is proportional to the wall
shear, u_t = b du_t/dn (Navier 1823; Lauga, Brenner & Stone 2007, Handbook of Experimental
Fluid Mechanics, ch. 19, eq. 19.1), with slip length b >= 0; the normal velocity vanishes.
Gas flows at finite Knudsen number (b ~ lambda, the mean free path) and hydrophobic surfaces
need it.

The model extends Morris, Fox & Zhu (1997, sec. 2.4): the fluid particle a at distance d_a
from the wall and the solid particle B at depth d_B behind the tangent plane at a's wall point.
Continuing the near-wall profile linearly through the wall,

- tangential: u(s) = u_a (b + s) / (b + d_a), s the distance from the wall into the fluid, so
  u_B = u_a (b - d_B) / (b + d_a) and v_aB,t = beta_t v_a,t with beta_t = (d_a + d_B) / (b + d_a);
- normal (no penetration): v_aB,n = beta_n v_a,n with beta_n = 1 + d_B / d_a (Morris' factor);

both capped at ``cap`` as Morris' factor is. b = 0 is Morris' no-slip wall; b -> infinity a
free-slip wall. The model is written only through porosph's public plugin API
(porosph.boundaries.BoundaryTerms): it contributes its pair term and damping factor as source,
and nothing under porosph/engine/ knows it.
"""
from __future__ import annotations

from numba import njit

from porosph import hookimpl
from porosph.boundaries import BoundarySpec, BoundaryTerms
from porosph.boundaries.builtin import PRESSURE
from porosph.schema import Field


@njit(cache=True, inline="always")
def slip_factors(d_fluid, d_solid, params):
    """(beta_n, beta_t) of the pair; params = [slip length b (m), cap]."""
    b = params[0]
    cap = params[1]
    if d_solid <= 0.0:                 # B on the fluid side of the tangent plane: v_B = 0
        return 1.0, 1.0
    d_a = d_fluid if d_fluid > 1e-300 else 1e-300
    bn = 1.0 + d_solid / d_a
    bt = (d_a + d_solid) / (b + d_a)
    return (bn if bn < cap else cap), (bt if bt < cap else cap)


TERMS = BoundaryTerms(
    # v_aB = beta_t v_a + (beta_n - beta_t) (v_a . n) n, n the wall normal at a (into the fluid)
    solid_velocity="""\
bn, bt = slip_factors(dwall, r0 * n0 + r1 * n1 + r2 * n2 - dwall, P.bnd)
vn = (vi0 * n0 + vi1 * n1 + vi2 * n2) * (bn - bt)
w0 = bt * vi0 + vn * n0
w1 = bt * vi1 + vn * n1
w2 = bt * vi2 + vn * n2""",
    # the larger factor bounds the pair's viscous damping rate
    damping="""\
bn, bt = slip_factors(dwall, r0 * n0 + r1 * n1 + r2 * n2 - dwall, P.bnd)
beta = bn if bn > bt else bt""",
    functions={"slip_factors": slip_factors})


def _nonneg(v):
    return v >= 0


def _cap_ok(v):
    return v is None or v >= 1.0


SPEC = BoundarySpec(
    "navier_slip", None, wall_distance="geometry", terms=TERMS,
    description="Navier slip wall u_t = b du_t/dn (slip length b), no penetration; Morris-type "
                "extrapolation across the wall tangent plane",
    reference="Navier (1823); Lauga, Brenner & Stone (2007) eq. 19.1; Morris, Fox & Zhu (1997) "
              "sec. 2.4",
    params={"slip_length": Field(float, 0.0, check=_nonneg, allowed=">= 0",
                                 doc="slip length b, m (0: no slip)"),
            "cap": Field((float, type(None)), 6.0, check=_cap_ok, allowed=">= 1 or null",
                         doc="cap on both extrapolation factors (as morris' cap)"),
            "pressure": PRESSURE})


@hookimpl
def porosph_boundaries():
    return [SPEC]


def slip_poiseuille_permeability(gap: float, slip_length: float) -> float:
    """k of plane Poiseuille flow with slip length b on both walls: u(y) = f/(2 nu)
    (y (gap - y) + b gap), superficial over the gap, k = gap^2 / 12 + b gap / 2."""
    return gap * gap / 12.0 + slip_length * gap / 2.0


def slip_poiseuille_velocity(y, gap, slip_length, nu, force):
    """The steady profile u(y) = f / (2 nu) (y (gap - y) + b gap)."""
    return force / (2.0 * nu) * (y * (gap - y) + slip_length * gap)
