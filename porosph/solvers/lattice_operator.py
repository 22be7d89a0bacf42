"""Matrix-free products with the steady solver's assembled lattice operators.

Every fixed particle sits on a site of the box lattice, and the preconditioner's finest-level
operators couple each fluid particle to the fluid particles at a fixed set of integer offsets
with one coefficient per offset: the viscous operator (Morris et al. 1997, eq. 8, at rest,
porosph.solvers.steady.viscous_operator) and the 2d-point site Laplacian of the Darcy part.
Only the diagonal varies from particle to particle (the walls' share of the viscous damping
rate, the number of fluid neighbours). Such an operator is a stencil on the lattice,

    (A X)_i = d_i X_i + sum_o c_o X_{j(i, o)},     j(i, o) the fluid particle at site(i) + o,

and its product needs neither the column indices nor the values of a sparse matrix: the
fluid values are placed on a zero-padded grid whose fastest axis is the particles' own
(periodic images copied into the padding), and each run of particles that are consecutive
in memory and on the grid takes, offset by offset, a contiguous slice of that grid. The inner
loop is a contiguous multiply-add, which the compiler turns into SIMD instructions, where the
sparse product gathers through an index per entry (timings: docs/benchmarks/
lattice_operator.md, made by benchmarks/lattice_operator.py).

Each particle's sum runs over the diagonal and then the offsets in their order, so the
result does not depend on the thread count. The grid holds prod(padded lattice) x k values,
against 12 bytes per entry of the sparse matrix it replaces.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


class LatticeOperator:
    """Y = alpha A X + beta B for the stencil operator A of the fixed lattice (see the
    module's docstring). ``ST``: the engine's Stencil (its fluid sites, the widened site map
    with the periodic images, its shape and widths); ``offsets``: (n_o, 3) integer offsets
    within the map's widths; ``coefficients``: c_o; ``diagonal``: d_i per fluid particle."""

    def __init__(self, ST, offsets, coefficients, diagonal):
        pn = [int(v) for v in ST.pn]
        pw = [int(v) for v in ST.pw]
        off = np.asarray(offsets, np.int64).reshape(-1, 3)
        if off.size and np.any(np.abs(off) > np.asarray(pw)[None, :]):
            raise ValueError(f"lattice offsets reach {np.abs(off).max(axis=0).tolist()} sites; "
                             f"the site map is widened by {pw}")
        # the grid: axis 2 fastest (the particles' own order on the lattice)
        self.n_grid = pn[0] * pn[1] * pn[2]
        f = ST.fsite.astype(np.int64)
        g = ((f[:, 0] + pw[0]) * pn[1] + (f[:, 1] + pw[1])) * pn[2] + (f[:, 2] + pw[2])
        # the widened map (axis 0 fastest) read in the grid's order: each entry's particle,
        # negative where solid or closed
        src = ST.pad.reshape(pn[2], pn[1], pn[0]).transpose(2, 1, 0).ravel()
        image = np.nonzero(src >= 0)[0]
        image = image[g[src[image]] != image]
        self.halo, self.halo_src = image.astype(np.int64), src[image].astype(np.int64)
        nf = g.size
        brk = np.nonzero(np.diff(g) != 1)[0] + 1
        self.run_i0 = np.concatenate([[0], brk]).astype(np.int64) if nf else np.zeros(0, np.int64)
        self.run_len = np.diff(np.concatenate([self.run_i0, [nf]])).astype(np.int64)
        self.run_g0 = g[self.run_i0] if nf else np.zeros(0, np.int64)
        self.shift = ((off[:, 0] * pn[1] + off[:, 1]) * pn[2] + off[:, 2]).astype(np.int64)
        self.coefficients = np.ascontiguousarray(coefficients, dtype=np.float64)
        self.diagonal = np.ascontiguousarray(diagonal, dtype=np.float64)
        self._grids = {}

    def reserve(self, k):
        """Allocate the grid for k vectors now (so that ``nbytes`` counts it)."""
        self._grid(k)

    def _grid(self, k):
        if k not in self._grids:
            self._grids[k] = np.zeros(self.n_grid * k)     # non-fluid entries stay zero
        return self._grids[k]

    def product(self, X, Y, B, alpha, beta):
        """Y = alpha A X + beta B (X, Y, B of shape (n, k), C-contiguous; B may be Y; with
        beta = 0 it is not read)."""
        k = X.shape[1]
        G = self._grid(k)
        _fill(self.run_i0, self.run_g0, self.run_len, self.halo, self.halo_src,
              X.reshape(-1), G, k)
        _apply(self.run_i0, self.run_g0, self.run_len, self.shift, self.coefficients,
               self.diagonal, G, X.reshape(-1), Y.reshape(-1), B.reshape(-1), alpha, beta, k)

    def __matmul__(self, X):
        X = np.ascontiguousarray(X, dtype=np.float64)
        one = X.ndim == 1
        X2 = X.reshape(X.shape[0], -1)
        Y = np.empty_like(X2)
        self.product(X2, Y, Y, 1.0, 0.0)
        return Y.ravel() if one else Y

    @property
    def nbytes(self) -> int:
        return (sum(a.nbytes for a in (self.run_i0, self.run_len, self.run_g0, self.shift,
                                       self.coefficients, self.diagonal, self.halo,
                                       self.halo_src))
                + sum(G.nbytes for G in self._grids.values()))


@njit(cache=True, parallel=True)
def _fill(run_i0, run_g0, run_len, halo, halo_src, X, G, k):
    """The fluid values onto the grid: each run's contiguous block, then the periodic
    images in the padding."""
    for r in prange(run_i0.shape[0]):
        a = run_i0[r] * k
        b = run_g0[r] * k
        n = run_len[r] * k
        G[b:b + n] = X[a:a + n]
    for h in prange(halo.shape[0]):
        a = halo_src[h] * k
        b = halo[h] * k
        for c in range(k):
            G[b + c] = X[a + c]


@njit(cache=True, parallel=True)
def _apply(run_i0, run_g0, run_len, shift, coef, diag, G, X, Y, B, alpha, beta, k):
    """Y = alpha (d X + sum_o c_o G[. + shift_o]) + beta B, run by run; each entry's sum in
    the order diagonal, offsets."""
    no = shift.shape[0]
    for r in prange(run_i0.shape[0]):
        i0 = run_i0[r]
        ln = run_len[r]
        n = ln * k
        a = i0 * k
        # slices, so that the inner loops index from 0 (no negative-index test per entry:
        # they vectorise)
        x = X[a:a + n]
        acc = np.empty(n)
        for t in range(ln):
            dt = diag[i0 + t]
            for c in range(k):
                acc[t * k + c] = dt * x[t * k + c]
        for o in range(no):
            b = (run_g0[r] + shift[o]) * k
            g = G[b:b + n]
            w = coef[o]
            for t in range(n):
                acc[t] += w * g[t]
        y = Y[a:a + n]
        if beta == 0.0:
            for t in range(n):
                y[t] = alpha * acc[t]
        else:
            bb = B[a:a + n]
            for t in range(n):
                y[t] = alpha * acc[t] + beta * bb[t]
