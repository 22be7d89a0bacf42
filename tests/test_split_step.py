"""The split step of moving particles (density drifted with the positions, from the half-step
velocities): stable where the one-pass step blows up, and the same flow where both are
stable."""
import numpy as np
import pytest

import porosph as pph


def _cyl(re, n, split, **run):
    return {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.126,
            "cell_size": 1e-3}, "resolution": n, "kernel": "wendland_c2",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": re},
            "time_step": {"split_step": split},
            "run": {"mode": "dynamic", "threads": 1, "progress_seconds": 1e9, **run}}


def test_moving_particles_at_re_50_stable_only_with_the_split_step():
    """Cylinder array (c = 0.126) at 20 across, target Re = 50, moving particles, dt at the
    acoustic CFL limit with dt c^2 / nu = 80: the one-pass step (forward Euler on v, rho) blows
    up within 5,000 steps (measured: step 4,025); the split step runs them with the density
    within 1% of rho0 (measured 0.35%) and the run picks it by itself."""
    cfg = _cyl(50.0, 20, "off", stop="steps", max_steps=5000)
    with pytest.raises(pph.SimulationUnstable, match="density deviation"):
        pph.Simulation.from_config(cfg).run(quiet=True)
    sim = pph.Simulation.from_config(_cyl(50.0, 20, "auto", stop="steps", max_steps=5000))
    res = sim.run(quiet=True)
    assert sim.plan.split_step and res.step_scheme == "verlet (split)" and res.steps == 5000
    assert np.abs(res.rho_fluid / 1000.0 - 1).max() < 0.01
    assert res.reynolds > 5      # the flow did develop


def test_split_and_one_pass_moving_particles_converge_together():
    """Re = 0.01 start-up where both steps are stable: they are the same scheme to first order
    in dt. Their mean velocities after 0.02 s differ by less than 0.3% at the viscous limit
    (measured 0.20%), and the difference halves with dt (measured 0.20% -> 0.10% -> 0.05%)."""
    sim = pph.Simulation.from_config(_cyl(0.01, 20, "off"))
    dt0 = 0.125 * sim.layout.h**2 / sim.fluid.nu          # the viscous limit (Morris 1997)
    diff = []
    for f in (1.0, 0.5):
        U = {}
        for split in ("on", "off"):
            cfg = _cyl(0.01, 20, split, stop="end_time", end_time=0.02)
            cfg["time_step"]["dt"] = f * dt0
            U[split] = pph.Simulation.from_config(cfg).run(quiet=True).superficial_velocity
        diff.append(U["on"] / U["off"] - 1)
    assert abs(diff[0]) < 3e-3, diff
    assert 1.6 < diff[0] / diff[1] < 2.4, diff


def test_split_step_on_for_an_integrator_without_one_is_refused():
    from porosph.integrators import IntegratorSpec
    from porosph.integrators.verlet import SOURCE
    one_pass_only = IntegratorSpec("verlet_one_pass", SOURCE.split("@njit(cache=True, "
                                   "parallel=True)\ndef run_chunk_split")[0], "test", "test")
    sim = pph.Simulation.from_config(_cyl(50.0, 20, "on", stop="steps", max_steps=10))
    sim.integrator = one_pass_only
    with pytest.raises(pph.ConfigError, match="split_step = on"):
        sim.run(quiet=True)
