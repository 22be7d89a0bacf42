"""Validation of the flow regimes: 2D cylinder arrays against porosph's steady Navier-Stokes FEM.

Square and hexagonal arrays of cylinders (cell 1 mm, water: rho 1000 kg/m^3, mu 1e-3 Pa s) at
two solid fractions, k_app = mu U / (rho f) from the creeping limit into the inertial range,
at 25, 50 and 100 particles across the cell: porosph in the eulerian mode (fixed particles with
the advection terms, mirror walls, Wendland C2) with the steady solver (inexact Newton,
porosph.solvers.steady), against porosph.analysis.fem (Taylor-Hood P2-P1, steady
Navier-Stokes by Picard iteration, by Newton's method continued in the force where Picard
does not converge, on a mesh of L/30 refined to L/90 at the cylinders) at the same body
force. The force of each point is the one fluid.reynolds gives a priori
(porosph.plan.force_for_reynolds, independent of the resolution), so the Reynolds number in
the table is porosph's measured one. Each point also records whether its Reynolds number is
within the resolution limit porosph.plan.resolved_reynolds_limit (the wall layer l Re^-1/2
spans one kernel support), so that the limit is checked against the errors it predicts.

    python benchmarks/validate_regimes.py [--arrays square_0.2 ...] [--resolutions 25 50 100]
    python benchmarks/validate_regimes.py --report     # only docs/validation/regimes.md
    python benchmarks/validate_regimes.py --fem-again  # the FEM where it found no solution

Prints one line per point, writes benchmarks/results/validate_regimes_cylinders.json after
each point (a stopped run keeps what it measured and resumes from it), and the report.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "validate_regimes_cylinders.json"
DOC = ROOT / "docs" / "validation" / "regimes.md"
FLUID = {"density": 1000.0, "dynamic_viscosity": 1e-3}
ARRAYS = {"square_0.2": ("square", 0.2), "square_0.4": ("square", 0.4),
          "hexagonal_0.2": ("hexagonal", 0.2), "hexagonal_0.4": ("hexagonal", 0.4)}
REYNOLDS = (0.01, 1.0, 3.0, 10.0, 30.0, 60.0)
RESOLUTIONS = (25, 50, 100)
MESH = 1e-3 / 30


def config(arrangement, fraction, n, re, threads=2):
    return {"dimension": 2,
            "geometry": {"type": "cylinders", "arrangement": arrangement, "cell_size": 1e-3,
                         "solid_fraction": fraction},
            "resolution": n,
            "fluid": dict(FLUID, body_force=[1.0, 0.0], reynolds=re),
            "kernel": "wendland_c2", "boundary": "mirror",
            "run": {"mode": "eulerian", "solver": "steady", "stop": "steady",
                    "tolerance": 1e-6, "steady_max_iterations": 4000, "threads": threads,
                    "progress_seconds": 1e9}}


def point(arrangement, fraction, n, re, fem_cache, threads=2):
    import porosph as pph
    from porosph.analysis.fem import fem_reference
    from porosph.plan import resolved_reynolds_for
    from porosph.plugins import get_manager
    cfg = config(arrangement, fraction, n, re, threads)
    sim = pph.Simulation.from_config(cfg)
    geo = sim.scene.geometry
    force = float(sim.fluid.force_magnitude)
    limit = resolved_reynolds_for(sim.config, sim.scene, get_manager())
    # the cell each resolution fits to whole spacings (a hexagonal cell's sqrt(3) height
    # rounds differently at each N): the FEM solves the same cell porosph does
    key = f"{arrangement}_{fraction}_{re}_{float(geo.L):.9g}x{float(geo.Ly):.9g}"
    t = time.perf_counter()
    res = sim.run(quiet=True)
    wall = time.perf_counter() - t
    if key not in fem_cache:
        t = time.perf_counter()
        try:
            fem = fem_reference(geo, FLUID["dynamic_viscosity"], FLUID["density"],
                                (force, 0.0), mesh_size=MESH, inertia=re > 0.05)
            fem_cache[key] = {"k": float(fem.permeability), "converged": True,
                              "method": fem.method}
        except RuntimeError as e:          # neither Picard nor Newton found one
            fem_cache[key] = {"k": None, "converged": False, "message": str(e)}
        fem_cache[key]["wall_s"] = time.perf_counter() - t
    fem = fem_cache[key]
    err = float(res.permeability / fem["k"] - 1) if fem["k"] else None
    return {"array": f"{arrangement}_{fraction}", "resolution": n, "target_reynolds": re,
            "force": force, "reynolds": float(res.reynolds), "k_app": float(res.permeability),
            "k_fem": fem["k"], "fem_converged": fem["converged"],
            "fem_method": fem.get("method"),
            "error": err, "converged": bool(res.converged),
            "iterations": (res.steady or {}).get("iterations"), "wall_s": wall,
            "resolved_reynolds": float(limit), "resolved": bool(re <= limit),
            "length": float(geo.flow_scales().length),
            "reynolds_definition": geo.flow_scales().definition}


def measure(arrays, resolutions, reynolds, threads=2):
    data = json.loads(DATA.read_text()) if DATA.exists() else {"rows": [], "fem": {}}
    done = {(r["array"], r["resolution"], r["target_reynolds"]) for r in data["rows"]}
    from porosph.io import atomic_write_text
    print(f"{'array':<14s} {'N':>4s} {'Re':>7s} {'k_app/k_fem-1':>13s} {'iters':>6s} "
          f"{'resolved':>8s} {'wall s':>7s}", flush=True)
    for name in arrays:
        arr, frac = ARRAYS[name]
        for n in resolutions:
            for re in reynolds:
                if (name, n, re) in done:
                    continue
                row = point(arr, frac, n, re, data["fem"], threads)
                row["threads"] = threads
                data["rows"].append(row)
                data["fem_method"] = FEM_METHOD
                atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")
                e = "FEM diverged" if row["error"] is None else f"{100 * row['error']:+.3f}%"
                print(f"{name:<14s} {n:>4d} {row['reynolds']:>7.3g} {e:>13s}"
                      f" {row['iterations'] or 0:>6d} {str(row['resolved']):>8s} "
                      f"{row['wall_s']:>7.1f}", flush=True)


FEM_METHOD = ("porosph.analysis.fem Taylor-Hood P2-P1, mesh L/30 (L/90 at the cylinders), "
              "steady Navier-Stokes by Picard iteration, and where that does not converge by "
              "Newton's method continued in the force (marked N)")


def fem_again():
    """Solve again the FEM references that found no steady solution (the rows keep
    porosph's values): the steady Navier-Stokes solve now continues by Newton's method where
    Picard's iteration stops converging."""
    import porosph as pph
    from porosph.analysis.fem import fem_reference
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text())
    for r in data["rows"]:
        if r["fem_converged"]:
            continue
        arr, frac = ARRAYS[r["array"]]
        geo = pph.Simulation.from_config(config(arr, frac, r["resolution"],
                                                r["target_reynolds"]),
                                         dry_run=True).scene.geometry
        key = f"{arr}_{frac}_{r['target_reynolds']}_{float(geo.L):.9g}x{float(geo.Ly):.9g}"
        c = data["fem"].get(key)
        if c is None or not c["converged"]:
            t = time.perf_counter()
            fem = fem_reference(geo, FLUID["dynamic_viscosity"], FLUID["density"],
                                (r["force"], 0.0), mesh_size=MESH, inertia=True)
            c = data["fem"][key] = {"k": float(fem.permeability), "converged": True,
                                    "method": fem.method,
                                    "wall_s": time.perf_counter() - t}
        r.update(k_fem=c["k"], fem_converged=True, fem_method=c["method"],
                 error=float(r["k_app"] / c["k"] - 1))
        print(f"{r['array']:<14s} {r['resolution']:>4d} Re {r['reynolds']:.3g}: FEM "
              f"{c['method']}, k_app / k_FEM - 1 = {100 * r['error']:+.3f}%", flush=True)
        data["fem_method"] = FEM_METHOD
        atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")


