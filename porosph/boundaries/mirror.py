"""Static interpolation weights of the mirror-ghost wall model (boundary ``mirror``).

Every solid particle j at depth d_j below the wall (unit normal n_j into the fluid, wall point
x_w = x_j + d_j n_j) carries the flow continued through the wall: the fluid velocity is
sampled at x_w + a n_j and x_w + 2a n_j, and the quadratic through the no-slip wall and the
two samples, v(s) = alpha s + beta s^2, is evaluated at s = -d_j,

    v_j = -(2r + r^2) v(a) + (r + r^2) / 2 v(2a),   r = d_j / a,

exact for any quadratic wall profile. a = d_j, or d_j / 2 where the second sample would reach
past the middle of a narrow pore; where neither fits, the odd image v_j = -(d_j / a) v(a)
with a halved (down to d_j / 8) until the sample is in the pore (the fixed ghost of Marrone
et al. 2011, Comput. Methods Appl. Mech. Engrg. 200, 1526, sec. 4), else v_j = 0.

The interpolation is moving least squares (Liu & Liu 2003, Smoothed Particle
Hydrodynamics, sec. 4.4; the corrected-kernel form of Bonet & Lok 1999): weights
w_k = W_k p_0^T M^-1 p_k with M = sum_k W_k p_k p_k^T and the quadratic basis
p_k = (1, y, y y^T) of y = (x_k - x')/h, exact for quadratic fields; where M is
ill-conditioned (few fluid neighbours, as in a narrow throat) the linear basis (1, y), then
the Shepard weights W_k / sum W. The particles are fixed (creeping and Eulerian modes), so the weights are
computed once per run; per step the engine forms v_j = sum_k g_jk v_k.
"""
from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

# Condition number of the MLS moment matrix above which a lower order is used.
MLS_MAX_COND = 1e6
# Quadratic MLS (exact for quadratic fields): the linear one biases a sample near the wall by
# about beta rc^2 / 6 for a profile of curvature beta, which the continuation amplifies
# (measured, FCC porosity 0.55 at 24^3: k error -5.2% linear, +0.56% quadratic).
MLS_ORDER = 2


@njit(cache=True)
def _solve_mls(P, W, nb):
    """MLS weights W_k p_0^T M^-1 p_k with the first nb basis functions, or None where the
    moment matrix is ill-conditioned (or the neighbours too few)."""
    n = P.shape[0]
    if n < nb + 1:
        return None
    M = np.zeros((nb, nb))
    for t in range(n):
        for p in range(nb):
            for q in range(nb):
                M[p, q] += W[t] * P[t, p] * P[t, q]
    if np.linalg.cond(M) > MLS_MAX_COND:
        return None
    e0 = np.zeros(nb)
    e0[0] = 1.0
    c = np.linalg.solve(M, e0)
    out = np.zeros(n)
    for t in range(n):
        s = 0.0
        for p in range(nb):
            s += c[p] * P[t, p]
        out[t] = W[t] * s
    return out


@njit(cache=True)
def _mls_weights(xm, xf, ptr, idx, box, per, h, qtab, ftab, dim, order, out):
    """Weights of MLS interpolation at the points xm: quadratic basis (order 2: 1, x, x x^T;
    exact for quadratic fields), else linear, else Shepard, whichever is first well posed."""
    nq = dim + 1 + (dim * (dim + 1)) // 2
    for j in range(xm.shape[0]):
        a, b = ptr[j], ptr[j + 1]
        n = b - a
        if n == 0:
            continue
        P = np.zeros((n, nq))
        W = np.zeros(n)
        for t in range(n):
            k = idx[a + t]
            rr = 0.0
            P[t, 0] = 1.0
            for d in range(dim):
                r = xf[k, d] - xm[j, d]
                if per[d]:
                    r -= box[d] * np.rint(r / box[d])
                P[t, d + 1] = r / h
                rr += r * r
            c = dim + 1
            for d in range(dim):
                for e in range(d, dim):
                    P[t, c] = P[t, d + 1] * P[t, e + 1]
                    c += 1
            W[t] = np.interp(np.sqrt(rr) / h, qtab, ftab)
        done = False
        for o in range(order, 0, -1):
            nb = dim + 1 if o == 1 else nq
            w = _solve_mls(P, W, nb)
            if w is not None:
                for t in range(n):
                    out[a + t] = w[t]
                done = True
                break
        if not done:
            ws = W.sum()
            for t in range(n):
                out[a + t] = W[t] / ws if ws > 0.0 else 0.0


