"""Compiled building blocks of the steady solver: a multi-vector algebraic multigrid V-cycle
and the Gram-Schmidt products of GMRES.

The V-cycle runs on a smoothed-aggregation hierarchy built by pyamg (Vanek, Mandel & Brezina
1996, Computing 56, 179): pyamg coarsens, and this module cycles. Each level's smoother is a
Jacobi-scaled Chebyshev polynomial (Saad 2003, Iterative Methods for Sparse Linear Systems,
2nd ed., Alg. 12.1; as a multigrid smoother, Adams, Brezina, Hu & Tuminaro 2003, J. Comput.
Phys. 188, 593), applied to the d velocity components at once: every pass reads the matrix
once for all of them, and its rows are split over the threads. A Gauss-Seidel sweep (pyamg's
default) is sequential and takes one vector at a time; measured on the SC lattice at 32^3
(viscous operator, 106 entries per row) the Chebyshev cycle for three vectors takes 44 ms on
2 threads where pyamg's three cycles take 122 ms, and as a preconditioner of conjugate
gradients to 1e-8 it needs 10 iterations where pyamg's needs 11.

Every reduction sums fixed chunks in a fixed order, so the results do not depend on the
thread count.
"""
from __future__ import annotations

import contextlib

import numpy as np
from numba import njit, prange

# The reductions' fixed partition: partial sums over this many chunks, added in order.
NCHUNK = 64
# Chebyshev smoothing interval [LOWER, UPPER] x the estimated largest eigenvalue of D^-1 A
# (with UPPER above 1 for the estimate's error), and the polynomial degree. On the SC lattice
# at 32^3, as PCG preconditioner to 1e-8: degree 2 with LOWER 0.3 took 12 iterations, with 0.1
# took 10; degree 3 took 10 and 9 at 1.4 times the cost.
LOWER, UPPER, DEGREE = 0.1, 1.1, 2


@contextlib.contextmanager
def seeded(seed: int = 0):
    """numpy's global random state fixed for the block and restored after it: pyamg's setup
    estimates spectral radii from np.random start vectors."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


# --------------------------------------------------------------------------------------------
# Sparse products on (n, k) blocks (CSR, rows split over threads)
# --------------------------------------------------------------------------------------------

@njit(cache=True, parallel=True)
def _product(indptr, indices, data, X, Y, B, alpha, beta):
    """Y = alpha A X + beta B, row by row (B may be Y; with beta = 0 it is not read). Each
    row's sum runs over its entries in order, the components in registers (for up to three
    of them: a row read once, not once per component, measured 2.5 times faster on the
    viscous operator of a 64^3 scan, 92 entries per row)."""
    n, k = Y.shape[0], Y.shape[1]
    for i in prange(n):
        lo, hi = indptr[i], indptr[i + 1]
        if k == 3:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for p in range(lo, hi):
                j = indices[p]
                a = data[p]
                s0 += a * X[j, 0]
                s1 += a * X[j, 1]
                s2 += a * X[j, 2]
            if beta == 0.0:
                Y[i, 0] = alpha * s0
                Y[i, 1] = alpha * s1
                Y[i, 2] = alpha * s2
            else:
                Y[i, 0] = alpha * s0 + beta * B[i, 0]
                Y[i, 1] = alpha * s1 + beta * B[i, 1]
                Y[i, 2] = alpha * s2 + beta * B[i, 2]
        elif k == 2:
            s0 = 0.0
            s1 = 0.0
            for p in range(lo, hi):
                j = indices[p]
                a = data[p]
                s0 += a * X[j, 0]
                s1 += a * X[j, 1]
            if beta == 0.0:
                Y[i, 0] = alpha * s0
                Y[i, 1] = alpha * s1
            else:
                Y[i, 0] = alpha * s0 + beta * B[i, 0]
                Y[i, 1] = alpha * s1 + beta * B[i, 1]
        else:
            for c in range(k):
                s = 0.0
                for p in range(lo, hi):
                    s += data[p] * X[indices[p], c]
                Y[i, c] = alpha * s if beta == 0.0 else alpha * s + beta * B[i, c]


@njit(cache=True, parallel=True)
def _scaled(dinv, r, theta, d):
    """r <- D^-1 r, d = r / theta."""
    n, k = r.shape[0], r.shape[1]
    for i in prange(n):
        for c in range(k):
            r[i, c] *= dinv[i]
            d[i, c] = r[i, c] / theta


@njit(cache=True, parallel=True)
def _chebyshev_update(x, d, r, t, dinv, last, c1, c2):
    """x += d; unless last: r -= D^-1 t, d = c1 d + c2 r."""
    n, k = x.shape[0], x.shape[1]
    for i in prange(n):
        for c in range(k):
            x[i, c] += d[i, c]
            if not last:
                r[i, c] -= dinv[i] * t[i, c]
                d[i, c] = c1 * d[i, c] + c2 * r[i, c]


def _chebyshev(apply, dinv, b, x, zero, degree, theta, delta, r, d, t):
    """x <- x + the Chebyshev correction of the given degree for A x = b, Jacobi scaled,
    for the eigenvalues of D^-1 A in [theta - delta, theta + delta] (Saad 2003, Alg. 12.1);
    ``apply(X, Y, B, alpha, beta)``: Y = alpha A X + beta B; ``zero``: x starts at 0 (no first
    product)."""
    if zero:
        x[...] = 0.0
        r[...] = b
    else:
        apply(x, r, b, -1.0, 1.0)
    _scaled(dinv, r, theta, d)
    sigma = theta / delta
    rho = 1.0 / sigma
    for it in range(degree):
        last = it == degree - 1
        if not last:
            apply(d, t, t, 1.0, 0.0)
        rho_next = 1.0 / (2.0 * sigma - rho)
        _chebyshev_update(x, d, r, t, dinv, last, rho_next * rho, 2.0 * rho_next / delta)
        rho = rho_next


@njit(cache=True)
def _dense(M, b, x):
    """x = M b for the coarsest level's (small) dense inverse."""
    n, k = b.shape[0], b.shape[1]
    for i in range(n):
        for c in range(k):
            s = 0.0
            for j in range(n):
                s += M[i, j] * b[j, c]
            x[i, c] = s


