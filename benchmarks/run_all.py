"""The benchmark suite in one command: every benchmark in turn, each writing its Markdown
table into docs/benchmarks/ and its JSON data into benchmarks/results/ (porosph bench: both
into docs/benchmarks/); run them on an otherwise idle machine: they time.

    python benchmarks/run_all.py [--skip peers ...]

engine          porosph bench: particle-steps and pair interactions per second, 2D and 3D, 1
                and 2 threads; bytes per particle; scaling 1e4 -> 4e6 particles; compile
                cold and warm; warm start                          -> engine.md/json
precision       the same cases in float32 against float64          -> engine_precision.md/json
creeping_step   time per creeping step on sphere lattices, high porosity to pore closure
                                          -> creeping_step.md, results/creeping_step.json
steady          fewer steps to steady state against plain marching
                                             -> steady.md, results/steady_state.json
peers           PySPH lattice_cylinders side by side (optional: pysph installed)
                          -> peers.md, peers/results/pysph_lattice_cylinders.json
blas_threads    a run with BLAS on one thread against BLAS on every core
                                  -> blas_threads.md, results/blas_threads.json
time_to_k       wall time to 1% of Zick & Homsy against lbmpy (optional: lbmpy installed)
                               -> time_to_k.md, results/time_to_permeability.json
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
SUITE = {
    "engine": [PY, "-m", "porosph.cli", "bench"],
    "precision": [PY, "-m", "porosph.cli", "bench", "--cases", "morris_lattice_100_creeping",
                  "morris_lattice_100_creeping_f32", "sc_40_creeping", "sc_40_creeping_f32",
                  "--threads", "2", "--scaling", "--json", "docs/benchmarks/engine_precision.json"],
    "creeping_step": [PY, str(ROOT / "benchmarks" / "creeping_step.py")],
    "steady": [PY, str(ROOT / "benchmarks" / "steady_state.py")],
    "peers": [PY, str(ROOT / "benchmarks" / "peers" / "pysph_lattice_cylinders.py")],
    "blas_threads": [PY, str(ROOT / "benchmarks" / "blas_threads.py")],
    "time_to_k": [PY, str(ROOT / "benchmarks" / "time_to_permeability.py")],
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip", nargs="*", default=[], choices=list(SUITE))
    ap.add_argument("--only", nargs="*", default=None, choices=list(SUITE))
    a = ap.parse_args(argv)
    failed = []
    for name, cmd in SUITE.items():
        if name in a.skip or (a.only is not None and name not in a.only):
            continue
        print(f"== {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call(cmd, cwd=ROOT)
        print(f"== {name}: exit {rc} after {time.perf_counter() - t0:.0f} s", flush=True)
        if rc:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