def mirror_weights(mod, P, xf, kernel, h, rc, dim, lo, L, per):
    """CSR weights (g_ptr, g_idx, g_w) with v_j = sum_k g_w v_k for every solid particle of
    ``P.xs`` from the fluid at ``xf``, and per solid particle the damping bound
    1 + max_k |g_jk| (the viscous diagonal, docs/choices.md "Time step near curved walls")."""
    xs = P.xs
    ns = xs.shape[0]
    d = np.zeros(ns)
    nrm = np.zeros((ns, 3))
    mod.wall_distances_normals(xs, P, d, nrm)
    depth = np.maximum(-d, 0.0)
    nrm = nrm[:, :dim]
    xw = xs[:, :dim] + depth[:, None] * nrm          # the wall point nearest to j

    def dist(x):
        out = np.zeros(x.shape[0])
        mod.fluid_wall_distances(np.ascontiguousarray(x), P, out)
        return out
    # samples at a and 2a along the normal (a = d_j, or d_j / 2 where 2a would reach past the
    # middle of the pore): the quadratic through the no-slip wall and the two samples,
    # continued to -d_j, gives v_j = c1 v(a) + c2 v(2a) with r = d_j / a:
    # c1 = -(2r + r^2), c2 = (r + r^2) / 2 (exact for v = alpha s + beta s^2)
    a = depth.copy()
    quad = np.zeros(ns, bool)
    for _ in range(2):
        ok = (dist(xw + a[:, None] * nrm) >= 0.9 * a) & (dist(xw + 2 * a[:, None] * nrm)
                                                         >= 1.8 * a)
        quad |= ok
        a = np.where(quad, a, 0.5 * a)
    a = np.where(quad, a, depth)
    # elsewhere the odd image, v_j = -(d_j / a) v(a), with a halved until it is in the pore
    lin = ~quad
    ok = np.zeros(ns, bool)
    for _ in range(4):
        ok = dist(xw + a[:, None] * nrm) >= 0.5 * a
        if (ok | ~lin).all():
            break
        a = np.where(ok | ~lin, a, 0.5 * a)
    r = np.where(a > 0.0, depth / np.where(a > 0.0, a, 1.0), 1.0)
    c1 = np.where(quad, -(2 * r + r * r), np.where(ok, -r, 0.0))
    c2 = np.where(quad, 0.5 * (r + r * r), 0.0)
    interp = _Interpolation(xf, kernel, h, rc, dim, lo, L, per)
    p1, i1, w1 = interp(xw + a[:, None] * nrm)
    # the second sample only where the quadratic uses it (elsewhere c2 = 0)
    p2q, i2, w2 = interp((xw + 2 * a[:, None] * nrm)[quad])
    n2 = np.zeros(ns, np.int64)
    n2[quad] = np.diff(p2q)
    p2 = np.zeros(ns + 1, np.int64)
    np.cumsum(n2, out=p2[1:])
    n1 = np.diff(p1)
    w1 = w1 * np.repeat(c1, n1)
    w2 = w2 * np.repeat(c2, n2)
    counts = n1 + n2
    ptr = np.zeros(ns + 1, np.int64)
    np.cumsum(counts, out=ptr[1:])
    idx = np.zeros(int(ptr[-1]), np.int64)
    w = np.zeros(int(ptr[-1]))
    owner = np.repeat(np.arange(ns), n1)
    pos1 = ptr[:-1][owner] + (np.arange(i1.size) - p1[:-1][owner])
    idx[pos1], w[pos1] = i1, w1
    owner2 = np.repeat(np.arange(ns), n2)
    pos2 = ptr[:-1][owner2] + n1[owner2] + (np.arange(i2.size) - p2[:-1][owner2])
    idx[pos2], w[pos2] = i2, w2
    bound = np.ones(max(ns, 1))
    if idx.size:
        amax = np.zeros(ns)
        np.maximum.at(amax, np.repeat(np.arange(ns), counts), np.abs(w))
        bound[:ns] = 1.0 + amax
    return ptr, idx, w, bound


class _Interpolation:
    """CSR weights of MLS interpolation (quadratic where well posed) from the fluid at xf, at
    any points: the search tree and the kernel table are built once."""

    def __init__(self, xf, kernel, h, rc, dim, lo, L, per, order=MLS_ORDER):
        self.box, self.shift = _box(L, per, dim)
        self.lo, self.dim, self.h, self.rc, self.order = lo, dim, float(h), rc, order
        self.per = np.asarray(per[:dim], np.bool_)
        self.pts = xf[:, :dim] - lo[:dim] + self.shift
        for a in range(dim):
            if per[a]:
                self.pts[:, a] %= self.box[a]
        self.tree = cKDTree(self.pts, boxsize=self.box)
        # the kernel's f(q) tabulated (the weights need it to ~1e-8, not the engine's
        # exactness)
        self.qtab = np.linspace(0.0, kernel.support, 20001)
        self.ftab = np.array([kernel.f(float(v)) for v in self.qtab])

    def __call__(self, xm):
        n = xm.shape[0]
        q = xm - self.lo[:self.dim] + self.shift
        for a in range(self.dim):
            if self.per[a]:
                q[:, a] %= self.box[a]
        lists = self.tree.query_ball_point(q, r=self.rc * (1 - 1e-12)) if n else []
        counts = np.fromiter((len(x) for x in lists), np.int64, n)
        ptr = np.zeros(n + 1, np.int64)
        np.cumsum(counts, out=ptr[1:])
        idx = np.fromiter((k for x in lists for k in x), np.int64, int(ptr[-1]))
        w = np.zeros(idx.shape[0])
        _mls_weights(q, self.pts, ptr, idx, self.box, self.per, self.h, self.qtab, self.ftab,
                     self.dim, self.order, w)
        return ptr, idx, w


def _box(L, per, dim):
    """cKDTree box: the cell edge on periodic axes; on a closed axis a box three times the
    edge with the points shifted into its middle, so that nothing wraps across it."""
    box = np.array([L[a] if per[a] else 3.0 * L[a] for a in range(dim)], float)
    shift = np.array([0.0 if per[a] else L[a] for a in range(dim)], float)
    return box, shift


def ghost_matrix(sim):
    """The mirror model's ghost operator of a Simulation, for analysis and tests: returns
    (G, x_solid, x_fluid) with G a scipy.sparse CSR matrix (n_solid x n_fluid) such that the
    solid velocities are G @ v_fluid, built exactly as a run builds it."""
    from scipy.sparse import csr_matrix
    if sim.boundary.wall_distance != "mirror":
        raise ValueError(f"boundary {sim.boundary.name!r} has no ghost operator (use mirror)")
    sim._build_engine()
    S = sim._initial_state()
    sim._static_wall_data(S)
    P = sim.P
    ns = P.xs.shape[0]
    G = csr_matrix((P.g_w[:P.g_ptr[-1]], P.g_idx[:P.g_ptr[-1]], P.g_ptr), shape=(ns, sim.nf))
    return G, P.xs, S.x
