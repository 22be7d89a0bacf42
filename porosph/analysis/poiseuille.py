"""Plane Poiseuille flow driven by a body force F between plates at y = 0 and y = L, started
from rest: Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214, eq. (21):

    u(y, t) = F/(2 nu) y (L - y)
              - sum_{n>=0} 4 F L^2 / (nu pi^3 (2n+1)^3) sin((2n+1) pi y / L)
                           exp(-(2n+1)^2 pi^2 nu t / L^2)
"""
from __future__ import annotations

import numpy as np


def series_velocity(y, t, L, nu, F, terms: int | None = None):
    y = np.asarray(y, dtype=float)
    steady = F / (2.0 * nu) * y * (L - y)
    if t == np.inf:
        return steady
    # Terms decay as (2n+1)^-3 exp(-(2n+1)^2 pi^2 nu t / L^2); 200 terms give < 1e-7 u_max
    # at t = 0 and far better at t > 0.
    n = np.arange(terms or 200)[:, None]
    k = 2 * n + 1
    s = (4.0 * F * L**2 / (nu * np.pi**3 * k**3) * np.sin(k * np.pi * y.ravel()[None, :] / L)
         * np.exp(-(k**2) * np.pi**2 * nu * t / L**2)).sum(axis=0)
    return steady - s.reshape(y.shape)


def u_max(L, nu, F):
    return F * L**2 / (8.0 * nu)


def write_profile(path, geo, fluid, dx, res):
    """Velocity profile across the channel: mean fluid velocity along f per particle row,
    with the analytic series solution at the same time (plates)."""
    ax = geo.profile_axis
    y = res.x_fluid[:, ax]
    u = res.v_fluid @ fluid.force_direction
    rows = np.floor((y - 0.0) / dx).astype(int)
    lines = ["y,u_sph,u_series,n"]
    for r in np.unique(rows):
        sel = rows == r
        yc = (r + 0.5) * dx
        ue = series_velocity(yc, res.simulated_time, geo.gap, fluid.nu,
                             fluid.force_magnitude)
        lines.append(f"{yc:.8g},{u[sel].mean():.10g},{float(ue):.10g},{int(sel.sum())}")
    from porosph.io import atomic_write_text
    atomic_write_text(path, "\n".join(lines) + "\n")
