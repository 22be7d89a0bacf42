"""Benchmark: wall time to 1% of the reference permeability, porosph against lbmpy in the same
run on the same machine, on four sphere lattices: SC at solid fraction 0.125 and 0.216 and with
touching spheres (Zick & Homsy 1982), FCC at porosity 0.5 (porosph's Stokes reference).

porosph: the config a user writes (the lattice, the resolution, a body force and a target
Reynolds number of 0.01): every component and the solver left to auto (mirror walls, Wendland
C2, creeping mode; the steady solver where auto takes it), each resolution a fresh process
after one warm-up run that fills the engine cache (the cold compile is reported apart).
lbmpy: D3Q19 TRT (magic 3/16), Guo force, halfway bounce-back on the voxelised spheres
(benchmarks/peers/lbmpy_sc.py), each resolution a fresh process whose wall time includes
lbmpy's code generation (it has no cache across processes).

For each code and case two times are reported, because bounce-back errors are not monotone in
N: the fastest run within 1%, and the run at the coarsest resolution from which every finer
measured run stays within 1%.

    python benchmarks/time_to_permeability.py [--cases sc_0.125 fcc_0.5] [--porosph 16 24 32]
                                              [--lbmpy 16 24 32 48 64] [--puma 16 24 32 48]
                                              [--puma-python /path/to/pumapy/env/bin/python]

Writes benchmarks/results/time_to_permeability.json (merged after every row) and
docs/benchmarks/time_to_k.md.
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

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "benchmarks" / "time_to_k.md"
DATA = Path(__file__).resolve().parent / "results" / "time_to_permeability.json"
LBMPY = ROOT / "benchmarks" / "peers" / "lbmpy_sc.py"
PUMA = ROOT / "benchmarks" / "peers" / "puma_lattice.py"
# each row records the run it was measured in (the start of that run, UTC)
RUN = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
# rows faster than this (seconds) are repeated (--repeat) and the fastest run kept
REPEAT_BELOW = 30.0

# case -> (lattice, geometry keys, label)
CASES = {
    "sc_0.125": ("sc", {"porosity": 0.875}, "SC, solid fraction 0.125"),
    "sc_0.216": ("sc", {"porosity": 0.784}, "SC, solid fraction 0.216"),
    "sc_touching": ("sc", {"radius_over_cell": 0.5}, "SC, touching spheres (0.524)"),
    "fcc_0.5": ("fcc", {"porosity": 0.5}, "FCC, porosity 0.5"),
}

ONE = r'''
import json, sys, time
t0 = time.perf_counter()
import porosph as pph
cfg = json.loads(sys.argv[1])
sim = pph.Simulation.from_config(cfg)
r = sim.run(quiet=True)
print(json.dumps({"k": r.permeability, "steps": r.steps,
                  "iterations": (r.steady or {}).get("iterations"),
                  "solver": sim.plan.solver, "converged": r.converged, "n_fluid": r.n_fluid,
                  "compile_s": r.timings["compile_or_cache_load_s"],
                  "wall_s": time.perf_counter() - t0}))
'''


# the floor of a porosph process: the interpreter, porosph's imports (numpy, numba, scipy)
# and one compiled function loaded from numba's cache
FLOOR = r'''
import numpy as np
import porosph
from porosph.solvers.multigrid import norm2
norm2(np.ones(8))
'''


def process_floor(repeat=5):
    """The fastest of ``repeat`` wall times of the FLOOR process (seconds)."""
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", FLOOR], check=True)
        walls.append(time.perf_counter() - t0)
    return min(walls)


def config(case: str, n: int) -> dict:
    lattice, geo, _ = CASES[case]
    return {"dimension": 3,
            "geometry": {"type": "lattice", "lattice": lattice, "cell_size": 1e-3, **geo},
            "resolution": n, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}


def reference(case: str):
    """k / L^2 of the case's reference and its source (porosph.analysis.references)."""
    from porosph.analysis.references import reference_permeability
    from porosph.scene import Scene
    cfg = config(case, 16)
    k, src = reference_permeability(cfg)
    geo = Scene.from_config(cfg).geometry
    return k / 1e-3 ** 2, src, float(geo.diameter) / 2 / 1e-3


