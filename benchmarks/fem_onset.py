"""Onset of unsteady flow in 2D cylinder arrays by the FEM's linear stability analysis: an
independent reference for porosph's stability test (benchmarks/regimes_onset.py).

For each array the steady Navier-Stokes flow of the periodic cell is followed up in the body
force by Newton's method (porosph.analysis.fem.PeriodicCell, Taylor-Hood P2-P1, each solve
from the last one's state: the steady branch past where the Picard iteration of
validate_regimes stops converging), and at every force the eigenvalues lambda of its
linearisation M dx'/dt = -J x' nearest the real shift 0 and the imaginary shift of the last
leading oscillatory mode (shift-and-invert Arnoldi). The steady flow is unstable where the
largest real part sigma = max Re lambda is positive; the onset Re_c is where sigma crosses
zero, refined by regula falsi in the force to |sigma d / U| < 0.005, with the frequency of the
mode that crosses, St = Im lambda d / (2 pi U). The periodic cell admits only perturbations
with its own period (every cylinder's wake in phase), as porosph's periodic box does.
Two meshes (cell / 30 and cell / 45 away from the cylinders, a third of that on them) give
the discretisation's share. Geometry: porosph's at 100 across (the hexagonal cell's aspect
ratio is fitted to the particle lattice), cell 1 mm, water; Re = U d / nu, U superficial.

    python benchmarks/fem_onset.py [--arrays square_0.2 hexagonal_0.2] [--meshes 30 45]
        [--re-start 80]

Writes benchmarks/results/fem_onset.json after each point (a finished array and mesh is
skipped when run again) and prints one line per point.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_regimes import ARRAYS, FLUID, config  # noqa: E402  (the same cases)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "fem_onset.json"
RESOLUTION = 100          # porosph's geometry at this resolution (the fitted hexagonal cell)
RE_START = 80.0           # the first point's Stokes Reynolds number
# the first point's shifts along the imaginary axis (Strouhal numbers St = omega d / (2 pi U));
# later points shift to the last point's leading oscillatory eigenvalue
SCAN_STROUHAL = (0.3, 0.6, 1.0, 1.5)
SCAN_RESTARTS = 20
FORCE_STEP = 1.3          # the continuation's factor on the force
RE_MAX = 400.0
SIGMA_TOL = 0.005         # |sigma d / U| at which the onset's refinement stops


def _geometry(name):
    import porosph as pph
    arr, frac = ARRAYS[name]
    sim = pph.Simulation.from_config(config(arr, frac, RESOLUTION, 10.0), dry_run=True)
    geo = sim.scene.geometry
    return geo, float(geo.flow_scales().length), geo.flow_scales().definition


def _point(cell, force, x0, d, nu, modes):
    """Newton's steady state at ``force`` (m/s^2, along x) from x0 and its leading
    eigenvalues, from the shifts 0 and ``modes`` (eigenvalues in units of U / d: the last
    point's leading oscillatory one, or the first point's scan along the imaginary axis)."""
    t = time.perf_counter()
    x, its = cell.newton((force, 0.0), x0)
    U = cell.superficial_velocity(x, (1.0, 0.0))
    t_newton = time.perf_counter() - t
    # a scan's shifts lie between eigenvalues, where Arnoldi converges slowly: fewer
    # restarts, and the eigenvalues that converged (the leading one is tracked from there)
    lam = cell.eigenvalues(x, [0.0] + [z * U / d for z in modes],
                           maxiter=SCAN_RESTARTS if len(modes) > 1 else 100)
    lead = lam[0]
    osc = [z for z in lam if abs(z.imag) > 1e-6 * abs(z)]
    return x, {"force": force, "U": U, "reynolds": U * d / nu, "newton_iterations": its,
               "sigma_advective": float(lead.real * d / U),
               "leading_strouhal": float(abs(lead.imag) * d / (2 * math.pi * U)),
               "oscillatory_sigma_advective": float(osc[0].real * d / U) if osc else None,
               "oscillatory_strouhal": float(abs(osc[0].imag) * d / (2 * math.pi * U))
               if osc else None,
               "eigenvalues_advective": [[float(z.real * d / U), float(z.imag * d / U)]
                                         for z in lam[:6]],
               "newton_s": t_newton, "wall_s": time.perf_counter() - t}


def _mode(p):
    """The leading oscillatory eigenvalue of a point, in units of U / d."""
    return complex(p["oscillatory_sigma_advective"],
                   2 * math.pi * p["oscillatory_strouhal"])


def measure_one(name, mesh_div, data, re_start=RE_START):
    from porosph.analysis.fem import PeriodicCell
    from porosph.io import atomic_write_text
    geo, d, definition = _geometry(name)
    nu = FLUID["dynamic_viscosity"] / FLUID["density"]
    t0 = time.perf_counter()
    cell = PeriodicCell(geo.L, geo.Ly, [tuple(c) for c in geo.centres], geo.a,
                        FLUID["dynamic_viscosity"], FLUID["density"], 1e-3 / mesh_div)
    u1 = cell.superficial_velocity(cell.stokes((1.0, 0.0)), (1.0, 0.0))
    force = re_start * nu / (u1 * d)
    row = {"array": name, "mesh": f"cell / {mesh_div}", "mesh_div": mesh_div,
           "n_dofs": cell.n_dofs, "reynolds_definition": definition, "length": d,
           "points": [], "onset": None}
    print(f"{name} mesh cell/{mesh_div}: {cell.n_dofs} unknowns", flush=True)

    def save():
        row["wall_s"] = time.perf_counter() - t0
        data["rows"] = [r for r in data["rows"]
                        if (r["array"], r["mesh_div"]) != (name, mesh_div)] + [row]
        data["rows"].sort(key=lambda r: (r["array"], r["mesh_div"]))
        atomic_write_text(DATA, json.dumps(data, indent=1) + "\n")

    def show(p):
        print(f"  Re {p['reynolds']:8.3f}  sigma d/U {p['sigma_advective']:+.4f}  St "
              f"{p['leading_strouhal']:.4f}  ({p['newton_iterations']} Newton, "
              f"{p['wall_s']:.0f} s)", flush=True)

    x, last = None, None
    modes = [2j * math.pi * st for st in SCAN_STROUHAL]
    states = {}
    while True:
        step = FORCE_STEP
        while True:
            try:
                x_new, p = _point(cell, force, x, d, nu, modes)
                break
            except RuntimeError:                 # Newton lost the branch: a smaller step
                step = math.sqrt(step)
                if last is None or step < 1.01:
                    raise
                force = last["force"] * step
        x, last = x_new, p
        states[force] = x
        row["points"].append(p)
        show(p)
        save()
        if p["oscillatory_strouhal"]:
            modes = [_mode(p)]
        if p["sigma_advective"] > 0 or p["reynolds"] > RE_MAX:
            break
        force *= FORCE_STEP
    pts = row["points"]
    if pts[-1]["sigma_advective"] <= 0 or len(pts) < 2:
        row["onset"] = None
        save()
        if len(pts) < 2:
            print(f"{name} cell/{mesh_div}: unstable at the first point (Re "
                  f"{pts[0]['reynolds']:.4g}); start lower (--re-start)", flush=True)
        return row
    # regula falsi on sigma(force) between the last stable and the first unstable point
    lo, hi = pts[-2], pts[-1]
    for _ in range(8):
        f = lo["force"] + (hi["force"] - lo["force"]) * (-lo["sigma_advective"]) / (
            hi["sigma_advective"] - lo["sigma_advective"])
        x, p = _point(cell, f, states[lo["force"]], d, nu, modes)
        states[f] = x
        pts.append(p)
        show(p)
        save()
        if abs(p["sigma_advective"]) < SIGMA_TOL:
            break
        lo, hi = (p, hi) if p["sigma_advective"] < 0 else (lo, p)
    a, b = sorted([lo, hi, p], key=lambda q: abs(q["sigma_advective"]))[:2]
    a, b = sorted([a, b], key=lambda q: q["reynolds"])
    s = (-a["sigma_advective"]) / (b["sigma_advective"] - a["sigma_advective"]) \
        if b["sigma_advective"] != a["sigma_advective"] else 0.0
    row["onset"] = {"reynolds": a["reynolds"] + s * (b["reynolds"] - a["reynolds"]),
                    "strouhal": a["leading_strouhal"]
                    + s * (b["leading_strouhal"] - a["leading_strouhal"]),
                    "kind": "Hopf (oscillatory)" if p["leading_strouhal"] > 1e-6
                    else "steady (real eigenvalue)"}
    save()
    print(f"{name} cell/{mesh_div}: onset Re {row['onset']['reynolds']:.4g}, St "
          f"{row['onset']['strouhal']:.4g} ({row['onset']['kind']})", flush=True)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arrays", nargs="+", default=list(ARRAYS), choices=list(ARRAYS))
    ap.add_argument("--meshes", nargs="+", type=int, default=[30, 45],
                    help="mesh size away from the cylinders: cell / this")
    ap.add_argument("--re-start", type=float, default=RE_START,
                    help="the first point's Stokes Reynolds number")
    a = ap.parse_args(argv)
    data = json.loads(DATA.read_text()) if DATA.exists() else {"rows": []}
    for mesh_div in a.meshes:
        for name in a.arrays:
            done = [r for r in data["rows"] if (r["array"], r["mesh_div"]) == (name, mesh_div)
                    and (r.get("onset") or (r["points"] and r["points"][-1]["reynolds"]
                                            > RE_MAX))]
            if not done:
                measure_one(name, mesh_div, data, a.re_start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
