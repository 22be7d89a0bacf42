"""Source generation of the pair passes.

Every pair loop of the engine is the same periodic cell-list walk around a point; ``pairs``
emits it once with the loop body pasted in, so the interaction pass, the kernel-sum wall
distances and any future pass share one neighbour search. Structural choices are the
module's compile-time constants (``D``, ``WALL_DISTANCE``, ``HAS_SOLIDS``, ``ADVECT``): the
generated code has no branch on which plugin is in use; numba removes the dead ``if`` arms.
A boundary model contributes its own source (porosph.boundaries.BoundaryTerms): the velocity
difference of a fluid-solid pair, the factor of the viscous diagonal and an optional pass over
the solid particles before the fluid loop; the engine pastes them in unchanged.
"""
from __future__ import annotations

_LOOP = """\
for oz in range(ZLO, ZHI):
    cz = 0
    sz = 0.0
    if D == 3:
        cz, sz = neighbour_cell(c2, oz, 2, P)
        if cz < 0:
            continue
    for oy in range(-1, 2):
        cy, sy = neighbour_cell(c1, oy, 1, P)
        if cy < 0:
            continue
        for ox in range(-1, 2):
            cx, sx = neighbour_cell(c0, ox, 0, P)
            if cx < 0:
                continue
            c = cx + nc0 * (cy + nc1 * cz)
            st = {start}[c]
            for k in range(st, st + {count}[c]):
                j = {order}[k]
                r0 = xi0 - {x}[j, 0] + sx
                r1 = xi1 - {x}[j, 1] + sy
                r2 = (xi2 - {x}[j, 2] + sz) if D == 3 else 0.0
                rr2 = r0 * r0 + r1 * r1 + r2 * r2
                if rr2 >= rc2{skip}:
                    continue
"""


def _indent(text: str, n: int) -> str:
    return "\n".join((" " * n + ln) if ln.strip() else ln for ln in text.splitlines())


def _outdent(text: str, n: int) -> str:
    return "\n".join(ln[n:] if ln[:n].isspace() else ln for ln in text.splitlines())


# The same pairs on the fixed lattice of the creeping-flow mode: particles stay at their sites,
# so the neighbours of every particle are the same integer offsets, and r, |r|, W and
# (1/r) dW/dr are per-offset constants computed once. ``pad`` maps a lattice site to its
# particle: a fluid index >= 0, a solid index js as -js - 2, -1 for none (culled or absent),
# on the site lattice widened by the stencil's reach on each side (the periodic image's sites
# on a periodic axis, -1 off a closed one), so that a neighbour's entry is the particle's own
# plus the offset's constant ``poff``: no wrap test in the loop.
_STENCIL_LOOP = """\
gp = (g0 + pw0) + pn0 * ((g1 + pw1) + pn1 * (g2 + pw2))
for kk in range(noff):
    code = pad[gp + poff[kk]]
    if {test}:
        continue
    j = {index}
    r0 = roff[kk, 0]
    r1 = roff[kk, 1]
    r2 = roff[kk, 2]
    rr2 = rr2off[kk]
"""

# Per-pair kernel work the stencil replaces with its per-offset constants.
_STENCIL_SUBS = (("(rr2 * F / (rr2 + eta2))", "voff[kk]"),
                 ("fnorm * kernel_dfdq(rr * hinv) / rr", "Foff[kk]"),
                 ("whnorm * kernel_f(math.sqrt(rr2) * hinv)", "Woff[kk]"),
                 ("whnorm * kernel_f(rr * hinv)", "Woff[kk]"),
                 ("math.sqrt(rr2)", "rroff[kk]"))


def pairs(kind: str, body: str, indent: int, skip_self: bool = False,
          stencil: bool = False) -> str:
    """Loop over the fluid (``kind='f'``) or solid (``'s'``) neighbours j of the point
    (xi0, xi1, xi2) in cell (c0, c1, c2); binds j, r0, r1, r2 (r = x_i - x_j, minimum image on
    periodic axes) and rr2 for pairs inside the support, then runs ``body``. With ``stencil``
    the point is the lattice site (g0, g1, g2) of a fixed particle and the neighbours come from
    the lattice stencil (the offset 0 is not in it)."""
    if stencil:
        test, index = ("code < 0", "code") if kind == "f" else ("code > -2", "-code - 2")
        loop = _STENCIL_LOOP.format(test=test, index=index)
        for old, new in _STENCIL_SUBS:
            body = body.replace(old, new)
        assert "kernel_" not in body, body
        return _indent(loop + _indent(body.strip("\n"), 4), indent)
    names = {"f": ("xf", "f_start", "f_count", "f_order"),
             "s": ("xs", "s_start", "s_count", "s_order")}[kind]
    loop = _LOOP.format(x=names[0], start=names[1], count=names[2], order=names[3],
                        skip=" or j == i" if skip_self else "")
    return _indent(loop + _indent(body.strip("\n"), 16), indent)


