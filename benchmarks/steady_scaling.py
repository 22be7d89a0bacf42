"""The steady solver against the march as the lattice grows: iterations, wall time, memory and
error for the SC lattice (solid fraction 0.125, Zick & Homsy 1982) and a low-porosity case
(FCC, touching spheres), each run in a fresh process so that its peak memory is its own.

    python benchmarks/steady_scaling.py [--sc 24 32 40 48 64 96] [--fcc 24 32 48]
                                        [--march-max 40] [--only sc_64] [--fresh]
                                        [--solvers steady march]
    python benchmarks/steady_scaling.py --largest [--largest-iterations 101]

Each row: the case, the solver (steady at run.tolerance 1e-5, the default, or the march to
the same tolerance), iterations or steps, setup and solve time, the whole process's wall
time and peak resident memory, k and its error against the reference (Zick & Homsy for SC,
porosph's Stokes reference for FCC). The engine cache is warmed first so that no row pays for
compilation. Results are merged into benchmarks/results/steady_scaling.json after every row
(--fresh starts it again) and the table docs/benchmarks/steady_scaling.md is written from it.

--largest: the largest SC resolution (in steps of 8) that porosph accepts on this machine (its
refusal, porosph.resources.require, takes 1.3 times the estimate against 90% of the memory
available), run for --largest-iterations iterations (at the default restart of 100, 101 fill
the GMRES basis, so the peak is the whole run's), its peak memory measured against the
estimate; and the largest resolution whose measured peak, scaled per lattice site, fits in the
machine's memory.
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "steady_scaling.json"
DOC = ROOT / "docs" / "benchmarks" / "steady_scaling.md"

CASES = {"sc": ("sc", 0.875, "SC, solid fraction 0.125"),
         "fcc": ("fcc", None, "FCC, touching spheres")}

ONE = r'''
import json, resource, sys, time
t0 = time.perf_counter()
import porosph as pph
from porosph.analysis.references import reference_permeability
cfg = json.loads(sys.argv[1])
sim = pph.Simulation.from_config(cfg)
r = sim.run(quiet=True)
ref = reference_permeability(sim.config)
st = r.steady or {}
print(json.dumps({"k": r.permeability, "reference": ref[0] if ref else None,
                  "reference_source": ref[1] if ref else None,
                  "steps": r.steps, "iterations": st.get("iterations"),
                  "converged": r.converged, "n_fluid": r.n_fluid,
                  "setup_s": (st.get("timings") or {}).get("setup_s"),
                  "solve_s": (st.get("timings") or {}).get("solve_s"),
                  "error_estimate": st.get("error_estimate"),
                  "momentum_residual": st.get("momentum_residual"),
                  "stored_bytes_per_particle": st.get("stored_bytes_per_particle"),
                  "wall_s": time.perf_counter() - t0,
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
'''


def config(kind: str, n: int, solver: str, tol: float = 1e-5) -> dict:
    lattice, phi, _ = CASES[kind]
    geo = {"type": "lattice", "lattice": lattice, "cell_size": 1e-3}
    if phi is None:
        geo["radius_over_cell"] = {"sc": 0.5, "bcc": 3 ** 0.5 / 4, "fcc": 2 ** 0.5 / 4}[lattice]
    else:
        geo["porosity"] = phi
    return {"dimension": 3, "geometry": geo, "resolution": n,
            "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
            "run": {"solver": solver, "tolerance": tol, "max_steps": 2_000_000,
                    "steady_max_iterations": 3000}}


def run_row(kind, n, solver):
    p = subprocess.run([sys.executable, "-c", ONE, json.dumps(config(kind, n, solver))],
                       capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"{kind} {n} {solver}: {p.stderr[-2000:]}")
    row = json.loads(p.stdout.strip().splitlines()[-1])
    row.update(case=kind, n=n, solver=solver,
               error=row["k"] / row["reference"] - 1 if row["reference"] else None)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sc", type=int, nargs="*", default=[24, 32, 40, 48, 64, 96])
    ap.add_argument("--fcc", type=int, nargs="*", default=[24, 32, 48])
    ap.add_argument("--march-max", type=int, default=40,
                    help="march only up to this resolution (its steps grow as N^2)")
    ap.add_argument("--only", nargs="*", help="rows to run, e.g. sc_64 fcc_32")
    ap.add_argument("--fresh", action="store_true", help="start the results file again")
    ap.add_argument("--solvers", nargs="+", default=["steady", "march"],
                    choices=["steady", "march"], help="which solvers' rows to (re)run")
    ap.add_argument("--largest", action="store_true",
                    help="measure the largest SC case porosph accepts here (see above)")
    ap.add_argument("--largest-iterations", type=int, default=101)
    a = ap.parse_args(argv)
    import numba
    if a.largest:
        return largest(a.largest_iterations)
    old = {} if a.fresh or not DATA.exists() else json.loads(DATA.read_text())
    rows = {(r["case"], r["n"], r["solver"]): r for r in old.get("rows", [])}
    todo = [(k, n) for k, ns in (("sc", a.sc), ("fcc", a.fcc)) for n in ns]
    if a.only:
        todo = [(k, n) for k, n in todo if f"{k}_{n}" in a.only]
    # warm the engine cache: no row pays for compilation
    subprocess.run([sys.executable, "-c", ONE, json.dumps(dict(config("sc", 12, "steady"),
                   run={"solver": "steady", "steady_max_iterations": 2}))],
                   check=True, capture_output=True)
    subprocess.run([sys.executable, "-c", ONE, json.dumps(dict(config("sc", 12, "march"),
                   run={"solver": "march", "max_steps": 20}))], check=True, capture_output=True)
    for kind, n in todo:
        for solver in a.solvers:
            if solver == "march" and n > a.march_max:
                continue
            row = run_row(kind, n, solver)
            rows[(kind, n, solver)] = row
            print(f"{kind} {n:3d}^3 {solver:6s} its {row['iterations']} steps {row['steps']} "
                  f"k {row['k']:.6e} error {row['error']:+.2%} wall {row['wall_s']:.1f} s "
                  f"peak {row['peak_rss_bytes'] / 2**30:.2f} GiB", flush=True)
            _write(sorted(rows.values(), key=lambda r: (r["case"], r["n"], r["solver"])),
                   numba.config.NUMBA_NUM_THREADS)
    report()


def largest(iterations):
    import numba
    from porosph import Simulation
    from porosph.resources import available_memory
    from porosph.schema import ConfigError
    accepted, est = None, None
    for n in range(96, 1025, 8):
        try:
            sim = Simulation.from_config(config("sc", n, "steady"), dry_run=True)
        except ConfigError:
            break
        accepted, est = n, sim.estimate
    if accepted is None:
        raise SystemExit("no SC resolution from 96^3 up is accepted on this machine")
    cfg = config("sc", accepted, "steady")
    cfg["run"]["steady_max_iterations"] = iterations
    print(f"largest accepted: {accepted}^3, estimate {est.bytes / 2**30:.2f} GiB; running "
          f"{iterations} iterations", flush=True)
    p = subprocess.run([sys.executable, "-c", ONE, json.dumps(cfg)], capture_output=True,
                       text=True)
    if p.returncode:
        raise RuntimeError(f"sc {accepted} steady: {p.stderr[-2000:]}")
    row = json.loads(p.stdout.strip().splitlines()[-1])
    total = available_memory()[0]
    sites = accepted ** 3
    per_site = row["peak_rss_bytes"] / sites
    fits = int((total / per_site) ** (1 / 3)) if total else None
    out = {"n": accepted, "sites": sites, "n_fluid": row["n_fluid"], "iterations": iterations,
           "estimate_bytes": est.bytes, "peak_rss_bytes": row["peak_rss_bytes"],
           "peak_bytes_per_site": per_site,
           "peak_bytes_per_fluid_particle": row["peak_rss_bytes"] / row["n_fluid"],
           "stored_bytes_per_particle": row["stored_bytes_per_particle"],
           "wall_s": row["wall_s"], "available_bytes": total,
           "largest_fitting_n_at_measured_bytes_per_site": fits,
           "threads": numba.config.NUMBA_NUM_THREADS}
    d = json.loads(DATA.read_text()) if DATA.exists() else {"rows": []}
    d["largest"] = out
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(json.dumps(d, indent=2) + "\n")
    tmp.replace(DATA)
    print(json.dumps(out, indent=1))
    report()


def _write(rows, threads):
    old = json.loads(DATA.read_text()) if DATA.exists() else {}
    out = {"machine": platform.processor() or platform.machine(), "threads": threads,
           "tolerance": 1e-5, "rows": rows}
    if "largest" in old:
        out["largest"] = old["largest"]
    DATA.parent.mkdir(parents=True, exist_ok=True)
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    tmp.replace(DATA)


def report():
    d = json.loads(DATA.read_text())
    lines = ["# The steady solver as the lattice grows (generated by benchmarks/steady_scaling.py)",
             "", f"run.tolerance 1e-5 (the default) for both solvers; mirror walls, Wendland C2, "
             f"Re = 0.01; {d['threads']} threads; each row a fresh process with a warm engine "
             "cache (wall time includes import, geometry, setup and output; peak memory is the "
             "process's). Error against Zick & Homsy (1982) for SC and porosph's Stokes "
             "reference for FCC.", "",
             "| case | N^3 | fluid particles | solver | iterations / steps | setup s | solve s "
             "| wall s | peak GiB | stored B / particle | error |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in d["rows"]:
        its = r["iterations"] if r["solver"] == "steady" else r["steps"]
        f = lambda v, fmt: "" if v is None else format(v, fmt)
        lines.append(f"| {CASES[r['case']][2]} | {r['n']} | {r['n_fluid']:,} | {r['solver']} | "
                     f"{its:,} | {f(r['setup_s'], '.2f')} | {f(r['solve_s'], '.1f')} | "
                     f"{r['wall_s']:.1f} | {r['peak_rss_bytes'] / 2**30:.2f} | "
                     f"{f(r['stored_bytes_per_particle'], ',.0f')} | "
                     f"{f(r['error'], '+.2%')} |")
    big = d.get("largest")
    if big:
        lines += ["", "## The largest case on this machine", "",
                  f"porosph accepts SC at solid fraction 0.125 up to {big['n']}^3 here "
                  f"({big['sites']:,} sites, {big['n_fluid']:,} fluid particles): its estimate, "
                  f"{big['estimate_bytes'] / 2**30:.2f} GiB, times 1.3 stays under 90% of the "
                  f"{big['available_bytes'] / 2**30:.1f} GiB available. Run for "
                  f"{big['iterations']} iterations (the GMRES basis full), it peaked at "
                  f"{big['peak_rss_bytes'] / 2**30:.2f} GiB: "
                  f"{big['peak_bytes_per_fluid_particle']:,.0f} bytes per fluid particle, of "
                  f"which the steady solver stores {big['stored_bytes_per_particle']:,.0f} "
                  f"({big['wall_s']:.0f} s). At the measured "
                  f"{big['peak_bytes_per_site']:,.0f} bytes per lattice site the largest cube "
                  f"that fits in all of that memory is "
                  f"{big['largest_fitting_n_at_measured_bytes_per_site']}^3."]
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
