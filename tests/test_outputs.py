"""Results that survive: atomic files, a full disk, folder locks, resuming a killed run bit for
bit, and study workers that end with their driver."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from porosph.io import OutputError, atomic_write_text, folder_lock

PLATES = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 10,
          "kernel": "wendland_c2", "boundary": "morris",
          "fluid": {"body_force": [2e-4, 0.0]}}


def test_atomic_write_keeps_the_old_file_when_the_disk_is_full(tmp_path):
    """A write that fails (here: the file-size limit, as a full disk would) raises one
    OutputError naming the file; the file keeps its previous content; no temporary stays."""
    target = tmp_path / "summary.json"
    target.write_text("old")
    code = ("import resource, signal\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))\n"
            "from porosph.io import atomic_write_text, OutputError\n"
            "try:\n"
            f"    atomic_write_text({str(target)!r}, 'x' * 100000)\n"
            "except OutputError as e:\n"
            "    print('REFUSED', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "REFUSED cannot write" in out.stdout and "summary.json" in out.stdout, out
    assert "EFBIG" in out.stdout
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_atomic_files_get_ordinary_permissions(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_second_study_on_the_same_folder_is_refused(tmp_path):
    from porosph.study import Study
    st = Study({"name": "s", "base": PLATES, "sweep": {"product": {"resolution": [10]}},
                "report": []})
    with folder_lock(tmp_path, "study"):
        with pytest.raises(OutputError, match=r"in use by another porosph study \(pid \d+\)"):
            st.run(tmp_path, quiet=True)
    assert not (tmp_path / "results.csv").exists()


def test_a_run_on_a_folder_in_use_is_refused(tmp_path):
    import porosph as pph
    sim = pph.Simulation.from_config(PLATES)
    with folder_lock(tmp_path, "run"):
        with pytest.raises(OutputError, match="in use by another porosph run"):
            sim.run(out_dir=tmp_path, quiet=True)


def _write(tmp_path, cfg):
    p = tmp_path / "case.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_a_killed_run_resumes_bit_for_bit(tmp_path):
    """SIGKILL a run after its first checkpoint, resume it: the final state and the summary's
    k and step count equal those of the uninterrupted run exactly."""
    cfg = dict(PLATES, resolution=16, run={"stop": "steps", "max_steps": 60000,
                                           "checkpoint_seconds": 0.2, "threads": 1})
    path = _write(tmp_path, cfg)
    env = dict(os.environ)
    full, part = tmp_path / "full", tmp_path / "part"
    subprocess.run(["porosph", "run", str(path), "--out", str(full), "--quiet"], check=True,
                   env=env, capture_output=True)
    p = subprocess.Popen(["porosph", "run", str(path), "--out", str(part), "--quiet"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not (part / "checkpoint.npz").exists() and time.time() - t0 < 120:
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (part / "checkpoint.npz").exists() and not (part / "summary.json").exists()
    subprocess.run(["porosph", "run", str(path), "--out", str(part), "--resume", "--quiet"],
                   check=True, env=env, capture_output=True)
    a = json.loads((full / "summary.json").read_text())
    b = json.loads((part / "summary.json").read_text())
    assert a["permeability"] == b["permeability"] and a["steps"] == b["steps"]
    import meshio
    va, vb = meshio.read(full / "final.vtu"), meshio.read(part / "final.vtu")
    assert np.array_equal(va.point_data["velocity"], vb.point_data["velocity"])
    assert np.array_equal(va.point_data["density"], vb.point_data["density"])
    assert not list(part.glob(".*.tmp"))


def _children(pid):
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc").exists(), reason="needs /proc (Linux)")
def test_study_workers_end_with_their_driver_and_the_study_resumes(tmp_path):
    study = {"name": "orphans", "base": dict(PLATES, run={"stop": "steps", "max_steps": 400000}),
             "sweep": {"product": {"resolution": [10, 12]}},
             "executor": {"type": "local", "workers": 2, "threads": 1}, "report": []}
    sp = tmp_path / "study.yaml"
    sp.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    drv = subprocess.Popen(["porosph", "study", str(sp), "--out", str(out), "--quiet"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    workers = []
    while time.time() - t0 < 120:
        workers = [c for c in _children(drv.pid)
                   if "spawn" in Path(f"/proc/{c}/cmdline").read_text(errors="ignore")]
        if len(workers) >= 2 and list((out / "cases").glob("*/.porosph.lock")):
            break
        time.sleep(0.1)
    assert len(workers) >= 2
    drv.send_signal(signal.SIGKILL)
    drv.wait()
    t0 = time.time()
    while any(_alive(w) for w in workers) and time.time() - t0 < 10:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "a worker outlived its killed driver"
    # a fresh driver takes the folder and finishes the cases (shorter, so the test is quick)
    study["base"]["run"]["max_steps"] = 200
    sp.write_text(yaml.safe_dump(study))
    subprocess.run(["porosph", "study", str(sp), "--out", str(out), "--quiet"], check=True,
                   capture_output=True)
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 3


def _read_vti(path):
    """A minimal reader of porosph's .vti (inline base64 binary, UInt64 headers)."""
    import base64
    import xml.etree.ElementTree as ET
    root = ET.parse(path).getroot()
    img = root.find("ImageData")
    ext = [int(v) for v in img.get("WholeExtent").split()]
    shape = tuple(ext[2 * i + 1] - ext[2 * i] + 1 for i in range(3))
    out = {"origin": [float(v) for v in img.get("Origin").split()],
           "spacing": [float(v) for v in img.get("Spacing").split()], "shape": shape}
    types = {"Float64": "<f8", "UInt8": "u1"}
    for da in img.iter("DataArray"):
        raw = base64.b64decode(da.text)
        n = int(np.frombuffer(raw[:8], "<u8")[0])
        a = np.frombuffer(raw[8:8 + n], types[da.get("type")])
        out[da.get("Name")] = a.reshape(-1, int(da.get("NumberOfComponents")))
    return out


def test_final_vti_holds_the_fields_on_the_lattice(tmp_path):
    import porosph as pph
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc", "porosity": 0.784,
                                        "cell_size": 1e-3},
           "resolution": 10, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
           "run": {"stop": "steps", "max_steps": 50}}
    sim = pph.Simulation.from_config(cfg)
    res = sim.run(out_dir=tmp_path, quiet=True)
    vti = _read_vti(tmp_path / "final.vti")
    assert vti["shape"] == (10, 10, 10) and np.allclose(vti["spacing"], 1e-4)
    assert np.allclose(vti["origin"], 0.5e-4)
    pore = vti["pore"][:, 0].reshape(vti["shape"], order="F")
    assert pore.sum() == res.n_fluid
    # every fluid particle's velocity at its lattice point (x fastest, as VTK orders points)
    idx = np.rint(res.x_fluid / 1e-4 - 0.5).astype(int)
    flat = idx[:, 0] + 10 * (idx[:, 1] + 10 * idx[:, 2])
    assert np.array_equal(vti["velocity"][flat], res.v_fluid)
    assert np.array_equal(vti["pressure"][flat, 0], res.p_fluid)
    assert np.all(vti["velocity"][vti["pore"][:, 0] == 0] == 0)
