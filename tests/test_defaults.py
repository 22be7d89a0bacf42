"""Defaults by mode, the resource estimate and the refusal of a case too large for the memory
(issue: a config that names no kernel or wall gets the measured best for the mode that runs;
a case that cannot fit is refused before it allocates)."""
import json
import resource
import subprocess
import sys

import pytest

import porosph as pph
from porosph import ConfigError, resources

SC = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc", "porosity": 0.784,
                                   "cell_size": 1e-3},
      "resolution": 12, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}


def _sc(**kw):
    return {**SC, **kw}


@pytest.mark.parametrize("re, mode, kernel, boundary", [
    (0.01, "creeping", "wendland_c2", "mirror"),
    (1.0, "eulerian", "wendland_c2", "mirror"),
    (50.0, "dynamic", "wendland_c2", "morris")])
def test_unnamed_components_follow_the_mode(re, mode, kernel, boundary):
    sim = pph.Simulation.from_config(_sc(fluid={"body_force": [1.0, 0, 0], "reynolds": re}))
    assert sim.mode == mode
    assert sim.config["kernel"]["type"] == kernel and sim.config["boundary"]["type"] == boundary
    assert set(sim.defaults) == {"kernel", "boundary"}
    assert all("docs/choices.md" in d["reason"] for d in sim.defaults.values())


def test_named_components_win():
    sim = pph.Simulation.from_config(_sc(boundary="morris"))
    assert sim.config["boundary"]["type"] == "morris"
    assert sim.config["kernel"]["type"] == "wendland_c2" and set(sim.defaults) == {"kernel"}
    sim = pph.Simulation.from_config(_sc(kernel={"type": "cubic_spline", "h_over_dx": 1.8},
                                         boundary="mirror"))
    assert sim.defaults == {} and sim.config["kernel"]["h_over_dx"] == 1.8


def test_auto_takes_no_options():
    with pytest.raises(ConfigError, match=r"kernel = .*'auto' takes no options"):
        pph.load_config(_sc(kernel={"type": "auto", "h_over_dx": 2.0}))


def test_a_named_mirror_wall_at_a_reynolds_number_that_moves_particles_is_refused():
    with pytest.raises(ConfigError, match="mirror interpolates at fixed mirror images"):
        pph.Simulation.from_config(_sc(boundary="mirror",
                                       fluid={"body_force": [1.0, 0, 0], "reynolds": 50.0}))


def test_the_choice_is_in_the_summary(tmp_path):
    res = pph.Simulation.from_config(_sc(run={"stop": "steps", "max_steps": 3})).run(
        out_dir=tmp_path, quiet=True)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["kernel"] == "wendland_c2" and s["boundary"] == "mirror"
    assert s["defaults"]["boundary"]["type"] == "mirror"
    assert s["resources"]["n_fluid"] == pytest.approx(res.n_fluid, rel=0.05)
    assert s["resources"]["sites"] == 12**3
    # the model against measured peaks of fresh processes: benchmarks/results/resources.json
    # (this process holds the whole test session, so only the record is checked here)
    assert s["timings"]["peak_rss_bytes"] > 0 and s["resources"]["bytes"] > 1.9e8


def test_estimate_counts_without_building_particles():
    sim = pph.Simulation.from_config(_sc(resolution=200), dry_run=True)
    est = sim.estimate
    assert est.sites == 200**3 and est.n_fluid == pytest.approx(0.784 * 200**3, rel=1e-3)
    assert est.mode == "creeping" and est.seconds > 0
    with pytest.raises(RuntimeError, match="dry-run"):
        sim.prepare()


def test_memory_model_grows_with_the_case():
    small = resources.memory_bytes(3, "creeping", "march", 10**4, 5000)
    big = resources.memory_bytes(3, "creeping", "march", 10**6, 5 * 10**5)
    steady = resources.memory_bytes(3, "creeping", "steady", 10**6, 5 * 10**5,
                                    basis_vectors=101)
    assert small < big < steady


