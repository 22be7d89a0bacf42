"""Where the fixed-particle (eulerian) and moving-particle (dynamic) modes both run: the overlap.

The regime study takes the eulerian mode (fixed particles with the advection terms, the steady
solver) while its cell Reynolds number allows central advection, and the dynamic mode
(Lagrangian SPH, the particles move) above it. In the overlap both must give the same flow.
This script runs one 2D cylinder array at one resolution in both modes at the same body
forces, each mode with its own defaults for kernel and walls (the scheme's measured choice,
porosph.plan.choose_components), the dynamic mode marched to a steady superficial velocity
(run.tolerance, over a whole window) or to STEP_CAP times porosph's a-priori steps to
steady state, and compares
k_app and k_app / k(lowest Re) (the inertial correction, free of each mode's creeping
offset) with the steady Navier-Stokes FEM (porosph.analysis.fem) at the same force. A
dynamic run that does not settle is classified from its history
(porosph.analysis.regimes.unsteady_signature): periodic, chaotic or still settling, never
reported as steady.

    python benchmarks/regimes_overlap.py [--array square_0.2] [--resolution 50] [--re 0.5 3 10]
    python benchmarks/regimes_overlap.py --report    # only docs/validation/regimes_overlap.md

Writes benchmarks/results/regimes_overlap.json after each point.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "regimes_overlap.json"
DOC = ROOT / "docs" / "validation" / "regimes_overlap.md"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_regimes import ARRAYS, FLUID, MESH  # noqa: E402  (the same cases and FEM mesh)

STEP_CAP = 4        # the dynamic march's cap, in a-priori steps to steady state


def config(arrangement, fraction, n, re, mode, threads=2, tolerance=1e-5, transport="auto"):
    run = {"mode": mode, "stop": "steady", "tolerance": tolerance, "threads": threads,
           "progress_seconds": 1e9}
    if mode == "eulerian":
        run.update(solver="steady", tolerance=1e-7, steady_max_iterations=6000)
    else:
        run.update(solver="march")
    return {"dimension": 2,
            "geometry": {"type": "cylinders", "arrangement": arrangement, "cell_size": 1e-3,
                         "solid_fraction": fraction},
            "resolution": n,
            "fluid": dict(FLUID, body_force=[1.0, 0.0], reynolds=re),
            "transport_velocity": transport,
            "run": run}


def run_mode(arrangement, fraction, n, re, mode, threads, transport="auto"):
    import porosph as pph
    from porosph.analysis.regimes import unsteady_signature
    make = lambda: config(arrangement, fraction, n, re, mode, threads, transport=transport)
    sim = pph.Simulation.from_config(make())
    geo = sim.scene.geometry
    if mode == "dynamic":
        # the march's cap: STEP_CAP times the planner's a-priori steps to steady state
        est = pph.Simulation.from_config(make(), dry_run=True).estimate
        cfg = make()
        cfg["run"]["max_steps"] = int(max(20_000, STEP_CAP * est.steps))
        sim = pph.Simulation.from_config(cfg)
    from porosph.solvers.callbacks import SimulationUnstable
    t = time.perf_counter()
    try:
        res = sim.run(quiet=True)
    except SimulationUnstable as e:          # stopped with its diagnosis: recorded as such
        return {"mode": mode, "unstable": str(e)[:400], "wall_s": time.perf_counter() - t,
                "k_app": float("nan"), "reynolds": float("nan"), "converged": False,
                "steps": 0, "kernel": sim.config["kernel"]["type"],
                "boundary": sim.config["boundary"]["type"]}, geo
    wall = time.perf_counter() - t
    out = {"mode": res.mode, "kernel": res.config["kernel"]["type"],
           "transport_velocity": res.transport_velocity is not None,
           "boundary": res.config["boundary"]["type"], "reynolds": float(res.reynolds),
           # the final state's k_app (an unsteady run reports its time average as
           # res.permeability and keeps the final one under res.unsteady)
           "k_app": float((res.unsteady or {}).get("permeability_last", res.permeability)),
           "converged": bool(res.converged),
           "steps": int(res.steps), "wall_s": wall, "force": float(sim.fluid.force_magnitude),
           "length": float(geo.flow_scales().length)}
    if mode == "dynamic" and not res.converged and res.history:
        t_ = np.array([h["time"] for h in res.history])
        u_ = np.array([h["U"] for h in res.history])
        sig = unsteady_signature(t_, u_)
        out["unsteady"] = sig
        # k_app of the time-averaged velocity over the last half (the same force)
        last = t_ >= t_[0] + 0.5 * (t_[-1] - t_[0])
        out["k_app_mean"] = out["k_app"] * float(np.mean(u_[last])) / float(u_[-1])
        out["history_tail"] = {"t": t_[-400:].tolist(), "U": u_[-400:].tolist()}
    return out, geo


def measure(array, n, reynolds, threads=2, again=False):
    from porosph.analysis.fem import fem_reference
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text()) if DATA.exists() else {"rows": []}
    done = set() if again else {(r["array"], r["resolution"], r["target_reynolds"])
                                for r in data["rows"]}
    arr, frac = ARRAYS[array]
    print(f"{'Re':>7s} {'eulerian k_app':>15s} {'dynamic k_app':>14s} {'FEM':>12s} "
          f"{'dyn steps':>9s} {'dyn s':>7s}", flush=True)
    for re in reynolds:
        if (array, n, re) in done:
            continue
        eu, geo = run_mode(arr, frac, n, re, "eulerian", threads)
        print(f"eulerian Re {eu['reynolds']:.3g}: k_app {eu['k_app']:.5e} in {eu['wall_s']:.0f} s",
              flush=True)
        dy, _ = run_mode(arr, frac, n, re, "dynamic", threads)
        # the same moving particles without the transport velocity (Morris 1997 as such)
        plain, _ = run_mode(arr, frac, n, re, "dynamic", threads, transport="off")
        t = time.perf_counter()
        try:
            kf = float(fem_reference(geo, FLUID["dynamic_viscosity"], FLUID["density"],
                                     (eu["force"], 0.0), mesh_size=MESH,
                                     inertia=re > 0.05).permeability)
        except RuntimeError:
            kf = None
        row = {"array": array, "resolution": n, "target_reynolds": re, "eulerian": eu,
               "dynamic": dy, "dynamic_plain": plain, "k_fem": kf, "fem_wall_s": time.perf_counter() - t,
               "threads": threads, "step_cap": STEP_CAP}
        data["rows"] = [r for r in data["rows"] if (r["array"], r["resolution"],
                                                     r["target_reynolds"]) != (array, n, re)]
        data["rows"].append(row)
        data["rows"].sort(key=lambda r: (r["array"], r["resolution"], r["target_reynolds"]))
        atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")
        print(f"{eu['reynolds']:>7.3g} {eu['k_app']:>15.5e} {dy['k_app']:>14.5e} "
              f"{kf or float('nan'):>12.5e} {dy['steps']:>9d} {dy['wall_s']:>7.0f}", flush=True)


def report():
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text())
    rows = data["rows"]
    md = ["# The eulerian and dynamic modes where both run", "",
          "Generated by `python benchmarks/regimes_overlap.py --report` from "
          "benchmarks/results/regimes_overlap.json (the command without `--report` measures "
          "it).", "",
          "Each mode with its own default kernel and walls; the eulerian mode by the steady "
          "solver (run.tolerance 1e-7), the dynamic mode marched to a steady superficial "
          "velocity (run.tolerance 1e-5 over a window) or to 4 times the planner's a-priori "
          "steps to steady state. FEM: porosph.analysis.fem (Taylor-Hood P2-P1, steady Navier-Stokes) at "
          "the same force. k_app / k_0: each mode's k_app over its own at the lowest Re of "
          "the table (the inertial correction alone); a dynamic run that did not settle "
          "counts with the k_app of its time-averaged velocity over the last half of its "
          "march. Cell 1 mm, water; Re = U d / nu.", ""]
    groups = {}
    for r in rows:
        groups.setdefault((r["array"], r["resolution"]), []).append(r)
    for (a, n), sub in sorted(groups.items()):
        sub.sort(key=lambda r: r["target_reynolds"])
        kd = lambda d: d.get("k_app_mean", d["k_app"])
        e0, d0 = sub[0]["eulerian"]["k_app"], kd(sub[0]["dynamic"])
        f0 = sub[0]["k_fem"]
        eu, dy = sub[0]["eulerian"], sub[0]["dynamic"]
        tv = ("with the transport velocity" if dy.get("transport_velocity") else
              "moving with the velocity")
        md += [f"## {a.replace('_', ', solid fraction ')}, {n} across", "",
               f"eulerian: kernel {eu['kernel']}, walls {eu['boundary']}; dynamic: kernel "
               f"{dy['kernel']}, walls {dy['boundary']}, {tv}; dynamic, plain: the same "
               "particles moving with the velocity (transport_velocity: off), where measured.",
               "", "| Re (eulerian / dynamic) | eulerian k_app / k_FEM - 1 | dynamic k_app / "
               "k_FEM - 1 | dynamic, plain: k_app / k_FEM - 1 | k_app / k_0: eulerian / "
               "dynamic / FEM | dynamic: state | dynamic steps, s | eulerian s |",
               "|---|---|---|---|---|---|---|---|"]
        for r in sub:
            e, d, kf = r["eulerian"], r["dynamic"], r["k_fem"]
            state = "unstable: " + d["unstable"][:120] if d.get("unstable") else \
                "steady" if d["converged"] else (
                f"unsteady ({d['unsteady']['kind']}, fluctuation "
                f"{d['unsteady']['fluctuation']:.2g})" if d.get("unsteady")
                else f"not settled in {d['steps']:,} steps ({r['step_cap']} x the a-priori "
                     "steps to steady state)")
            err = (lambda k: f"{100 * (k / kf - 1):+.2f}%") if kf else (lambda k: "no FEM")
            ratio = (f"{e['k_app'] / e0:.4f} / {kd(d) / d0:.4f} / "
                     + (f"{kf / f0:.4f}" if kf and f0 else "-"))
            pl = r.get("dynamic_plain")
            plain = "-" if pl is None else (
                "unstable: " + pl["unstable"][:80] if pl.get("unstable") else err(kd(pl))
                + ("" if pl["converged"] else " (not settled)"))
            md.append(f"| {e['reynolds']:.3g} / {d['reynolds']:.3g} | {err(e['k_app'])} | "
                      f"{err(kd(d))} | {plain} | {ratio} | {state} | {d['steps']}, "
                      f"{d['wall_s']:.0f} | {e['wall_s']:.0f} |")
        md.append("")
    atomic_write_text(DOC, "\n".join(md) + "\n")
    print(f"wrote {DOC}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--array", default="square_0.2", choices=list(ARRAYS))
    ap.add_argument("--resolution", type=int, default=50)
    ap.add_argument("--re", nargs="+", type=float, default=[1.0, 8.0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--again", action="store_true",
                    help="measure the asked points again where they are done")
    a = ap.parse_args(argv)
    if not a.report:
        measure(a.array, a.resolution, a.re, a.threads, a.again)
    report()
    return 0


if __name__ == "__main__":
    sys.exit(main())