def stencil_both(fluid_body: str, solid_body: str, indent: int, solid_test: str = "") -> str:
    """One walk of the fixed lattice's stencil for both kinds of neighbour: each site is read
    once and runs ``fluid_body`` (j a fluid index) or ``solid_body`` (j a solid index, where
    ``solid_test`` holds), instead of one walk per kind that skips the other's sites."""
    bodies = []
    for b in (fluid_body, solid_body):
        for old, new in _STENCIL_SUBS:
            b = b.replace(old, new)
        assert "kernel_" not in b, b
        bodies.append(_indent(b.strip("\n"), 4))
    loop = _STENCIL_LOOP.format(test="code == -1", index="code")
    both = ("if code >= 0:\n" + bodies[0] + "\n"
            + (f"elif {solid_test}:\n" if solid_test else "else:\n")
            + "    j = -code - 2\n" + bodies[1])
    return _indent(loop + _indent(both, 4), indent)


# The fluid neighbours of fixed solid particle i from the list built once for the stencil
# (porosph.engine.stencil_pairs: the same pairs in the same order as the stencil walk, without
# visiting the solid sites around it).
_SOLID_LIST_LOOP = """\
for kp in range(sptr[i], sptr[i + 1]):
    j = snbr[kp]
    kk = soff[kp]
    r0 = roff[kk, 0]
    r1 = roff[kk, 1]
    r2 = roff[kk, 2]
    rr2 = rr2off[kk]
"""


def solid_fluid_pairs(body: str, indent: int) -> str:
    """Loop over the fluid neighbours j of fixed solid particle i (creeping mode); binds j,
    kk, r0, r1, r2 and rr2 as the stencil walk does, then runs ``body``."""
    for old, new in _STENCIL_SUBS:
        body = body.replace(old, new)
    assert "kernel_" not in body, body
    return _indent(_SOLID_LIST_LOOP + _indent(body.strip("\n"), 4), indent)


PROLOGUE = """\
    xf = S.x
    vf = S.v
    rhof = S.rho
    pf = S.p
    f_start = S.cell_start
    f_count = S.cell_count
    f_order = S.order
    xs = P.xs
    ds = P.ds
    vsol = P.vsol
    s_start = P.s_start
    s_count = P.s_count
    s_order = P.s_order
    nf = xf.shape[0]
    h = P.h
    hinv = 1.0 / h
    rc = SUPPORT * h
    rc2 = rc * rc
    m = P.m
    nc0 = P.nc[0]
    nc1 = P.nc[1]
    whnorm = P.sigma_h                 # W = (sigma_d / h^d) f(q)
    fnorm = P.sigma_h * hinv           # dW/dr = (sigma_d / h^d) (1/h) df/dq"""

STENCIL_PROLOGUE = """
    off = ST.off
    roff = ST.r
    rr2off = ST.rr2
    rroff = ST.rr
    Foff = ST.F
    Woff = ST.W
    fsite = ST.fsite
    ssite = ST.ssite
    noff = off.shape[0]
    sptr = ST.s_ptr
    snbr = ST.s_nbr
    soff = ST.s_off
    pad = ST.pad
    poff = ST.poff
    pn0 = ST.pn[0]
    pn1 = ST.pn[1]
    pw0 = ST.pw[0]
    pw1 = ST.pw[1]
    pw2 = ST.pw[2]"""

SITE_OF_FLUID = """\
        g0 = fsite[i, 0]
        g1 = fsite[i, 1]
        g2 = fsite[i, 2]"""

CELL_OF_POINT = """\
        c0 = coord(xi0, P.lo[0], P.cs[0], nc0)
        c1 = coord(xi1, P.lo[1], P.cs[1], nc1)
        c2 = coord(xi2, P.lo[2], P.cs[2], P.nc[2]) if D == 3 else 0"""

