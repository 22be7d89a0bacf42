"""Benchmark: time per creeping-mode step on sphere lattices, from high porosity to pore
closure, with the mirror walls and adjoint solid pressure of the validation table.

Each point runs in a fresh process with a warm engine cache: a warm-up run, a run of 20 steps,
then one of 20 + N steps; the difference over N is the time per step (set-up, wall weights and compile
excluded). Particles = fluid + simulated solid; pairs = fluid-fluid and fluid-solid pairs
inside the support. `--label` names the code measured, so a run of an older checkout
(PYTHONPATH=that checkout) can be stored beside the current one:

    python benchmarks/creeping_step.py                       # this checkout
    PYTHONPATH=/tmp/old python benchmarks/creeping_step.py --label "before (d65336b)"

Writes benchmarks/results/creeping_step.json (merged per label) and
docs/benchmarks/creeping_step.md.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"      # the report
DATA = Path(__file__).resolve().parent / "results"                    # the rows

POINTS = [("sc", 0.4764), ("fcc", 0.7), ("bcc", 0.15), ("bcc", 0.05)]


def case(lattice, porosity, n, threads, steps):
    return {"dimension": 3,
            "geometry": {"type": "lattice", "lattice": lattice, "porosity": porosity,
                         "cell_size": 1e-3},
            "resolution": n, "kernel": "wendland_c2",
            "boundary": {"type": "mirror"},
            "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
            "run": {"mode": "creeping", "stop": "steps", "max_steps": steps,
                    "threads": threads, "progress_seconds": 1e9}}


def _child(lattice, porosity, n, threads, steps):
    import numpy as np
    import porosph as pph
    times = {}

    def timed(m):
        sim = pph.Simulation.from_config(case(lattice, porosity, n, threads, m))
        t = time.perf_counter()
        r = sim.run(quiet=True)
        times[m] = time.perf_counter() - t
        return sim, r
    timed(5)                                 # loads the engine (warm-up)
    timed(20)
    timed(120)
    # enough steps for about `steps` x 20 ms of stepping (at least `steps`): the set-up
    # (wall weights) varies by some 10 ms between runs
    est = max((times[120] - times[20]) / 100, 1e-5)
    steps = int(min(max(steps, 0.02 * steps / est), 20000))
    sim, r = timed(20 + steps)
    us = 1e6 * (times[20 + steps] - times[20]) / steps
    # pairs inside the support, from the lattice stencil of the last run
    ST = sim.engine.ST
    n_off = ST.off.shape[0]
    site = ST.site
    fs = 0
    ff = 0
    for kk in range(n_off):
        g = ST.fsite.astype(np.int64) + ST.off[kk]
        g %= ST.n
        code = site[g[:, 0] + ST.n[0] * (g[:, 1] + ST.n[1] * g[:, 2])]
        ff += int((code >= 0).sum())
        fs += int((code <= -2).sum())
    print(json.dumps({"lattice": lattice, "porosity": porosity, "resolution": n,
                      "threads": threads, "steps": steps, "us_per_step": us,
                      "n_fluid": r.n_fluid, "n_solid": r.n_solid,
                      "n_solid_culled": r.n_solid_culled, "pairs_ff": ff, "pairs_fs": fs,
                      "step_scheme": r.step_scheme}))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resolutions", type=int, nargs="*", default=[24, 40])
    ap.add_argument("--threads", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--label", default="this checkout")
    ap.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        lat, phi, n, th, st = a.child
        _child(lat, float(phi), int(n), int(th), int(st))
        return
    rows = []
    for lat, phi in POINTS:
        for n in a.resolutions:
            for th in a.threads:
                p = subprocess.run([sys.executable, __file__, "--child", lat, str(phi), str(n),
                                    str(th), str(a.steps)], capture_output=True, text=True,
                                   env=os.environ.copy())
                if p.returncode:
                    raise SystemExit(f"{lat} {phi} {n}^3: {p.stderr[-2000:]}")
                row = json.loads(p.stdout.strip().splitlines()[-1])
                rows.append(row)
                print(f"{lat.upper()} {phi:.4f} {n}^3 threads={th}: {row['us_per_step']:.0f} "
                      f"us/step ({row['n_fluid']} fluid, {row['n_solid']} solid)", flush=True)
    path = DATA / "creeping_step.json"
    data = json.loads(path.read_text()) if path.exists() else {"runs": {}}
    data["runs"][a.label] = {"machine": platform.processor() or platform.machine(),
                             "cpus": os.cpu_count(), "python": platform.python_version(),
                             "rows": rows}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)
    write_markdown(data)


def write_markdown(data):
    labels = list(data["runs"])
    key = lambda r: (r["lattice"], r["porosity"], r["resolution"], r["threads"])
    byl = {lab: {key(r): r for r in data["runs"][lab]["rows"]} for lab in labels}
    keys = sorted({k for d in byl.values() for k in d}, key=lambda k: (k[1] < 0.3, -k[1], k[0],
                                                                          k[2], k[3]))
    lines = ["# Creeping-mode step on sphere lattices (generated by benchmarks/creeping_step.py)",
             "", "Wendland C2 (h = 1.5 dx), mirror walls with the adjoint solid pressure, creeping "
             "mode (split step), Re = 0.01; time per step from the difference of a 20-step and a "
             "(20 + N)-step run in one fresh process (set-up and compile excluded). Pairs: "
             "fluid-fluid and fluid-solid pairs inside the support (ordered, per step); speed-up: the "
             "first label's time over the last's. "
             + "; ".join(f"{lab}: {data['runs'][lab]['cpus']} CPUs, Python "
                         f"{data['runs'][lab]['python']}" for lab in labels) + ".", "",
             "| lattice | porosity | N^3 | threads | fluid | solid simulated | pairs ff / fs | "
             + " | ".join(f"us/step {lab}" for lab in labels)
             + (" | speed-up |" if len(labels) > 1 else " |"),
             "|---|---|---|---|---|---|---|" + "---|" * len(labels)
             + ("---|" if len(labels) > 1 else "")]
    for k in keys:
        r = next(d[k] for d in byl.values() if k in d)
        cells = [f"{byl[lab][k]['us_per_step']:.0f}" if k in byl[lab] else "" for lab in labels]
        sp = ""
        if len(labels) > 1 and all(k in byl[lab] for lab in labels[:2]):
            sp = f" {byl[labels[0]][k]['us_per_step'] / byl[labels[-1]][k]['us_per_step']:.2f}x |"
        lines.append(f"| {k[0].upper()} | {k[1]:.4f} | {k[2]} | {k[3]} | {r['n_fluid']} | "
                     f"{r['n_solid']} | {r['pairs_ff']} / {r['pairs_fs']} | "
                     + " | ".join(cells) + (" |" + sp if len(labels) > 1 else " |"))
    (OUT / "creeping_step.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
