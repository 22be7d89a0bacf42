"""The contract later work relies on: `porosph run CONFIG --out DIR` writes summary.json and
final.vtu; bad input exits with a clear message; runs are reproducible and resumable."""
import json
import subprocess
import sys

import meshio
import numpy as np
import pytest
import yaml

import porosph as pph
from porosph.cli import main

CASE = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 10,
        "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [2e-4, 0.0]},
        "kernel": "wendland_c2", "boundary": "morris",
        "run": {"stop": "steady", "tolerance": 1e-4}}

REQUIRED = ["permeability", "porosity", "reynolds", "steps", "simulated_time", "wall_seconds",
            "converged", "n_fluid", "n_solid", "kernel", "boundary", "integrator", "config"]


def write(tmp_path, case, name="case.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(case))
    return p


def test_run_writes_summary_and_vtu(tmp_path):
    cfg = write(tmp_path, CASE)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for k in REQUIRED:
        assert k in s, k
    assert s["converged"] is True and s["kernel"] == "wendland_c2"
    assert abs(s["permeability"] / (1e-6 / 12) - 1) < 0.05
    assert s["config"]["geometry"] == {"type": "plates", "gap": 1e-3, "length": None}
    # the run plan that ran, as porosph.plan decided it
    plan = s["plan"]
    assert plan["mode"] == s["mode"] and plan["dt"] == s["dt"] and plan["h"] == s["h"]
    assert plan["dt_limited_by"] == s["dt_limited_by"] and plan["chunk_steps"] >= 1
    m = meshio.read(out / "final.vtu")
    n = s["n_fluid"] + s["n_solid"]
    assert m.points.shape == (n, 3)
    assert m.point_data["velocity"].shape == (n, 3)
    for k in ("density", "pressure", "kind"):
        assert m.point_data[k].shape == (n,)
    assert (m.point_data["kind"] == 0).sum() == s["n_fluid"]
    fluid = m.point_data["kind"] == 0
    assert m.point_data["velocity"][fluid, 0].mean() > 0
    assert np.all(m.point_data["velocity"][~fluid] == 0)


def test_a_simulation_run_twice_gives_the_same_result():
    sim = pph.Simulation.from_config(dict(CASE, run={"stop": "steps", "max_steps": 200}))
    a, b = sim.run(quiet=True), sim.run(quiet=True)
    assert a.steps == b.steps == 200
    np.testing.assert_array_equal(a.v_fluid, b.v_fluid)


def test_cli_bad_config_exits_with_message(tmp_path, capsys):
    bad = dict(CASE, fluid={**CASE["fluid"], "dynamic_viscosity": -1.0})
    cfg = write(tmp_path, bad, "bad.yaml")
    assert main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "fluid.dynamic_viscosity" in err and "must be in" in err
    assert "Traceback" not in err


def test_plugins_command_lists_every_category():
    p = subprocess.run([sys.executable, "-m", "porosph.cli", "plugins"], capture_output=True,
                       text=True, check=True)
    for cat in ("kernel:", "eos:", "boundary:", "integrator:", "geometry:", "scheme:"):
        assert cat in p.stdout
    for name in ("cubic_spline", "wendland_c2", "morris", "rigid", "verlet", "plates"):
        assert name in p.stdout
    assert "(built-in)" in p.stdout


def test_same_config_same_numbers():
    a = pph.run(CASE, quiet=True)
    b = pph.run(CASE, quiet=True)
    assert a.permeability == b.permeability
    np.testing.assert_array_equal(a.v_fluid, b.v_fluid)


class _Interrupt:
    """A run-time plugin that kills the run after a given step, as a SIGKILL would."""

    def __init__(self, at):
        self.at = at

    @pph.hookimpl
    def porosph_chunk_end(self, simulation, record):
        if record["step"] >= self.at:
            raise KeyboardInterrupt


def test_resumed_run_equals_uninterrupted(tmp_path):
    case = dict(CASE, run={"stop": "steps", "max_steps": 600, "chunk_steps": 50,
                           "checkpoint_seconds": 1e-9})
    full = pph.run(case, quiet=True)
    out = tmp_path / "o"
    stopper = _Interrupt(350)
    pm = pph.get_manager()
    pm.register(stopper, name="interrupt")
    try:
        with pytest.raises(KeyboardInterrupt):
            pph.run(case, out_dir=out, quiet=True)
    finally:
        pm.pm.unregister(stopper)
    assert (out / "checkpoint.npz").exists() and not (out / "summary.json").exists()
    resumed = pph.Simulation.from_config(case).run(out_dir=out, resume=True, quiet=True)
    assert resumed.steps == 600
    assert resumed.history[0]["step"] == 50          # history carried over from the checkpoint
    np.testing.assert_array_equal(resumed.v_fluid, full.v_fluid)
    np.testing.assert_array_equal(resumed.x_fluid, full.x_fluid)
    assert not (out / "checkpoint.npz").exists()      # removed once the run finished


def test_checkpoint_for_other_config_is_refused(tmp_path):
    out = tmp_path / "o"
    case = dict(CASE, run={"stop": "steps", "max_steps": 20})
    sim = pph.Simulation.from_config(case)
    r = sim.run(out_dir=out, quiet=True)
    from porosph.io.checkpoint import save_checkpoint
    save_checkpoint(out / "checkpoint.npz", sim.state, r.simulated_time, r.steps, r.history,
                    sim.config)
    other = dict(case, resolution=12)
    with pytest.raises(pph.ConfigError, match="different config"):
        pph.Simulation.from_config(other).run(out_dir=out, resume=True, quiet=True)


def test_unstable_run_stops_with_diagnosis(tmp_path):
    case = dict(CASE, time_step={"dt": 5e-2}, run={"stop": "steps", "max_steps": 400,
                                                    "chunk_steps": 10})
    with pytest.raises(pph.SimulationUnstable, match=r"unstable at step \d+.*dt = 0.05") as e:
        pph.run(case, out_dir=tmp_path / "o", quiet=True)
    assert "failure.vtu" in str(e.value)
    m = meshio.read(tmp_path / "o" / "failure.vtu")
    assert m.point_data["flag"].sum() > 0


def test_python_api_from_objects_matches_config():
    scene = pph.Scene(pph.Plates(2, gap=1e-3), 10)
    fluid = pph.Fluid(1000.0, 1e-3, (2e-4, 0.0))
    sim = pph.Simulation(scene, fluid, kernel="wendland_c2", boundary="morris",
                         run={"stop": "steady", "tolerance": 1e-4})
    a = sim.run(quiet=True)
    b = pph.run(CASE, quiet=True)
    assert a.permeability == b.permeability


class NarrowPlates(pph.Plates):
    """A user's geometry by subclassing, never registered: the object API accepts it."""
    name = "narrow_plates"


def test_unregistered_geometry_subclass_runs():
    sim = pph.Simulation(pph.Scene(NarrowPlates(2, gap=1e-3), 10),
                         pph.Fluid(1000.0, 1e-3, (2e-4, 0.0)), kernel="wendland_c2",
                         run={"stop": "steady", "tolerance": 1e-4})
    r = sim.run(quiet=True)
    assert r.converged and abs(r.permeability / (1e-6 / 12) - 1) < 0.05
    assert r.config["geometry"]["type"] == "narrow_plates"
