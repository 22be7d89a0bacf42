"""Static interpolation weights of the mirror-ghost wall model (boundary ``mirror``).

Every solid particle j at depth d_j below the wall (unit normal n_j into the fluid, wall point
x_w = x_j + d_j n_j) carries the flow continued through the wall: the fluid velocity is
sampled at x_w + a n_j and x_w + 2a n_j, and the quadratic through the no-slip wall and the
two samples, v(s) = alpha s + beta s^2, is evaluated at s = -d_j,

    v_j = -(2r + r^2) v(a) + (r + r^2) / 2 v(2a),   r = d_j / a,

exact for any quadratic wall profile. a = d_j, or d_j / 2 where the second sample would reach
past the middle of a narrow pore. Where the normal leaves no room for either (a contact
wedge between touching grains, a throat narrower than the kernel support) the same
continuation runs along a line through x_j tilted from the normal by 20, 40 or 60 degrees,
with d_j replaced by the distance to the line's wall crossing (exact for a quadratic field
vanishing on a plane wall). Where no line fits two samples, the odd image v_j = -(d_j / a)
v(a) along the normal or a tilted line, with a halved (down to d_j / 8) until the sample is
in the pore (the fixed ghost of Marrone et al. 2011, Comput. Methods Appl. Mech. Engrg. 200,
1526, sec. 4), else v_j = 0. The wall point and normal of a solid particle come from the
geometry's exact ``nearest_wall`` where it has one (inside fused grains the tabulated
distance's gradient can point at a wall point inside the neighbouring grain).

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
from numba import njit, prange
from scipy.spatial import cKDTree

# Condition number of the MLS moment matrix above which a lower order is used.
MLS_MAX_COND = 1e6
# Quadratic MLS (exact for quadratic fields): the linear one biases a sample near the wall by
# about beta rc^2 / 6 for a profile of curvature beta, which the continuation amplifies
# (measured, FCC porosity 0.55 at 24^3: k error -5.2% linear, +0.56% quadratic).
MLS_ORDER = 2
# Tilts of the oblique continuation lines from the normal, in degrees. Steeper lines were
# measured worse (FCC touching at 24^3; the wall drag error of the ghost velocities against
# the continuation of the Stokes solution into the grains, benchmarks/ghost_error.py, with
# a = d_t tried at every tilt before d_t / 2: -11% with 20/40/60 and 8 lines per ring,
# -13% with 10 to 50 degrees, -15% with 15 to 75 or 10 to 80, 12 per ring).
OBLIQUE_THETAS = (20.0, 40.0, 60.0)
# How each solid particle's ghost velocity is continued (mirror_weights' ``kind``).
NORMAL, OBLIQUE, ODD, OBLIQUE_ODD, ZERO = range(5)
KIND_NAMES = ("normal", "oblique", "odd image", "oblique odd image", "zero")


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


@njit(cache=True, parallel=True)
def _mls_weights(xm, xf, ptr, idx, box, per, h, qtab, ftab, dim, order, out):
    """Weights of MLS interpolation at the points xm: quadratic basis (order 2: 1, x, x x^T;
    exact for quadratic fields), else linear, else Shepard, whichever is first well posed.
    Each point's weights are its own (the points split over the threads)."""
    nq = dim + 1 + (dim * (dim + 1)) // 2
    for j in prange(xm.shape[0]):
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


