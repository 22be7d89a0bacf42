"""Solid pressure of the mirror walls: extrapolated (Adami et al. 2012) against adjoint.

``pressure: adjoint`` (the mirror default) adds to the continuity equation the adjoint of the
extrapolated solid pressure, which keeps the linearised acoustics energy-stable
(docs/choices.md, "Solid pressure"). It changes the discrete equations near every wall, so the
permeability moves a little. This script runs the sphere-lattice points of
benchmarks/validate_lattices.py at one resolution with ``adjoint`` and compares with the
latest extrapolated-pressure run of that point on file (benchmarks/results/
validate_lattices.json, current or superseded rows without a ``solid_pressure`` key or with
``extrapolated``), running that too where there is none.

    python benchmarks/solid_pressure.py                          # every point at 24^3
    python benchmarks/solid_pressure.py --points fcc:0.4 --resolution 32
Writes benchmarks/results/solid_pressure.json and docs/validation/solid_pressure.md.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import porosph as pph
from porosph.analysis.lattices import TABLE_POROSITIES as POROSITIES
from porosph.analysis.lattices import TOUCHING_POROSITY as TOUCHING
from porosph.analysis.lattices import lattice_case as case
from porosph.analysis.lattices import lattice_key
from porosph.analysis.runstore import RunStore
from porosph.geometry.lattice import radius_for_porosity
from porosph.analysis.references import reference_permeability

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "results"
PATH = DATA / "solid_pressure.json"
REPORT = ROOT / "docs" / "validation" / "solid_pressure.md"
LATTICE_RUNS = DATA / "validate_lattices.json"


def run(lat, phi, n, pressure, threads):
    cfg = case(lat, phi, n, boundary={"type": "mirror", "pressure": pressure})
    cfg["run"]["max_steps"] = 400000
    if threads:
        cfg["run"]["threads"] = threads
    sim = pph.Simulation.from_config(cfg)
    cpu0 = time.process_time()
    r = sim.run(quiet=True)
    return {"k_over_d2": r.permeability / sim.scene.geometry.diameter**2, "steps": r.steps,
            "cpu_s": time.process_time() - cpu0, "converged": r.converged}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", nargs="*", default=None,
                    help="lattice:porosity; default every point of the lattice table")
    ap.add_argument("--resolution", type=int, default=24)
    ap.add_argument("--threads", type=int, default=None)
    a = ap.parse_args(argv)
    pts = ([parse_point(s) for s in a.points] if a.points else
           [(lat, phi) for lat in POROSITIES for phi in POROSITIES[lat]])
    data = json.loads(PATH.read_text()) if PATH.exists() else {"rows": []}
    on_file = RunStore(LATTICE_RUNS, lattice_key)
    for lat, phi in pts:
        n = a.resolution
        row = next((r for r in data["rows"] if (r["lattice"], round(r["porosity"], 6),
                                                r["resolution"]) == (lat, round(phi, 6), n)),
                   None) or {"lattice": lat, "porosity": phi, "resolution": n}
        key = (lat, round(phi, 6), n, "mirror")
        old = on_file.get(key)
        old_pressure = old.get("solid_pressure", "extrapolated") if old else None
        if old and old_pressure == "adjoint" and "k_over_d2" in old and "adjoint" not in row:
            row["adjoint"] = {k: old.get(k) for k in ("k_over_d2", "steps", "cpu_s",
                                                       "converged")}
            old = next((r for r in reversed(on_file.history(key))
                        if r.get("solid_pressure", "extrapolated") in (None, "extrapolated")),
                       None)
        if "extrapolated" not in row:
            if old and "unstable" in old:
                row["extrapolated"] = {"unstable": old["unstable"]}
            elif old and "k_over_d2" in old and old.get("solid_pressure", "extrapolated") \
                    == "extrapolated":
                row["extrapolated"] = {k: old.get(k) for k in ("k_over_d2", "steps", "cpu_s",
                                                                "converged")}
                row["extrapolated"]["source"] = "validate_lattices run on file"
            else:
                try:
                    row["extrapolated"] = run(lat, phi, n, "extrapolated", a.threads)
                except pph.SimulationUnstable as e:
                    row["extrapolated"] = {"unstable": str(e).split(";")[0]}
        if "adjoint" not in row:
            try:
                row["adjoint"] = run(lat, phi, n, "adjoint", a.threads)
            except pph.SimulationUnstable as e:
                row["adjoint"] = {"unstable": str(e).split(";")[0]}
        ref = reference_permeability(case(lat, phi, n))
        d = 2 * radius_for_porosity(lat, phi) * case(lat, phi, n)["geometry"]["cell_size"]
        row["reference_k_over_d2"] = ref[0] / d**2 if ref else None
        data["rows"] = [r for r in data["rows"] if (r["lattice"], round(r["porosity"], 6),
                                                    r["resolution"]) != (lat, round(phi, 6), n)]
        data["rows"].append(row)
        write(data)
        print(line(row), flush=True)


def parse_point(spec):
    """lattice:porosity or lattice:touching; a porosity within 1e-3 of a point of the lattice
    table is that point (so that 0.2595 names FCC touching, 0.25951951...)."""
    lat, p = spec.split(":")
    if p == "touching":
        return lat, TOUCHING[lat]
    phi = float(p)
    near = [q for q in POROSITIES[lat] if abs(q - phi) < 1e-3]
    return lat, (near[0] if near else phi)


def _err(x, ref):
    if "k_over_d2" not in x:
        return "unstable"
    return f"{100 * (x['k_over_d2'] / ref - 1):+.2f}%" if ref else ""


def line(r):
    e, j, ref = r["extrapolated"], r["adjoint"], r.get("reference_k_over_d2")
    change = (f"{100 * (j['k_over_d2'] / e['k_over_d2'] - 1):+.2f}%"
              if "k_over_d2" in e and "k_over_d2" in j else "")
    return (f"| {r['lattice'].upper()} | {r['porosity']:.4f} | {r['resolution']} | "
            f"{_err(e, ref)} | {e.get('steps', '')} | {_err(j, ref)} | {j.get('steps', '')} | "
            f"{change} |")


def write(data):
    data["rows"].sort(key=lambda r: (r["lattice"], r["porosity"], r["resolution"]))
    PATH.parent.mkdir(parents=True, exist_ok=True)
    tmp = PATH.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, PATH)
    lines = ["# Mirror walls: extrapolated against adjoint solid pressure "
             "(benchmarks/solid_pressure.py)", "",
             "Error of k against the reference of docs/validation/lattices.md at one "
             "resolution, and steps to steady state; change: k(adjoint) / k(extrapolated) - 1. "
             "Extrapolated runs from the lattice table where on file.", "",
             "| lattice | porosity | N | extrapolated: error | steps | adjoint: error | steps | "
             "change of k |", "|---|---|---|---|---|---|---|---|"]
    lines += [line(r) for r in data["rows"]]
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    tmp = REPORT.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, REPORT)


if __name__ == "__main__":
    main()
