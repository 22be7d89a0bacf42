"""Ghost velocities of the mirror wall model against the exact continuation of the flow.

The wall-force error eps of porosph.analysis.ghost_error.wall_force_error (the mirror model's
ghost operator applied to the exact Stokes flow of a lattice of separate spheres, against the
flow's continuation into the grains), with and without the oblique continuation lines, per
point and resolution. A negative eps is too little drag (the permeability comes out high). It
screens wall models without a flow run; it does not predict the run's error.

    python benchmarks/ghost_error.py                       # FCC touching and 0.4, 24^3 and 40^3
    python benchmarks/ghost_error.py --points bcc:touching sc:touching
    python benchmarks/ghost_error.py --points fcc:0.55 --resolutions 24
Writes benchmarks/results/ghost_error.json and docs/validation/ghost_error.md.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "validation"                     # the report
DATA = Path(__file__).resolve().parent / "results"     # the rows


def main(argv=None):
    import porosph as pph
    from porosph.reference.periodic_stokes import LatticeFlow
    from porosph.analysis.ghost_error import wall_force_error
    from porosph.analysis.lattices import lattice_case as case
    from porosph.geometry.lattice import TOUCHING, porosity_of
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", nargs="*", default=["fcc:touching", "fcc:0.4"],
                    help="lattice:porosity (or lattice:touching), separate spheres only")
    ap.add_argument("--resolutions", type=int, nargs="*", default=[24, 40])
    ap.add_argument("--sources", type=int, default=600)
    ap.add_argument("--json", default="ghost_error.json",
                    help="rows file under benchmarks/results (the report takes its name, .md, "
                         "under docs/validation)")
    a = ap.parse_args(argv)
    rows = []
    path = DATA / a.json
    if path.exists():
        rows = json.loads(path.read_text())["rows"]
    for spec in a.points:
        lat, p = spec.split(":")
        phi = porosity_of(lat, TOUCHING[lat]) if p == "touching" else float(p)
        t0 = time.perf_counter()
        flow = LatticeFlow(lat, 1 - phi, n_sources=a.sources)
        for n in a.resolutions:
            cfg = case(lat, phi, n, boundary="mirror")
            cfg["run"]["threads"] = int(os.environ.get("NUMBA_NUM_THREADS", "2"))
            for obl in (False, True):
                sim = pph.Simulation.from_config(cfg)
                eps, by_kind, counts, nv = wall_force_error(sim, flow, oblique=obl)
                row = {"lattice": lat, "porosity": phi, "resolution": n, "oblique": obl,
                       "sources": a.sources, "eps": eps, "eps_by_kind": by_kind,
                       "counts": counts, "n_solid": int(sim.engine.n_solid), "n_valid": nv}
                rows = [r for r in rows if (r["lattice"], round(r["porosity"], 9),
                                            r["resolution"], r["oblique"]) !=
                        (lat, round(phi, 9), n, obl)] + [row]
                print(f"{lat} phi={phi:.4f} N={n} oblique={obl}: wall force error "
                      f"{100 * eps:+.2f}%  by kind " + ", ".join(
                          f"{k} {100 * v:+.2f}% ({counts[k]})" for k, v in by_kind.items()
                          if counts[k]) + f"  [{time.perf_counter() - t0:.0f} s]", flush=True)
        write(rows, path)


def write(rows, path):
    from porosph.boundaries.mirror import KIND_NAMES
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"rows": rows}, indent=2) + "\n")
    os.replace(tmp, path)
    rows = sorted(rows, key=lambda r: (r["lattice"], -r["porosity"], r["resolution"],
                                       r["oblique"]))
    lines = ["# Mirror ghost velocities against the continuation of the Stokes flow "
             "(benchmarks/ghost_error.py)", "",
             "eps: change of the viscous wall force from the ghost-velocity errors, relative "
             "to the wall force of the exact field (negative: too little drag, k too high). "
             "Per continuation kind: its share of eps (solid particles of that kind in "
             "brackets). Solid particles deeper than 1.1 source radii are left out "
             "(n valid).", "",
             "| lattice | porosity | N | oblique lines | eps | " +
             " | ".join(KIND_NAMES) + " | n valid / n solid |",
             "|---|---|---|---|---|" + "---|" * len(KIND_NAMES) + "---|"]
    for r in rows:
        cells = [f"{100 * r['eps_by_kind'][k]:+.2f}% ({r['counts'][k]})" if r["counts"][k]
                 else "" for k in KIND_NAMES]
        lines.append(f"| {r['lattice'].upper()} | {r['porosity']:.4f} | {r['resolution']} | "
                     f"{'yes' if r['oblique'] else 'no'} | {100 * r['eps']:+.2f}% | " +
                     " | ".join(cells) + f" | {r['n_valid']} / {r['n_solid']} |")
    report = OUT / path.with_suffix(".md").name
    report.parent.mkdir(parents=True, exist_ok=True)
    tmp = report.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, report)


if __name__ == "__main__":
    main()