def mirror_weights(mod, P, xf, kernel, h, rc, dim, lo, L, per, nearest=None):
    """CSR weights (g_ptr, g_idx, g_w) with v_j = sum_k g_w v_k for every solid particle of
    ``P.xs`` from the fluid at ``xf``, and per solid particle the damping bound
    1 + max_k |g_jk| (the viscous diagonal, docs/choices.md "Time step near curved walls"),
    and its continuation kind (NORMAL, OBLIQUE, ODD, OBLIQUE_ODD or ZERO).
    ``nearest``: the geometry's exact ``nearest_wall`` (signed distance and normal), where it
    has one; else the tabulated distance and its gradient (which inside fused grains can put
    the wall point inside the neighbouring grain)."""
    xs = P.xs
    ns = xs.shape[0]
    exact = nearest(xs) if nearest is not None and ns else None
    if exact is not None:
        d, nrm = exact
    else:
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
    # the line of the continuation: the normal through the wall point, or where the normal
    # leaves no room (contact wedges, throats) a line tilted from it (_oblique)
    tdir, dt, xc = nrm.copy(), depth.copy(), xw.copy()
    kind = np.where(quad, NORMAL, ZERO).astype(np.int8)
    if (~quad).any():
        sel = np.flatnonzero(~quad)
        got, ts, ds_, as_, lin_, tilt_ = _oblique(dist, xs[sel, :dim], nrm[sel], h,
                                           OBLIQUE_THETAS)
        g = sel[got]
        tdir[g], dt[g], a[g] = ts[got], ds_[got], as_[got]
        xc[g] = xs[g, :dim] + ds_[got, None] * ts[got]
        kind[g] = np.where(lin_[got], np.where(tilt_[got], OBLIQUE_ODD, ODD), OBLIQUE)
    # where no line fits two samples, the odd image along the normal,
    # v_j = -(d_j / a) v(a), with a halved until the sample is in the pore, else v_j = 0
    rest = kind == ZERO
    for _ in range(4):
        if not rest.any():
            break
        ok = rest & (dist(xw + a[:, None] * nrm) >= 0.5 * a)
        kind[ok] = ODD
        rest &= ~ok
        a = np.where(rest, 0.5 * a, a)
    quad = (kind == NORMAL) | (kind == OBLIQUE)
    ok = (kind == ODD) | (kind == OBLIQUE_ODD)
    r = np.where(a > 0.0, dt / np.where(a > 0.0, a, 1.0), 1.0)
    c1 = np.where(quad, -(2 * r + r * r), np.where(ok, -r, 0.0))
    c2 = np.where(quad, 0.5 * (r + r * r), 0.0)
    interp = _Interpolation(xf, kernel, h, rc, dim, lo, L, per)
    ptr, idx, w, bound = _ghost_operator(interp, xc, a, tdir, c1, c2, quad, ns)
    return ptr, idx, w, bound, kind


def _ghost_operator(interp, xc, a, tdir, c1, c2, quad, ns):
    """The CSR ghost operator v_j = c1_j v(x_c + a t) + c2_j v(x_c + 2a t) from the MLS
    weights of the samples, and the damping bound 1 + max_k |g_jk| per solid particle."""
    p1, i1, w1 = interp(xc + a[:, None] * tdir)
    # the second sample only where the quadratic uses it (elsewhere c2 = 0)
    p2q, i2, w2 = interp((xc + 2 * a[:, None] * tdir)[quad])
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