# Morris et al. (1997): continuity eq. (4); pressure gradient and viscous term eq. (8).
FLUID_PAIR = """
rr = math.sqrt(rr2)
F = fnorm * kernel_dfdq(rr * hinv) / rr
v0 = vi0 - vf[j, 0]
v1 = vi1 - vf[j, 1]
v2 = (vi2 - vf[j, 2]) if D == 3 else 0.0
rhoj = rhof[j]
if TVF:
    # Transport-velocity formulation (Adami, Hu & Adams 2013, J. Comput. Phys. 241, 292):
    # particles move with vt = v + dvt, dvt from the background pressure's push
    # -p_b sum_j m_j (1/rho_i^2 + 1/rho_j^2) grad_i W_ij (their eq. 13, in the pair form of
    # Morris et al.'s pressure term); the density follows their motion (Morris eq. 4 with vt,
    # the time derivative of the summation density the paper uses)
    dr += m * ((ti0 - vtf[j, 0]) * r0 + (ti1 - vtf[j, 1]) * r1
               + (((ti2 - vtf[j, 2]) * r2) if D == 3 else 0.0)) * F
    if TVF_CORRECTION == 1:
        # the paper's stress term (1/rho) div A, A = rho v (vt - v) (their eq. 8):
        # sum_j m_j (A_i / rho_i^2 + A_j / rho_j^2) . grad_i W_ij
        ej = ((vtf[j, 0] - vf[j, 0]) * r0 + (vtf[j, 1] - vf[j, 1]) * r1
              + (((vtf[j, 2] - vf[j, 2]) * r2) if D == 3 else 0.0)) * irho[j]
        ei = (ei0 * r0 + ei1 * r1 + ei2 * r2) * irhoi
        fa = m * F
        a0 += fa * (vi0 * ei + vf[j, 0] * ej)
        a1 += fa * (vi1 * ei + vf[j, 1] * ej)
        if D == 3:
            a2 += fa * (vi2 * ei + vf[j, 2] * ej)
    elif TVF_CORRECTION == 2:
        # the velocity seen from a particle that moves with vt: + ((vt - v) . grad) v (the
        # advective form; the difference form of the SPH gradient as in ADVECT)
        adv = -m * irho[j] * (ei0 * r0 + ei1 * r1 + ei2 * r2) * F
        a0 += adv * v0
        a1 += adv * v1
        a2 += adv * v2
    fb = -m * pb * (irhoi * irhoi + irho[j] * irho[j]) * F
    b0 += fb * r0
    b1 += fb * r1
    b2 += fb * r2
else:
    dr += m * (v0 * r0 + v1 * r1 + v2 * r2) * F
fp = -m * (pi_r2 + pr2[j]) * F
fv = m * two_mu * irhoi * irho[j] * (rr2 * F / (rr2 + eta2))
a0 += fp * r0 + fv * v0
a1 += fp * r1 + fv * v1
a2 += fp * r2 + fv * v2
if ADVECT:
    # Eulerian advection on fixed particles (Lind & Stansby 2016, J. Comput. Phys. 326, 290,
    # eqs. (3)-(4); the difference form of the SPH gradient, Monaghan 2005, eq. (2.13)):
    # -(v_i . grad) v_i = sum_j (m_j / rho_j) (v_i - v_j) (v_i . grad_i W_ij),
    # -(v_i . grad) rho_i = sum_j (m_j / rho_j) (rho_i - rho_j) (v_i . grad_i W_ij)
    adv = m * irho[j] * (vi0 * r0 + vi1 * r1 + vi2 * r2) * F
    a0 += adv * v0
    a1 += adv * v1
    a2 += adv * v2
    dr += adv * (rhoi - rhoj)
if WALL_DISTANCE == 2:
    wf += whnorm * kernel_f(rr * hinv)
"""

KERNEL_SUM = "wsum += whnorm * kernel_f(math.sqrt(rr2) * hinv)"

ADAMI_SUM = """
w = whnorm * kernel_f(math.sqrt(rr2) * hinv)
wsum += w
psum += pf[j] * w
gsum += rhof[j] * (body[0] * r0 + body[1] * r1 + body[2] * r2) * w
"""

