"""Benchmark: what porosph does on hard cases (docs/validation/stability.md).

Each case runs as `porosph run` in a fresh process (2 threads, warm engine cache) with a wall
limit; the outcome is one of: converged (with the error against the reference where porosph has
one), not converged (the step bound, reported as such), refused before running (the message),
unstable (the diagnosis, and whether failure.vtu was written), or the wall limit of this
script. A NaN in a result reported as converged would be a defect and is counted.

    python benchmarks/stability.py                 # about 40 minutes on 2 cores
    python benchmarks/stability.py --only kernels  # one group

Writes benchmarks/results/stability.json (merged per case) and docs/validation/stability.md.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "stability.json"
DOC = ROOT / "docs" / "validation" / "stability.md"
LIMIT_S = 900

CYL = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.3,
                                    "cell_size": 1e-3},
       "resolution": 25, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}


def _lat(lattice, porosity, n, **kw):
    return {"dimension": 3, "geometry": {"type": "lattice", "lattice": lattice,
                                         "porosity": porosity, "cell_size": 1e-3},
            "resolution": n, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}, **kw}


def _with(base, **kw):
    out = json.loads(json.dumps(base))
    for k, v in kw.items():
        d = out
        parts = k.split("__")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def cases():
    c = {}
    # pore closure: each lattice just above it (SC closes at porosity 0.0349, BCC 0.0055,
    # FCC 0.0359), at 24^3 and 40^3 (the lowest points of docs/validation/lattices.md)
    for lat, phi in (("sc", 0.1), ("bcc", 0.05), ("fcc", 0.08)):
        c[f"closure {lat} {phi} 24^3"] = ("closure", _lat(lat, phi, 24))
    # throats of 4 particles: square cylinders whose gap is 4 spacings at 25 across
    # (2a = L - 4 dx, solid fraction pi (0.42)^2 = 0.554); plates 4 particles across
    c["throat: cylinders, gap 4 dx"] = ("throat", _with(CYL, geometry__solid_fraction=0.5542))
    c["throat: plates, 4 across"] = ("throat", {"dimension": 2,
                                                "geometry": {"type": "plates", "gap": 1e-3},
                                                "resolution": 4,
                                                "fluid": {"body_force": [2e-4, 0.0]}})
    # the creeping force times 1e6, and a viscosity 1e-3 of the default at the creeping force
    # (F_CREEP: filled in by main from the base case)
    c["force x 1e6 (Re 1e4)"] = ("force", _with(CYL, fluid__reynolds=1e4,
                                                run={"max_steps": 200000}))
    c["viscosity 1e-3 of default"] = ("viscosity", _with(CYL, fluid={
        "body_force": ["F_CREEP", 0.0], "dynamic_viscosity": 1e-6},
        run={"max_steps": 200000}))
    # dynamic mode at Re 100 and 1000
    for re in (100.0, 1000.0):
        c[f"dynamic, Re {re:g}"] = ("dynamic", _with(CYL, fluid__reynolds=re,
                                                     run={"mode": "dynamic",
                                                          "max_steps": 100000}))
    # CFL at 0.9 (dt = 0.9 h / c, 3.6 times the default 0.25): creeping and dynamic
    c["cfl 0.9, creeping"] = ("cfl", _with(CYL, time_step={"cfl": 0.9}))
    c["cfl 0.9, dynamic Re 1"] = ("cfl", _with(CYL, fluid__reynolds=1.0, time_step={"cfl": 0.9},
                                               run={"mode": "dynamic", "max_steps": 100000}))
    # each kernel and boundary model on the base cylinder array, creeping
    for k in ("cubic_spline", "wendland_c2", "quintic_spline", "wendland_c4"):
        for b in ("mirror", "morris", "holmes", "rigid"):
            c[f"{k} + {b}"] = ("kernels", _with(CYL, kernel=k, boundary=b))
    # the minimal config of the issue: SC at 40^3, geometry, resolution and fluid only
    c["minimal config: SC 0.784 40^3"] = ("minimal", _lat("sc", 0.784, 40))
    return c


def _child(cfg_json, out):
    """Run one case; print one JSON line with its outcome."""
    import numpy as np
    import porosph as pph
    from porosph.reference import geometry_reference
    cfg = json.loads(cfg_json)
    row = {}
    t0 = time.perf_counter()
    try:
        sim = pph.Simulation.from_config(cfg)
        row.update(mode=sim.mode, kernel=sim.config["kernel"]["type"],
                   boundary=sim.config["boundary"]["type"])
        res = sim.run(out_dir=out, quiet=True)
    except pph.ConfigError as e:
        row.update(outcome="refused", message=str(e))
    except pph.SimulationUnstable as e:
        row.update(outcome="unstable", message=str(e).splitlines()[0][:400],
                   failure_vtu=(Path(out) / "failure.vtu").exists())
    else:
        k = res.permeability
        ref = geometry_reference(sim.scene.geometry)
        row.update(outcome="converged" if res.converged else "not converged",
                   permeability=k, steps=res.steps, reynolds=res.reynolds,
                   nan=not np.isfinite(k), warnings=res.warnings[:3],
                   reference=ref[1] if ref else None,
                   error=(k / ref[0] - 1) if ref and np.isfinite(k) else None)
    row["wall_s"] = time.perf_counter() - t0
    print("ROW " + json.dumps(row))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="groups to run (closure, throat, force, "
                    "viscosity, dynamic, cfl, kernels, minimal)")
    ap.add_argument("--fresh", action="store_true", help="rerun cases already in the data")
    ap.add_argument("--note", help="a sentence on how this run was measured, kept in the data "
                                   "and printed in the report")
    ap.add_argument("--_child", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a._child:
        return _child(*a._child)
    from porosph.io import atomic_write_text
    import porosph as pph
    rows = json.loads(DATA.read_text()) if DATA.exists() else {}
    if a.note:
        rows["_note"] = a.note
    all_cases = cases()
    # the creeping base's force, for the low-viscosity case (same force, 1e-3 the viscosity)
    f_creep = pph.Simulation.from_config(CYL, dry_run=True).fluid.force_magnitude
    tmp = Path(tempfile.mkdtemp(prefix="porosph-stability-"))
    for i, (name, (group, cfg)) in enumerate(all_cases.items()):
        if a.only and group not in a.only:
            continue
        if not a.fresh and name in rows and rows[name].get("config") is not None:
            continue                          # measured before (merged per case)
        cfg = json.loads(json.dumps(cfg).replace('"F_CREEP"', repr(f_creep)))
        out = tmp / f"case_{i}"
        t0 = time.perf_counter()
        try:
            p = subprocess.run([sys.executable, __file__, "--_child", json.dumps(cfg), str(out)],
                               capture_output=True, text=True, timeout=LIMIT_S)
            line = [l for l in p.stdout.splitlines() if l.startswith("ROW ")]
            row = json.loads(line[-1][4:]) if line else {
                "outcome": "crashed", "message": p.stderr[-600:]}
        except subprocess.TimeoutExpired:
            row = {"outcome": f"wall limit {LIMIT_S} s of this script"}
        row.update(group=group, config=cfg, wall_s=row.get("wall_s", time.perf_counter() - t0))
        rows[name] = row
        err = row.get("error")
        print(f"{name:<34s} {row['outcome']:<14s} "
              + (f"{100 * err:+.2f}% " if err is not None else "")
              + f"{row.get('steps', '')} {row['wall_s']:.0f} s  {row.get('message', '')[:90]}",
              flush=True)
        atomic_write_text(DATA, json.dumps(rows, indent=1) + "\n")
    write_doc(rows)


def _fmt_row(name, r):
    err = r.get("error")
    out = r["outcome"]
    if out in ("refused", "unstable", "crashed"):
        what = r.get("message", "").replace("|", "/").replace("\n", " ")
        what = what[:220] + ("..." if len(what) > 220 else "")
        if out == "unstable":
            what += " (failure.vtu written)" if r.get("failure_vtu") else ""
    else:
        what = "; ".join(w.replace("|", "/")[:160] for w in r.get("warnings", [])[:1])
    e = f"{100 * err:+.2f}%" if err is not None and math.isfinite(err) else ""
    return (f"| {name} | {r.get('mode', '')} | {r.get('kernel', '')} | {r.get('boundary', '')} "
            f"| {out} | {e} | {r.get('steps', '')} | {r['wall_s']:.0f} | {what} |")


def write_doc(rows):
    from porosph.io import atomic_write_text
    note = rows.get("_note", "")
    rows = {k: v for k, v in rows.items() if not k.startswith("_")}
    nan_converged = sum(1 for r in rows.values() if r.get("nan") and r["outcome"] == "converged")
    counts = {}
    for r in rows.values():
        key = "wall limit" if r["outcome"].startswith("wall limit") else r["outcome"]
        counts[key] = counts.get(key, 0) + 1
    lines = [
        "# Stability on hard cases (generated by `benchmarks/stability.py`)", "",
        "Each case runs as a fresh `porosph run` process (2 threads, warm engine cache, this "
        "machine: 2 cores) with the components `auto` chooses unless the row names them. "
        "Error: k against the reference porosph holds for the geometry (Sangani & Acrivos for "
        "the square cylinder arrays, Zick & Homsy or porosph's Stokes solution for the sphere "
        "lattices, the exact solution for plates). Data: `benchmarks/results/stability.json`.",
        "", f"Outcomes: {', '.join(f'{n} {k}' for k, n in sorted(counts.items()))}. Results "
        f"reported as converged with a NaN permeability: {nan_converged}. An unstable run stops "
        "with its diagnosis (what went wrong, where, when, and what to try) and writes the "
        "offending particles to failure.vtu.", "", *([note, ""] if note else []),
        "| case | mode | kernel | boundary | outcome | error | steps | wall s | message or first "
        "warning |", "|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        lines.append(_fmt_row(name, r))
    atomic_write_text(DOC, "\n".join(lines) + "\n")
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
