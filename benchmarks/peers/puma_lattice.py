"""Peer benchmark: NASA PuMA (pumapy 3.2.2) finite-element permeability on a sphere lattice.

Voxelises one periodic unit cell of an SC (one sphere at the centre) or FCC (four spheres)
lattice on N^3 voxels: a voxel is solid when its centre lies inside a sphere or one of its
periodic images. The radius comes from ``--radius-over-cell`` or from ``--porosity`` for
separate spheres (phi = 1 - n_spheres 4/3 pi r^3, cell edge 1). pumapy's
``compute_permeability`` path (``physics_models.finite_element.fe_permeability.Permeability``,
Lopes et al. 2023): first-order Q1-Q1 hexahedral Stokes elements with pressure stabilisation,
one element per voxel, solid voxels removed, periodic on all sides, a unit body force along
``--direction``. Defaults are PuMA's own defaults for that function: matrix-free operator,
``minres`` with NO preconditioner (PuMA's default: its Jacobi option is refused with minres
and switches to ``cg``), tol 1e-8 (scipy 1.11 minres relative test), maxiter 10000. PuMA's
other options: ``--solver cg [--precondition]`` (Jacobi), ``--solver direct`` (scipy spsolve
on the assembled matrix; all three directions in one factorisation, far more memory).

PuMA returns the tensor in m^2 for the workspace's voxel length (k = voxel_length^2 times the
mean voxel-unit velocity under a unit force and viscosity); the voxel length is set to
cell / N with a cell of ``--cell`` m (1e-3), so k / L^2 = k_m2 / cell^2.

    /tmp/pumavenv/bin/python benchmarks/peers/puma_lattice.py --lattice sc --n 32 \
        --porosity 0.875 --direction x [--solver minres] [--tol 1e-8] [--maxiter 10000]

Run it with the pumapy environment (pumapy, numpy<2, scipy 1.11), made from PuMA's source
(github.com/nasa/puma, python/ with setup.py and pyproject.toml; pumapy 3.2.2):

    python3 -m venv /tmp/pumavenv
    /tmp/pumavenv/bin/pip install --only-binary=:all: "numpy<2" "scipy==1.11.*" \
        scikit-image matplotlib pyvista Cython
    cd PUMA_SOURCE && /tmp/pumavenv/bin/pip install --no-build-isolation --no-deps .

(its four Cython extensions build in about a minute). benchmarks/time_to_permeability.py
runs it with ``--puma-python /tmp/pumavenv/bin/python``. PuMA's progress printing
goes to stderr; its log file goes to a temporary folder. Prints one JSON line: k (along the
direction, as k / L^2 and in m^2), the tensor column, iterations (the solver callback's
count), wall_s (voxelisation, Workspace, setup and solve; wall_with_import_s adds the
interpreter's imports of numpy and pumapy, with vtk), solve_s
(PuMA's own solve timer), the peak resident memory, N and the voxel image's porosity.
The peak memory includes about 205 MiB that importing pumapy (pyvista, vtk) takes alone
(rss_after_import_bytes). SC, porosity 0.875, x, defaults (one core): k / L^2 0.03519,
0.03653, 0.03778 at N = 16, 32, 64 (-11.7%, -8.3%, -5.2% against Zick & Homsy's 0.039850,
i.e. their drag K +5.5% at 64^3); 141, 276, 541 MINRES iterations; minres agrees with
``--solver direct`` to 1e-10 at N = 16 and 24.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import resource
import sys
import tempfile
import time

import numpy as np

T_START = time.perf_counter()

AXES = "xyz"
# sphere centres of the unit cell (fractions of the cell edge)
CENTRES = {"sc": [(0.5, 0.5, 0.5)],
           "fcc": [(0.0, 0.0, 0.0), (0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0)]}
TOUCHING = {"sc": 0.5, "fcc": math.sqrt(2) / 4}          # r / cell where spheres touch


def voxelise(n, kind, radius_over_cell):
    """Boolean (x, y, z) image of an N^3 cell, True where the voxel centre is inside a sphere
    (the nearest periodic image of each centre)."""
    idx = np.arange(n) + 0.5
    X, Y, Z = np.meshgrid(idx, idx, idx, indexing="ij")
    a = radius_over_cell * n
    solid = np.zeros((n, n, n), bool)
    for c in np.array(CENTRES[kind]) * n:
        d2 = 0.0
        for xd, cd in ((X, c[0]), (Y, c[1]), (Z, c[2])):
            r = np.abs(xd - cd)
            r = np.minimum(r, n - r)
            d2 = d2 + r * r
        solid |= d2 < a * a
    return solid


def run(n, kind="sc", porosity=None, radius_over_cell=None, direction="x", solver="minres",
        tol=1e-8, maxiter=10000, precondition=False, matrix_free=True, cell=1e-3):
    with contextlib.redirect_stdout(sys.stderr):           # pumapy prints a TexGen notice
        import pumapy
        from pumapy.physics_models.finite_element.fe_permeability import Permeability
    rss_import = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    t0 = time.perf_counter()
    if radius_over_cell is None:
        radius_over_cell = (3 * (1 - porosity) / (4 * math.pi * len(CENTRES[kind]))) ** (1 / 3)
        if radius_over_cell > TOUCHING[kind]:
            raise SystemExit(f"porosity {porosity}: spheres would overlap on the {kind} lattice")
    solid = voxelise(n, kind, radius_over_cell)
    pumapy.settings["log_location"] = tempfile.mkdtemp(prefix="pumapy_log_")
    ws = pumapy.Workspace.from_array(solid.astype(np.uint16))   # axes (x, y, z), 1 = solid
    ws.voxel_length = cell / n
    with contextlib.redirect_stdout(sys.stderr):
        # the body of pumapy.compute_permeability, kept to read the solver's iteration count
        s = Permeability(ws, (1, 1), direction, tol, maxiter, solver, True, matrix_free,
                         precondition, False)
        s.error_check()
        s.log_input()
        s.compute()
        s.log_output()
    wall = time.perf_counter() - t0
    i = AXES.index(direction)
    k_m2 = float(s.keff[i, i])
    return {"peer": "pumapy 3.2.2 FE Q1-Q1 (compute_permeability)", "lattice": kind, "n": n,
            "direction": direction, "solver": s.solver_type, "precondition": precondition,
            "matrix_free": matrix_free and s.solver_type != "direct", "tol": tol, "maxiter": maxiter,
            "radius_over_cell": radius_over_cell, "porosity_target": porosity,
            "voxel_porosity": float(1 - solid.mean()),
            "k_over_L2": k_m2 / cell ** 2, "k_m2": k_m2, "cell_m": cell,
            "column_m2": [float(v) for v in s.keff[:, i]],
            "iterations": None if s.solver_type == "direct" else s.callback.niter,
            "wall_s": wall, "wall_with_import_s": time.perf_counter() - T_START,
            "solve_s": float(s.solve_time),
            "rss_after_import_bytes": rss_import,
            "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lattice", choices=sorted(CENTRES), default="sc")
    ap.add_argument("--n", type=int, required=True, help="voxels per cell edge")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--porosity", type=float)
    g.add_argument("--radius-over-cell", type=float)
    ap.add_argument("--direction", choices=list(AXES), default="x")
    ap.add_argument("--solver", choices=["minres", "cg", "direct"], default="minres")
    ap.add_argument("--precondition", action="store_true", help="Jacobi (cg only)")
    ap.add_argument("--assembled", action="store_true",
                    help="assemble the sparse matrix instead of PuMA's matrix-free default")
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--maxiter", type=int, default=10000)
    ap.add_argument("--cell", type=float, default=1e-3, help="cell edge, m")
    a = ap.parse_args(argv)
    print(json.dumps(run(a.n, a.lattice, a.porosity, a.radius_over_cell, a.direction, a.solver,
                         a.tol, a.maxiter, a.precondition, not a.assembled, a.cell)))


if __name__ == "__main__":
    main()