def best_of(run, repeat):
    """The row of the fastest of up to ``repeat`` runs (the machine's timings vary by 10 to
    25% between runs): a row that takes longer than REPEAT_BELOW seconds runs once. Every
    wall time is kept in the row."""
    row = run()
    walls = [row["process_wall_s"]]
    for _ in range(repeat - 1):
        if row["process_wall_s"] > REPEAT_BELOW:
            break
        again = run()
        walls.append(again["process_wall_s"])
        if again["process_wall_s"] < row["process_wall_s"]:
            row = again
    row["walls_s"] = walls
    return row


def run_porosph(case, n, env=None):
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", ONE, json.dumps(config(case, n))],
                       capture_output=True, text=True, env=env)
    if p.returncode:
        raise RuntimeError(f"porosph {case} {n}: {p.stderr[-2000:]}")
    row = json.loads(p.stdout.strip().splitlines()[-1])
    row.update(peer="porosph", case=case, n=n, k_over_L2=row["k"] / 1e-3 ** 2,
               process_wall_s=time.perf_counter() - t0)
    return row


def run_lbmpy(case, n, radius_over_cell):
    lattice = CASES[case][0]
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, str(LBMPY), "--n", str(n), "--lattice", lattice,
                        "--radius-over-cell", repr(radius_over_cell)],
                       capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"lbmpy {case} {n}: {p.stderr[-2000:]}")
    row = json.loads(p.stdout.strip().splitlines()[-1])
    row.update(case=case, process_wall_s=time.perf_counter() - t0)
    return row


def run_puma(case, n, python):
    """NASA PuMA's finite-element permeability (benchmarks/peers/puma_lattice.py) in its own
    environment (``python``: pumapy needs scipy 1.11 and a Cython build; docs/benchmarks/
    peers.md), on the same lattice voxelised, with PuMA's default solver."""
    lattice, geo, _ = CASES[case]
    key, val = next(iter(geo.items()))
    flag = "--porosity" if key == "porosity" else "--radius-over-cell"
    t0 = time.perf_counter()
    p = subprocess.run([python, str(PUMA), "--lattice", lattice, "--n", str(n), flag,
                        repr(val), "--direction", "x"], capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"puma {case} {n}: {p.stderr[-2000:]}")
    row = json.loads(p.stdout.strip().splitlines()[-1])
    row.update(peer="puma", case=case, n=n, solver=row.get("solver", "minres"),
               steps=0, process_wall_s=time.perf_counter() - t0)
    return row


