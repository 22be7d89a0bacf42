"""The spectrum of the linearised creeping equations on a small cell, from the whole Jacobian.

    python benchmarks/steady_modes.py [--resolution 12]

The SC lattice at porosity 0.784 (mirror walls, Wendland C2): every column of the Jacobian
J of the engine's rates (accelerations and density rates) at rest is probed with one rate
evaluation, in the steady solver's scaled unknowns (porosph.solvers.steady). Its singular
values, the share of the superficial velocity each band of singular vectors carries in the
exact (least-squares) solution of J x = -R(rest), and that solution's k, which the steady
solver and a long march are measured against. Prints a table and writes
benchmarks/results/steady_modes.json.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "steady_modes.json"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=12)
    args = ap.parse_args(argv)
    import porosph as pph
    from porosph.plan import scale_permeability
    from porosph.solvers.steady import SteadySolver
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc", "porosity": 0.784,
                                        "cell_size": 1e-3},
           "resolution": args.resolution,
           "fluid": {"body_force": [0.0, 0.0, 1.0], "reynolds": 0.01},
           "kernel": "wendland_c2", "boundary": "mirror"}
    sim = pph.Simulation.from_config(cfg)
    eng = sim.prepare()
    sol = SteadySolver(eng, sim.plan, sim.fluid, sim.scene.geometry,
                       scale_permeability(sim.scene.geometry))
    sol._scales()
    nf, D = eng.n_fluid, eng.dim
    rho0 = sim.fluid.density
    v0, r0 = np.zeros((nf, D)), np.full(nf, rho0)
    R0 = sol._pack(*sol._rates(v0, r0)).copy()
    n = R0.size
    J = np.zeros((n, n))
    eps = 1e-3
    for k in range(n):
        z = np.zeros(n)
        z[k] = eps
        dv, dr = sol._unpack(z)
        J[:, k] = (sol._pack(*sol._rates(v0 + dv, r0 + dr)) - R0) / eps
    U_, s, Vt = np.linalg.svd(J)
    coef = (U_.T @ -R0) / np.where(s > 1e-10 * s[0], s, np.inf)
    x = Vt.T @ coef
    dv, dr = sol._unpack(x)
    eng.S.v[:] = dv
    eng.S.rho[:] = r0 + dr
    mu, F = sim.fluid.dynamic_viscosity, sim.fluid.force_magnitude
    k_exact = mu / (rho0 * F) * eng.superficial_velocity()
    axis = int(np.flatnonzero(sim.fluid.force_direction)[0])
    share = np.array([coef[i] * Vt[i][:nf * D].reshape(nf, D)[:, axis].sum() for i in range(n)])
    share /= share.sum()
    bands = []
    edges = [0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, math.inf]
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (s / s[0] >= lo) & (s / s[0] < hi)
        if not m.any():
            continue
        pressure = float(np.mean([np.sum(Vt[i][nf * D:] ** 2) for i in np.nonzero(m)[0]]))
        bands.append({"sv_over_max_from": lo, "sv_over_max_to": hi, "modes": int(m.sum()),
                      "velocity_share": float(share[m].sum()),
                      "mean_density_energy": pressure})
        print(f"sv/max in [{lo:g}, {hi:g}): {int(m.sum()):5d} modes, share of U "
              f"{share[m].sum():+.2e}, density part of the mode {pressure:.3f}")
    print(f"unknowns {n}, k of the exact solution {k_exact:.7e} m^2")
    out = {"case": cfg, "unknowns": n, "n_fluid": nf, "singular_value_max": float(s[0]),
           "null_vectors": int((s < 1e-10 * s[0]).sum()), "k_exact": k_exact, "bands": bands}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    tmp = DATA.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    tmp.replace(DATA)
    print(f"wrote {DATA}")


if __name__ == "__main__":
    main()
