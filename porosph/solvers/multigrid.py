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
def _spmm(indptr, indices, data, X, Y, add):
    """Y = A X, or Y += A X."""
    n, k = Y.shape[0], X.shape[1]
    for i in prange(n):
        if not add:
            for c in range(k):
                Y[i, c] = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            a = data[p]
            for c in range(k):
                Y[i, c] += a * X[j, c]


@njit(cache=True, parallel=True)
def _residual(indptr, indices, data, b, x, r):
    """r = b - A x."""
    n, k = b.shape[0], b.shape[1]
    for i in prange(n):
        for c in range(k):
            s = b[i, c]
            for p in range(indptr[i], indptr[i + 1]):
                s -= data[p] * x[indices[p], c]
            r[i, c] = s


@njit(cache=True, parallel=True)
def _chebyshev(indptr, indices, data, dinv, b, x, zero, degree, theta, delta, r, d, t):
    """x <- x + the Chebyshev correction of the given degree for A x = b, Jacobi scaled,
    for the eigenvalues of D^-1 A in [theta - delta, theta + delta] (Saad 2003, Alg. 12.1);
    ``zero``: x starts at 0 (no first product)."""
    n, k = b.shape[0], b.shape[1]
    if zero:
        for i in prange(n):
            for c in range(k):
                x[i, c] = 0.0
                r[i, c] = dinv[i] * b[i, c]
    else:
        for i in prange(n):
            for c in range(k):
                s = b[i, c]
                for p in range(indptr[i], indptr[i + 1]):
                    s -= data[p] * x[indices[p], c]
                r[i, c] = dinv[i] * s
    sigma = theta / delta
    rho = 1.0 / sigma
    for i in prange(n):
        for c in range(k):
            d[i, c] = r[i, c] / theta
    for it in range(degree):
        for i in prange(n):
            for c in range(k):
                x[i, c] += d[i, c]
        if it == degree - 1:
            break
        for i in prange(n):
            for c in range(k):
                s = 0.0
                for p in range(indptr[i], indptr[i + 1]):
                    s += data[p] * d[indices[p], c]
                t[i, c] = s
        rho_next = 1.0 / (2.0 * sigma - rho)
        for i in prange(n):
            for c in range(k):
                r[i, c] -= dinv[i] * t[i, c]
                d[i, c] = rho_next * rho * d[i, c] + 2.0 * rho_next / delta * r[i, c]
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


def _spectral_radius(A, dinv, iterations=30):
    """The largest eigenvalue of D^-1 A (A symmetric positive semi-definite) by power
    iteration from a fixed start vector; a few per cent low at most, hence UPPER."""
    x = np.linspace(1.0, 2.0, A.shape[0])
    lam = 0.0
    for _ in range(iterations):
        y = dinv * (A @ x)
        lam = float(np.linalg.norm(y) / np.linalg.norm(x))
        x = y / np.linalg.norm(y)
    return lam


class VCycle:
    """One V-cycle of smoothed-aggregation AMG for A X = B with k right-hand sides at once
    (``cycle(B)``, B of shape (n, k)); a fixed linear map, as GMRES's right preconditioner
    needs. A: symmetric positive (semi-)definite, scipy sparse."""

    def __init__(self, A, k: int, max_coarse: int = 500):
        import pyamg
        with seeded(0):
            ml = pyamg.smoothed_aggregation_solver(A.tocsr(), symmetry="symmetric",
                                                   max_coarse=max_coarse)
        self.k = int(k)
        self.levels = []
        for lev in ml.levels[:-1]:
            Al = lev.A.tocsr()
            dinv = 1.0 / Al.diagonal()
            lam = _spectral_radius(Al, dinv)
            lo, hi = LOWER * lam, UPPER * lam
            n = Al.shape[0]
            self.levels.append({"A": _csr(Al), "dinv": dinv, "P": _csr(lev.P),
                                "R": _csr(lev.P.T), "theta": (hi + lo) / 2,
                                "delta": (hi - lo) / 2,
                                "b": np.zeros((n, k)), "x": np.zeros((n, k)),
                                "work": [np.zeros((n, k)) for _ in range(3)]})
        coarse = ml.levels[-1].A.toarray()
        self.coarse_inverse = np.linalg.pinv(coarse)
        nc = coarse.shape[0]
        self.coarse_b, self.coarse_x = np.zeros((nc, k)), np.zeros((nc, k))
        self.sizes = [lev.A.shape[0] for lev in ml.levels]

    @property
    def nbytes(self) -> int:
        total = self.coarse_inverse.nbytes + self.coarse_b.nbytes + self.coarse_x.nbytes
        for L in self.levels:
            total += sum(a.nbytes for m in ("A", "P", "R") for a in L[m]) + L["dinv"].nbytes
            total += L["b"].nbytes + L["x"].nbytes + sum(w.nbytes for w in L["work"])
        return total

    def _cycle(self, level, b, x):
        if level == len(self.levels):
            _dense(self.coarse_inverse, b, x)
            return
        L = self.levels[level]
        A = L["A"]
        r, t1, t2 = L["work"]
        _chebyshev(*A, L["dinv"], b, x, True, DEGREE, L["theta"], L["delta"], r, t1, t2)
        _residual(*A, b, x, r)
        if level + 1 < len(self.levels):
            bc, xc = self.levels[level + 1]["b"], self.levels[level + 1]["x"]
        else:
            bc, xc = self.coarse_b, self.coarse_x
        _spmm(*L["R"], r, bc, False)
        self._cycle(level + 1, bc, xc)
        _spmm(*L["P"], xc, x, True)
        _chebyshev(*A, L["dinv"], b, x, False, DEGREE, L["theta"], L["delta"], r, t1, t2)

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
    """h[:m] = V[:m] w, summed over NCHUNK fixed chunks in order."""
    n = w.shape[0]
    size = (n + NCHUNK - 1) // NCHUNK
    part = np.zeros((NCHUNK, m))
    for c in prange(NCHUNK):
        lo = c * size
        hi = min(n, lo + size)
        for q in range(m):
            s = 0.0
            for i in range(lo, hi):
                s += V[q, i] * w[i]
            part[c, q] = s
    for q in range(m):
        s = 0.0
        for c in range(NCHUNK):
            s += part[c, q]
        h[q] = s


@njit(cache=True, parallel=True)
def basis_combine(V, m, h, w, sign):
    """w += sign * h[:m] V[:m]."""
    n = w.shape[0]
    size = (n + NCHUNK - 1) // NCHUNK
    for c in prange(NCHUNK):
        lo = c * size
        hi = min(n, lo + size)
        for q in range(m):
            a = sign * h[q]
            for i in range(lo, hi):
                w[i] += a * V[q, i]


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
