"""The fluid neighbours of particles on the fixed lattice (creeping mode), as a compressed
list of (fluid index, stencil offset) pairs: those of every solid particle for the solid pass,
and those of the fluid particles for the steady solver's assembled operators.

The solid pass (extrapolated pressure, the adjoint's Q_s) needs only the fluid neighbours of
each solid particle. Walking the whole stencil for each of them visits every offset, and near
pore closure most of those sites are solid: at BCC porosity 0.05 on 24^3 the 5952 simulated
solid particles have 45k fluid neighbours among 672k stencil sites. The list is built once,
in stencil order (so the sums are the same, bit for bit, as the walk's), in two parallel passes
(count, then fill) with no temporary of size particles x offsets.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _widened(sites, pn, pw, i):
    """The entry of the particle at sites[i] in the widened site map."""
    return (sites[i, 0] + pw[0]) + pn[0] * ((sites[i, 1] + pw[1]) + pn[1] * (sites[i, 2] + pw[2]))


@njit(cache=True, parallel=True)
def lattice_pairs(pad, pn, pw, sites, poff):
    """(ptr, nbr, koff): the fluid neighbours of the particle at sites[i] are
    nbr[ptr[i]:ptr[i+1]] at the offsets koff[...] (offset order), read from the widened site
    map (porosph.engine.prepare.padded_sites: pad, its shape pn and widths pw, each offset's
    shift poff)."""
    ns = sites.shape[0]
    noff = poff.shape[0]
    cnt = np.zeros(ns + 1, np.int64)
    for i in prange(ns):
        g = _widened(sites, pn, pw, i)
        c = 0
        for kk in range(noff):
            if pad[g + poff[kk]] >= 0:
                c += 1
        cnt[i + 1] = c
    ptr = np.cumsum(cnt)
    nbr = np.empty(ptr[ns], np.int32)
    koff = np.empty(ptr[ns], np.int16)
    for i in prange(ns):
        g = _widened(sites, pn, pw, i)
        p = ptr[i]
        for kk in range(noff):
            j = pad[g + poff[kk]]
            if j >= 0:
                nbr[p] = j
                koff[p] = kk
                p += 1
    return ptr, nbr, koff
