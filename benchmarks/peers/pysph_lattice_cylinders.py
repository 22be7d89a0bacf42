"""Peer benchmark: PySPH 1.0b2's own `lattice_cylinders` example (the Morris 1997 cylinder
lattice, 100 x 100 particles, transport-velocity formulation, Adami walls) against porosph on
the same case, same machine, same run.

PySPH: the example as shipped, run to its end time (tf = 1000 s) with OpenMP (threads from
--threads, OMP_WAIT_POLICY=passive as ../shared/PEERS.md advises); solve() timed alone; its
permeability from the final fluid particles, k = nu U / F, U = sum(m/rho u) / L^2.
porosph: the same lattice (L = 0.1 m, a = 0.02 m, F = 1.5e-7 m/s^2, nu = 1e-6 m^2/s) at 100
across (Re ~ 2), moving particles (dynamic) and fixed particles with the advection terms
(eulerian), run to the steady-state criterion, and eulerian with the transient extrapolation.
All against the steady Navier-Stokes FEM reference (porosph.analysis.fem).

    python benchmarks/peers/pysph_lattice_cylinders.py [--threads 2]

Writes benchmarks/peers/results/pysph_lattice_cylinders.json and docs/benchmarks/peers.md.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "benchmarks"                                    # the report
DATA = Path(__file__).resolve().parent / "results" / "pysph_lattice_cylinders.json"

PYSPH = r'''
import json, sys, time
import numpy as np
from pysph.examples import lattice_cylinders as lc
app = lc.LatticeCylinders()
argv = ["--disable-output", "--openmp"] + sys.argv[1:]
t_setup = time.perf_counter()
app.setup(argv)
t0 = time.perf_counter()
app.solve()
t_solve = time.perf_counter() - t0
fluid = [p for p in app.particles if p.name == "fluid"][0]
U = float(np.sum(fluid.m / fluid.rho * fluid.u) / lc.L**2)
n = fluid.get_number_of_particles()
steps = app.solver.count
print(json.dumps({"peer": "pysph", "n_fluid": n, "steps": steps, "solve_s": t_solve,
                  "setup_s": t0 - t_setup, "U": U, "k": lc.nu * U / lc.fx,
                  "particle_steps_per_s": n * steps / t_solve}))
'''


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args(argv)
    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads), OMP_WAIT_POLICY="passive")
    rows = []
    for extra in (["--max-steps", "20"], []):          # the first also compiles
        p = subprocess.run([sys.executable, "-c", PYSPH] + extra, env=env, capture_output=True,
                           text=True)
        if p.returncode:
            print(p.stderr[-3000:])
            raise SystemExit("PySPH run failed (is pysph installed? ../shared/PEERS.md)")
        rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
    pysph = rows[-1]
    import porosph as pph
    from porosph.analysis.fem import fem_reference
    fem = None
    ours = []
    # the moving-particle run's mean velocity carries the noise of the particle disorder and
    # does not meet the steady criterion at every sample of a window: it runs for the flow
    # time the eulerian run needed to meet it
    for label, run in (("porosph eulerian", {"mode": "eulerian"}),
                       ("porosph eulerian + extrapolation", {"mode": "eulerian",
                                                             "extrapolate": True}),
                       ("porosph dynamic", {"mode": "dynamic", "stop": "end_time"})):
        if run["mode"] == "dynamic":
            run["end_time"] = ours[0]["simulated_time"]
        cfg = {"dimension": 2, "geometry": {"type": "cylinders", "arrangement": "square",
               "cell_size": 0.1, "radius": 0.02}, "resolution": 100, "kernel": "wendland_c2",
               "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3,
                         "body_force": [1.5e-7, 0.0]},
               "run": {**run, "threads": a.threads, "progress_seconds": 1e9}}
        sim = pph.Simulation.from_config(cfg)
        t0 = time.perf_counter()
        r = sim.run(quiet=True)
        wall = time.perf_counter() - t0
        if fem is None:
            fem = fem_reference(sim.scene.geometry, 1e-3, 1000.0, (1.5e-7, 0.0),
                                                   mesh_size=0.1 / 40, inertia=True)
        row = {"peer": label, "n_fluid": r.n_fluid, "steps": r.steps,
               "solve_s": r.timings["stepping_s"], "wall_s": wall, "k": r.permeability,
               "k_marched": r.permeability_marched,
               "extrapolation_error_estimate": (r.extrapolation or {}).get("error_estimate"),
               "particle_steps_per_s": r.timings["particle_steps_per_s"], "mode": r.mode,
               "step_scheme": r.step_scheme, "reynolds": r.reynolds,
               "simulated_time": r.simulated_time, "converged": r.converged,
               # how far the marched flow was at PySPH's end time
               "U_at_1000s_over_final": (pph.Simulation._value_at(r.history, 1000.0)
                                         / r.superficial_velocity)}
        ours.append(row)
        print(label, row, flush=True)
    for row in [pysph] + ours:
        row["k_fem"] = fem.permeability
        row["error"] = row["k"] / fem.permeability - 1
    best = min(ours, key=lambda r: r["wall_s"])
    res = {"threads": a.threads, "pysph": pysph, "porosph": ours,
           "speed_ratio": {r["peer"]: r["particle_steps_per_s"] / pysph["particle_steps_per_s"]
                           for r in ours},
           "time_ratio": {r["peer"]: pysph["solve_s"] / r["wall_s"] for r in ours},
           "fastest": best["peer"]}
    OUT.mkdir(parents=True, exist_ok=True)
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps(res, indent=2) + "\n")
    lines = ["# porosph against PySPH on the Morris (1997) cylinder lattice "
             "(generated by benchmarks/peers/pysph_lattice_cylinders.py)", "",
             f"100 x 100 particles, {a.threads} threads, same machine and run. PySPH 1.0b2 "
             "`lattice_cylinders` as shipped (TVF scheme, run to its tf = 1000 s; solve() "
             "timed alone). porosph (Wendland C2, Morris walls; wall time includes setup and "
             "the engine's cache load): fixed particles with the "
             "advection terms (eulerian, the mode auto picks here) run to its "
             "steady-state criterion (tolerance 1e-5 per window), eulerian with the "
             "transient extrapolation (Aitken on the approach to steady state, stopped when "
             "its estimate is stable to the tolerance), and moving particles (dynamic) run "
             "for the flow time the eulerian run needed (their mean velocity carries the "
             "noise of the particle disorder and does not meet the criterion). k against the steady Navier-Stokes "
             "FEM of the same cell (Re ~ 2).", "",
             "| code | mode / step | fluid particles | steps | M particle-steps/s | wall s | "
             "k (m^2) | k error vs FEM | speed ratio | time ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in [pysph] + ours:
        sr = res["speed_ratio"].get(row["peer"])
        tr = res["time_ratio"].get(row["peer"])
        lines.append(f"| {row['peer']} | {row.get('mode', 'TVF')}"
                     f"{' / ' + row['step_scheme'] if row.get('step_scheme') else ''} | "
                     f"{row['n_fluid']} | {row['steps']} | "
                     f"{row['particle_steps_per_s'] / 1e6:.2f} | "
                     f"{row.get('wall_s', row['solve_s']):.1f} | {row['k']:.5g} | "
                     f"{100 * row['error']:+.2f}% | {f'{sr:.1f}' if sr else '1'} | "
                     f"{f'{tr:.1f}' if tr else '1'} |")
    lag = ours[0]["U_at_1000s_over_final"] - 1
    lines += ["", "Speed ratio: porosph particle-steps per second / PySPH's; time ratio: "
              "PySPH's wall time / porosph's to the steady permeability. At PySPH's end time "
              f"(t = 1000 s) porosph's marched eulerian flow is {100 * lag:+.1f}% from its "
              "steady mean velocity: PySPH's run stops on the approach, which is part of "
              "its error."]
    (OUT / "peers.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
