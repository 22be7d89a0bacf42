"""Exact signed distance and wall normal of a union of equal balls (consolidated grains).

Outside every ball the nearest wall point is the radial projection onto the nearest sphere.
Inside the union the per-ball depth max_i (R - |x - c_i|) is only a lower bound: where balls
overlap, the projection onto a sphere can lie inside a neighbouring ball (the lens of two
fused grains), and the nearest wall point is then on the free part of another sphere or on
the neck, the circle where two spheres meet. The boundary of a union of balls consists of
sphere patches, circular arcs and vertices (Edelsbrunner 1995, Discrete Comput. Geom. 13,
415, sec. 2), and the distance from a point to a sphere or a circle has a single local
minimum, so the nearest boundary point is, unless it is a vertex, the nearest of

- the radial projections c_i + R u onto the spheres that lie on no other ball, and
- the nearest points of the neck circles (centre (c_i + c_j)/2, radius sqrt(R^2 - D^2/4) for
  equal radii) that lie in no third ball.

Where neither exists within reach (the nearest point is a vertex, or deeper than R) the lower
bound stands, as before.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


def periodic_images(centres, L, R):
    """Centres and their periodic images (cubic cell of edge L) that can reach the cell
    [0, L)^3 or its neighbourhood within 2R."""
    reach = int(math.ceil(2.0 * R / L)) + 1
    shifts = np.arange(-reach, reach + 1) * L
    out = []
    for c in np.asarray(centres, float) % L:
        for a in shifts:
            for b in shifts:
                for e in shifts:
                    q = c + (a, b, e)
                    # distance from q to the cell box
                    g = np.maximum(np.maximum(-q, q - L), 0.0)
                    if np.sqrt((g * g).sum()) < 3.0 * R:
                        out.append(q)
    return np.array(out)


@njit(cache=True)
def _inside_other(p, balls, loc, nl, R2, skip_a, skip_b):
    for t in range(nl):
        k = loc[t]
        if k == skip_a or k == skip_b:
            continue
        d0 = p[0] - balls[k, 0]
        d1 = p[1] - balls[k, 1]
        d2 = p[2] - balls[k, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 < R2 * (1.0 - 1e-12):
            return True
    return False


@njit(cache=True, parallel=True)
def union_nearest(pts, balls, R, L, out_d, out_n):
    """Signed distance (positive in the pore space) and unit normal into the pore space of
    the nearest wall point of the union of balls (centres ``balls``, all periodic images
    already listed) at every point of ``pts`` (wrapped into [0, L)^3)."""
    m = balls.shape[0]
    R2 = R * R
    for i in prange(pts.shape[0]):
        x = np.empty(3)
        for d in range(3):
            x[d] = pts[i, d] - L * math.floor(pts[i, d] / L)
        loc = np.empty(m, np.int64)
        nl = 0
        best_out = 1e300          # outside: distance to the nearest sphere
        kout = -1
        lb = -1e300               # inside: the per-ball depth (lower bound)
        klb = -1
        for k in range(m):
            r = math.sqrt((x[0] - balls[k, 0]) ** 2 + (x[1] - balls[k, 1]) ** 2
                          + (x[2] - balls[k, 2]) ** 2)
            if r < 2.0 * R:
                loc[nl] = k
                nl += 1
            if r - R < best_out:
                best_out = r - R
                kout = k
            if R - r > lb:
                lb = R - r
                klb = k
        p = np.empty(3)
        if best_out >= 0.0:
            # in the pore space: the radial projection onto the nearest sphere is exact
            r = best_out + R
            out_d[i] = best_out
            for d in range(3):
                out_n[i, d] = (x[d] - balls[kout, d]) / r if r > 0.0 else 0.0
            continue
        nb = np.zeros(3)
        best = _free_projection(x, balls, loc, nl, R, R2, p, nb)
        best = _free_neck_point(x, balls, loc, nl, R, R2, p, nb, best)
        if best < 1e300 and best > 0.0:
            out_d[i] = -best
            for d in range(3):
                out_n[i, d] = nb[d] / best
        else:
            # no free point within reach (a vertex, or deep in the grain): the lower bound
            r = R - lb
            out_d[i] = -lb
            for d in range(3):
                out_n[i, d] = (x[d] - balls[klb, d]) / r if r > 0.0 else 0.0


@njit(cache=True)
def _free_projection(x, balls, loc, nl, R, R2, p, nb):
    """The nearest radial projection of x onto a sphere that lies on no other ball: its
    distance (1e300 if none), and nb = that point - x."""
    best = 1e300
    # free radial projections
    for t in range(nl):
        k = loc[t]
        r = math.sqrt((x[0] - balls[k, 0]) ** 2 + (x[1] - balls[k, 1]) ** 2
                      + (x[2] - balls[k, 2]) ** 2)
        dist = abs(R - r)
        if dist >= best or r == 0.0:
            continue
        for d in range(3):
            p[d] = balls[k, d] + R * (x[d] - balls[k, d]) / r
        if not _inside_other(p, balls, loc, nl, R2, k, -1):
            best = dist
            for d in range(3):
                nb[d] = p[d] - x[d]
    return best


@njit(cache=True)
def _free_neck_point(x, balls, loc, nl, R, R2, p, nb, best):
    """The nearest point of a neck circle (where two spheres meet) that lies in no third
    ball, if nearer than ``best``: its distance, and nb = that point - x."""
    # free points of the neck circles
    for t in range(nl):
        ka = loc[t]
        ra = math.sqrt((x[0] - balls[ka, 0]) ** 2 + (x[1] - balls[ka, 1]) ** 2
                       + (x[2] - balls[ka, 2]) ** 2)
        if abs(R - ra) >= best:
            continue              # the circle lies on sphere a: no nearer than |R - ra|
        for u in range(t + 1, nl):
            kb = loc[u]
            e0 = balls[kb, 0] - balls[ka, 0]
            e1 = balls[kb, 1] - balls[ka, 1]
            e2 = balls[kb, 2] - balls[ka, 2]
            D = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            if D >= 2.0 * R or D == 0.0:
                continue
            e0 /= D
            e1 /= D
            e2 /= D
            rho = math.sqrt(R2 - 0.25 * D * D)
            w0 = x[0] - 0.5 * (balls[ka, 0] + balls[kb, 0])
            w1 = x[1] - 0.5 * (balls[ka, 1] + balls[kb, 1])
            w2 = x[2] - 0.5 * (balls[ka, 2] + balls[kb, 2])
            s = w0 * e0 + w1 * e1 + w2 * e2
            w0 -= s * e0
            w1 -= s * e1
            w2 -= s * e2
            wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if wn == 0.0:
                continue              # on the axis: every circle point is as near
            dist = math.sqrt(s * s + (wn - rho) ** 2)
            if dist >= best:
                continue
            p[0] = x[0] - s * e0 + (rho / wn - 1.0) * w0
            p[1] = x[1] - s * e1 + (rho / wn - 1.0) * w1
            p[2] = x[2] - s * e2 + (rho / wn - 1.0) * w2
            if not _inside_other(p, balls, loc, nl, R2, ka, kb):
                best = dist
                for d in range(3):
                    nb[d] = p[d] - x[d]
    return best