def test_a_case_too_large_is_refused_before_it_allocates():
    """Under a 4 GiB address-space limit a 700^3 lattice (501 GiB) is refused with the largest
    resolution that fits, and the process never came near the limit."""
    code = ("import resource, porosph as pph\n"
            "resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, resource.RLIM_INFINITY))\n"
            f"cfg = {_sc(resolution=700)!r}\n"
            "try:\n"
            "    pph.Simulation.from_config(cfg)\n"
            "except pph.ConfigError as e:\n"
            "    print('REFUSED', e)\n"
            "print('PEAK', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert "REFUSED" in out.stdout, out.stdout + out.stderr
    assert "resolution = 700" in out.stdout and "ulimit -v" in out.stdout
    assert "largest resolution that fits is about" in out.stdout
    fit = int(out.stdout.split("fits is about ")[1].split()[0].rstrip(",;"))
    assert 20 < fit < 700
    peak_kib = int(out.stdout.split("PEAK")[1].split()[0])
    assert peak_kib * 1024 < 1.5 * 2**30


def test_dry_run_command_prints_the_estimate(tmp_path):
    import yaml
    p = tmp_path / "sc.yaml"
    p.write_text(yaml.safe_dump(_sc(resolution=100)))
    from porosph.cli import main
    import io
    import contextlib
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(p), "--dry-run"]) == 0
    text = buf.getvalue()
    assert "1,000,000 lattice sites" in text and "mode creeping" in text
    assert "auto: kernel wendland_c2 and boundary mirror" in text
    assert not (tmp_path / "runs").exists()


def test_memory_constants_are_the_measured_fits():
    """porosph.resources carries the fits of benchmarks/resources.py (its JSON is the data)."""
    from pathlib import Path
    data = json.loads((Path(__file__).parents[1] / "benchmarks" / "results"
                       / "resources.json").read_text())
    keys = {"3d_fixed": (3, "fixed", "analytic"), "3d_dynamic": (3, "dynamic", "analytic"),
            "2d_fixed": (2, "fixed", "analytic"), "2d_dynamic": (2, "dynamic", "analytic"),
            "3d_ct": (3, "fixed", "image")}
    for fam, key in keys.items():
        fit = data["fits"][fam]
        base, per_site = resources.MEMORY[key]
        assert per_site == pytest.approx(fit["bytes_per_site"], rel=0.02), fam
        assert base == pytest.approx(fit["base_bytes"], rel=0.02), fam
    # the steady solver's preconditioner and setup: at least the largest measured excess of a
    # steady run's peak over the march's, less the basis (benchmarks/steady_scaling.py)
    sc = json.loads((Path(__file__).parents[1] / "benchmarks" / "results"
                     / "steady_scaling.json").read_text())["rows"]
    peaks = {(r["case"], r["n"], r["solver"]): r for r in sc}
    excess = [(r["peak_rss_bytes"] - peaks[(c, n, "march")]["peak_rss_bytes"]) / r["n_fluid"]
              - 8.0 * 4 * (min(100, r["iterations"]) + 1)
              for (c, n, s), r in peaks.items() if s == "steady" and (c, n, "march") in peaks]
    assert excess
    assert max(excess) <= resources.STEADY_SETUP_BYTES_PER_FLUID < 2 * max(excess)
    # the model against measured peaks away from the fitted porosity: within what the
    # refusal's factor covers
    for c in data["checks"]:
        assert resources.UNDER * c["ratio"] >= 1.0 and c["ratio"] < 1.5, c


def test_an_image_too_large_is_refused_before_its_distance_transforms(tmp_path):
    """A 200^3 image (8 MB of grey) would need about 28 GB as a run: under a 4 GiB
    address-space limit (room for the interpreter, numba and their thread stacks) it is
    refused naming the file, the crop and the voxels_per_particle that would fit, and the
    process stays far below the limit (no distance transform ran)."""
    import numpy as np
    img = np.zeros((200, 200, 200), np.uint8)
    img[:, :, :50] = 200
    np.save(tmp_path / "big.npy", img)
    cfg = {"dimension": 3, "geometry": {"type": "ct", "path": str(tmp_path / "big.npy"),
                                        "voxel_size": 1e-6, "threshold": 100},
           "fluid": {"body_force": [0.0, 1.0, 0.0], "reynolds": 0.01}}
    code = ("import resource, porosph as pph\n"
            "resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, resource.RLIM_INFINITY))\n"
            f"cfg = {cfg!r}\n"
            "try:\n"
            "    pph.Simulation.from_config(cfg)\n"
            "except pph.ConfigError as e:\n"
            "    print('REFUSED', e)\n"
            "print('PEAK', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert "REFUSED" in out.stdout and "big.npy" in out.stdout, out.stdout + out.stderr
    assert "8,000,000 voxels" in out.stdout and "geometry.crop" in out.stdout
    assert "voxels_per_particle = " in out.stdout
    assert int(out.stdout.split("PEAK")[1].split()[0]) * 1024 < 2**30
