"""Studies: sweep expansion (product, zip, names), validation before running, resume after a
SIGKILL, and the local and Dask executors giving the same table."""
import os
import signal
import subprocess
import sys

import pytest
import yaml

from porosph import ConfigError
from porosph.study import Study, plan_workers, read_results

BASE = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 8,
        "fluid": {"body_force": [2e-4, 0.0]}, "kernel": "wendland_c2",
        "run": {"stop": "steady", "tolerance": 1e-3}}


def study(**kw):
    spec = {"name": "t", "base": BASE, "sweep": {"product": {}, "zip": {}}}
    spec.update(kw)
    return Study(spec)


def test_product_and_zip_expansion_and_names():
    s = study(sweep={"product": {"resolution": [8, 10], "kernel": ["cubic_spline", "wendland_c2"]},
                     "zip": {"fluid.density": [1000.0, 998.0], "run.tolerance": [1e-3, 1e-4]}},
              case_name="n{resolution}-{kernel}-rho{fluid.density}")
    assert len(s.cases) == 2 * 2 * 2
    names = [c.name for c in s.cases]
    assert names[0] == "n8-cubic_spline-rho1000" and len(set(names)) == 8
    c = next(c for c in s.cases if c.name == "n10-wendland_c2-rho998")
    assert c.config["resolution"] == 10 and c.config["run"]["tolerance"] == 1e-4
    assert c.config["kernel"]["type"] == "wendland_c2"


def test_default_names_and_duplicates_refused():
    s = study(sweep={"product": {"resolution": [8, 10]}})
    assert [c.name for c in s.cases] == ["resolution=8", "resolution=10"]
    with pytest.raises(ConfigError, match="twice"):
        study(sweep={"product": {"resolution": [8, 10]}}, case_name="same")


def test_unknown_sweep_key_refused_before_running():
    with pytest.raises(ConfigError, match=r"sweep key 'resolutoin'.*did you mean 'resolution'"):
        study(sweep={"product": {"resolutoin": [8]}})
    with pytest.raises(ConfigError, match=r"unknown key 'geometry\.gapp'"):
        study(sweep={"product": {"geometry.gapp": [1e-3]}})


def test_wrong_value_type_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"case 'resolution=ten'.*resolution = 'ten'"):
        study(sweep={"product": {"resolution": ["ten"]}})


def test_zip_lengths_checked():
    with pytest.raises(ConfigError, match="equal lengths"):
        study(sweep={"zip": {"resolution": [8, 10], "kernel": ["cubic_spline"]}})


def test_workers_respect_cpus():
    cpus = len(os.sched_getaffinity(0))
    W, T = plan_workers(10)
    assert W * T <= cpus
    assert plan_workers(1) == (1, cpus)


def _write(tmp_path, executor=None):
    spec = {"name": "plates", "base": BASE,
            "sweep": {"product": {"resolution": [8, 10, 12]}}, "case_name": "n{resolution}",
            "report": [{"type": "error_vs_wall_time"}, {"type": "convergence"}]}
    if executor:
        spec["executor"] = executor
    p = tmp_path / "study.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def _table(path):
    keep = ("case", "config_hash", "porosity", "permeability", "steps", "reynolds", "error")
    return [{k: r[k] for k in keep} for r in read_results(path)]


def test_study_runs_resumes_and_reports(tmp_path):
    p = _write(tmp_path)
    out = tmp_path / "out"
    rows = Study.from_yaml(p).run(out, quiet=True)
    assert len(rows) == 3
    t1 = _table(out / "results.csv")
    assert all(abs(float(r["error"])) < 0.25 for r in t1)        # plates: against gap^2/12
    for f in ("results.md", "error_vs_wall_time.png", "convergence.png"):
        assert (out / f).exists()
    # a re-run recomputes nothing: the case folders are untouched
    stamp = (out / "cases" / "n8" / "summary.json").stat().st_mtime_ns
    Study.from_yaml(p).run(out, quiet=True)
    assert (out / "cases" / "n8" / "summary.json").stat().st_mtime_ns == stamp
    assert _table(out / "results.csv") == t1


_KILL_AFTER_FIRST_ROW = """
import os, signal, sys
import porosph.study as st
_write = st.write_results
def write_then_die(*a, **k):          # the node dies right after the first row is committed,
    _write(*a, **k)                   # while the worker is already inside the next case
    os.killpg(0, signal.SIGKILL)
st.write_results = write_then_die
from porosph.cli import main
main(sys.argv[1:])
"""


@pytest.mark.slow
def test_sigkill_midway_then_resume_equals_uninterrupted(tmp_path):
    """SIGKILL of the whole process group (driver and worker, as when a node dies) right after
    the first case is in the table: deterministic, unlike a timed kill (cases take milliseconds
    in creeping mode, so a polling parent could see the study finish first)."""
    p = _write(tmp_path)
    ref = tmp_path / "ref"
    Study.from_yaml(p).run(ref, quiet=True)
    out = tmp_path / "killed"
    proc = subprocess.run([sys.executable, "-c", _KILL_AFTER_FIRST_ROW, "study", str(p),
                           "--out", str(out), "--workers", "1"], start_new_session=True,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    done = read_results(out / "results.csv")
    assert len(done) == 1                                       # one whole row, nothing half
    first = done[0]["case"]
    stamp = (out / "cases" / first / "summary.json").stat().st_mtime_ns
    Study.from_yaml(p).run(out, quiet=True)
    assert (out / "cases" / first / "summary.json").stat().st_mtime_ns == stamp  # not redone
    assert _table(out / "results.csv") == _table(ref / "results.csv")


def test_dask_local_cluster_gives_the_same_table(tmp_path):
    pytest.importorskip("dask.distributed")
    p_local = _write(tmp_path)
    Study.from_yaml(p_local).run(tmp_path / "local", quiet=True)
    d = tmp_path / "d"
    d.mkdir()
    p_dask = _write(d, executor={"type": "dask", "workers": 2})
    Study.from_yaml(p_dask).run(tmp_path / "dask", quiet=True)
    assert _table(tmp_path / "dask" / "results.csv") == _table(tmp_path / "local" / "results.csv")


@pytest.mark.parametrize("report, match", [
    ({"type": "rev"}, "geometry.crop"),
    ({"type": "permeability_vs_key"}, "needs key"),
    ({"type": "permeability_vs_key", "key": "fluid.density"}, "fluid.density.*not swept"),
    ({"type": "permeability_vs_key", "key": "resolution", "group": "resolution, kernel"},
     "'kernel' is not swept"),
    ({"type": "error_vs_wall_time", "group": "kernel"}, "'kernel' is not swept"),
])
def test_reports_refused_before_any_case_runs(report, match):
    """What a report needs from the sweep is checked when the study is read."""
    with pytest.raises(ConfigError, match=match):
        study(sweep={"product": {"resolution": [8, 10]}, "zip": {}}, report=[report])
