"""Peer benchmark: lbmpy (lattice Boltzmann, generated C) on the SC sphere lattice.

D3Q19 two-relaxation-time collision with magic parameter 3/16 (permeability independent of
the relaxation time; Ginzburg 2008), Guo forcing, halfway bounce-back on voxel faces, fully
periodic cube of N^3 cells with one sphere of solid fraction c at its centre. Darcy
permeability k = nu U / g (lattice units, U superficial) against Zick & Homsy (1982).
The velocity lbmpy stores after a step is computed from post-collision populations with the
Guo force model: it is too high by the force in every fluid cell (../shared/PEERS.md), so
g is subtracted before averaging; the plates check below confirms it.

    python benchmarks/peers/lbmpy_sc.py --n 48 [--check-plates]
    python benchmarks/peers/lbmpy_sc.py --n 48 --lattice fcc --solid-fraction 0.5

Prints one JSON line (n, steps, k/d^2, error, wall seconds with code generation).
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np


def make_step(shape, periodicity, omega, g):
    from lbmpy import LBMConfig, Method, ForceModel, Stencil
    from lbmpy.lbstep import LatticeBoltzmannStep
    from lbmpy.relaxationrates import relaxation_rate_from_magic_number
    omega_minus = relaxation_rate_from_magic_number(omega, 3 / 16)
    cfg = LBMConfig(stencil=Stencil.D3Q19, method=Method.TRT,
                    relaxation_rates=[omega, omega_minus], force_model=ForceModel.GUO,
                    force=(g, 0, 0), compressible=False)
    return LatticeBoltzmannStep(domain_size=shape, periodicity=periodicity, lbm_config=cfg)


def mean_velocity(step, fluid, g):
    u = np.asarray(step.velocity[:, :, :, 0])
    return float(np.sum(np.where(fluid, u - g, 0.0)) / fluid.size)


def run_to_steady(step, fluid, g, tol=1e-6, chunk=200, max_steps=200000):
    last, steps = None, 0
    while steps < max_steps:
        step.run(chunk)
        steps += chunk
        U = mean_velocity(step, fluid, g)
        if last is not None and abs(U - last) < tol * abs(U) * 1.0:
            return U, steps
        last = U
    return U, steps


# sphere centres of the unit cell (fractions of the cell edge)
CENTRES = {"sc": [(0.5, 0.5, 0.5)],
           "fcc": [(0.0, 0.0, 0.0), (0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0)]}


def lattice(n, kind="sc", radius_over_cell=None, solid_fraction=None, omega=1 / 1.7):
    """k / L^2 of an SC or FCC lattice of separate (or touching) spheres on an N^3 cell:
    halfway bounce-back on the voxelised spheres (a voxel is solid when its centre lies
    inside a sphere or one of its periodic images)."""
    from lbmpy.boundaries import NoSlip
    t0 = time.perf_counter()
    cen = np.array(CENTRES[kind]) * n
    if radius_over_cell is None:
        radius_over_cell = (3 * solid_fraction / (4 * math.pi * len(cen))) ** (1 / 3)
    a = radius_over_cell * n
    g = 1e-6
    step = make_step((n, n, n), (True, True, True), omega, g)

    def solid(x, y, z):
        inside = np.zeros(np.shape(x), bool)
        for c in cen:
            d2 = 0.0
            for xd, cd in ((x, c[0]), (y, c[1]), (z, c[2])):
                r = np.abs(xd - cd)
                r = np.minimum(r, n - r)                  # the nearest periodic image
                d2 = d2 + r * r
            inside |= d2 < a * a
        return inside
    step.boundary_handling.set_boundary(NoSlip(), mask_callback=solid)
    idx = np.arange(n) + 0.5
    X, Y, Z = np.meshgrid(idx, idx, idx, indexing="ij")
    fluid = ~solid(X, Y, Z)
    U, steps = run_to_steady(step, fluid, g)
    nu = (1 / omega - 0.5) / 3
    k = nu * U / g
    wall = time.perf_counter() - t0
    return {"peer": "lbmpy", "lattice": kind, "n": n, "steps": steps,
            "k_over_L2": k / n ** 2, "radius_over_cell": radius_over_cell,
            "voxel_solid_fraction": float(1 - fluid.mean()), "wall_s": wall,
            "cell_updates_per_s": n**3 * steps / wall}


def sc(n, c=0.125, omega=1 / 1.7):
    from lbmpy.boundaries import NoSlip
    t0 = time.perf_counter()
    a = (3 * c / (4 * math.pi)) ** (1 / 3) * n
    g = 1e-6
    step = make_step((n, n, n), (True, True, True), omega, g)

    def solid(x, y, z):
        return (x - n / 2) ** 2 + (y - n / 2) ** 2 + (z - n / 2) ** 2 < a * a
    step.boundary_handling.set_boundary(NoSlip(), mask_callback=solid)
    idx = np.arange(n) + 0.5
    X, Y, Z = np.meshgrid(idx, idx, idx, indexing="ij")
    fluid = ~solid(X, Y, Z)
    U, steps = run_to_steady(step, fluid, g)
    nu = (1 / omega - 0.5) / 3
    k = nu * U / g
    K = 4.292   # Zick & Homsy (1982) Table 2, SC, c = 0.125
    k_zh = 2 * a * a / (9 * c * K)
    return {"peer": "lbmpy", "case": "SC c=0.125", "n": n, "steps": steps,
            "k_over_d2": k / (2 * a) ** 2, "error": k / k_zh - 1,
            "voxel_solid_fraction": float(1 - fluid.mean()),
            "wall_s": time.perf_counter() - t0,
            "cell_updates_per_s": n**3 * steps / (time.perf_counter() - t0)}


def plates(h=16, omega=1 / 1.7):
    """Force-driven flow between bounce-back walls: U against g H^2 / (12 nu) (H = h cells)."""
    from lbmpy.boundaries import NoSlip
    g = 1e-6
    step = make_step((4, h + 2, 4), (True, False, True), omega, g)
    step.boundary_handling.set_boundary(NoSlip(), mask_callback=lambda x, y, z:
                                        (y < 1) | (y > h + 1))
    idx = np.arange(h + 2) + 0.5
    X, Y, Z = np.meshgrid(np.arange(4) + 0.5, idx, np.arange(4) + 0.5, indexing="ij")
    fluid = (Y > 1) & (Y < h + 1)
    U, steps = run_to_steady(step, fluid, g)
    nu = (1 / omega - 0.5) / 3
    U_mean_fluid = U * fluid.size / fluid.sum()
    return {"plates_error": U_mean_fluid / (g * h * h / (12 * nu)) - 1, "steps": steps}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=48)
    ap.add_argument("--check-plates", action="store_true")
    ap.add_argument("--lattice", choices=sorted(CENTRES),
                    help="with --radius-over-cell or --solid-fraction: k / L^2 of that lattice")
    ap.add_argument("--radius-over-cell", type=float)
    ap.add_argument("--solid-fraction", type=float)
    a = ap.parse_args()
    if a.check_plates:
        print(json.dumps(plates()))
    if a.lattice:
        print(json.dumps(lattice(a.n, a.lattice, a.radius_over_cell, a.solid_fraction)))
    else:
        print(json.dumps(sc(a.n)))
