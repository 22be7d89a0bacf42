"""The compiled pass against a brute-force numpy evaluation of the same equations (Morris et
al. 1997, eqs. 4 and 8) over all pairs with periodic images: this checks the periodic cell-list
neighbour search (any axes periodic) and the pair formulas together."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import porosph as pph
from porosph.engine.prepare import initial_state
from porosph.engine.state import State


def make_sim(dim, kernel="wendland_c2", boundary="rigid", geometry=None, res=12):
    geometry = geometry or {"type": "plates", "gap": 1e-3}
    cfg = {"dimension": dim, "geometry": geometry, "resolution": res,
           "fluid": {"body_force": [2e-4] + [0.0] * (dim - 1)},
           "kernel": kernel, "boundary": boundary,
           "run": {"stop": "steps", "max_steps": 1}}
    sim = pph.Simulation.from_config(cfg)
    sim.prepare()
    return sim


def brute_force(sim, x, v, rho):
    """All pairs, minimum image on periodic axes."""
    P = sim.engine.P
    dim = x.shape[1]
    k = sim.kernel
    h, m, mu, eta2 = sim.plan.h, sim.engine.mass, sim.fluid.dynamic_viscosity, P.eta2
    eos = sim.eos
    p = np.array([eos.pressure(r, sim.engine.P.eos) for r in rho])
    L = P.L[:dim]
    per = P.per[:dim].astype(bool)
    xs = P.xs
    psol = np.full(len(xs), P.ps)
    if sim.config["boundary"].get("pressure") == "extrapolated":
        # Adami, Hu & Adams (2012) eq. 27, static wall
        for s_ in range(len(xs)):
            r = xs[s_] - x
            r[:, per] -= L[per] * np.round(r[:, per] / L[per])
            rr = np.linalg.norm(r, axis=1)
            w = np.where(rr < k.support * h, k.w(rr, h, dim), 0.0)
            if w.sum() > 0:
                psol[s_] = (np.sum(p * w) + np.sum(rho * (r @ P.body[:dim]) * w)) / w.sum()
    a = np.zeros_like(x)
    dr = np.zeros(len(x))
    for i in range(len(x)):
        for pts, vel, rhos, ps, solid in ((x, v, rho, p, False),
                                         (xs, np.zeros_like(xs), np.full(len(xs), P.rho0),
                                          psol, True)):
            r = x[i] - pts
            r[:, per] -= L[per] * np.round(r[:, per] / L[per])
            rr = np.linalg.norm(r, axis=1)
            sel = (rr < k.support * h) & (rr > 0)
            if not solid:
                sel[i] = False
            r, rr = r[sel], rr[sel]
            F = k.dwdr(rr, h, dim) / rr
            vij = v[i] - vel[sel]
            beta = 1.0
            if solid and sim.boundary.needs_wall_distance:
                yi = x[i, 1]
                gap = sim.scene.geometry.gap
                d_a, n = (yi, np.eye(dim)[1]) if yi < gap / 2 else (gap - yi, -np.eye(dim)[1])
                d_b = r @ n - d_a
                beta = np.array([sim.boundary.factor(d_a, db, sim.engine.P.bnd) for db in d_b])
                beta = beta[:, None]
            dr[i] += np.sum(m * np.sum(vij * r, axis=1) * F) if not solid else \
                np.sum(m * (r @ v[i]) * F)
            fp = -m * (p[i] / rho[i] ** 2 + ps[sel] / rhos[sel] ** 2) * F
            fv = m * 2 * mu / (rho[i] * rhos[sel]) * rr**2 * F / (rr**2 + eta2)
            a[i] += np.sum(fp[:, None] * r + (fv[:, None] * vij * beta), axis=0)
    a += P.body[:dim]
    return a, dr


def engine_pass(sim, x, v, rho):
    nf, dim = x.shape
    nc = int(np.prod(sim.engine.P.nc))
    S = State(x=x.copy(), v=v.copy(), rho=rho.copy(), a=np.zeros_like(x), drho=np.zeros(nf),
              p=np.zeros(nf), cell_of=np.zeros(nf, np.int64), cell_start=np.zeros(nc, np.int64),
              cell_count=np.zeros(nc, np.int64), order=np.zeros(nf, np.int64),
              vt=v.copy() if sim.engine.transport else np.zeros((0, dim)),
              at=np.zeros_like(x) if sim.engine.transport else np.zeros((0, dim)))
    P = sim.engine.P
    sim.engine.module.build_cells_arrays(P.xs, P, np.zeros(len(P.xs), np.int64), P.s_start, P.s_count,
                               P.s_order)
    sim.engine.module.build_cells(S, P)
    sim.engine.module.interact(S, P)
    return S.a, S.drho


# Each combination compiles an engine of its own: the default run checks the dynamic mode's
# default components (cubic_spline, morris) in 2D, -m slow the rest.
_PLATE_COMBOS = [pytest.param(d, k, b, marks=() if (d, k, b) == (2, "cubic_spline", "morris")
                              else pytest.mark.slow)
                 for d in (2, 3) for k in ("cubic_spline", "wendland_c2")
                 for b in ("rigid", "morris")]


@pytest.mark.parametrize("dim,kernel,boundary", _PLATE_COMBOS)
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_pass_equals_brute_force_plates(dim, kernel, boundary, seed):
    """Plates: periodic along x (and z), walls along y (non-periodic axis)."""
    sim = make_sim(dim, kernel, boundary, res=6 if dim == 3 else 10)
    rng = np.random.default_rng(seed)
    x = sim.particles.x_fluid + rng.uniform(-0.3, 0.3, sim.particles.x_fluid.shape) * sim.plan.dx
    lo, L = sim.engine.lo, sim.engine.L
    x[:, 1] = np.clip(x[:, 1], 0.05 * sim.plan.dx, sim.scene.geometry.gap - 0.05 * sim.plan.dx)
    per = sim.engine.periodic
    x[:, per] = lo[per] + np.mod(x[:, per] - lo[per], L[per])
    v = rng.normal(0, 1e-5, x.shape)
    rho = 1000.0 * (1 + rng.uniform(-0.01, 0.01, len(x)))
    a_e, dr_e = engine_pass(sim, x, v, rho)
    a_b, dr_b = brute_force(sim, x, v, rho)
    scale_a = np.abs(a_b).max()
    np.testing.assert_allclose(a_e, a_b, rtol=0, atol=1e-10 * scale_a)
    np.testing.assert_allclose(dr_e, dr_b, rtol=0, atol=1e-10 * np.abs(dr_b).max())


@pytest.mark.parametrize("dim", [2, pytest.param(3, marks=pytest.mark.slow)])
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_pass_equals_brute_force_fully_periodic(dim, seed):
    """A periodic box: every axis periodic, particles near every face see their images."""
    sim = make_sim(dim, "wendland_c2" if dim == 3 else "cubic_spline", "rigid",
                   geometry={"type": "box", "size": 1e-3}, res=10 if dim == 3 else 14)
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1e-3, sim.particles.x_fluid.shape)
    v = rng.normal(0, 1e-5, x.shape)
    rho = 1000.0 * (1 + rng.uniform(-0.01, 0.01, len(x)))
    a_e, dr_e = engine_pass(sim, x, v, rho)
    a_b, dr_b = brute_force(sim, x, v, rho)
    np.testing.assert_allclose(a_e, a_b, rtol=0, atol=1e-10 * np.abs(a_b).max())
    np.testing.assert_allclose(dr_e, dr_b, rtol=0, atol=1e-10 * np.abs(dr_b).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_momentum_conserved_in_periodic_box(dim):
    """No walls, no force: total momentum is conserved to round-off (pairwise antisymmetric
    forces, Morris 1997 eq. 8), starting from random positions and velocities."""
    sim = make_sim(dim, "wendland_c2", "rigid", geometry={"type": "box", "size": 1e-3},
                   res=10 if dim == 3 else 16)
    P = sim.engine.P._replace(body=np.zeros(3))
    S = initial_state(sim.particles.x_fluid, P.nc, 1000.0, np.float64, sim.engine.transport)
    rng = np.random.default_rng(7)
    S.x[:] += rng.uniform(-0.2, 0.2, S.x.shape) * sim.plan.dx
    S.v[:] = rng.normal(0, 1e-4, S.v.shape)
    sim.engine.module.wrap(S.x, P)
    sim.engine.module.build_cells(S, P)
    sim.engine.module.interact(S, P)
    p0 = (sim.engine.mass * S.v).sum(axis=0)
    sim.engine.module.run_chunk(300, sim.plan.dt, S, P)
    p1 = (sim.engine.mass * S.v).sum(axis=0)
    scale = sim.engine.mass * np.abs(S.v).sum()
    assert np.all(np.abs(p1 - p0) < 1e-12 * scale)
    assert np.abs(S.v).max() > 0  # something moved


def test_engine_compiled_once_and_cached_module_name():
    sim = make_sim(2)
    res = sim.run(quiet=True)
    assert res.steps == 1
    loop = sim.engine.module.run_chunk_fixed if res.mode == "creeping" else sim.engine.module.run_chunk
    assert len(loop.signatures) == 1
    if res.mode == "creeping":          # the stencil pass, once; the cell walk never compiled
        assert len(sim.engine.module.interact_fixed.signatures) == 1
        assert len(sim.engine.module.interact.signatures) == 0
    else:
        assert len(sim.engine.module.interact.signatures) == 1
    sim2 = make_sim(2)
    assert sim2.engine.module is sim.engine.module                     # same combination, same module
    sim3 = make_sim(2, kernel="cubic_spline")
    assert sim3.engine.module.__name__ != sim.engine.module.__name__   # another kernel, another module


@settings(max_examples=60, deadline=None)
@given(dim=st.sampled_from([2, 3]), n=st.lists(st.integers(1, 7), min_size=3, max_size=3),
       per=st.lists(st.booleans(), min_size=3, max_size=3), reach=st.integers(1, 3),
       seed=st.integers(0, 2**16))
def test_padded_site_map_reads_the_wrapped_site_of_every_offset(dim, n, per, reach, seed):
    """pad[gp + poff[kk]] (porosph.engine.prepare.padded_sites) is the site map's entry at
    the neighbour o of site g wrapped on periodic axes (as often as the reach needs), and -1
    off a closed axis: the pair loops' lookup without a wrap test."""
    from porosph.engine.prepare import padded_sites
    rng = np.random.default_rng(seed)
    n = np.array(n[:dim] + [1] * (3 - dim), np.int64)
    site = rng.integers(-5, 50, int(np.prod(n))).astype(np.int32)
    rngo = np.arange(-reach, reach + 1)
    off = np.zeros((rngo.size ** dim, 3), np.int64)
    for d, g in enumerate(np.meshgrid(*[rngo] * dim, indexing="ij")):
        off[:, d] = g.ravel()
    pad, pn, pw, poff = padded_sites(site, n, off, np.array(per, np.int64), dim)
    for g in np.ndindex(*n[::-1]):
        g = np.array(g[::-1])
        gp = (g[0] + pw[0]) + pn[0] * ((g[1] + pw[1]) + pn[1] * (g[2] + pw[2]))
        for kk, o in enumerate(off):
            s = g + o
            inside = all(per[d] or 0 <= s[d] < n[d] for d in range(3))
            want = site[int(np.sum((s % n) * [1, n[0], n[0] * n[1]]))] if inside else -1
            assert pad[gp + poff[kk]] == want
