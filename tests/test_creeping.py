"""Creeping-flow mode (fixed particles, lattice stencil) and transient extrapolation: the fast
paths give the numbers of the plain path."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import porosph as pph
from porosph.plan import velocity_scale


def _sim(cfg):
    """The prepared engine of a case (porosph.engine.prepare): fluid at rest on its lattice,
    cell lists, static wall data and, in the fixed modes, the stencil."""
    eng = pph.Simulation.from_config(cfg).prepare()
    return eng, eng.S


CASES = {
    "plates_morris": {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3},
                      "resolution": 12, "boundary": "morris"},
    "cylinder_holmes": {"dimension": 2, "geometry": {"type": "cylinders", "arrangement":
                        "hexagonal", "solid_fraction": 0.3, "cell_size": 1e-3},
                        "resolution": 16, "boundary": "holmes"},
    "cylinder_morris": {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                        "cell_size": 1e-3}, "resolution": 16, "boundary": "morris"},
    "sc_morris": {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc",
                  "porosity": 0.6, "cell_size": 1e-3}, "resolution": 10},
    "plates3d_rigid": {"dimension": 3, "geometry": {"type": "plates", "gap": 1e-3},
                       "resolution": 8, "boundary": "rigid"},
}


# Each case compiles a stencil and a cell-walk engine: the default run checks one, -m slow all.
@pytest.mark.parametrize("case", [c if c == "cylinder_morris" else
                                  pytest.param(c, marks=pytest.mark.slow) for c in sorted(CASES)])
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_stencil_pass_equals_cell_walk(case, seed):
    """On the lattice, the stencil pass (per-offset kernel constants, site map) gives the
    accelerations and density rates of the cell-walk pass, walls and solid pressure included."""
    _stencil_equals_walk(dict(CASES[case], kernel="wendland_c2"), seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_stencil_pass_equals_cell_walk_mirror_adjoint(seed):
    """The same with mirror walls and the adjoint solid pressure (the solid pass walks the
    list of each solid particle's fluid neighbours, porosph.engine.stencil_pairs) on a
    consolidated BCC packing, where most stencil sites around a solid particle are solid; the
    split step's acceleration pass (no Q_s) gives the same accelerations."""
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "bcc", "porosity": 0.15,
                                        "cell_size": 1e-3}, "resolution": 12,
           "boundary": {"type": "mirror", "pressure": "adjoint"}}
    eng, S, ST = _stencil_equals_walk(cfg, seed)
    a, q = S.a.copy(), eng.P.qsol.copy()
    assert np.abs(q).max() > 0
    eng.module.interact_fixed(S, eng.P, ST, False)
    np.testing.assert_array_equal(S.a, a)
    # the density pass alone: the same Q_s, and the density rate of the fused pass
    dr = S.drho.copy()
    eng.module.interact_fixed(S, eng.P, ST, True)
    eng.P.qsol[:] = 0.0
    eng.module.density_rate_fixed(S, eng.P, ST)
    np.testing.assert_array_equal(eng.P.qsol, q)
    np.testing.assert_allclose(S.drho, dr, rtol=0, atol=1e-12 * np.abs(dr).max())
    # every fluid neighbour of every solid particle is in its list, once, in stencil order
    r = eng.P.xs[:, None, :] - S.x[None, :, :]
    r -= eng.L * np.round(r / eng.L)
    q2 = np.rint((r**2).sum(-1) / eng.dx**2)          # |offset|^2, an integer on the lattice
    inside = q2 < (eng.support / eng.dx) ** 2 - 1e-9
    np.testing.assert_array_equal(np.diff(ST.s_ptr), inside.sum(axis=1))
    for i in range(eng.n_solid):
        assert sorted(ST.s_nbr[ST.s_ptr[i]:ST.s_ptr[i + 1]]) == list(np.flatnonzero(inside[i]))
    assert all(np.all(np.diff(ST.s_off[ST.s_ptr[i]:ST.s_ptr[i + 1]]) > 0)
               for i in range(eng.n_solid))