# With ``pressure: adjoint`` the solid particle also collects the density rate it would have
# as a particle at rest, Q_s = sum_f m_f (v_f . (x_f - x_s)) F_fs (Morris et al. 1997, eq. 4
# with v_s = 0; here r = x_s - x_f), for the continuity equation's adjoint term (SOLID_PAIR).
ADJOINT_SUM = """
rr = math.sqrt(rr2)
F = fnorm * kernel_dfdq(rr * hinv) / rr
if TVF:                        # the velocities the particles move with (FLUID_PAIR)
    qs -= m * (vtf[j, 0] * r0 + vtf[j, 1] * r1 + ((vtf[j, 2] * r2) if D == 3 else 0.0)) * F
else:
    qs -= m * (vf[j, 0] * r0 + vf[j, 1] * r1 + ((vf[j, 2] * r2) if D == 3 else 0.0)) * F
"""

# A static wall: v_j = 0 in the continuity equation; the boundary model's own term
# (porosph.boundaries.BoundaryTerms.solid_velocity, pasted at $SOLID_VELOCITY) forms the
# velocity difference w = v_i - v_j of the viscous term.
SOLID_PAIR = """
rr = math.sqrt(rr2)
F = fnorm * kernel_dfdq(rr * hinv) / rr
$SOLID_VELOCITY
if TVF:
    # a static solid particle: vt_j = v_j = 0 (its A_j vanishes); the background pressure
    # pushes the fluid off the wall as off any particle (FLUID_PAIR)
    dr += m * (ti0 * r0 + ti1 * r1 + ti2 * r2) * F
    if TVF_CORRECTION == 1:           # the stress term's A_i (a solid particle's A_j = 0)
        ei = (ei0 * r0 + ei1 * r1 + ei2 * r2) * irhoi * m * F
        a0 += vi0 * ei
        a1 += vi1 * ei
        a2 += vi2 * ei
    elif TVF_CORRECTION == 2:         # the advective form, w the wall model's v_i - v_j
        adv = -m / rho0 * (ei0 * r0 + ei1 * r1 + ei2 * r2) * F
        a0 += adv * w0
        a1 += adv * w1
        a2 += adv * w2
    fb = -m * pb * (irhoi * irhoi + irho0 * irho0) * F
    b0 += fb * r0
    b1 += fb * r1
    b2 += fb * r2
else:
    dr += m * (vi0 * r0 + vi1 * r1 + vi2 * r2) * F
if SOLID_PRESSURE == 2:
    # the adjoint of the extrapolated solid pressure (_solid_pressure_pass): the density rate
    # Q_s the static solid particle j would have, handed back to the fluid particles its
    # pressure is extrapolated from, with the same weights W_jf / sum_f W_jf (qsol_j =
    # Q_j / sum_f W_jf). The linearised acoustic pair (v, rho) is then skew in the energy
    # norm, as it is with fixed p_s: without it p_s feeds pressure from one fluid particle to
    # another through the wall with no matching mass flux (docs/choices.md, "Solid pressure").
    dr += whnorm * kernel_f(rr * hinv) * qsol[j]
if SOLID_PRESSURE >= 1:
    fp = -m * (pi_r2 + psol[j] * inv_rho0_2) * F
else:
    fp = -m * (pi_r2 + ps_r2) * F
fv = m * two_mu * irhoi * irho0 * (rr2 * F / (rr2 + eta2))
a0 += fp * r0 + fv * w0
a1 += fp * r1 + fv * w1
a2 += fp * r2 + fv * w2
if ADVECT:
    # the solid particle carries the boundary model's velocity (v_i - v_j = w, the same
    # extrapolation the viscous term uses) and rho_j = rho0
    adv = m / rho0 * (vi0 * r0 + vi1 * r1 + vi2 * r2) * F
    a0 += adv * w0
    a1 += adv * w1
    a2 += adv * w2
    dr += adv * (rhoi - rho0)
"""


# The wall distance d_a (and normal) of fluid particle i, where the boundary model needs it;
# ``near`` says whether any solid particle can be inside its support.
def wall_distance_src(stencil: bool) -> str:
    return """\
            dwall = 0.0
            n0 = 0.0
            n1 = 0.0
            n2 = 0.0
            near = True
            if WALL_DISTANCE == 1:
                dwall, n0, n1, n2 = wall_distance(xi0, xi1, xi2, P)
                near = dwall < rc
            elif WALL_DISTANCE == 2:
                # wall distance from kernel sums, d = kappa h (2 chi - 1), chi the fluid share
                # of the particle's kernel sum (docs/boundaries.md)
                wsum = 0.0
""" + pairs("s", KERNEL_SUM, 16, stencil=stencil) + """
                near = wsum > 0.0
                dwall = rc * (2.0 * wf / (wf + wsum) - 1.0)
                if dwall < 0.01 * rc:
                    dwall = 0.01 * rc"""


