"""Built-in boundary models for solid walls (docs/boundaries.md)."""
from numba import njit

from porosph.boundaries import BoundarySpec, BoundaryTerms
from porosph.schema import Field
from porosph.hookspec import hookimpl


@njit(cache=True, inline="always")
def rigid_factor(d_fluid, d_solid, params):
    # Plain rigid particles: the solid particle's velocity is the wall's (zero), beta = 1.
    return 1.0


@njit(cache=True, inline="always")
def morris_factor(d_fluid, d_solid, params):
    # Morris, Fox & Zhu (1997), sec. 2.4: fictitious solid velocity v_B = -(d_B/d_a) v_a, so
    # v_aB = (1 + d_B/d_a) v_a, with the ratio capped: beta = min(beta_max, 1 + d_B/d_a).
    # A solid particle on the fluid side of the tangent plane (d_B <= 0) keeps v_B = 0.
    cap = params[0]
    if d_solid <= 0.0:
        return 1.0
    d_a = d_fluid if d_fluid > 1e-300 else 1e-300
    beta = 1.0 + d_solid / d_a
    return beta if beta < cap else cap


# Mirror ghosts: solid particle j carries the flow continued through the wall,
# vsol_j = sum_k g_jk v_k, the quadratic through the no-slip wall and two MLS samples along
# its normal evaluated at its depth (porosph.boundaries.mirror, which computes the static
# weights g; Marrone et al. 2011's fixed ghosts where only one sample fits), and the pair's
# velocity difference is v_i - vsol_j; ds_j (static data) bounds the damping.
MIRROR_TERMS = BoundaryTerms(
    solid_pass="""\
gptr = P.g_ptr
gidx = P.g_idx
gw = P.g_w
for js in prange(xs.shape[0]):
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    for kk in range(gptr[js], gptr[js + 1]):
        k = gidx[kk]
        w = gw[kk]
        u0 += w * vf[k, 0]
        u1 += w * vf[k, 1]
        if D == 3:
            u2 += w * vf[k, 2]
    vsol[js, 0] = u0
    vsol[js, 1] = u1
    vsol[js, 2] = u2""",
    solid_velocity="w0 = vi0 - vsol[j, 0]\nw1 = vi1 - vsol[j, 1]\nw2 = vi2 - vsol[j, 2]",
    damping="beta = ds[j]")


def kernel_sum_depths(engine, scene):
    """Depth of every solid particle below the wall from kernel sums (holmes)."""
    engine.module.solid_kernel_distances(engine.S, engine.P, engine.P.ds)
    return engine.P


def _mirror_static(engine, scene):
    from porosph.boundaries.mirror import static_data
    return static_data(engine, scene)


def _mirror_hint(engine, particles):
    from porosph.boundaries.mirror import instability_hint
    return instability_hint(engine, particles)


def _cap_ok(v):
    return v is None or v >= 1.0


def _pressure(default):
    return Field(str, default, choices=("fixed", "extrapolated", "adjoint"),
                 doc="solid pressure: fixed p(rho0); extrapolated from the fluid each step "
                     "(Adami, Hu & Adams 2012, eq. 27); or adjoint: extrapolated, with the "
                     "matching term in the continuity equation, which keeps the acoustics "
                     "energy-stable (docs/choices.md, 'Solid pressure'); defaults chosen by "
                     "measurement")


PRESSURE = _pressure("extrapolated")


def _cap(default, doc):
    return Field((float, type(None)), default, check=_cap_ok, allowed=">= 1 or null (no cap)",
                 doc=doc)


@hookimpl
def porosph_boundaries():
    return [
        BoundarySpec("rigid", rigid_factor, wall_distance="none",
                     description="rigid solid particles at rest (v = 0), as in the seed poster"),
        BoundarySpec(
            "morris", morris_factor, wall_distance="geometry",
            description="Morris 1997 no-slip: fictitious velocities extrapolated across the "
                        "wall tangent plane, ratio capped",
            reference="Morris, Fox & Zhu (1997) J. Comput. Phys. 136:214, sec. 2.4",
            params={"cap": _cap(6.0, "cap beta_max on 1 + d_B/d_a (Morris used 1.5); default "
                                     "chosen by measurement, docs/choices.md"),
                    "pressure": PRESSURE},
        ),
        BoundarySpec(
            "mirror", None, wall_distance="none", terms=MIRROR_TERMS, static_data=_mirror_static,
            instability_hint=_mirror_hint, needs_fixed_particles=True,
            description="mirror ghosts: each solid particle carries the flow continued "
                        "through the wall, the quadratic through the no-slip wall and the "
                        "fluid velocity sampled (quadratic MLS) at two points along its "
                        "normal, or along a tilted line where the normal has no room; "
                        "fixed-particle modes (creeping, eulerian)",
            reference="Marrone et al. (2011) Comput. Methods Appl. Mech. Engrg. 200:1526, "
                      "sec. 4 (fixed ghost particles); porosph.boundaries.mirror",
            params={"pressure": _pressure("adjoint")},
        ),
        BoundarySpec(
            "holmes", morris_factor, wall_distance="kernel_sum", static_data=kernel_sum_depths,
            description="Holmes, Williams & Tilke 2011 (as read from secondary sources): Morris "
                        "extrapolation with wall distances from kernel sums, "
                        "d = kappa h (2 chi - 1); needs no geometry",
            reference="Holmes, Williams & Tilke (2011) IJNAMG 35:419; reading: docs/boundaries.md",
            params={"cap": _cap(1.5, "cap beta_max on 1 + d_B/d_a (1.5 in the sources)"),
                    "pressure": PRESSURE},
        ),
    ]