def _stencil_equals_walk(case_cfg, seed):
    cfg = dict(case_cfg,
               fluid={"body_force": [1e-4] + [0.0] * (case_cfg["dimension"] - 1)},
               run={"mode": "creeping", "stop": "steps", "max_steps": 1})
    eng, S = _sim(cfg)
    rng = np.random.default_rng(seed)
    S.v[:] = rng.normal(0, 1e-5, S.v.shape)
    S.rho[:] = 1000.0 * (1 + rng.uniform(-0.01, 0.01, eng.n_fluid))
    eng.module.interact(S, eng.P)
    a, dr, psol = S.a.copy(), S.drho.copy(), eng.P.psol.copy()
    ST = eng.ST
    eng.module.interact_fixed(S, eng.P, ST, True)
    np.testing.assert_allclose(S.a, a, rtol=0, atol=1e-11 * np.abs(a).max())
    np.testing.assert_allclose(S.drho, dr, rtol=0, atol=1e-11 * np.abs(dr).max())
    # Solid pressure where a fluid particle is strictly inside the support (at exactly one
    # support radius the Adami average is 0/0 and either value is unused: W = dW = 0 there).
    r = eng.P.xs[:, None, :] - S.x[None, :, :]
    per = eng.periodic
    r[..., per] -= eng.L[per] * np.round(r[..., per] / eng.L[per])
    inside = (np.sqrt((r**2).sum(-1)).min(axis=1) < 0.999 * eng.support)
    assert inside.sum() > 0
    np.testing.assert_allclose(eng.P.psol[inside], psol[inside], rtol=0,
                               atol=1e-11 * max(np.abs(psol).max(), 1))
    return eng, S, ST


def test_creeping_poiseuille_matches_series():
    """Creeping mode on plane Poiseuille at Re << 1: the steady profile within 0.5% of u_max of
    the exact parabola (the dynamic path gets 0.37% at 40 across with wendland_c2), and the
    permeability within 0.6% of gap^2 / 12."""
    gap, nu = 1e-3, 1e-6
    cfg = {"dimension": 2, "geometry": {"type": "plates", "gap": gap}, "resolution": 40,
           "kernel": "wendland_c2", "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
           "run": {"mode": "creeping", "tolerance": 1e-7}}
    sim = pph.Simulation.from_config(cfg)
    res = sim.run(quiet=True)
    f = sim.fluid.force_magnitude
    y = res.x_fluid[:, 1]
    exact = f / (2 * nu) * y * (gap - y)
    err = np.abs(res.v_fluid[:, 0] - exact).max() / exact.max()
    assert err < 5e-3, err
    assert abs(res.permeability / (gap**2 / 12) - 1) < 6e-3
    assert np.array_equal(res.x_fluid, sim.particles.x_fluid)      # nothing moved


def test_creeping_equals_dynamic_at_low_reynolds():
    """At Re = 0.01, over the start-up (particles move less than 5% of dx), fixed and
    moving particles give the same mean velocity to 0.1% for a cylinder array."""
    # morris walls in both modes (the mirror model, the fixed modes' default, needs fixed
    # particles); the moving particles move with the velocity, as Morris et al.'s do (the
    # transport velocity's push rearranges them near the walls from the first steps:
    # tests/test_transport_velocity.py)
    base = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.3,
            "cell_size": 1e-3}, "resolution": 20, "kernel": "wendland_c2", "boundary": "morris",
            "transport_velocity": "off",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}
    U = {}
    for mode in ("dynamic", "creeping"):
        sim = pph.Simulation.from_config(dict(base, run={"mode": mode, "stop": "end_time",
                                                          "end_time": 0.02}))
        res = sim.run(quiet=True)
        assert res.mode == mode
        U[mode] = res.superficial_velocity
        if mode == "dynamic":
            moved = np.abs(res.x_fluid - sim.particles.x_fluid).max()
            assert 0 < moved < 0.05 * sim.layout.dx
    assert abs(U["creeping"] / U["dynamic"] - 1) < 1e-3, U


