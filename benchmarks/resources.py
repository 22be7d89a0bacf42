"""Benchmark: peak memory and time per particle-step of whole runs, the data behind
porosph.resources (the estimate that `porosph run --dry-run` prints and that refuses a case
too large for the machine before it allocates).

Each point runs in a fresh process with a warm engine cache: the case is built, prepared and
run for a few steps, and the process reports its peak
resident set (getrusage ru_maxrss), the lattice sites of the particle box, the fluid and
simulated solid particles and the time per fluid particle-step. The memory per lattice site
of a family is the slope between its two largest points (the intercept, interpreter, numba and
the compiled engine, is measured by the smallest). Prints a table and writes
benchmarks/results/resources.json.

    python benchmarks/resources.py            # about 10 minutes on 2 cores

The steady solver's memory beyond the march's is measured by benchmarks/steady_scaling.py.
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parent / "results" / "resources.json"

# family -> (config builder, resolutions)
FAMILIES = {
    "3d_fixed": ("sc", [12, 24, 40, 56]),          # creeping, mirror walls (auto)
    "3d_dynamic": ("sc_dynamic", [12, 24, 40]),    # moving particles, morris walls (auto)
    "2d_fixed": ("cyl", [50, 200, 400]),
    "2d_dynamic": ("cyl_dynamic", [50, 200, 400]),
    "3d_ct": ("ct", [24, 48, 64]),                 # a voxel image, one voxel per particle
}
# the estimate against measured peaks away from the fitted porosity (kind, N, porosity)
CHECKS = [("sc", 40, 0.3), ("sc", 40, 0.95), ("cyl", 300, 0.9),
          ("ct", 48, 0.85)]
# the time estimate against whole runs to steady state (kind, N, porosity)
TIME_CHECKS = [("sc_full", 16, 0.875), ("sc_full", 24, 0.6), ("cyl_full", 50, 0.7),
               ("cyl_full", 100, 0.9)]


def config(kind, n, tmp, porosity=None):
    base = {"fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
            "run": {"stop": "steps", "max_steps": 20, "threads": 2, "progress_seconds": 1e9},
            "output": {"vtu": False}}
    if kind in ("sc_full", "cyl_full"):
        cfg = config(kind[:-5] if kind == "cyl_full" else "sc", n, tmp, porosity)
        cfg["run"] = {"threads": 2, "progress_seconds": 1e9}
        return cfg
    if kind in ("sc", "sc_dynamic"):
        cfg = dict(base, dimension=3, resolution=n,
                   geometry={"type": "lattice", "lattice": "sc",
                             "porosity": porosity or 0.6, "cell_size": 1e-3})
        if kind == "sc_dynamic":
            cfg["fluid"] = {"body_force": [1.0, 0.0, 0.0], "reynolds": 20.0}
            cfg["run"] = dict(base["run"], mode="dynamic")
        return cfg
    if kind in ("cyl", "cyl_dynamic"):
        dyn = kind == "cyl_dynamic"
        return dict(base, dimension=2, resolution=n, fluid={"body_force": [1.0, 0.0],
                                                            "reynolds": 20.0 if dyn else 0.01},
                    run=dict(base["run"], mode="dynamic" if dyn else "auto"),
                    geometry={"type": "cylinders", "solid_fraction": 1 - (porosity or 0.7),
                              "cell_size": 1e-3})
    if kind == "ct":
        import numpy as np
        rng = np.random.default_rng(1)
        idx = np.indices((n, n, n)).reshape(3, -1).T
        solid = np.zeros(n**3, bool)
        count = 70 if porosity is None else int(-np.log(porosity) / 0.00724)
        for c in rng.uniform(0, n, (count, 3)):        # overlapping balls of radius 0.12 n
            d = np.abs(idx - c)
            d = np.minimum(d, n - d)
            solid |= np.sum(d**2, axis=1) < (0.12 * n) ** 2
        path = Path(tmp) / f"spheres_{n}_{count}.npy"
        np.save(path, solid.reshape(n, n, n).astype(np.uint8))
        return dict(base, dimension=3, geometry={"type": "ct", "path": str(path),
                                                  "voxel_size": 1e-6, "solid_labels": [1]})
    raise ValueError(kind)


def _child(kind, n, tmp, porosity=None):
    import resource
    import porosph as pph
    cfg = config(kind, n, tmp, porosity)
    sim = pph.Simulation.from_config(cfg)
    est = sim.estimate.bytes
    lo, L, per, cells = sim.scene.box(sim.layout.support)
    t = time.perf_counter()
    res = sim.run(quiet=True)
    wall = time.perf_counter() - t
    steps = res.steps if res.steady is None else res.steady["iterations"]
    print(json.dumps({
        "kind": kind, "resolution": n, "mode": res.mode, "solver": sim.plan.solver,
        "kernel": res.config["kernel"]["type"], "boundary": res.config["boundary"]["type"],
        "sites": int(cells.prod()), "n_fluid": res.n_fluid, "n_solid": res.n_solid,
        "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "estimate_bytes": est, "porosity": res.porosity,
        "estimate_steps": sim.estimate.steps, "estimate_seconds": sim.estimate.seconds,
        "steps": steps, "stepping_s": res.timings["stepping_s"], "wall_s": wall,
        "seconds_per_particle_step": res.timings["stepping_s"] / max(steps, 1)
        / max(res.n_fluid, 1)}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", nargs="*", default=list(FAMILIES))
    ap.add_argument("--_child", nargs=4, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a._child:
        por = None if a._child[3] == "-" else float(a._child[3])
        return _child(a._child[0], int(a._child[1]), a._child[2], por)
    import tempfile
    from porosph.io import atomic_write_text
    rows = []
    tmp = tempfile.mkdtemp(prefix="porosph-resources-")
    print(f"{'family':<11s} {'N':>4s} {'sites':>9s} {'fluid':>9s} {'solid':>9s} "
          f"{'peak MB':>9s} {'ns/p-step':>10s}")
    for fam in a.families:
        kind, ns = FAMILIES[fam]
        for n in ns:
            for attempt in (0, 1):    # the first run of a family may compile its engine
                out = subprocess.run([sys.executable, __file__, "--_child", kind, str(n), tmp,
                                      "-"], capture_output=True, text=True)
                if out.returncode != 0:
                    raise SystemExit(f"{fam} {n}: {out.stderr[-2000:]}")
                if attempt == 1 or n != ns[0]:
                    break
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["family"] = fam
            rows.append(r)
            print(f"{fam:<11s} {n:>4d} {r['sites']:>9d} {r['n_fluid']:>9d} {r['n_solid']:>9d} "
                  f"{r['peak_rss_bytes'] / 1e6:>9.0f} "
                  f"{r['seconds_per_particle_step'] * 1e9:>10.1f}", flush=True)
    fits = {}
    for fam in a.families:
        sub = sorted((r for r in rows if r["family"] == fam), key=lambda r: r["sites"])
        b, c = sub[-2], sub[-1]
        slope = (c["peak_rss_bytes"] - b["peak_rss_bytes"]) / (c["sites"] - b["sites"])
        fits[fam] = {"bytes_per_site": slope,
                     "base_bytes": sub[0]["peak_rss_bytes"] - slope * sub[0]["sites"],
                     "seconds_per_particle_step_largest": c["seconds_per_particle_step"]}
        print(f"{fam}: {slope:.0f} bytes per lattice site above "
              f"{fits[fam]['base_bytes'] / 1e6:.0f} MB")
    checks = []
    print(f"{'check':<22s} {'estimate MB':>12s} {'peak MB':>9s} {'ratio':>6s}")
    for kind, n, por in CHECKS:
        out = subprocess.run([sys.executable, __file__, "--_child", kind, str(n), tmp, str(por)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"check {kind} {n} {por}: {out.stderr[-2000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        r["ratio"] = r["estimate_bytes"] / r["peak_rss_bytes"]
        checks.append(r)
        print(f"{kind + ' ' + str(n) + ' phi ' + str(por):<22s} "
              f"{r['estimate_bytes'] / 1e6:>12.0f} {r['peak_rss_bytes'] / 1e6:>9.0f} "
              f"{r['ratio']:>6.2f}", flush=True)
    time_checks = []
    print(f"{'time check':<22s} {'steps est':>9s} {'steps':>7s} {'s est':>7s} {'s':>7s}")
    for kind, n, por in TIME_CHECKS:
        out = subprocess.run([sys.executable, __file__, "--_child", kind, str(n), tmp, str(por)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"time check {kind} {n} {por}: {out.stderr[-2000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        time_checks.append(r)
        print(f"{kind + ' ' + str(n) + ' phi ' + str(por):<22s} {r['estimate_steps']:>9.0f} "
              f"{r['steps']:>7d} {r['estimate_seconds']:>7.1f} {r['stepping_s']:>7.1f}",
              flush=True)
    atomic_write_text(DATA, json.dumps({
        "machine": f"{platform.machine()}, Python {platform.python_version()}",
        "threads": 2, "rows": rows, "fits": fits, "checks": checks,
        "time_checks": time_checks}, indent=1) + "\n")
    print(f"wrote {DATA}")


if __name__ == "__main__":
    main()
