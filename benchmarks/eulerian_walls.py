"""Benchmark: wall models in the eulerian mode (fixed particles with the advection terms)
against the steady Navier-Stokes FEM of the same cell: the Morris (1997) cylinder lattice
(L = 0.1 m, a = 0.02 m, nu = 1e-6 m^2/s) at Re 2 (50 across) and Re 12 (40 across),
wendland_c2, mirror and morris walls. The measurement behind the fixed-particle default
(docs/choices.md, "Defaults by mode").

    python benchmarks/eulerian_walls.py      # about 5 minutes on 2 cores

Prints a table and writes benchmarks/results/eulerian_walls.json.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

DATA = Path(__file__).resolve().parent / "results" / "eulerian_walls.json"
LATTICE = {"dimension": 2, "geometry": {"type": "cylinders", "arrangement": "square",
           "cell_size": 0.1, "radius": 0.02},
           "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3}}
POINTS = [(1.5e-7, 50), (1e-6, 40)]      # body force m/s^2, particles across


def main():
    import porosph as pph
    from porosph.analysis.fem import fem_reference
    from porosph.io import atomic_write_text
    rows = []
    print(f"{'f (m/s^2)':>9s} {'N':>4s} {'boundary':<8s} {'Re':>6s} {'k error':>9s} "
          f"{'steps':>7s} {'wall s':>7s}")
    for f, n in POINTS:
        fem = None
        for bnd in ("mirror", "morris"):
            cfg = dict(LATTICE, resolution=n, boundary=bnd, kernel="wendland_c2",
                       fluid=dict(LATTICE["fluid"], body_force=[f, 0.0]),
                       run={"mode": "eulerian", "progress_seconds": 1e9, "threads": 2})
            sim = pph.Simulation.from_config(cfg)
            if fem is None:
                fem = fem_reference(sim.scene.geometry, 1e-3, 1000.0, (f, 0.0),
                                    mesh_size=0.1 / 20, inertia=True)
            t = time.perf_counter()
            res = sim.run(quiet=True)
            row = {"force": f, "resolution": n, "boundary": bnd, "reynolds": res.reynolds,
                   "k": res.permeability, "k_fem": fem.permeability,
                   "error": res.permeability / fem.permeability - 1, "steps": res.steps,
                   "converged": res.converged, "wall_s": time.perf_counter() - t}
            rows.append(row)
            print(f"{f:>9.2g} {n:>4d} {bnd:<8s} {row['reynolds']:>6.2f} "
                  f"{100 * row['error']:>+8.3f}% {row['steps']:>7d} {row['wall_s']:>7.1f}",
                  flush=True)
            atomic_write_text(DATA, json.dumps({"fem": "porosph.analysis.fem P2-P1, mesh "
                                                       "L/20, steady Navier-Stokes (Picard)",
                                                "rows": rows}, indent=1) + "\n")
    print(f"wrote {DATA}")


if __name__ == "__main__":
    main()