def report():
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text())
    rows = data["rows"]
    arrays = sorted({r["array"] for r in rows}, key=list(ARRAYS).index)
    res = sorted({r["resolution"] for r in rows})
    md = ["# Flow regimes: validation", "",
          "Generated by `python benchmarks/validate_regimes.py --report` from "
          "benchmarks/results/validate_regimes_cylinders.json (the command without `--report` "
          "measures it).", "",
          "The sphere lattices' regime maps against lattice Boltzmann are in "
          "regimes_lattices.md, the onset of unsteady flow in regimes_onset.md, the eulerian "
          "and dynamic modes side by side in regimes_overlap.md.", "",
          "## 2D cylinder arrays against the steady Navier-Stokes FEM", "",
          "porosph: eulerian mode (fixed particles with the advection terms), mirror walls, "
          "Wendland C2 at h = 1.5 dx, the steady solver (inexact Newton) to run.tolerance "
          "1e-6. FEM: " + data.get("fem_method", "porosph.analysis.fem") + ", at the same "
          "body force. Cell 1 mm, rho 1000 kg/m^3, mu 1e-3 Pa s. "
          f"{rows[0]['reynolds_definition']}. Each entry: k_app / k_FEM - 1 at the measured "
          "Re; in brackets where Re is above the resolution limit porosph states before it "
          "runs (porosph.plan.resolved_reynolds_limit: the wall layer l Re^-1/2 thinner than "
          "one kernel support).", ""]
    for a in arrays:
        sub = [r for r in rows if r["array"] == a]
        tre = sorted({r["target_reynolds"] for r in sub})
        md += [f"### {a.replace('_', ', solid fraction ')}", "",
               "| Re (target) | k_FEM (m^2; per resolution where its fitted cell differs) | "
               + " | ".join(f"{n} across" for n in res)
               + " |", "|---|---|" + "---|" * len(res)]
        for re in tre:
            cells = []
            kfs = []
            for n in res:
                r = next((r for r in sub if r["resolution"] == n and r["target_reynolds"] == re),
                         None)
                if r is None:
                    cells.append("")
                    continue
                newton = "newton" in (r.get("fem_method") or "")
                kf = f"{r['k_fem']:.4g}" + (" N" if newton else "") if r["k_fem"] else None
                if kf and kf not in kfs:
                    kfs.append(kf)
                e = ("no steady FEM solution" if r["error"] is None
                     else f"{100 * r['error']:+.2f}%") + f" (Re {r['reynolds']:.3g})"
                if not r["converged"]:
                    e += " not converged"
                cells.append(e if r["resolved"] else f"[{e}]")
            md.append(f"| {re:g} | {' / '.join(kfs)} | "
                      + " | ".join(cells) + " |")
        lim = {n: next(r["resolved_reynolds"] for r in sub if r["resolution"] == n)
               for n in res if any(r["resolution"] == n for r in sub)}
        md += ["", "Resolution limit (largest resolved Re): "
               + ", ".join(f"{v:.3g} at {n} across" for n, v in lim.items()) + ".", ""]
        walls = [r["wall_s"] for r in sub]
        th = " or ".join(map(str, sorted({r.get("threads", 2) for r in sub})))
        md += [f"porosph wall time per point {min(walls):.1f} to {max(walls):.1f} s "
               f"({th} thread{'' if th == '1' else 's'}, 2 cores).", ""]
    resolved = [abs(r["error"]) for r in rows
                if r["resolved"] and r["converged"] and r["error"] is not None]
    over = [abs(r["error"]) for r in rows if not r["resolved"] and r["error"] is not None]
    if resolved:
        md.append(f"Within the resolution limit the largest |error| of a converged point is "
                  f"{100 * max(resolved):.2f}%"
                  + (f"; above it {100 * max(over):.2f}%." if over else "."))
    top = max(res)
    fine = [r for r in rows if r["resolution"] == top and r["error"] is not None]
    if fine:
        w = max(fine, key=lambda r: abs(r["error"]))
        md.append(f"At {top} across the largest |error| is {100 * abs(w['error']):.2f}% "
                  f"({w['array']}, Re {w['reynolds']:.3g}), over {len(fine)} points from "
                  f"Re {min(r['reynolds'] for r in fine):.2g} to "
                  f"{max(r['reynolds'] for r in fine):.3g}"
                  + (f"; {sum(1 for r in rows if r['resolution'] == top) - len(fine)} without "
                     "a FEM solution" if len(fine) < sum(1 for r in rows
                                                         if r["resolution"] == top) else "")
                  + ".")
    short = [r for r in rows if not r["converged"]]
    if short:
        md.append(f"{len(short)} of {len(rows)} points stopped at run.steady_max_iterations "
                  "before the steady solver's criterion was met (marked not converged): "
                  "their k_app is the last Newton iterate's.")
    atomic_write_text(DOC, "\n".join(md) + "\n")
    print(f"wrote {DOC}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arrays", nargs="+", default=list(ARRAYS), choices=list(ARRAYS))
    ap.add_argument("--resolutions", nargs="+", type=int, default=list(RESOLUTIONS))
    ap.add_argument("--re", nargs="+", type=float, default=list(REYNOLDS))
    ap.add_argument("--threads", type=int, default=2, help="porosph's threads (default 2)")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--fem-again", action="store_true",
                    help="solve again the FEM references that found no steady solution")
    a = ap.parse_args(argv)
    if a.fem_again:
        fem_again()
    elif not a.report:
        measure(a.arrays, a.resolutions, a.re, a.threads)
    report()
    return 0


if __name__ == "__main__":
    sys.exit(main())
