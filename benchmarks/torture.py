"""Benchmark: results survive kills, full disks, read-only folders and concurrent studies.

- ``run``: `porosph run` (checkpoints every 0.1 s) is SIGKILLed at a random moment, every file
  left in its folder is checked (each is whole: summary.json parses, checkpoint.npz loads,
  final.vtu reads, no stray temporary counts as a result), then it is resumed with --resume;
  the resumed result must equal an uninterrupted run of the same case bit for bit (k, steps,
  the final velocity and density fields).
- ``study``: `porosph study` (2 workers) is SIGKILLed at a random moment; results.csv must
  parse and every row in it must equal the uninterrupted study's row; no worker may outlive the
  driver; then the study is resumed and every row must equal the uninterrupted one (all
  columns but the wall times).
- ``disk``: a run on a 64 KiB tmpfs (a full disk) and on a read-only folder end with
  one "output error" line and exit status 4, no traceback, and keep what was written before;
  two studies started on the same folder: the second is refused.

Prints a table and writes benchmarks/results/torture.json (the counts). The tmpfs needs root
(mount); without it that part is reported as skipped.

    python benchmarks/torture.py --kills 100      # about 25 minutes on 2 cores
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parent / "results" / "torture.json"

CASE = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 16,
        "kernel": "wendland_c2", "boundary": "morris", "fluid": {"body_force": [2e-4, 0.0]},
        "run": {"stop": "steps", "max_steps": 40000, "checkpoint_seconds": 0.1, "threads": 1}}
STUDY = {"name": "torture", "base": {**CASE, "run": {"stop": "steady", "tolerance": 1e-6,
                                                      "checkpoint_seconds": 0.2}},
         "sweep": {"product": {"resolution": [8, 9, 10, 11, 12, 13, 14, 15]}},
         "executor": {"type": "local", "workers": 2, "threads": 1}, "report": []}
VOLATILE = ("wall_seconds",)


def _yaml(path, data):
    import yaml
    path.write_text(yaml.safe_dump(data))
    return path


def _whole(folder) -> list[str]:
    """Problems with the files a killed run or study left (empty: every file is whole)."""
    bad = []
    for f in Path(folder).rglob("*"):
        if not f.is_file() or f.name.startswith("."):
            continue            # hidden: the lock and interrupted temporaries (never results)
        try:
            if f.suffix == ".json":
                json.loads(f.read_text())
            elif f.suffix == ".npz":
                import numpy as np
                with np.load(f) as z:
                    [z[k] for k in z.files]
            elif f.suffix == ".vtu":
                import meshio
                meshio.read(f)
            elif f.suffix == ".csv":
                rows = list(csv.reader(io.StringIO(f.read_text())))
                if rows and any(len(r) != len(rows[0]) for r in rows):
                    bad.append(f"{f}: ragged rows")
        except Exception as e:                      # noqa: BLE001 (any failure is a finding)
            bad.append(f"{f}: {type(e).__name__}: {e}")
    return bad


def _fields(folder):
    import meshio
    m = meshio.read(Path(folder) / "final.vtu")
    return m.point_data["velocity"].tobytes(), m.point_data["density"].tobytes()


def _summary(folder):
    s = json.loads((Path(folder) / "summary.json").read_text())
    return s["permeability"], s["steps"]


def torture_run(kills, rng, tmp):
    cfg = _yaml(tmp / "case.yaml", CASE)
    ref = tmp / "run_ref"
    t0 = time.perf_counter()
    subprocess.run(["porosph", "run", str(cfg), "--out", str(ref), "--quiet"], check=True,
                   capture_output=True)
    t_ref = time.perf_counter() - t0
    want, want_fields = _summary(ref), _fields(ref)
    counts = {"kills": 0, "killed_before_end": 0, "lost": 0, "corrupted": 0, "differs": 0,
              "resumed_from_checkpoint": 0, "examples": []}
    for i in range(kills):
        d = tmp / f"run_{i}"
        p = subprocess.Popen(["porosph", "run", str(cfg), "--out", str(d), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.2, t_ref))
        p.send_signal(signal.SIGKILL)
        p.wait()
        counts["kills"] += 1
        counts["killed_before_end"] += not (d / "summary.json").exists()
        counts["resumed_from_checkpoint"] += (d / "checkpoint.npz").exists()
        bad = _whole(d)
        if bad:
            counts["corrupted"] += 1
            counts["examples"].append(bad[:3])
        r = subprocess.run(["porosph", "run", str(cfg), "--out", str(d), "--resume", "--quiet"],
                           capture_output=True, text=True)
        if r.returncode != 0 or not (d / "summary.json").exists():
            counts["lost"] += 1
            counts["examples"].append(r.stderr[-500:])
        elif _summary(d) != want or _fields(d) != want_fields:
            counts["differs"] += 1
            counts["examples"].append(f"run {i}: {_summary(d)} != {want}")
        shutil.rmtree(d, ignore_errors=True)
    counts["reference"] = {"permeability": want[0], "steps": want[1], "wall_s": t_ref}
    return counts


def _rows(folder):
    p = Path(folder) / "results.csv"
    if not p.exists():
        return {}
    return {r["case"]: {k: v for k, v in r.items() if k not in VOLATILE}
            for r in csv.DictReader(io.StringIO(p.read_text()))}


def _children(pid):
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def torture_study(kills, rng, tmp):
    sp = _yaml(tmp / "study.yaml", STUDY)
    ref = tmp / "study_ref"
    t0 = time.perf_counter()
    subprocess.run(["porosph", "study", str(sp), "--out", str(ref), "--quiet"], check=True,
                   capture_output=True)
    t_ref = time.perf_counter() - t0
    want = _rows(ref)
    counts = {"kills": 0, "rows_present_at_kill": 0, "lost": 0, "corrupted": 0,
              "differs": 0, "orphans": 0, "examples": []}
    for i in range(kills):
        d = tmp / f"study_{i}"
        p = subprocess.Popen(["porosph", "study", str(sp), "--out", str(d), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.3, t_ref))
        kids = _children(p.pid)
        p.send_signal(signal.SIGKILL)
        p.wait()
        counts["kills"] += 1
        t1 = time.time()
        while any(_alive(k) for k in kids) and time.time() - t1 < 5:
            time.sleep(0.05)
        counts["orphans"] += sum(_alive(k) for k in kids)
        for k in kids:                       # never leave one behind for the next trial
            if _alive(k):
                os.kill(k, signal.SIGKILL)
        bad = _whole(d)
        got = _rows(d)
        counts["rows_present_at_kill"] += len(got)
        if bad or any(got[c] != want.get(c) for c in got):
            counts["corrupted"] += 1
            counts["examples"].append(bad[:3] or [f"study {i}: a row differs at the kill"])
        r = subprocess.run(["porosph", "study", str(sp), "--out", str(d), "--quiet"],
                           capture_output=True, text=True)
        got = _rows(d)
        if r.returncode != 0 or set(got) != set(want):
            counts["lost"] += 1
            counts["examples"].append(r.stderr[-500:])
        elif got != want:
            counts["differs"] += 1
            diff = [c for c in want if got[c] != want[c]]
            counts["examples"].append(f"study {i}: rows differ: {diff}")
        shutil.rmtree(d, ignore_errors=True)
    counts["reference"] = {"cases": len(want), "wall_s": t_ref}
    return counts


def _cli(args):
    r = subprocess.run(["porosph", *args], capture_output=True, text=True)
    return r.returncode, r.stderr


def disk_checks(tmp):
    out = {}
    cfg = _yaml(tmp / "case_disk.yaml", {**CASE, "resolution": 40,
                                         "run": {**CASE["run"], "max_steps": 3000}})
    sp = _yaml(tmp / "study_disk.yaml", STUDY)
    # a read-only folder (a read-only tmpfs where we may mount, else chmod for non-root)
    mnt = tmp / "mnt"
    mnt.mkdir()
    can_mount = os.geteuid() == 0 and shutil.which("mount") and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
        capture_output=True).returncode == 0
    if not can_mount:
        out["full_disk"] = out["read_only"] = "skipped (needs root to mount a tmpfs)"
    else:
        try:
            # full disk: 64 KiB hold the small files but not final.vtu of 40 across
            rc, err = _cli(["run", str(cfg), "--out", str(mnt / "run"), "--quiet"])
            kept = sorted(p.name for p in (mnt / "run").iterdir()) if (mnt / "run").exists() \
                else []
            out["full_disk_run"] = {"exit": rc, "message": err.strip().splitlines()[-1:],
                                    "traceback": "Traceback" in err, "kept": kept}
            subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
            rc, err = _cli(["run", str(cfg), "--out", str(mnt / "run"), "--quiet"])
            out["read_only_run"] = {"exit": rc, "message": err.strip().splitlines()[-1:],
                                    "traceback": "Traceback" in err,
                                    "kept": sorted(p.name for p in (mnt / "run").iterdir())
                                    == kept}
            rc, err = _cli(["study", str(sp), "--out", str(mnt / "study"), "--quiet"])
            out["read_only_study"] = {"exit": rc, "message": err.strip().splitlines()[-1:],
                                      "traceback": "Traceback" in err}
        finally:
            subprocess.run(["umount", str(mnt)], capture_output=True)
    # two studies on one folder: the second is refused while the first runs
    d = tmp / "two"
    first = subprocess.Popen(["porosph", "study", str(sp), "--out", str(d), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not (d / ".porosph.lock").exists() and time.time() - t0 < 60:
        time.sleep(0.05)
    time.sleep(0.5)
    rc, err = _cli(["study", str(sp), "--out", str(d), "--quiet"])
    first.wait()
    out["second_study"] = {"exit": rc, "message": err.strip().splitlines()[-1:],
                           "traceback": "Traceback" in err,
                           "first_finished": first.returncode == 0}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kills", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--parts", nargs="*", default=["run", "study", "disk"])
    a = ap.parse_args()
    rng = random.Random(a.seed)
    tmp = Path(tempfile.mkdtemp(prefix="porosph-torture-"))
    res = {"seed": a.seed, "kills_per_part": a.kills}
    try:
        if "run" in a.parts:
            res["run"] = torture_run(a.kills, rng, tmp)
            print("run:", {k: v for k, v in res["run"].items() if k != "examples"}, flush=True)
        if "study" in a.parts:
            res["study"] = torture_study(a.kills, rng, tmp)
            print("study:", {k: v for k, v in res["study"].items() if k != "examples"},
                  flush=True)
        if "disk" in a.parts:
            res["disk"] = disk_checks(tmp)
            print("disk:", json.dumps(res["disk"], indent=1), flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    from porosph.io import atomic_write_text
    old = json.loads(DATA.read_text()) if DATA.exists() else {}
    old.update(res)
    atomic_write_text(DATA, json.dumps(old, indent=1) + "\n")
    print(f"wrote {DATA}")


if __name__ == "__main__":
    main()
