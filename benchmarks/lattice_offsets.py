"""Placement noise of sphere-lattice permeability, and Richardson extrapolation on averages.

Where the spheres sit against the particle lattice changes the discretisation of their
surface; at a fixed N the permeability scatters with that placement, and a resolution series
at one placement is not smooth in N (issue #4: BCC 0.6 with Morris walls is closer at 32^3
than at 40^3). This runs every (lattice, porosity) at each N for K placements (the lattice
offset drawn uniformly from the unit cell, seeded), and extrapolates the mean over the
placements, k(N) = k_inf + A N^-p (porosph.analysis.richardson), against the reference.

Writes benchmarks/results/lattice_offsets.json and docs/validation/lattice_offsets.md
(resumable: points on file are not rerun).

    python benchmarks/lattice_offsets.py --points sc:0.657 fcc:0.55 --resolutions 24 32 40 --offsets 4
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import porosph as pph
from porosph.analysis.lattices import FORMAL_ORDER as ORDER
from porosph.analysis.lattices import TOUCHING_POROSITY as TOUCHING
from porosph.analysis.lattices import lattice_case as case
from porosph.analysis.lattices import lattice_key
from porosph.analysis.richardson import richardson
from porosph.analysis.runstore import RunStore
from porosph.analysis.references import reference_permeability

OUT = Path(__file__).resolve().parents[1] / "docs" / "validation"
DATA = Path(__file__).resolve().parent / "results"
FILE = DATA / "lattice_offsets.json"
LATTICE_RUNS = DATA / "validate_lattices.json"


def offsets(k, seed=2026):
    """The first placement is the default (sphere centre at the cell centre); the others
    uniform random, the same for every N and point."""
    rng = np.random.default_rng(seed)
    return [[0.5, 0.5, 0.5]] + [[float(v) for v in rng.uniform(0, 1, 3)] for _ in range(k - 1)]


def parse_point(s):
    lat, phi = s.split(":")
    return lat, (TOUCHING[lat] if phi == "touching" else float(phi))


def load():
    return json.loads(FILE.read_text()) if FILE.exists() else {"runs": []}


def save(data):
    tmp = FILE.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, FILE)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", nargs="+", default=["sc:0.657", "fcc:0.55"],
                    help="lattice:porosity (porosity a number or 'touching')")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[24, 32, 40])
    ap.add_argument("--offsets", type=int, default=4)
    ap.add_argument("--boundary", default="mirror")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args(argv)
    data = load()
    have = {(r["lattice"], round(r["porosity"], 6), r["resolution"], r["boundary"],
             tuple(r["offset"])) for r in data["runs"]}
    # the default placement is the run of benchmarks/validate_lattices.py (the same config,
    # deterministic): taken from its files where it is there, not run twice
    sweep = RunStore(LATTICE_RUNS, lattice_key).runs if not a.report_only else {}
    if not a.report_only:
        for pt in a.points:
            lat, phi = parse_point(pt)
            for n in a.resolutions:
                for off in offsets(a.offsets):
                    key = (lat, round(phi, 6), n, a.boundary, tuple(off))
                    if key in have:
                        continue
                    prev = sweep.get((lat, round(phi, 6), n, a.boundary))
                    if off == [0.5, 0.5, 0.5] and prev and "k" in prev:
                        data["runs"].append({
                            "lattice": lat, "porosity": phi, "resolution": n,
                            "boundary": a.boundary, "offset": off, "k": prev["k"],
                            "diameter": prev["diameter"], "steps": prev["steps"],
                            "converged": prev["converged"], "cpu_s": prev.get("cpu_s"),
                            "from": "validate_lattices"})
                        have.add(key)
                        save(data)
                        continue
                    cfg = case(lat, phi, n, boundary=a.boundary)
                    cfg["geometry"]["offset"] = off
                    cfg["run"]["threads"] = a.threads
                    sim = pph.Simulation.from_config(cfg)
                    c0 = time.process_time()
                    r = sim.run(quiet=True)
                    row = {"lattice": lat, "porosity": phi, "resolution": n,
                           "boundary": a.boundary, "offset": off, "k": r.permeability,
                           "diameter": sim.scene.geometry.diameter, "steps": r.steps,
                           "converged": r.converged, "cpu_s": time.process_time() - c0}
                    data["runs"].append(row)
                    have.add(key)
                    save(data)
                    print(f"{lat} {phi:.4f} N={n} offset={np.round(off, 3)} "
                          f"k/d^2={r.permeability / row['diameter']**2:.5g} "
                          f"steps={r.steps} {row['cpu_s']:.0f}s", flush=True)
    report(data)


def report(data):
    groups = {}
    for r in data["runs"]:
        groups.setdefault((r["lattice"], round(r["porosity"], 6), r["boundary"]), {}) \
              .setdefault(r["resolution"], []).append(r)
    lines = ["# Placement noise and Richardson on placement averages "
             "(generated by benchmarks/lattice_offsets.py)", "",
             "Each point at each N for K placements of the spheres against the particle "
             "lattice (offset uniform in the cell, the first one the default centre). Errors "
             "against the reference (benchmarks/validate_lattices.py). Richardson through the "
             "three finest N: of the default placement alone, and of the mean over the "
             "placements.", "",
             "| lattice | porosity | walls | N | K | error, default placement | mean error | "
             "spread (min..max) | std. error of the mean |", "|---|---|---|---|---|---|---|---|---|"]
    rich = []
    for (lat, phi, bnd), byn in sorted(groups.items()):
        ref = reference_permeability(case(lat, phi, 16))[0]
        ns = sorted(byn)
        means, defaults = [], []
        for n in ns:
            rs = byn[n]
            e = np.array([r["k"] / ref - 1 for r in rs])
            d = [r["k"] / ref - 1 for r in rs if r["offset"] == [0.5, 0.5, 0.5]]
            means.append(float(np.mean([r["k"] for r in rs])))
            defaults.append(ref * (1 + d[0]) if d else None)
            sem = e.std(ddof=1) / np.sqrt(e.size) if e.size > 1 else float("nan")
            lines.append(f"| {lat.upper()} | {phi:.4f} | {bnd} | {n}^3 | {e.size} | "
                         + (f"{100 * d[0]:+.2f}%" if d else "") + f" | {100 * e.mean():+.2f}% | "
                         f"{100 * e.min():+.2f}%..{100 * e.max():+.2f}% | {100 * sem:.2f}% |")
        if len(ns) >= 3:
            row = [lat.upper(), f"{phi:.4f}", bnd]
            for ks in (defaults, means):
                if None in ks:
                    row.append("")
                    continue
                kinf, p, fitted, err = richardson(ns, ks, ORDER.get(bnd, 1.0))
                row.append(f"{100 * (kinf / ref - 1):+.2f}% +- {100 * err / ref:.2f}% "
                           f"(p = {p:.2f}{'' if fitted else ', assumed'})")
            rich.append("| " + " | ".join(row) + " |")
    lines += ["", "| lattice | porosity | walls | Richardson error, default placement | "
              "Richardson error, placement mean |", "|---|---|---|---|---|"] + rich
    (OUT / "lattice_offsets.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