def test_auto_mode_and_reynolds_warning():
    """run.mode auto: creeping at a low a-priori Re, eulerian above run.creeping_reynolds; a
    creeping run whose measured Re exceeds it carries a warning in the summary."""
    base = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 10,
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
            "run": {"stop": "steps", "max_steps": 20}}
    assert pph.Simulation.from_config(base).mode == "creeping"
    assert pph.Simulation.from_config(dict(base, fluid={"body_force": [1.0, 0.0],
                                                        "reynolds": 5.0})).mode == "eulerian"
    hot = dict(base, fluid={"body_force": [1.0, 0.0], "reynolds": 5.0},
               run={"mode": "creeping", "stop": "steps", "max_steps": 3000})
    res = pph.Simulation.from_config(hot).run(quiet=True)
    assert res.reynolds > 0.1 and any("creeping regime" in w for w in res.summary()["warnings"])
    # a steady-state run cut off by max_steps says so in its summary
    short = dict(base, run={"max_steps": 50})
    res = pph.Simulation.from_config(short).run(quiet=True)
    assert not res.converged
    assert any("not the steady one" in w for w in res.summary()["warnings"])
    with pytest.raises(pph.ConfigError, match="creeping needs"):
        pph.Simulation.from_config({"dimension": 2, "geometry": {"type": "box", "size": 1e-3},
                                    "resolution": 10, "fluid": {"body_force": [1.0, 0.0]},
                                    "run": {"mode": "creeping"}})


@settings(max_examples=30, deadline=None)
@given(u_inf=st.floats(1e-9, 1.0), amp=st.floats(-0.9, 0.9).filter(lambda a: abs(a) > 1e-3),
       tau_w=st.floats(0.5, 10.0), fast=st.floats(0.0, 0.5))
def test_aitken_estimator_on_decaying_modes(u_inf, amp, tau_w, fast):
    """U(t) = U_inf (1 + A exp(-t/tau) + B exp(-4 t/tau)): once the fast mode has died, the
    estimate equals U_inf, and it is trusted only when the decay time is stable."""
    from porosph.solvers.callbacks import extrapolate
    window = 1.0
    tau = tau_w * window
    hist = []
    for k in range(400):
        t = 0.05 * k
        hist.append({"time": t, "U": u_inf * (1 + amp * np.exp(-t / tau)
                                              + fast * np.exp(-4 * t / tau))})
    t = hist[-1]["time"]
    est = extrapolate(hist, t, window)
    rem = abs(amp) * np.exp(-t / tau)             # what is left to extrapolate
    if rem < 1e-8:                                # below that, round-off decides
        return
    clean = (fast * np.exp(-4 * t / tau) < 1e-3 * rem        # one mode dominates
             and np.exp(-window / tau) < 0.95)            # and decays within the window
    if not clean:
        return
    assert est is not None
    gain = 1 / (1 - np.exp(-window / tau))    # the extrapolation's amplification
    # what is left of the fast mode, and the round-off of the sample differences
    eps = fast * np.exp(-4 * t / tau) * gain
    roundoff = 1e-15 * gain / rem
    assert est[0] == pytest.approx(u_inf, rel=1e-9 + 10 * eps + 10 * roundoff * rem)
    assert est[1] == pytest.approx(tau, rel=1e-6 + 10 * eps / rem + 10 * roundoff)


def test_extrapolation_agrees_with_marching():
    """Square array, c = 0.1, 40 across: transient extrapolation stops earlier than the plain
    criterion at the same tolerance and lands within 0.02% of the run marched to a tolerance
    10 times tighter, and its error estimate is reported."""
    base = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.1,
            "cell_size": 1e-3}, "resolution": 40, "kernel": "wendland_c2", "boundary": "morris",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}
    ref = pph.Simulation.from_config(dict(base, run={"tolerance": 1e-6})).run(quiet=True)
    plain = pph.Simulation.from_config(dict(base, run={"tolerance": 1e-5})).run(quiet=True)
    ex = pph.Simulation.from_config(dict(base, run={"tolerance": 1e-5, "extrapolate": True})
                                    ).run(quiet=True)
    assert ex.extrapolation is not None and ex.converged
    assert ex.steps < plain.steps < ref.steps
    assert abs(ex.permeability / ref.permeability - 1) < 2e-4
    s = ex.summary()
    assert s["permeability_marched"] is not None and s["extrapolation"]["error_estimate"] < 1e-5


