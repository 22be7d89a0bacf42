"""Validation: plane Poiseuille flow against the series solution of Morris et al. (1997).

Runs the Morris (1997) case (gap 1 mm, nu = 1e-6 m^2/s, F = 2e-4 m/s^2, u_max = 2.5e-5 m/s,
Re = 0.025) for both kernels with the default settings and with Morris' published settings, at
10, 20, 40 and 80 particles across, with `morris` and `rigid` walls, and writes
benchmarks/results/validate_poiseuille.json and docs/validation/poiseuille.md.

    python benchmarks/validate_poiseuille.py            # everything (several minutes)
    python benchmarks/validate_poiseuille.py --quick    # 40 across only
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import porosph as pph
from porosph.analysis.poiseuille import series_velocity, u_max

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "examples" / "poiseuille.yaml"
GAP, NU, F = 1.0e-3, 1.0e-6, 2.0e-4
UMAX = u_max(GAP, NU, F)
TIMES = [0.0225, 0.1125, 0.225, 1.0]


def profile_error(x, v, t):
    """Max |u_sph - u_series| over all fluid particles, relative to u_max."""
    ue = series_velocity(x[:, 1], t, GAP, NU, F)
    return float(np.max(np.abs(v[:, 0] - ue)) / UMAX)


def run_case(label, overrides):
    ov = {"run.snapshots": TIMES, "run.tolerance": 1e-6, "run.max_time": 5.0, **overrides}
    sim = pph.Simulation.from_config(CASE, ov)
    t0 = time.perf_counter()
    r = sim.run(quiet=True)
    wall = time.perf_counter() - t0
    row = {
        "label": label, "resolution": sim.scene.resolution,
        "kernel": r.config["kernel"]["type"], "h_over_dx": r.config["kernel"]["h_over_dx"],
        "boundary": r.config["boundary"]["type"], "cap": r.config["boundary"].get("cap"),
        "eos": r.config["eos"]["type"], "viscous_eta": r.config["viscous_eta"],
        "steps": r.steps, "steady_time": r.simulated_time, "converged": r.converged,
        "wall_seconds": wall,
        "errors_at_times": {f"{s['requested_time']:.4g}": profile_error(s["x"], s["v"], s["time"])
                            for s in r.snapshots},
        "error_steady": profile_error(r.x_fluid, r.v_fluid, math.inf),
        "permeability": r.permeability, "permeability_exact": GAP**2 / 12,
        "permeability_error": r.permeability / (GAP**2 / 12) - 1,
        "reynolds": r.reynolds,
    }
    row["error_max_over_times"] = max(list(row["errors_at_times"].values())
                                      + [row["error_steady"]])
    print(f"{label:<44s} N={row['resolution']:<3d} steady err {100 * row['error_steady']:.3f}%"
          f"  max over times {100 * row['error_max_over_times']:.3f}%  k err "
          f"{100 * row['permeability_error']:+.3f}%  steps {r.steps}  {wall:.1f}s", flush=True)
    return row


def order(rows):
    """Observed order of convergence between successive resolutions (steady error)."""
    out = []
    for a, b in zip(rows, rows[1:]):
        if a["error_steady"] > 0 and b["error_steady"] > 0:
            out.append(math.log(a["error_steady"] / b["error_steady"])
                       / math.log(b["resolution"] / a["resolution"]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 across only")
    ap.add_argument("--out", default=str(ROOT / "docs" / "validation"),
                    help="folder of the report (poiseuille.md)")
    ap.add_argument("--data", default=str(Path(__file__).resolve().parent / "results"),
                    help="folder of the data (validate_poiseuille.json)")
    a = ap.parse_args(argv)
    res_list = [40] if a.quick else [10, 20, 40, 80]
    rows, series = [], {}
    published = {"scheme": "morris1997_published", "kernel": None, "boundary": None,
                 "eos": None, "viscous_eta": 0.01}
    setups = [
        ("default cubic_spline, morris walls", {"kernel": "cubic_spline"}),
        ("default wendland_c2, morris walls", {"kernel": "wendland_c2"}),
        ("default quintic_spline, morris walls", {"kernel": "quintic_spline"}),
        ("cubic_spline, rigid walls", {"kernel": "cubic_spline", "boundary": "rigid"}),
        ("wendland_c2, rigid walls", {"kernel": "wendland_c2", "boundary": "rigid"}),
        ("Morris 1997 published (quintic h=dx, p=c^2 rho, cap 1.5, eta^2=0.01h^2)", published),
        ("published, but eos linear", {**published, "eos": "linear"}),
        ("published, but cap 6", {**published, "boundary": {"type": "morris", "cap": 6.0}}),
        ("published, but eta^2 = 1e-4 h^2", {**published, "viscous_eta": 1e-4}),
        ("cubic_spline, morris walls, cap 1.5", {"kernel": "cubic_spline",
                                                 "boundary": {"type": "morris", "cap": 1.5}}),
        ("wendland_c2, morris walls, cap 1.5", {"kernel": "wendland_c2",
                                                "boundary": {"type": "morris", "cap": 1.5}}),
    ]
    for label, ov in setups:
        srows = []
        for n in res_list:
            row = run_case(label, {**ov, "resolution": n})
            rows.append(row)
            srows.append(row)
        series[label] = {"resolutions": res_list, "order": order(srows)}
        write(a.out, a.data, rows, series)


def write(out_dir, data_dir, rows, series):
    out, data = Path(out_dir), Path(data_dir)
    out.mkdir(parents=True, exist_ok=True)
    data.mkdir(parents=True, exist_ok=True)
    meta = {"case": "plane Poiseuille, Morris et al. (1997)", "gap": GAP, "nu": NU, "F": F,
            "u_max": UMAX, "times": TIMES, "python": sys.version.split()[0],
            "porosph": pph.__version__}
    (data / "validate_poiseuille.json").write_text(json.dumps(
        {"meta": meta, "rows": rows, "series": series}, indent=2) + "\n")
    lines = ["# Poiseuille validation (generated by benchmarks/validate_poiseuille.py)", "",
             f"Gap {GAP} m, nu {NU} m^2/s, F {F} m/s^2, u_max {UMAX:.3g} m/s, Re 0.025. "
             "Errors: max over all fluid particles of |u_sph - u_series| / u_max; at the "
             f"listed times {TIMES} s and at steady state. k against gap^2/12.", "",
             "| setup | N | " + " | ".join(f"t={t}" for t in TIMES)
             + " | steady | k error | steps | wall s |",
             "|---|---|" + "---|" * len(TIMES) + "---|---|---|---|"]
    for r in rows:
        errs = " | ".join(f"{100 * r['errors_at_times'].get(f'{t:.4g}', float('nan')):.3f}%"
                          for t in TIMES)
        lines.append(f"| {r['label']} | {r['resolution']} | {errs} | "
                     f"{100 * r['error_steady']:.3f}% | {100 * r['permeability_error']:+.3f}% | "
                     f"{r['steps']} | {r['wall_seconds']:.1f} |")
    lines += ["", "Observed order of convergence of the steady error (successive pairs):", ""]
    for label, s in series.items():
        lines.append(f"- {label}: " + (", ".join(f"{o:.2f}" for o in s["order"]) or "n/a"))
    (out / "poiseuille.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {data / 'validate_poiseuille.json'} and {out / 'poiseuille.md'}")


if __name__ == "__main__":
    main()