WALL_DISTANCE = wall_distance_src(False)


def _solid_pressure_pass(stencil: bool, pressure: bool = True, adjoint=True) -> str:
    """The pass over solid particles before the fluid loop: the extrapolated solid pressure
    (``pressure``) and, with ``pressure: adjoint`` and ``adjoint``, the density rate each solid
    particle would have (qsol). The split step's density pass needs only the latter, from its
    own velocities; its acceleration pass only the former."""
    cell_s = "" if stencil else _indent(CELL_OF_POINT, 4) + "\n"
    if pressure and adjoint:
        # ``adjoint`` is a condition: the fixed lattice's pass skips Q_s when its caller (the
        # split step) takes the density rate from its own pass (one loop for both, a branch
        # on a loop-invariant flag rather than a second parallel loop to compile)
        test = "SOLID_PRESSURE >= 1"
        cond = "SOLID_PRESSURE == 2" + ("" if adjoint is True else f" and {adjoint}")
        body = ADAMI_SUM + f"if {cond}:\n" + _indent(ADJOINT_SUM.strip("\n"), 4)
    elif pressure:
        test = "SOLID_PRESSURE >= 1"
        body = ADAMI_SUM
    else:
        test = "SOLID_PRESSURE == 2"
        body = ("\nw = whnorm * kernel_f(math.sqrt(rr2) * hinv)\nwsum += w\n"
                + ADJOINT_SUM)
    sums = ("            psum = 0.0\n            gsum = 0.0\n" if pressure else "") \
        + ("            qs = 0.0\n" if adjoint else "")
    store = ("            psol[i] = (psum + gsum) / wsum if wsum > 0.0 else P.ps\n"
             if pressure else "")
    if adjoint:
        cond = "SOLID_PRESSURE == 2" + ("" if adjoint is True else f" and {adjoint}")
        store += (f"            if {cond}:\n"
                  "                qsol[i] = qs / wsum if wsum > 0.0 else 0.0\n")
    return f"""\
    if {test}:
        # Solid pressure extrapolated from the fluid, Adami, Hu & Adams (2012),
        # J. Comput. Phys. 231, 7057, eq. (27) for a static wall:
        # p_s = (sum_f p_f W_sf + f . sum_f rho_f (x_s - x_f) W_sf) / sum_f W_sf;
        # with pressure: adjoint also qsol_s = Q_s / sum_f W_sf (ADJOINT_SUM)
        for i in prange(xs.shape[0]):
            xi0 = xs[i, 0]
            xi1 = xs[i, 1]
            xi2 = xs[i, 2] if D == 3 else 0.0
{cell_s}            wsum = 0.0
{sums}{solid_fluid_pairs(body, 12) if stencil else pairs("f", body, 12)}
{store}"""