def test_sound_speed_raised_to_viscous_limit():
    """At low Re the Morris rule's c sits below what the viscous time step allows; c is raised
    until the acoustic limit meets the binding one (same dt), and an explicit c is kept."""
    base = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 20,
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}
    sim = pph.Simulation.from_config(base)
    sim.prepare()
    plan = sim.plan
    dt_viscous = 0.125 * plan.h**2 / sim.fluid.nu
    # the viscous limit binds, or the walls' damping bound below it (which leaves c alone)
    assert plan.dt_limited_by in ("viscous", "damping (walls)")
    assert plan.dt <= dt_viscous * (1 + 1e-12)
    assert plan.sound_speed == pytest.approx(0.25 * plan.h / dt_viscous)
    morris = sim.fluid.sound_speed_for(velocity_scale(sim.scene.geometry, sim.fluid),
                                       sim.scene.geometry.reference_length)
    assert plan.sound_speed > morris
    fixed = pph.Simulation.from_config(dict(base, fluid=dict(base["fluid"], sound_speed=0.5)))
    fixed.prepare()
    assert fixed.plan.sound_speed == 0.5


def test_start_from_coarse_run(tmp_path):
    """Coarse-to-fine: a run started from a finished run (a Result or its output directory)
    starts with that run's flow (interpolated, scaled by the force ratio) and reaches the same
    permeability as a run from rest; another geometry is refused by name."""
    base = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.3,
            "cell_size": 1e-3}, "kernel": "wendland_c2",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
            "run": {"tolerance": 1e-6}}
    coarse = pph.Simulation.from_config(dict(base, resolution=16))
    rc = coarse.run(quiet=True, out_dir=tmp_path / "coarse")
    cold = pph.Simulation.from_config(dict(base, resolution=24)).run(quiet=True)
    for source in (rc, str(tmp_path / "coarse")):
        fine = pph.Simulation.from_config(dict(base, resolution=24))
        first = fine.run(quiet=True, start_from=source,
                         progress=False) if source is rc else \
            pph.Simulation.from_config(dict(base, resolution=24, run={
                "tolerance": 1e-6, "start_from": source})).run(quiet=True)
        assert abs(first.permeability / cold.permeability - 1) < 2e-4
        assert first.history[0]["U"] > 0.8 * rc.superficial_velocity   # started moving
    other = dict(base, resolution=24, geometry=dict(base["geometry"], solid_fraction=0.2))
    with pytest.raises(pph.ConfigError, match="geometry"):
        pph.Simulation.from_config(other).run(quiet=True, start_from=rc)


@pytest.mark.parametrize("mode", ["creeping", pytest.param("dynamic", marks=pytest.mark.slow)])
def test_float32_storage_gives_the_float64_permeability(mode):
    """run.precision = float32 (fields stored in float32, sums in float64): the permeability
    of a cylinder array within 0.1% of the float64 run, in both step loops."""
    base = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
            "cell_size": 1e-3}, "resolution": 20,
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
            "run": {"mode": mode, "tolerance": 1e-4}}
    ks = {}
    for prec in ("float64", "float32"):
        cfg = {**base, "run": {**base["run"], "precision": prec}}
        sim = pph.Simulation.from_config(cfg)
        r = sim.run(quiet=True)
        assert sim.state.v.dtype == np.dtype(prec)
        ks[prec] = r.permeability
    assert abs(ks["float32"] / ks["float64"] - 1) < 1e-3, ks


def test_steady_needs_the_whole_window_not_a_turning_point():
    """A decaying oscillation meets |U(t) - U(t - w)| < tol at single samples near its turning
    points; steady state is declared only when every sample of the last window meets it."""
    from porosph.solvers.callbacks import steady_over_window
    from porosph.solvers.march import relative_change
    window = 1.0
    tol = 1e-5

    def history(U, dt=0.25, T=12.0):
        h = []
        for i in range(int(T / dt) + 1):
            t = i * dt
            h.append({"time": t, "U": U(t)})
            h[-1]["relative_change"] = relative_change(h, t, window)
        return h
    osc = history(lambda t: 1.0 + 0.05 * np.exp(-t / 40) * np.cos(2 * np.pi * t / 2.0))
    singles = [r for r in osc if r["relative_change"] is not None and r["relative_change"] < tol]
    assert singles                                  # the old one-sample test would stop here
    assert not any(steady_over_window(osc[: i + 1], r["time"], tol, window)
                   for i, r in enumerate(osc))
    mono = history(lambda t: 1.0 - np.exp(-t / 0.3), T=8.0)
    assert steady_over_window(mono, mono[-1]["time"], tol, window)
