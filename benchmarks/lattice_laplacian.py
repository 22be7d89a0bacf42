"""Consistency of the Morris viscous operator on the particle lattice, against h/dx.

For u = y^2 (exact Laplacian 2) the SPH operator of Morris et al. (1997), eq. (8), on a square
(cubic) lattice of unit spacing gives 2 (1 + e); e depends on the kernel and h/dx but not on the
resolution, so it is a floor under every lattice flow. Rows of a sheared flow slide past each
other, so the script also reports e over all row offsets (2D). Writes benchmarks/results/
lattice_laplacian.json and prints a table; docs/choices.md uses it to choose h/dx.
"""
import json
from pathlib import Path

import numpy as np

from porosph.plugins import get_manager

ROOT = Path(__file__).resolve().parents[1]


def bias(spec, hdx, dim, eta=0.0):
    n = int(np.ceil(spec.support * hdx)) + 1
    ii = np.arange(-n, n + 1)
    G = np.meshgrid(*([ii] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in G)).ravel()
    y = G[1].ravel().astype(float)
    m = r > 0
    r, y = r[m], y[m]
    F = spec.sigma[dim] / hdx ** (dim + 1) * np.array([spec.dfdq(t) for t in r / hdx]) / r
    return -np.sum(F * y * y * r * r / (r * r + eta * hdx * hdx)) - 1.0


def sheared_range(spec, hdx):
    n = int(np.ceil(spec.support * hdx)) + 1
    js = np.arange(-n - 1, n + 2)
    lo = hi = 0.0
    for k in range(-n, n + 1):
        if k == 0:
            continue
        g = []
        for s in np.linspace(0, 1, 41)[:-1]:
            r = np.sqrt((js + s) ** 2 + k * k)
            F = spec.sigma[2] / hdx**3 * np.array([spec.dfdq(t) for t in r / hdx]) / r
            g.append(-np.sum(F) * k * k)
        lo += min(g)
        hi += max(g)
    return lo - 1.0, hi - 1.0


def main():
    pm = get_manager()
    rows = []
    print(f"{'kernel':<15s} {'h/dx':>5s} {'2D':>8s} {'3D':>8s} {'2D eta.01':>9s} {'2D sheared range':>20s}")
    for name in ("cubic_spline", "wendland_c2", "quintic_spline"):
        spec = pm.lookup("kernel", name)
        for hdx in (1.0, 1.2, 1.3, 1.5, 1.6, 1.8, 2.0):
            e2, e3, e2eta = bias(spec, hdx, 2), bias(spec, hdx, 3), bias(spec, hdx, 2, 0.01)
            lo, hi = sheared_range(spec, hdx)
            rows.append({"kernel": name, "h_over_dx": hdx, "bias_2d": e2, "bias_3d": e3,
                         "bias_2d_eta_0.01": e2eta, "sheared_2d_min": lo, "sheared_2d_max": hi})
            print(f"{name:<15s} {hdx:>5.2f} {100 * e2:>+7.2f}% {100 * e3:>+7.2f}% "
                  f"{100 * e2eta:>+8.2f}% [{100 * lo:+.2f}%, {100 * hi:+.2f}%]")
    out = Path(__file__).resolve().parent / "results" / "lattice_laplacian.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
