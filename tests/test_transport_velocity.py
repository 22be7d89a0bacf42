"""The transport velocity of moving particles (Adami, Hu & Adams 2013; config key
transport_velocity): when it is on, what it does to the particle arrangement, and what it
leaves alone."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import cKDTree

import porosph as pph
from porosph.engine.prepare import initial_state
from porosph.schema import ConfigError

BOX = 1e-3


def _sim(kernel="wendland_c2", transport="auto", res=16, geometry=None, **extra):
    cfg = {"dimension": 2, "geometry": geometry or {"type": "box", "size": BOX},
           "resolution": res, "fluid": {"body_force": [1e-4, 0.0]}, "kernel": kernel,
           "boundary": "morris", "transport_velocity": transport,
           "run": {"mode": "dynamic", "stop": "steps", "max_steps": 1, "threads": 1}, **extra}
    sim = pph.Simulation.from_config(cfg)
    sim.prepare()
    return sim


def _state(sim, shift, seed):
    """The particles at rest at their lattice sites displaced by up to ``shift`` dx, no
    force."""
    eng = sim.engine
    P = eng.P._replace(body=np.zeros(3))
    S = initial_state(sim.particles.x_fluid, P.nc, 1000.0, np.float64, eng.transport)
    rng = np.random.default_rng(seed)
    S.x[:] += rng.uniform(-shift, shift, S.x.shape) * sim.plan.dx
    eng.module.wrap(S.x, P)
    eng.module.build_cells(S, P)
    eng.module.interact(S, P)
    return S, P


def _nearest(x, dx):
    d, _ = cKDTree(np.mod(x, BOX), boxsize=BOX).query(np.mod(x, BOX), k=2)
    return d[:, 1] / dx


def test_on_by_default_with_a_pairing_free_kernel_only():
    """auto: on for moving particles with a Wendland kernel, off with the cubic spline (the
    background pressure pairs its particles) and for fixed particles (they do not move)."""
    assert _sim().engine.transport
    assert not _sim(kernel="cubic_spline").engine.transport
    assert _sim(kernel="cubic_spline", transport="on").engine.transport
    assert not _sim(transport="off").engine.transport
    fixed = pph.Simulation.from_config({"dimension": 2,
                                        "geometry": {"type": "plates", "gap": BOX},
                                        "resolution": 16, "fluid": {"body_force": [1e-4, 0.0]},
                                        "run": {"mode": "creeping", "stop": "steps",
                                                "max_steps": 1}})
    fixed.prepare()
    assert not fixed.engine.transport


def test_refused_for_an_integrator_that_cannot_carry_it():
    """transport_velocity: on with an integrator whose steps drift with v only: one error
    naming the key, the integrator and what is allowed."""
    from porosph.engine.prepare import transport_velocity
    from porosph.integrators import IntegratorSpec
    sim = _sim()
    plain = IntegratorSpec("plain_drift", "")
    with pytest.raises(ConfigError, match="transport_velocity = on: integrator 'plain_drift'"):
        transport_velocity({"transport_velocity": "on"}, sim.layout, plain, sim.kernel)
    assert not transport_velocity({"transport_velocity": "auto"}, sim.layout, plain,
                                  sim.kernel)


@pytest.mark.parametrize("key,value", [("transport_velocity", "yes"),
                                       ("transport_pressure", 0.0),
                                       ("transport_pressure", 1e3)])
def test_bad_values_refused(key, value):
    with pytest.raises(ConfigError, match=key):
        _sim(**{key: value}) if key != "transport_velocity" else _sim(transport=value)


def test_no_push_on_an_even_arrangement():
    """On the lattice the kernel sum is flat: the background pressure pushes no particle
    (to round-off), so the transport velocity equals the velocity there."""
    sim = _sim()
    S, _ = _state(sim, 0.0, 0)
    scale = sim.engine.P.pb / 1000.0 / sim.plan.dx          # p_b / (rho0 dx)
    assert np.abs(S.at).max() < 1e-9 * scale


@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_pushes_a_disordered_arrangement_towards_an_even_one(seed):
    """Particles at rest displaced by up to 0.25 dx: with the transport velocity the closest
    pair moves apart within 2000 steps (the smallest neighbour distance grows by more than
    0.15 dx; measured over 20 seeds: by 0.24 dx or more, to 0.79 dx or more) and the spread
    of the neighbour distances drops by more than a third (measured: to 0.48 of it or less);
    without it the fluid at rest and uniform density does not move."""
    for transport in ("on", "off"):
        sim = _sim(transport=transport)
        S, P = _state(sim, 0.25, seed)
        n0 = _nearest(S.x, sim.plan.dx)
        x0 = S.x.copy()
        sim.engine.module.run_chunk(2000, sim.plan.dt, S, P)
        n1 = _nearest(S.x, sim.plan.dx)
        if transport == "on":
            assert n1.min() > n0.min() + 0.15, (n0.min(), n1.min())
            assert n1.std() < 0.67 * n0.std(), (n0.std(), n1.std())
        else:
            assert np.abs(S.x - x0).max() == 0.0


@pytest.mark.parametrize("correction", ["none", "stress"])
def test_momentum_conserved_in_a_periodic_box(correction):
    """No walls, no force: with the transport velocity under the momentum terms none and
    stress every pair force stays antisymmetric, so the total momentum is conserved to
    round-off (the advective form ((vt - v) . grad) v is not a pair-antisymmetric sum)."""
    sim = _sim(transport_correction=correction)
    assert sim.engine.transport
    S, P = _state(sim, 0.2, 11)
    S.v[:] = np.random.default_rng(3).normal(0, 1e-4, S.v.shape)
    sim.engine.module.interact(S, P)
    p0 = (sim.engine.mass * S.v).sum(axis=0)
    sim.engine.module.run_chunk(300, sim.plan.dt, S, P)
    p1 = (sim.engine.mass * S.v).sum(axis=0)
    assert np.all(np.abs(p1 - p0) < 1e-12 * sim.engine.mass * np.abs(S.v).sum())
    assert np.abs(S.at).max() > 0                     # the push acted
