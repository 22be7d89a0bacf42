"""The mirror wall model's ghost velocities against the exact continuation of the flow.

For a lattice of separate spheres the Stokes solution of porosph.reference.periodic_stokes
(periodic Stokeslets inside each grain) can be evaluated inside the grains too, where it is
the analytic continuation of the flow: what a ghost-velocity wall model tries to give its solid
particles. :func:`wall_force_error` builds the mirror model's ghost operator exactly as a run
does (porosph.boundaries.mirror.ghost_matrix), applies it to the exact fluid velocities, and
compares with the exact continuation at every solid particle farther than 1.1 source radii
from the centre (the rest are too deep to matter).

The measure is the error of the viscous wall force. With the Morris operator the force of
solid particle j on the fluid is sum_i F_ij (u_i - u_j), F_ij = -W'(r_ij) / r_ij (Morris et
al. 1997, J. Comput. Phys. 136, 214, eq. 8, up to constant factors), so a ghost error e_j
changes the wall force by -C_j e_j, C_j = sum_i F_ij, against the wall force of the exact field
D = sum_ij F_ij (u_i - u_j,exact): eps = -sum_j C_j e_j / D. A negative eps is too little drag
(the permeability comes out high). It screens wall models without a flow run; it does not
predict the run's error (the SPH operator in the fluid and the flow's response are not in it).
benchmarks/ghost_error.py tabulates it.
"""
from __future__ import annotations

import numpy as np


def wall_force_error(sim, flow, oblique=True):
    """Wall-force error of the mirror ghosts of ``sim`` against the continuation of ``flow``.

    Parameters
    ----------
    sim : porosph.Simulation
        A sphere-lattice case with ``mirror`` walls (built, not run: the ghost operator is
        built from it).
    flow : porosph.reference.periodic_stokes.LatticeFlow
        The Stokes solution of the same lattice and porosity (its velocities are cached on
        it for the next call with the same particles).
    oblique : bool
        Whether the ghost operator may use the oblique continuation lines
        (porosph.boundaries.mirror.OBLIQUE_THETAS); False gives the operator without them.

    Returns
    -------
    eps : float
        The relative error of the wall force (negative: too little drag).
    by_kind : dict
        Each continuation kind's share of eps (porosph.boundaries.mirror.KIND_NAMES).
    counts : dict
        Solid particles of each kind.
    n_valid : int
        Solid particles compared (those farther than 1.1 source radii from the centre).
    """
    from scipy.spatial import cKDTree
    import porosph.boundaries.mirror as M
    saved = M.OBLIQUE_THETAS
    try:
        if not oblique:
            M.OBLIQUE_THETAS = ()
        G, xs, xf = M.ghost_matrix(sim)
        kind = sim.engine.ghost_kind.copy()
    finally:
        M.OBLIQUE_THETAS = saved
    geo = sim.scene.geometry
    L = geo.L
    c0 = geo.centres[0]
    key = (id(flow), xs.shape[0], xf.shape[0])
    if getattr(flow, "_cache_key", None) != key:
        uf = flow.velocity((xf[:, :3] - c0) / L)[:, 0]
        valid = flow.centre_distance((xs - c0) / L) > 1.1 * flow.source_radius
        us = np.full(len(xs), np.nan)
        us[valid] = flow.velocity((xs[valid] - c0) / L)[:, 0]
        flow._cache_key, flow._cache = key, (uf, us, valid)
    uf, us, valid = flow._cache
    e = G @ uf - us
    # couplings F_ij = -f'(q) / q (the Morris pair factor up to constants)
    q = np.linspace(1e-6, sim.kernel.support, 4001)
    fq = -np.array([sim.kernel.dfdq(float(v)) for v in q]) / q
    ts = cKDTree(np.mod(xs, L), boxsize=L)
    tf = cKDTree(np.mod(xf[:, :3], L), boxsize=L)
    C = ts.sparse_distance_matrix(tf, sim.layout.support * (1 - 1e-12), output_type="coo_matrix")
    F = np.interp(C.data / sim.layout.h, q, fq)
    Cj = np.bincount(C.row, weights=F, minlength=len(xs))
    ok = valid[C.row]
    D = float(np.sum(F[ok] * (uf[C.col[ok]] - us[C.row[ok]])))
    m = valid & (Cj > 0)
    eps = float(-np.sum(Cj[m] * e[m]) / D)
    by_kind = {name: float(-np.sum(Cj[m & (kind == i)] * e[m & (kind == i)]) / D)
               for i, name in enumerate(M.KIND_NAMES)}
    counts = {name: int(np.sum(kind == i)) for i, name in enumerate(M.KIND_NAMES)}
    return eps, by_kind, counts, int(valid.sum())