def _interact(fastmath: bool, stencil: bool, one_walk: bool, terms) -> str:
    """The fused pass (pressures, solid pressures, density rate and acceleration), walking
    cells (``interact(S, P)``) or the fixed lattice's stencil (``interact_fixed(S, P, ST,
    density)``). The fixed lattice's split step uses only the acceleration of this pass and
    takes the density rate from its own pass (``density_rate_fixed``), so with ``density``
    false the solid pass skips the adjoint's Q_s, which only the density rate uses; the
    density rate this pass then leaves in S.drho is not the step's and is overwritten."""
    fluid_loop = pairs("f", FLUID_PAIR, 8, skip_self=True, stencil=stencil)
    solid_pair = SOLID_PAIR.replace("$SOLID_VELOCITY", terms.solid_velocity.strip("\n"))
    solid_loop = pairs("s", solid_pair, 16, stencil=stencil)
    neighbours = f"""\
        # ---- fluid neighbours ----------------------------------------------------------
{fluid_loop}
        # ---- solid neighbours (static wall) --------------------------------------------
        if HAS_SOLIDS:
{wall_distance_src(stencil)}
            if near:
{solid_loop}"""
    if stencil and one_walk:
        # one walk for both kinds where the wall needs no fluid sum first
        neighbours = f"""\
{_outdent(wall_distance_src(stencil), 4)}
{stencil_both(FLUID_PAIR, solid_pair, 8, solid_test="near")}"""
    name, args = ("interact_fixed", "S, P, ST, density") if stencil else ("interact", "S, P")
    solid_pass = _solid_pressure_pass(stencil, adjoint="density" if stencil else True)
    # the boundary model's own pass over the solid particles (e.g. mirror ghost velocities)
    boundary_pass = (_indent(terms.solid_pass.strip("\n"), 4) + "\n") if terms.solid_pass \
        else ""
    cell = SITE_OF_FLUID if stencil else CELL_OF_POINT
    voff = ("    voff = np.empty(noff)\n    for kk in range(noff):\n"
            "        voff[kk] = rr2off[kk] * Foff[kk] / (rr2off[kk] + eta2)\n") if stencil else ""
    return f'''
@njit(cache=True, parallel=True, fastmath={fastmath})
def {name}({args}):
    """Density rate and acceleration of every fluid particle in gather form (each particle
    sums over its own neighbours: no write conflicts, deterministic). Arrays are unpacked
    from the namedtuples before prange: numba's parfors drop writes made through a tuple
    attribute inside a prange body."""
{PROLOGUE}{STENCIL_PROLOGUE if stencil else ""}
    af = S.a
    drf = S.drho
    body = P.body
    two_mu = 2.0 * P.mu
    eta2 = P.eta2
    rho0 = P.rho0
    wself = whnorm * kernel_f(0.0)      # the particle's own kernel value W(0)
    # per particle p / rho^2 and 1 / rho, and on the lattice the viscous factor
    # r^2 F / (r^2 + eta^2) per offset: no division inside the pair loops (28% of the
    # fixed pass on a 64^3 scan)
    pr2 = np.empty(nf)
    irho = np.empty(nf)
    for i in prange(nf):
        pf[i] = eos_pressure(rhof[i], P.eos)
        pr2[i] = pf[i] / (rhof[i] * rhof[i])
        irho[i] = 1.0 / rhof[i]
{voff}    ps_r2 = P.ps / (rho0 * rho0)
    inv_rho0_2 = 1.0 / (rho0 * rho0)
    irho0 = 1.0 / rho0
    psol = P.psol
    qsol = P.qsol
    vtf = S.vt
    atf = S.at
    pb = P.pb
    if TVF and (vtf.shape[0] != nf or atf.shape[0] != nf):
        raise ValueError("transport velocity on: S.vt and S.at must hold every fluid "
                         "particle (porosph.engine.prepare.initial_state(..., transport=True))")
{solid_pass}{boundary_pass}    for i in prange(nf):
        xi0 = xf[i, 0]
        xi1 = xf[i, 1]
        xi2 = xf[i, 2] if D == 3 else 0.0
        vi0 = vf[i, 0]
        vi1 = vf[i, 1]
        vi2 = vf[i, 2] if D == 3 else 0.0
        rhoi = rhof[i]
        pi_r2 = pr2[i]
        irhoi = irho[i]
        ti0 = vi0
        ti1 = vi1
        ti2 = vi2
        ei0 = 0.0
        ei1 = 0.0
        ei2 = 0.0
        if TVF:
            ti0 = vtf[i, 0]
            ti1 = vtf[i, 1]
            ti2 = vtf[i, 2] if D == 3 else 0.0
            ei0 = ti0 - vi0
            ei1 = ti1 - vi1
            ei2 = ti2 - vi2
{cell}
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        b0 = 0.0
        b1 = 0.0
        b2 = 0.0
        dr = 0.0
        wf = wself
{neighbours}
        af[i, 0] = a0 + body[0]
        af[i, 1] = a1 + body[1]
        if D == 3:
            af[i, 2] = a2 + body[2]
        drf[i] = dr
        if TVF:
            atf[i, 0] = b0
            atf[i, 1] = b1
            if D == 3:
                atf[i, 2] = b2
'''


# Creeping-flow mode (Re -> 0): the particles stay at their initial sites, so the Lagrangian
# advection the scene does not need is not computed and pairs come from the lattice stencil.
# The velocity and density are advanced with the integrator's kicks (Stormer-Verlet without
# its drift; the second half kick of one step and the first of the next are one loop).
FIXED_CHUNK = """

@njit(cache=True, parallel=True)
def run_chunk_fixed(nsteps, dt, S, P, ST):
    vf, rhof, af, drhof = S.v, S.rho, S.a, S.drho
    nf = vf.shape[0]
    half = 0.5 * dt
    if nsteps <= 0:
        return
    # a run-time bool, typed as the one Python passes (a literal True would be typed
    # Literal[bool] and compile interact_fixed a second time)
    density = nsteps > 0
    for i in prange(nf):
        for d in range(D):
            vf[i, d] += half * af[i, d]
        rhof[i] += half * drhof[i]
    for step in range(nsteps):
        interact_fixed(S, P, ST, density)
        w = half if step == nsteps - 1 else dt
        for i in prange(nf):
            for d in range(D):
                vf[i, d] += w * af[i, d]
            rhof[i] += w * drhof[i]
"""


