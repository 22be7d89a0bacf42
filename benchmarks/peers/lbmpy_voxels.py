"""Peer benchmark: lbmpy (lattice Boltzmann, generated C) on a periodic voxel image.

D3Q19 two-relaxation-time collision with magic parameter 3/16 (permeability independent of
the relaxation time; Ginzburg 2008), Guo forcing, halfway bounce-back on the voxel faces: the
wall half-way between a pore and a solid voxel centre, where porosph's ``ct`` source puts it.
Fully periodic. One solve per listed direction, the force along it; each gives one column of
the permeability tensor from the superficial velocity vector, k_ij = nu U_i / g (lattice
units), times voxel_size^2 for m^2. The velocity lbmpy stores after a step is too high by the
force in every fluid cell (Guo forcing, ../shared/PEERS.md), so g is subtracted before
averaging. Steady when the superficial speed changes by less than ``--tol`` (relative) over
``--chunk`` steps.

    python benchmarks/peers/lbmpy_voxels.py SOLID.npy --voxel-size 1.3e-6 [--directions x y z]

SOLID.npy holds a boolean array with axes (z, y, x), True where solid (the ``ct`` source's
image axes). Prints one JSON line: the tensor columns (m^2), steps and wall seconds per
direction (code generation included), and the peak resident memory.
"""
from __future__ import annotations

import argparse
import json
import resource
import time

import numpy as np

AXES = "xyz"


def solve(solid_xyz, axis, omega=1 / 1.7, g=1e-6, tol=1e-6, chunk=200, max_steps=400_000,
          threads=1):
    """Column ``axis`` of the tensor in lattice units (k_i. = nu U_i / g), and the steps;
    ``threads`` > 1 compiles the kernels with OpenMP (pystencils' cpu.openmp options)."""
    from lbmpy import ForceModel, LBMConfig, Method, Stencil
    from lbmpy.boundaries import NoSlip
    from lbmpy.lbstep import LatticeBoltzmannStep
    from lbmpy.relaxationrates import relaxation_rate_from_magic_number
    force = [0.0, 0.0, 0.0]
    force[axis] = g
    cfg = LBMConfig(stencil=Stencil.D3Q19, method=Method.TRT,
                    relaxation_rates=[omega, relaxation_rate_from_magic_number(omega, 3 / 16)],
                    force_model=ForceModel.GUO, force=tuple(force), compressible=False)
    kw = {}
    if threads > 1:
        from pystencils import CreateKernelConfig
        kc = CreateKernelConfig()
        kc.cpu.openmp.enable = True
        kc.cpu.openmp.num_threads = threads
        kw["config"] = kc
    step = LatticeBoltzmannStep(domain_size=solid_xyz.shape, periodicity=(True, True, True),
                                lbm_config=cfg, **kw)
    shape = solid_xyz.shape

    def mask(x, y, z):
        i = np.floor(x).astype(int) % shape[0]
        j = np.floor(y).astype(int) % shape[1]
        k = np.floor(z).astype(int) % shape[2]
        return solid_xyz[i, j, k]
    step.boundary_handling.set_boundary(NoSlip(), mask_callback=mask)
    fluid = ~solid_xyz
    last, steps = None, 0
    while steps < max_steps:
        step.run(chunk)
        steps += chunk
        u = np.asarray(step.velocity[:, :, :, :])
        U = np.array([np.sum(np.where(fluid, u[..., d] - force[d], 0.0)) for d in range(3)])
        U /= fluid.size
        if last is not None and abs(U[axis] - last) < tol * abs(U[axis]):
            break
        last = U[axis]
    nu = (1 / omega - 0.5) / 3
    return nu * U / g, steps, steps < max_steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("solid", help=".npy boolean array, axes (z, y, x), True where solid")
    ap.add_argument("--voxel-size", type=float, required=True, help="voxel edge, m")
    ap.add_argument("--directions", nargs="+", default=["x", "y", "z"], choices=list(AXES))
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--threads", type=int, default=1,
                    help="OpenMP threads of the generated kernels (1: serial)")
    a = ap.parse_args(argv)
    solid = np.load(a.solid).astype(bool).transpose(2, 1, 0).copy()      # (x, y, z)
    cols, runs = {}, []
    for d in a.directions:
        t0 = time.perf_counter()
        col, steps, ok = solve(solid, AXES.index(d), tol=a.tol, threads=a.threads)
        cols[d] = [float(v) * a.voxel_size ** 2 for v in col]
        runs.append({"direction": d, "steps": steps, "converged": ok,
                     "wall_s": time.perf_counter() - t0})
    print(json.dumps({"peer": "lbmpy 2.0 D3Q19 TRT, halfway bounce-back", "columns": cols,
                      "threads": a.threads,
                      "runs": runs, "porosity": float(1 - solid.mean()),
                      "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))


if __name__ == "__main__":
    main()
