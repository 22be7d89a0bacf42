"""Moving particles with and without the transport velocity, and its three momentum terms.

The dynamic mode on the square cylinder array (solid fraction 0.2, 50 across; Wendland C2 at
h = 1.5 dx, morris walls) at the body forces of Re 1 and 8, marched for the same simulated
time, with the particles moving with the velocity (transport_velocity: off, Morris et al.
1997) and with the transport velocity of Adami, Hu & Adams (2013) under each
transport_correction (none; stress, the paper's div(rho v (vt - v)) / rho; advective,
((vt - v) . grad) v). Each row: k_app of the mean superficial velocity over the second half
of the march against the steady Navier-Stokes FEM at the same force
(benchmarks/results/regimes_overlap.json, the same cell and forces), the drift of U over that
half (least-squares slope over the mean, per second), the particle arrangement at the end
(the smallest and the spread of the nearest-neighbour distances, in dx) and the cost.

    python benchmarks/transport_velocity.py [--re 1 8] [--end-time 1.9] [--variants ...]
    python benchmarks/transport_velocity.py --report

Writes benchmarks/results/transport_velocity.json after each run and
docs/validation/transport_velocity.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "transport_velocity.json"
FEM = ROOT / "benchmarks" / "results" / "regimes_overlap.json"
DOC = ROOT / "docs" / "validation" / "transport_velocity.md"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from regimes_overlap import config  # noqa: E402  (the same case)

N = 50
# variant: (transport_velocity, transport_correction, kernel)
VARIANTS = {"off": ("off", "none", "wendland_c2"), "none": ("on", "none", "wendland_c2"),
            "stress": ("on", "stress", "wendland_c2"),
            "advective": ("on", "advective", "wendland_c2"),
            "cubic": ("on", "none", "cubic_spline"),
            # the same kernel and walls on fixed particles (eulerian, the steady solver)
            "fixed": (None, None, "wendland_c2")}


def run(re, variant, end_time, threads):
    import porosph as pph
    from scipy.spatial import cKDTree
    from porosph.solvers.callbacks import SimulationUnstable
    transport, correction, kernel = VARIANTS[variant]
    row = {"re_target": re, "variant": variant, "end_time": end_time, "threads": threads}
    if transport is None:
        cfg = config("square", 0.2, N, re, "eulerian", threads)
        cfg.update(kernel=kernel, boundary="morris")
        t0 = time.perf_counter()
        r = pph.Simulation.from_config(cfg).run(quiet=True)
        row.update(reynolds=float(r.reynolds), k_app=float(r.permeability),
                   drift_per_s=None, fluctuation=None, steps=int(r.steps), nearest_min=None,
                   nearest_std=None, wall_s=time.perf_counter() - t0, stepping_s=None,
                   fixed=True)
        return row
    cfg = config("square", 0.2, N, re, "dynamic", threads, transport=transport)
    cfg.update(kernel=kernel, boundary="morris", transport_correction=correction)
    cfg["run"].update(stop="end_time", end_time=end_time, max_steps=10**9)
    sim = pph.Simulation.from_config(cfg)
    t0 = time.perf_counter()
    try:
        r = sim.run(quiet=True)
    except SimulationUnstable as e:
        row.update(unstable=str(e)[:300], wall_s=time.perf_counter() - t0)
        return row
    t = np.array([h["time"] for h in r.history])
    u = np.array([h["U"] for h in r.history])
    half = t >= 0.5 * t[-1]
    slope = np.polyfit(t[half], u[half], 1)[0]
    mu, rho0, f = (sim.fluid.dynamic_viscosity, sim.fluid.density,
                   sim.fluid.force_magnitude)
    L = float(cfg["geometry"]["cell_size"])
    x = np.mod(r.x_fluid, L)
    d, _ = cKDTree(x, boxsize=L).query(x, k=2)
    nn = d[:, 1] / r.dx
    row.update(reynolds=float(r.reynolds), k_app=float(mu * np.mean(u[half]) / (rho0 * f)),
               drift_per_s=float(slope / np.mean(u[half])), steps=int(r.steps),
               wall_s=time.perf_counter() - t0, force=float(f),
               stepping_s=float(r.timings.get("stepping_s", float("nan"))),
               nearest_min=float(nn.min()), nearest_std=float(nn.std()),
               fluctuation=float(np.std(u[half] - np.polyval(np.polyfit(t[half], u[half], 1),
                                                              t[half])) / np.mean(u[half])))
    return row


def measure(reynolds, end_time, threads, again=False, variants=None):
    from porosph.io import atomic_write_text
    data = json.loads(DATA.read_text()) if DATA.exists() else {"rows": []}
    for re in reynolds:
        for v in variants or VARIANTS:
            if not again and any(r["re_target"] == re and r["variant"] == v
                                 and r["end_time"] == end_time for r in data["rows"]):
                continue
            row = run(re, v, end_time, threads)
            data["rows"] = [r for r in data["rows"]
                            if (r["re_target"], r["variant"]) != (re, v)] + [row]
            atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")
            print(json.dumps({k: row[k] for k in row if k != "unstable"}),
                  row.get("unstable", "")[:120], flush=True)


def report():
    from porosph.io import atomic_write_text
    rows = json.loads(DATA.read_text())["rows"]
    fem = {r["target_reynolds"]: r for r in json.loads(FEM.read_text())["rows"]
           if r["array"] == "square_0.2" and r["resolution"] == N}
    what = {"off": "off (the velocity)", "none": "on, none", "stress": "on, stress (Adami 2013)",
            "advective": "on, advective", "cubic": "on, none; cubic_spline at h = 2 dx",
            "fixed": "fixed particles (eulerian steady state), the same kernel and walls"}
    md = ["# Moving particles: the transport velocity", "",
          "Generated by `python benchmarks/transport_velocity.py --report` from "
          "benchmarks/results/transport_velocity.json (the command without `--report` "
          "measures it).", "",
          "The dynamic mode on the square cylinder array (solid fraction 0.2, 50 across, cell "
          "1 mm, water), Wendland C2 at h = 1.5 dx (one row: the cubic spline at h = 2 dx) "
          "with morris walls, marched from rest for "
          "the simulated time given, at the body force of the target Re. transport_velocity "
          "off: the particles move with the velocity (Morris et al. 1997); on: with the "
          "transport velocity (Adami, Hu & Adams 2013, p_b = rho0 c^2), under each "
          "transport_correction. k_app from the mean superficial velocity over the second "
          "half, against the steady Navier-Stokes FEM at the same force "
          "(benchmarks/results/regimes_overlap.json); the eulerian mode's steady state of "
          "the same cell (mirror walls, fixed particles) beside it. Drift: the least-squares "
          "slope of U over the second half over its mean. Nearest neighbour: the smallest "
          "distance between two fluid particles at the end and the spread (standard "
          "deviation) of each particle's nearest distance, in dx (1 and 0 on the lattice the "
          "run starts from). Stepping s: the time in the step loop (2 threads), without the "
          "engine's compilation; wall s includes it.", "",
          "| target Re | Re | transport velocity, correction | k_app / k_FEM - 1 | drift of U, "
          "per s | fluctuation | nearest neighbour: min, spread (dx) | steps | stepping s | "
          "wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["re_target"], list(VARIANTS).index(r["variant"]))):
        f = fem.get(r["re_target"])
        if "unstable" in r:
            md.append(f"| {r['re_target']:g} | - | {what[r['variant']]} | failed: "
                      f"{r['unstable'][:150]} | | | | | | {r['wall_s']:.0f} |")
            continue
        err = f"{100 * (r['k_app'] / f['k_fem'] - 1):+.2f}%" if f and f.get("k_fem") else "-"
        if r.get("fixed"):
            md.append(f"| {r['re_target']:g} | {r['reynolds']:.3g} | {what[r['variant']]} | "
                      f"{err} | - | - | - | {r['steps']:,} (steady solver) | - | "
                      f"{r['wall_s']:.0f} |")
            continue
        md.append(f"| {r['re_target']:g} | {r['reynolds']:.3g} | {what[r['variant']]} | {err} | "
                  f"{100 * r['drift_per_s']:+.2f}% | {r['fluctuation']:.1e} | "
                  f"{r['nearest_min']:.2f}, {r['nearest_std']:.3f} | {r['steps']:,} | "
                  f"{r.get('stepping_s', float('nan')):.0f} | {r['wall_s']:.0f} |")
    md.append("")
    for re, f in sorted(fem.items()):
        if f.get("k_fem") and any(r["re_target"] == re for r in rows):
            e = f["eulerian"]
            md.append(f"- Re {re:g}: the eulerian steady state (fixed particles, "
                      f"{e['kernel']}, {e['boundary']} walls) is "
                      f"{100 * (e['k_app'] / f['k_fem'] - 1):+.2f}% from the FEM.")
    atomic_write_text(DOC, "\n".join(md) + "\n")
    print(f"wrote {DOC}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--re", nargs="+", type=float, default=[1.0, 8.0])
    ap.add_argument("--end-time", type=float, default=1.9)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--again", action="store_true", help="measure the asked rows again")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=None,
                    help="the variants to run (default: all)")
    a = ap.parse_args(argv)
    if not a.report:
        measure(a.re, a.end_time, a.threads, a.again, a.variants)
    report()
    return 0


if __name__ == "__main__":
    sys.exit(main())
