"""The steady solver against the march on the same cases, in the same run: k, its distance from
the most converged steady state, steps or iterations, wall time.

    python benchmarks/steady_vs_march.py [--cases plates_20 cyl_20 sc_12 sc_16 sc_24]

Each case runs in this process one after the other (warm engine cache, the machine's threads):
the march at run.tolerance 1e-5 (the default) and 1e-7, the steady solver at 1e-5 and 1e-7,
and the reference, the steady solver at 1e-9 (up to 3000 iterations). Marches that would take
longer than --max-march-steps are left out. Prints a table and writes
benchmarks/results/steady_vs_march.json.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "steady_vs_march.json"


def case_config(name: str) -> dict:
    kind, n = name.rsplit("_", 1)
    n = int(n)
    if kind == "plates":
        return {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": n,
                "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3,
                          "body_force": [2e-4, 0.0]},
                "kernel": "wendland_c2", "boundary": "mirror"}
    if kind == "cyl":
        return {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                             "cell_size": 1e-3},
                "resolution": n, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
                "kernel": "wendland_c2", "boundary": "mirror"}
    lattice, phi = {"sc": ("sc", 0.784), "fcc": ("fcc", 0.5), "bcc": ("bcc", 0.4)}[kind]
    return {"dimension": 3, "geometry": {"type": "lattice", "lattice": lattice,
                                         "porosity": phi, "cell_size": 1e-3},
            "resolution": n, "fluid": {"body_force": [0.0, 0.0, 1.0], "reynolds": 0.01},
            "kernel": "wendland_c2", "boundary": "mirror"}


def run_one(cfg, solver, tol, max_steps=400_000, max_its=3000):
    import porosph as pph
    cfg = dict(cfg, run={"solver": solver, "tolerance": tol, "max_steps": max_steps,
                         "steady_max_iterations": max_its})
    t = time.perf_counter()
    r = pph.Simulation.from_config(cfg).run(quiet=True)
    wall = time.perf_counter() - t
    st = r.steady or {}
    return {"solver": solver, "tolerance": tol, "k": r.permeability, "steps": r.steps,
            "iterations": st.get("iterations"), "converged": r.converged, "wall_s": wall,
            "solve_s": (st.get("timings") or {}).get("solve_s"),
            "stored_bytes_per_particle": st.get("stored_bytes_per_particle"),
            "n_fluid": r.n_fluid}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["plates_20", "cyl_20", "sc_12", "sc_16",
                                                   "sc_24"])
    ap.add_argument("--max-march-steps", type=int, default=100_000)
    args = ap.parse_args(argv)
    import numba
    rows = []
    for name in args.cases:
        cfg = case_config(name)
        # warm the engine cache (compile) so that no timed run pays for it
        run_one(cfg, "steady", 1e-2, max_its=5)
        ref = run_one(cfg, "steady", 1e-9)
        runs = [run_one(cfg, "march", 1e-5, max_steps=args.max_march_steps),
                run_one(cfg, "march", 1e-7, max_steps=args.max_march_steps),
                run_one(cfg, "steady", 1e-5), run_one(cfg, "steady", 1e-7), ref]
        for r in runs:
            r["case"] = name
            r["error_vs_reference"] = r["k"] / ref["k"] - 1.0
            rows.append(r)
            print(f"{name:10s} {r['solver']:6s} tol {r['tolerance']:.0e}  k {r['k']:.7e}  "
                  f"err {r['error_vs_reference']:+.1e}  steps {r['steps']:7d}  its "
                  f"{r['iterations']}  conv {r['converged']}  {r['wall_s']:7.2f} s", flush=True)
        _write(rows, numba.get_num_threads())        # after every case: a stop keeps them
    print(f"wrote {DATA}")


def _write(rows, threads):
    out = {"machine": platform.processor() or platform.machine(), "threads": threads,
           "reference": "the steady solver at run.tolerance 1e-9 (up to 3000 iterations)",
           "rows": rows}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    tmp.replace(DATA)


if __name__ == "__main__":
    main()
