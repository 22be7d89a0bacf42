"""Eulerian mode (fixed particles with the advection terms) and the split step of the fixed
modes: the Navier-Stokes permeability where inertia matters, the creeping one where it does
not, and stability where the one-pass kick is not stable."""
import numpy as np
import pytest

import porosph as pph
from porosph.analysis.fem import fem_reference

LATTICE = {"dimension": 2, "geometry": {"type": "cylinders", "arrangement": "square",
           "cell_size": 0.1, "radius": 0.02}, "kernel": "wendland_c2",
           "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3}}


def _case(n, force, **run):
    return dict(LATTICE, resolution=n, fluid=dict(LATTICE["fluid"], body_force=[force, 0.0]),
                run={"progress_seconds": 1e9, **run})


def test_eulerian_equals_creeping_at_low_reynolds():
    """At Re = 0.01 the advection terms change the mean velocity over the start-up by less
    than 1e-4 (the inertial correction to Darcy's law is of order Re^2 in a symmetric array,
    Mei & Auriault 1991)."""
    base = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.3,
            "cell_size": 1e-3}, "resolution": 20, "kernel": "wendland_c2",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}
    U = {}
    for mode in ("creeping", "eulerian"):
        res = pph.Simulation.from_config(dict(base, run={"mode": mode, "stop": "end_time",
                                                          "end_time": 0.02})).run(quiet=True)
        assert res.mode == mode
        U[mode] = res.superficial_velocity
        assert np.array_equal(res.x_fluid, pph.Simulation.from_config(base).particles.x_fluid)
    assert abs(U["eulerian"] / U["creeping"] - 1) < 1e-4, U


@pytest.mark.slow
def test_eulerian_matches_navier_stokes_fem_where_inertia_matters():
    """Morris (1997) cylinder lattice at Re ~ 12 (f = 1e-6 m/s^2), 40 particles across: inertia
    lowers k by 10% against Stokes flow. The eulerian run lands within 1.5% of the steady
    Navier-Stokes FEM of the same cell (measured +0.3%); the creeping run, which leaves
    inertia out, is more than 8% above it (measured +11.9%)."""
    cfg = _case(40, 1e-6, mode="eulerian")
    sim = pph.Simulation.from_config(cfg)
    fem = fem_reference(sim.scene.geometry, 1e-3, 1000.0, (1e-6, 0.0), mesh_size=0.1 / 20,
                                           inertia=True)
    res = sim.run(quiet=True)
    assert res.converged and res.mode == "eulerian"
    err = res.permeability / fem.permeability - 1
    assert abs(err) < 0.015, err
    creeping = pph.Simulation.from_config(_case(40, 1e-6, mode="creeping",
                                                extrapolate=True)).run(quiet=True)
    assert creeping.permeability / fem.permeability - 1 > 0.08


@pytest.mark.slow
def test_split_step_is_stable_where_the_one_pass_kick_is_not():
    """Fixed particles at dt c^2 / nu = 1.27 (Morris lattice at 50 across, the Morris c of
    Re ~ 2, dt at the acoustic CFL limit): the one-pass kick (forward Euler on the acoustic
    pair) blows up; the run takes the split step there, stays stable and reaches the k of a
    one-pass run at a time step it is stable at (dt c^2 / nu = 1.0)."""
    sim = pph.Simulation.from_config(_case(50, 1.5e-7, mode="creeping"))
    res = sim.run(quiet=True)
    plan = sim.plan
    assert plan.split_step and plan.dt * plan.sound_speed**2 / sim.fluid.nu > 1.2
    small = pph.Simulation.from_config(dict(_case(50, 1.5e-7, mode="creeping"),
                                            time_step={"dt": 1.0 * 1e-6 / plan.sound_speed**2,
                                                       "split_step": "off"}))
    ref = small.run(quiet=True)
    assert not small.plan.split_step
    assert abs(res.permeability / ref.permeability - 1) < 1e-4
    # the one-pass kick at the split run's dt: unstable
    fwd = pph.Simulation.from_config(dict(_case(50, 1.5e-7, mode="creeping", stop="steps",
                                                max_steps=20000),
                                          time_step={"dt": plan.dt, "split_step": "off"}))
    with pytest.raises(pph.SimulationUnstable):
        fwd.run(quiet=True)


def test_auto_mode_picks_eulerian_between_creeping_and_cell_reynolds_limit():
    base = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 10,
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}
    modes = {re: pph.Simulation.from_config(dict(base, fluid={"body_force": [1.0, 0.0],
                                                              "reynolds": re})).mode
             for re in (0.01, 5.0, 500.0)}
    assert modes == {0.01: "creeping", 5.0: "eulerian", 500.0: "dynamic"}, modes
    # an eulerian run above the creeping Re is told its k is not the intrinsic one, not that
    # it neglects inertia
    res = pph.Simulation.from_config(dict(base, fluid={"body_force": [1.0, 0.0],
                                                       "reynolds": 5.0},
                                          run={"stop": "steps", "max_steps": 3000})).run(quiet=True)
    assert res.mode == "eulerian" and res.reynolds > 0.1
    assert any("no longer the intrinsic" in w for w in res.warnings), res.warnings
    assert not any("neglects inertia" in w for w in res.warnings), res.warnings
    with pytest.raises(pph.ConfigError, match="eulerian needs"):
        pph.Simulation.from_config({"dimension": 2, "geometry": {"type": "box", "size": 1e-3},
                                    "resolution": 10, "fluid": {"body_force": [1.0, 0.0]},
                                    "run": {"mode": "eulerian"}})