def time_to_1pct(rows):
    """(fastest row within 1%, row at the coarsest N from which every finer row is within
    1%), either None."""
    ok = [r for r in rows if abs(r["error"]) < 0.01]
    fastest = min(ok, key=lambda r: r["process_wall_s"]) if ok else None
    stable = None
    for r in sorted(rows, key=lambda r: -r["n"]):
        if abs(r["error"]) >= 0.01:
            break
        stable = r
    return fastest, stable


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--porosph", type=int, nargs="*", default=[16, 24, 32, 40, 48])
    ap.add_argument("--lbmpy", type=int, nargs="*", default=[16, 24, 32, 48, 64])
    ap.add_argument("--puma", type=int, nargs="*", default=[16, 24, 32, 48])
    ap.add_argument("--puma-python", default=os.environ.get("PUMA_PYTHON"),
                    help="the Python of an environment with pumapy (default $PUMA_PYTHON; "
                         "without it the PuMA rows are skipped)")
    ap.add_argument("--repeat", type=int, default=3,
                    help=f"runs of each row under {REPEAT_BELOW:.0f} s, the fastest kept (both codes)")
    ap.add_argument("--fresh", action="store_true", help="start the results file again")
    a = ap.parse_args(argv)
    old = {} if a.fresh or not DATA.exists() else json.loads(DATA.read_text())
    rows = {(r["peer"], r["case"], r["n"]): r for r in old.get("rows", [])
            if isinstance(old, dict)}
    cold = old.get("cold_compile") if isinstance(old, dict) else None
    # warm-up: the engine cache is filled (or loaded) before the timed rows
    t0 = time.perf_counter()
    warm = run_porosph(a.cases[0], 12)
    cold = {"case": a.cases[0], "n": 12, "compile_s": warm["compile_s"],
            "process_wall_s": time.perf_counter() - t0}
    print(f"warm-up: compile or cache load {warm['compile_s']:.1f} s", flush=True)
    cold["floor_s"] = process_floor()
    print(f"floor: a porosph process with one compiled function {cold['floor_s']:.2f} s",
          flush=True)
    for case in a.cases:
        ref, src, roc = reference(case)
        for n in a.porosph:
            row = best_of(lambda: run_porosph(case, n), a.repeat)
            row["error"] = row["k_over_L2"] / ref - 1
            row["run"] = RUN
            rows[("porosph", case, n)] = row
            print(f"porosph {case} {n}^3 {row['solver']} error {row['error']:+.2%} "
                  f"wall {row['process_wall_s']:.1f} s", flush=True)
            _write(rows, cold)
        for n in a.lbmpy:
            row = best_of(lambda: run_lbmpy(case, n, roc), a.repeat)
            row["error"] = row["k_over_L2"] / ref - 1
            row["run"] = RUN
            rows[("lbmpy", case, n)] = row
            print(f"lbmpy   {case} {n}^3 error {row['error']:+.2%} "
                  f"wall {row['process_wall_s']:.1f} s", flush=True)
            _write(rows, cold)
        if not a.puma_python:
            if a.puma:
                print("puma: no --puma-python (or $PUMA_PYTHON): skipped", flush=True)
            continue
        for n in a.puma:
            row = run_puma(case, n, a.puma_python)
            row["error"] = row["k_over_L2"] / ref - 1
            row["run"] = RUN
            rows[("puma", case, n)] = row
            print(f"puma    {case} {n}^3 error {row['error']:+.2%} "
                  f"wall {row['process_wall_s']:.1f} s", flush=True)
            _write(rows, cold)
    report()


def _write(rows, cold):
    out = {"machine": platform.processor() or platform.machine(), "cold_compile": cold,
           "rows": sorted(rows.values(), key=lambda r: (r["case"], r["peer"], r["n"]))}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    tmp.replace(DATA)