# The continuity equation alone (Morris et al. 1997, eq. 4; with ADVECT the Eulerian term of the
# fused pass too), for the split steps below: a solid neighbour carries v_j = 0, rho_j = rho0.
DENSITY_RATE_FLUID = """
rr = math.sqrt(rr2)
F = fnorm * kernel_dfdq(rr * hinv) / rr
vr = vi0 * r0 + vi1 * r1 + vi2 * r2
rhoj = rhof[j]
if TVF:
    # the transport velocities the particles move with (FLUID_PAIR)
    dr += m * (ti0 * r0 + ti1 * r1 + ti2 * r2
               - (vtf[j, 0] * r0 + vtf[j, 1] * r1 + ((vtf[j, 2] * r2) if D == 3 else 0.0))) * F
else:
    dr += m * (vr - (vf[j, 0] * r0 + vf[j, 1] * r1 + ((vf[j, 2] * r2) if D == 3 else 0.0))) * F
if ADVECT:
    dr += m / rhoj * vr * F * (rhoi - rhoj)
"""

DENSITY_RATE_SOLID = """
rr = math.sqrt(rr2)
F = fnorm * kernel_dfdq(rr * hinv) / rr
vr = vi0 * r0 + vi1 * r1 + vi2 * r2
if TVF:
    dr += m * (ti0 * r0 + ti1 * r1 + ti2 * r2) * F
else:
    dr += m * vr * F
if SOLID_PRESSURE == 2:
    dr += whnorm * kernel_f(rr * hinv) * qsol[j]      # the adjoint term (SOLID_PAIR)
if ADVECT:
    dr += m / rho0 * vr * F * (rhoi - rho0)
"""


def _density_rate(stencil: bool) -> str:
    """drho/dt alone from the current velocities, walking cells (``density_rate(S, P)``,
    moving particles) or the fixed lattice's stencil (``density_rate_fixed(S, P, ST)``)."""
    name, args = ("density_rate_fixed", "S, P, ST") if stencil else ("density_rate", "S, P")
    cell = SITE_OF_FLUID if stencil else CELL_OF_POINT
    neighbours = f"""\
{pairs("f", DENSITY_RATE_FLUID, 8, skip_self=True, stencil=stencil)}
        if HAS_SOLIDS:
{pairs("s", DENSITY_RATE_SOLID, 12, stencil=stencil)}"""
    if stencil:
        neighbours = f"""\
        if HAS_SOLIDS:
{stencil_both(DENSITY_RATE_FLUID, DENSITY_RATE_SOLID, 12)}
        else:
{_indent(neighbours, 4)}"""
    return f'''

@njit(cache=True, parallel=True)
def {name}({args}):
    """drho_i/dt of every fluid particle from the current positions and velocities: the
    density half of the split step."""
{PROLOGUE}{STENCIL_PROLOGUE if stencil else ""}
    drf = S.drho
    rho0 = P.rho0
    qsol = P.qsol
    vtf = S.vt
{_solid_pressure_pass(stencil, pressure=False)}    for i in prange(nf):
        xi0 = xf[i, 0]
        xi1 = xf[i, 1]
        xi2 = xf[i, 2] if D == 3 else 0.0
        vi0 = vf[i, 0]
        vi1 = vf[i, 1]
        vi2 = vf[i, 2] if D == 3 else 0.0
        rhoi = rhof[i]
        ti0 = vi0
        ti1 = vi1
        ti2 = vi2
        if TVF:
            ti0 = vtf[i, 0]
            ti1 = vtf[i, 1]
            ti2 = vtf[i, 2] if D == 3 else 0.0
{cell}
        dr = 0.0
{neighbours}
        drf[i] = dr
'''