def _csr(M):
    M = M.tocsr()
    M.sort_indices()
    index = np.int32 if M.nnz < 2**31 else np.int64        # 4 bytes per entry saved
    return (M.indptr.astype(np.int64), M.indices.astype(index),
            np.ascontiguousarray(M.data, dtype=np.float64))


class _CSR:
    """A sparse matrix's arrays (_csr) and its product in the form the cycle calls."""

    def __init__(self, M):
        self.arrays = _csr(M)

    def product(self, X, Y, B, alpha, beta):
        _product(*self.arrays, X, Y, B, alpha, beta)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.arrays)


def _spectral_radius(apply, dinv, iterations=30):
    """The largest eigenvalue of D^-1 A (A symmetric positive semi-definite, ``apply`` its
    product) by power iteration from a fixed start vector; a few per cent low at most, hence
    UPPER. The products are the cycle's own, over the threads."""
    n = dinv.shape[0]
    x = np.linspace(1.0, 2.0, n).reshape(n, 1)
    y = np.empty((n, 1))
    lam = 0.0
    for _ in range(iterations):
        apply(x, y, y, 1.0, 0.0)
        y[:, 0] *= dinv
        ny = float(np.linalg.norm(y))
        lam = ny / float(np.linalg.norm(x))
        x = y / ny
    return lam