def report():
    d = json.loads(DATA.read_text())
    rows = d["rows"]
    lines = ["# Wall time to 1% of the reference permeability (generated by "
             "benchmarks/time_to_permeability.py)", "",
             "porosph, lbmpy and NASA PuMA on 2 cores, each row a fresh process (wall time "
             "of the whole process; porosph's and lbmpy's rows under "
             f"{REPEAT_BELOW:.0f} s are the fastest of three runs, since this machine's "
             "timings vary by 10 to 25% between runs); the run column says when each row "
             "was measured. "
             "porosph: the minimal config (lattice, resolution, body "
             "force, Re = 0.01), every component and the solver left to auto (mirror walls, "
             "Wendland C2, creeping mode, the steady solver where auto takes it), warm engine "
             "cache (a cold start compiles for about a minute once per machine, "
             "docs/benchmarks/engine.md). lbmpy: D3Q19 TRT (magic 3/16), "
             "Guo force, halfway bounce-back on the voxelised spheres, stopped when U changes "
             "by less than 1e-6 over 200 steps; its wall time includes its code generation. "
             "PuMA (pumapy 3.2.2, benchmarks/peers/puma_lattice.py): its finite-element "
             "permeability (Q1-Q1) on the voxelised cell with its defaults, matrix-free "
             "unpreconditioned MINRES to 1e-8, one thread (its operator is numpy). "
             "References: Zick & Homsy (1982) for SC, porosph's Stokes solution for FCC "
             "(porosph.analysis.references).", "",
             "| case | code | N^3 | solver | steps / iterations | error | wall s | run |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        its = (r.get("iterations") if r.get("solver") in ("steady", "minres", "cg")
               else r["steps"])
        lines.append(f"| {CASES[r['case']][2]} | {r['peer']} | {r['n']} | "
                     f"{r.get('solver', '')} | {its:,} | {100 * r['error']:+.2f}% | "
                     f"{r['process_wall_s']:.1f} | {r.get('run', 'before runs were dated')} |")
    lines += ["", "## Time to 1%", "",
              "Fastest: the quickest run within 1%. Stable: the run at the coarsest N from "
              "which every finer measured run stays within 1%.", "",
              "| case | porosph fastest | lbmpy fastest | ratio | PuMA fastest | ratio | "
              "porosph stable | lbmpy stable | ratio |",
              "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda r: "not reached" if r is None else f"{r['process_wall_s']:.1f} s ({r['n']}^3)"
    ratio = lambda p, lb: "" if p is None or lb is None else \
        f"{lb['process_wall_s'] / p['process_wall_s']:.2f}"

    def beyond(p, peer_rows):
        # not reached: at least the largest measured run's time, a lower bound on the ratio
        if p is None or not peer_rows:
            return ""
        big = max(peer_rows, key=lambda r: r["n"])
        return f"> {big['process_wall_s'] / p['process_wall_s']:.2f}"
    for case in CASES:
        pr = [r for r in rows if r["case"] == case and r["peer"] == "porosph"]
        lr = [r for r in rows if r["case"] == case and r["peer"] == "lbmpy"]
        ur = [r for r in rows if r["case"] == case and r["peer"] == "puma"]
        if not pr or not lr:
            continue
        (pf, ps), (lf, ls) = time_to_1pct(pr), time_to_1pct(lr)
        uf = time_to_1pct(ur)[0] if ur else None
        puma = ("not run", "") if not ur else \
            (fmt(uf), ratio(pf, uf) if uf is not None else beyond(pf, ur))
        lines.append(f"| {CASES[case][2]} | {fmt(pf)} | {fmt(lf)} | {ratio(pf, lf)} | "
                     f"{puma[0]} | {puma[1]} | {fmt(ps)} | {fmt(ls)} | {ratio(ps, ls)} |")
    lines += ["", "Ratio: the peer's time over porosph's (above 1: porosph first). Where "
              "the peer never came within 1%, '> x' is its largest run's time over "
              "porosph's.", "",
              "What limits the comparison: lbmpy runs halfway bounce-back on the voxelised "
              "spheres, whose error is first order and changes sign with N (the staircase "
              "of the sphere); its interpolated bounce-back (benchmarks/peers/"
              "lbmpy_lattices.py) converges smoothly and is not in this table. PuMA's "
              "voxel finite elements are first order too; its default MINRES is not its "
              "fastest option (conjugate gradients with its Jacobi preconditioner took half "
              "the iterations and 80% of the time at 16^3, and its docs warn that path may "
              "not converge), and it runs on one thread. Resolutions "
              "are the listed ones only, so a run between two of them that would reach 1% "
              "sooner is not seen. porosph's rows load a warm engine cache; lbmpy generates "
              "its kernel's code in every process (pystencils' cache of compiled kernels "
              "warm)."]
    floor = (d.get("cold_compile") or {}).get("floor_s")
    if floor:
        budget = []
        for case in CASES:
            pr = [r for r in rows if r["case"] == case and r["peer"] == "porosph"]
            lr = [r for r in rows if r["case"] == case and r["peer"] == "lbmpy"]
            pf, lf = time_to_1pct(pr)[0], time_to_1pct(lr)[0]
            if pf is not None and lf is not None:
                budget.append(f"{CASES[case][2]}: a third of lbmpy's {lf['process_wall_s']:.1f} s "
                              f"leaves {lf['process_wall_s'] / 3 - floor:.2f} s beyond the floor, "
                              f"where porosph's fastest run spends "
                              f"{pf['process_wall_s'] - floor:.2f} s")
        lines += ["", f"The floor: a process that imports porosph and runs one of its "
                  f"compiled functions from numba's cache takes {floor:.2f} s on this machine "
                  "(interpreter, numpy, numba, scipy); no porosph run is faster. What a run "
                  "has beyond it for the geometry, the wall data, the preconditioner and the "
                  "solve, to be 3 times faster than lbmpy's fastest run within 1%"
                  + (": " + "; ".join(budget) + "." if budget else ".")]
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    if "--report" in sys.argv:
        report()
    else:
        main()