def _directions(nrm, theta, nphi):
    """Unit vectors at angle theta from each normal (rows): nphi of them about it in 3D, the
    two in the plane in 2D."""
    ct, st = np.cos(np.radians(theta)), np.sin(np.radians(theta))
    if nrm.shape[1] == 2:
        perp = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
        return [ct * nrm + st * perp, ct * nrm - st * perp]
    ref = np.where(np.abs(nrm[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    e1 = np.cross(nrm, ref)
    n1 = np.linalg.norm(e1, axis=1)
    e1 /= np.where(n1 > 0, n1, 1.0)[:, None]   # a zero normal (a ridge of a tabulated
    #                                             distance) gives zero directions: no line fits
    e2 = np.cross(nrm, e1)
    # the rings staggered by half a step, so that successive rings fill each other's gaps
    off = 0.5 * (round(theta / 20.0) % 2)
    return [ct * nrm + st * (np.cos(ph) * e1 + np.sin(ph) * e2)
            for ph in 2 * np.pi * (np.arange(nphi) + off) / nphi]


def _oblique(dist, xs, nrm, h, thetas=OBLIQUE_THETAS, nphi=8):
    """Lines for the solid particles whose normal leaves no room for the two samples (a
    contact wedge, a throat narrower than the support): the same continuation along a line
    through the particle tilted from the normal by theta, exact for a quadratic field that
    vanishes on a plane wall. The line's wall crossing, at distance d_t from the particle,
    is found by sphere tracing inside the grain; the samples, at a and 2a beyond it, must lie
    nearer to this wall than to any other (dist >= 0.9 s cos theta, s their distance from
    the crossing). Tried in order of theta, each with a = d_t then d_t / 2; where none fits,
    the odd image along the normal and then along the tilted lines (one sample, dist >= 0.5
    a cos theta, a = d_t, d_t / 2, d_t / 4). Returns (found, direction, d_t, a, odd, tilted)."""
    n = xs.shape[0]
    found = np.zeros(n, bool)
    odd = np.zeros(n, bool)
    tilted = np.zeros(n, bool)
    best_t = np.zeros(nrm.shape)
    best_d = np.zeros(n)
    best_a = np.zeros(n)
    tries = [(th, f) for th in thetas for f in (1, 2)]
    tries += [(th, -f) for f in (1, 2, 4) for th in (0.0,) + tuple(thetas)]
    for th, f in tries:
        ct = np.cos(np.radians(th))
        for t_all in (_directions(nrm, th, nphi) if th > 0 else [nrm]):
            live = np.flatnonzero(~found)
            if live.size == 0:
                return found, best_t, best_d, best_a, odd, tilted
            t = t_all[live]
            x0 = xs[live]
            d = np.zeros(live.size)
            inside = np.ones(live.size, bool)
            for _ in range(40):
                if not inside.any():
                    break
                ii = np.flatnonzero(inside)
                sd = dist(x0[ii] + d[ii, None] * t[ii])
                now = sd < 0
                d[ii[now]] += np.maximum(-sd[now], 0.02 * h)
                inside[ii[~now]] = False
            xc = x0 + d[:, None] * t
            a = d / abs(f)
            ok = ~inside & (d > 0)
            if f > 0:
                ok &= (dist(xc + a[:, None] * t) >= 0.9 * ct * a) & (
                    dist(xc + 2 * a[:, None] * t) >= 1.8 * ct * a)
            else:
                ok &= dist(xc + a[:, None] * t) >= 0.5 * ct * a
            g = live[ok]
            found[g] = True
            odd[g] = f < 0
            tilted[g] = th > 0
            best_t[g], best_d[g], best_a[g] = t[ok], d[ok], a[ok]
    return found, best_t, best_d, best_a, odd, tilted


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
        # every (point, fluid particle) pair within the support, as arrays (no Python list
        # per point), in the order of the point and then of the particle
        for a in range(self.dim):
            if self.per[a]:             # x % box can round up to box itself
                q[:, a] = np.where(q[:, a] >= self.box[a], q[:, a] - self.box[a], q[:, a])
        # a tree of the points needs them inside its box; a point beyond the closed axes'
        # margin has no fluid particle within reach
        inside = np.flatnonzero(np.all((q >= 0.0) & (q < self.box), axis=1))
        if inside.size:
            pairs = cKDTree(q[inside], boxsize=self.box).sparse_distance_matrix(
                self.tree, self.rc * (1 - 1e-12), output_type="ndarray")
            order = np.argsort(pairs["i"].astype(np.int64) * self.pts.shape[0] + pairs["j"],
                               kind="stable")
            rows = inside[pairs["i"][order]].astype(np.int64)
            idx = pairs["j"][order].astype(np.int64)
        else:
            rows = idx = np.zeros(0, np.int64)
        ptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=ptr[1:])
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


def static_data(engine, scene):
    """The mirror model's static data of a prepared engine: the ghost weights of every solid
    particle from the fluid on its lattice, the damping bound per solid particle (as the
    solid depth ``ds``), and the count of each continuation in ``engine.wall_model``."""
    P = engine.P
    ptr, idx, w, bound, kind = mirror_weights(
        engine.module, P, engine.S.x, engine.kernel, engine.h, engine.support, engine.dim,
        P.lo, P.L, engine.periodic, nearest=scene.geometry.nearest_wall)
    engine.ghost_kind = kind
    engine.wall_model = {"ghost_continuation": {
        name: int(np.sum(kind == i)) for i, name in enumerate(KIND_NAMES)}}
    return P._replace(g_ptr=ptr, g_idx=idx if idx.size else P.g_idx,
                      g_w=w if w.size else P.g_w, ds=bound)


def instability_hint(engine, particles) -> str:
    """For an unstable run with mirror walls where some solid particles have no room for the
    quadratic continuation: how under-resolved the pores are (the model is known to go
    unstable near pore closure, docs/choices.md "Wall model on curved walls"), and what ran
    there; "" where every ghost has its continuation."""
    kind = engine.ghost_kind
    if kind is None or not kind.size:
        return ""
    share = float(np.mean((kind != NORMAL) & (kind != OBLIQUE)))
    if share == 0.0:                     # every ghost has its continuation: nothing to add
        return ""
    mean_d = float(np.mean(particles.wall_distance_fluid)) / engine.dx
    return (f" Mirror walls: the fluid's mean wall distance is {mean_d:.2f} dx and "
            f"{100 * share:.0f}% of the solid particles have no room for the quadratic "
            f"continuation (odd images or zero); near pore closure the model can go "
            f"unstable at any time step: use a finer resolution, or boundary: morris "
            f"with time_step.split_step: on.")


def ghost_matrix(sim):
    """The mirror model's ghost operator of a Simulation, for analysis and tests: returns
    (G, x_solid, x_fluid) with G a scipy.sparse CSR matrix (n_solid x n_fluid) such that the
    solid velocities are G @ v_fluid, built exactly as a run builds it."""
    from scipy.sparse import csr_matrix
    if sim.boundary.name != "mirror":
        raise ValueError(f"boundary {sim.boundary.name!r} has no ghost operator (use mirror)")
    eng = sim.prepare()
    P = eng.P
    ns = P.xs.shape[0]
    G = csr_matrix((P.g_w[:P.g_ptr[-1]], P.g_idx[:P.g_ptr[-1]], P.g_ptr), shape=(ns, eng.n_fluid))
    return G, P.xs, eng.S.x
