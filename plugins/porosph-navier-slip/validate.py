"""Validation of the Navier slip wall against the slip Poiseuille solution: plates, slip
lengths b / gap = 0 ... 2 at 10, 20 and 40 particles across (Wendland C2, creeping mode).
Prints a table, writes validate.json beside this script and docs/validation/navier_slip.md.

    python plugins/porosph-navier-slip/validate.py
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import porosph as pph
from porosph.io import atomic_write_text
from porosph_navier_slip import slip_poiseuille_permeability, slip_poiseuille_velocity

HERE = Path(__file__).resolve().parent
DOC = HERE.parents[1] / "docs" / "validation" / "navier_slip.md"
GAP, MU, RHO, F = 1e-3, 1e-3, 1000.0, 2e-4
SLIPS = (0.0, 0.02, 0.1, 0.5, 2.0)
RESOLUTIONS = (10, 20, 40)


def case(b_over_gap, n):
    return {"dimension": 2, "geometry": {"type": "plates", "gap": GAP}, "resolution": n,
            "fluid": {"density": RHO, "dynamic_viscosity": MU, "body_force": [F, 0.0]},
            "kernel": "wendland_c2",
            "boundary": {"type": "navier_slip", "slip_length": b_over_gap * GAP},
            "run": {"tolerance": 1e-6, "progress_seconds": 1e9}}


def main():
    rows = []
    print(f"{'b/gap':>6} {'N':>4} {'k error':>9} {'profile':>9} {'steps':>7} {'wall s':>7}")
    for s in SLIPS:
        for n in RESOLUTIONS:
            t0 = time.perf_counter()
            r = pph.run(case(s, n), quiet=True)
            b = s * GAP
            k = slip_poiseuille_permeability(GAP, b)
            u = slip_poiseuille_velocity(r.x_fluid[:, 1], GAP, b, MU / RHO, F)
            peak = slip_poiseuille_velocity(GAP / 2, GAP, b, MU / RHO, F)
            row = {"b_over_gap": s, "resolution": n, "permeability": r.permeability,
                   "k_exact": k, "k_error": r.permeability / k - 1,
                   "profile_error": float(np.abs(r.v_fluid[:, 0] - u).max() / peak),
                   "steps": r.steps, "converged": r.converged,
                   "wall_s": time.perf_counter() - t0}
            rows.append(row)
            print(f"{s:>6g} {n:>4d} {100 * row['k_error']:>+8.3f}% "
                  f"{100 * row['profile_error']:>8.3f}% {r.steps:>7d} {row['wall_s']:>7.1f}",
                  flush=True)
    atomic_write_text(HERE / "validate.json", json.dumps(
        {"script": "plugins/porosph-navier-slip/validate.py", "rows": rows}, indent=1) + "\n")
    lines = ["# Navier slip walls against the slip Poiseuille solution", "",
             "Plates (gap 1 mm, nu = 1e-6 m^2/s, f = 2e-4 m/s^2), boundary `navier_slip` "
             "(plugins/porosph-navier-slip) with slip length b on both walls, Wendland C2, "
             "creeping mode, run.tolerance 1e-6. Exact: u(y) = f / (2 nu) (y (gap - y) + b gap), "
             "k = gap^2/12 + b gap/2. Profile error: max |u - u_exact| over the fluid "
             "particles, relative to the exact peak. Made by "
             "`python plugins/porosph-navier-slip/validate.py` (data: "
             "plugins/porosph-navier-slip/validate.json).", "",
             "| b / gap | N | k / k_exact - 1 | profile error | steps |", "|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['b_over_gap']:g} | {row['resolution']} | "
                     f"{100 * row['k_error']:+.3f}% | {100 * row['profile_error']:.3f}% | "
                     f"{row['steps']} |")
    atomic_write_text(DOC, "\n".join(lines) + "\n")
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