class VCycle:
    """One V-cycle of smoothed-aggregation AMG for A X = B with k right-hand sides at once
    (``cycle(B)``, B of shape (n, k)); a fixed linear map, as GMRES's right preconditioner
    needs. A: symmetric positive (semi-)definite, scipy sparse."""

    def __init__(self, A, k: int, max_coarse: int = 500, finest=None):
        """``finest``: an operator equal to A with a faster product (``product(X, Y, B,
        alpha, beta)``, porosph.solvers.lattice_operator), used on the finest level in place
        of A's sparse arrays, which the cycle then does not keep."""
        import pyamg
        with seeded(0):
            ml = pyamg.smoothed_aggregation_solver(A.tocsr(), symmetry="symmetric",
                                                   max_coarse=max_coarse)
        self.k = int(k)
        self.levels = []
        for i, lev in enumerate(ml.levels[:-1]):
            Al = lev.A.tocsr()
            dinv = 1.0 / Al.diagonal()
            op = finest if i == 0 and finest is not None else _CSR(Al)
            if op is finest and hasattr(op, "reserve"):
                op.reserve(self.k)           # its work grid counted in nbytes from the start
            lam = _spectral_radius(op.product, dinv)
            lo, hi = LOWER * lam, UPPER * lam
            n = Al.shape[0]
            self.levels.append({"A": op, "dinv": dinv, "P": _CSR(lev.P),
                                "R": _CSR(lev.P.T), "theta": (hi + lo) / 2,
                                "delta": (hi - lo) / 2,
                                # written before read (np.empty: huge pages, see _GMRES)
                                "b": np.empty((n, k)), "x": np.empty((n, k)),
                                "work": [np.empty((n, k)) for _ in range(3)]})
        coarse = ml.levels[-1].A.toarray()
        self.coarse_inverse = np.linalg.pinv(coarse)
        nc = coarse.shape[0]
        self.coarse_b, self.coarse_x = np.zeros((nc, k)), np.zeros((nc, k))
        self.sizes = [lev.A.shape[0] for lev in ml.levels]

    @property
    def nbytes(self) -> int:
        total = self.coarse_inverse.nbytes + self.coarse_b.nbytes + self.coarse_x.nbytes
        for L in self.levels:
            total += sum(L[m].nbytes for m in ("A", "P", "R")) + L["dinv"].nbytes
            total += L["b"].nbytes + L["x"].nbytes + sum(w.nbytes for w in L["work"])
        return total

    def _cycle(self, level, b, x):
        if level == len(self.levels):
            _dense(self.coarse_inverse, b, x)
            return
        L = self.levels[level]
        apply = L["A"].product
        r, t1, t2 = L["work"]
        _chebyshev(apply, L["dinv"], b, x, True, DEGREE, L["theta"], L["delta"], r, t1, t2)
        apply(x, r, b, -1.0, 1.0)                      # r = b - A x
        if level + 1 < len(self.levels):
            bc, xc = self.levels[level + 1]["b"], self.levels[level + 1]["x"]
        else:
            bc, xc = self.coarse_b, self.coarse_x
        L["R"].product(r, bc, bc, 1.0, 0.0)
        self._cycle(level + 1, bc, xc)
        L["P"].product(xc, x, x, 1.0, 1.0)
        _chebyshev(apply, L["dinv"], b, x, False, DEGREE, L["theta"], L["delta"], r, t1, t2)

    def __call__(self, B):
        B = np.ascontiguousarray(B, dtype=np.float64)
        if B.ndim != 2 or B.shape[1] != self.k:
            raise ValueError(f"VCycle built for {self.k} vectors; got shape {B.shape}")
        X = np.empty_like(B)
        self._cycle(0, B, X)
        return X


# --------------------------------------------------------------------------------------------
# GMRES's products with the basis (V holds the basis vectors as rows)
# --------------------------------------------------------------------------------------------

@njit(cache=True, parallel=True)
def basis_dots(V, m, w, h):
    """h[:m] = V[:m] w, summed over NCHUNK fixed chunks in order. Four basis vectors at a
    time: four independent sums (each in its own order, as one at a time would) keep the
    floating-point adder busy where one sum waits on its last addition."""
    n = w.shape[0]
    size = (n + NCHUNK - 1) // NCHUNK
    part = np.zeros((NCHUNK, m))
    for c in prange(NCHUNK):
        lo = c * size
        hi = min(n, lo + size)
        q = 0
        while q + 4 <= m:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for i in range(lo, hi):
                x = w[i]
                s0 += V[q, i] * x
                s1 += V[q + 1, i] * x
                s2 += V[q + 2, i] * x
                s3 += V[q + 3, i] * x
            part[c, q] = s0
            part[c, q + 1] = s1
            part[c, q + 2] = s2
            part[c, q + 3] = s3
            q += 4
        while q < m:
            s = 0.0
            for i in range(lo, hi):
                s += V[q, i] * w[i]
            part[c, q] = s
            q += 1
    for q in range(m):
        s = 0.0
        for c in range(NCHUNK):
            s += part[c, q]
        h[q] = s


@njit(cache=True, parallel=True)
def basis_combine(V, m, h, w, sign):
    """w += sign * h[:m] V[:m], the terms added to each entry in the order of q, four basis
    vectors per pass over w."""
    n = w.shape[0]
    size = (n + NCHUNK - 1) // NCHUNK
    for c in prange(NCHUNK):
        lo = c * size
        hi = min(n, lo + size)
        q = 0
        while q + 4 <= m:
            a0 = sign * h[q]
            a1 = sign * h[q + 1]
            a2 = sign * h[q + 2]
            a3 = sign * h[q + 3]
            for i in range(lo, hi):
                w[i] = (((w[i] + a0 * V[q, i]) + a1 * V[q + 1, i]) + a2 * V[q + 2, i]) \
                    + a3 * V[q + 3, i]
            q += 4
        while q < m:
            a = sign * h[q]
            for i in range(lo, hi):
                w[i] += a * V[q, i]
            q += 1


@njit(cache=True, parallel=True)
def norm2(w):
    """The Euclidean norm, summed over NCHUNK fixed chunks in order."""
    n = w.shape[0]
    size = (n + NCHUNK - 1) // NCHUNK
    part = np.zeros(NCHUNK)
    for c in prange(NCHUNK):
        s = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            s += w[i] * w[i]
        part[c] = s
    s = 0.0
    for c in range(NCHUNK):
        s += part[c]
    return np.sqrt(s)
