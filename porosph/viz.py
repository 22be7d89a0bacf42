"""Plots (matplotlib, optional dependency ``porosph[viz]``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SystemExit("porosph: plotting needs matplotlib: pip install 'porosph[viz]'") from None
    return plt


def plot_profile(out_dir) -> Path:
    """profile.png from DIR/profile.csv: SPH velocity across the channel against the series
    solution of Morris et al. (1997) at the same time."""
    plt = _plt()
    out = Path(out_dir)
    d = np.genfromtxt(out / "profile.csv", delimiter=",", names=True)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    umax = np.max(np.abs(d["u_series"]))
    ax.plot(d["u_series"] / umax, d["y"] * 1e3, "-", color="0.3", label="series solution")
    ax.plot(d["u_sph"] / umax, d["y"] * 1e3, "o", ms=3, label="SPH (row means)")
    ax.set_xlabel("u / u_max")
    ax.set_ylabel("y (mm)")
    ax.legend(frameon=False)
    ax2.plot(100 * (d["u_sph"] - d["u_series"]) / umax, d["y"] * 1e3, ".-")
    ax2.set_xlabel("(u_sph - u_series) / u_max (%)")
    ax2.axvline(0, color="0.7", lw=0.8)
    fig.tight_layout()
    path = out / "profile.png"
    from porosph.io import atomic_savefig
    try:
        atomic_savefig(fig, path, dpi=120)
    finally:
        plt.close(fig)
    return path