# Symplectic Euler on the fixed lattice: the velocity kick first, then the density from the
# new velocities (Hairer, Lubich & Wanner 2006, Geometric Numerical Integration, sec. I.1.2,
# eq. (1.9)). The velocity-density pair is the acoustic system, which the one-pass kick above
# advances as forward Euler: stable only while viscous damping outweighs it (measured:
# dt c^2 / nu up to about 1). The split step is stable up to the acoustic CFL limit whatever
# c, for one extra walk of the stencil per step; the run picks it where dt c^2 / nu > 0.75.
FIXED_SPLIT_CHUNK = """

@njit(cache=True, parallel=True)
def run_chunk_fixed_split(nsteps, dt, S, P, ST):
    vf, rhof, af, drhof = S.v, S.rho, S.a, S.drho
    nf = vf.shape[0]
    density = nsteps < 0                # a run-time False (see run_chunk_fixed)
    for step in range(nsteps):
        interact_fixed(S, P, ST, density)
        for i in prange(nf):
            for d in range(D):
                vf[i, d] += dt * af[i, d]
        density_rate_fixed(S, P, ST)
        for i in prange(nf):
            rhof[i] += dt * drhof[i]
"""


def interact_source(fastmath: bool, one_walk: bool, terms) -> str:
    """The pair passes. ``one_walk``: the fixed lattice's fused pass reads fluid and solid
    neighbours in one stencil walk (solids present, walls that need no fluid sum before the
    solid pairs, i.e. not kernel-sum walls)."""
    return (_interact(fastmath, False, False, terms) + _interact(fastmath, True, one_walk, terms)
            + FIXED_CHUNK
            + _density_rate(True) + FIXED_SPLIT_CHUNK + _density_rate(False)
            + _solid_kernel_distances())


def _solid_kernel_distances() -> str:
    return f'''

@njit(cache=True)
def solid_kernel_distances(S, P, out):
    """Depth of every solid particle below the wall from kernel sums, d = kappa h (2 chi - 1),
    chi the solid share of its kernel sum (fluid at its current positions)."""
{PROLOGUE}
    for i in prange(xs.shape[0]):
        xi0 = xs[i, 0]
        xi1 = xs[i, 1]
        xi2 = xs[i, 2] if D == 3 else 0.0
{CELL_OF_POINT}
        wsum = 0.0
{pairs("f", KERNEL_SUM, 8)}
        wf = wsum
        wsum = 0.0
{pairs("s", KERNEL_SUM, 8)}
        d = rc * (2.0 * wsum / (wf + wsum) - 1.0)
        out[i] = d if d > 0.0 else 0.0
'''


VISC_DIAG_FLUID = """
rr = math.sqrt(rr2)
F = -fnorm * kernel_dfdq(rr * hinv) / rr
lam += m * two_mu / (rhoi * rhof[j]) * rr2 * F / (rr2 + eta2)
if WALL_DISTANCE == 2:
    wf += whnorm * kernel_f(rr * hinv)
"""

# The boundary model's damping factor (BoundaryTerms.damping, pasted at $DAMPING_FACTOR)
# scales the solid pair's share of the viscous diagonal.
VISC_DIAG_SOLID = """
rr = math.sqrt(rr2)
F = -fnorm * kernel_dfdq(rr * hinv) / rr
$DAMPING_FACTOR
lam += m * two_mu / (rhoi * P.rho0) * rr2 * F / (rr2 + eta2) * beta
"""


def viscous_diagonal_source(terms) -> str:
    """The diagonal of the viscous operator per fluid particle: the damping rate lambda_i of
    dv_i/dt = -lambda_i v_i + ..., which bounds the explicit time step (dt lambda < 2 for
    Stormer-Verlet on a damping term). Walls with beta > 1 raise it near the wall."""
    return f'''

@njit(cache=True)
def viscous_diagonal(S, P, out):
{PROLOGUE}
    two_mu = 2.0 * P.mu
    eta2 = P.eta2
    for i in prange(nf):
        xi0 = xf[i, 0]
        xi1 = xf[i, 1]
        xi2 = xf[i, 2] if D == 3 else 0.0
        rhoi = rhof[i]
{CELL_OF_POINT}
        lam = 0.0
        wf = whnorm * kernel_f(0.0)
{pairs("f", VISC_DIAG_FLUID, 8, skip_self=True)}
        if HAS_SOLIDS:
{WALL_DISTANCE}
            if near:
{pairs("s", VISC_DIAG_SOLID.replace("$DAMPING_FACTOR", terms.damping.strip(chr(10))), 16)}
        out[i] = lam
'''
