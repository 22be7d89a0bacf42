"""Sub-voxel walls for segmented images: the signed distance at the voxel centres to a smooth
surface reconstructed from the segmentation, in place of the staircase of the voxels.

A segmented image says, for each voxel centre, on which side of the wall it lies, and nothing
of where between two centres of different phase the wall passes. The distance transforms'
answer (half-way between the two centres, as halfway bounce-back puts it) is off by a quarter
of a voxel (rms) on smooth shapes, and an SPH wall model built on it loses 3-13% of the
permeability of voxelised sphere lattices (docs/validation/ct.md). Here the wall is the level
set of the smoothed pore indicator instead:

1. f = G_sigma * chi, the pore indicator chi (1 in the pore, 0 in the solid) convolved with a
   periodic Gaussian of ``sigma`` voxels. Across a plane wall f is the normal distribution
   Phi(d / sigma) of the distance d, so sigma Phi^-1(f) is the exact distance to a plane; on a
   curved wall the 0.5 level set of f is displaced towards the centre of curvature by
   sigma^2 kappa / 2 (kappa = div n, the sum of the principal curvatures; the leading term of
   the heat-kernel expansion of a smoothed indicator, Merriman, Bence & Osher 1994, "Motion
   of multiple junctions: a level set approach", sec. 2). The level function
   phi = sigma Phi^-1(f) - sigma^2 kappa / 2 (voxels, positive in the pore) corrects both;
   kappa is the divergence of grad f / |grad f| by central differences.
   That term holds for one wall. Where walls crowd (throats, the creases between grains) the
   surface is then corrected so that it holds the image's pore volume at the scale of the
   Gaussian: the smoothed volume fractions of the voxels it cuts must give f
   (_volume_consistent).
2. The zero set of phi as triangles (marching cubes, Lorensen & Cline 1987, scikit-image),
   periodic through a wrapped margin.
3. At each voxel centre within ``band`` voxels of the staircase, the exact distance to the
   nearest of those triangles (closest point on a triangle: Ericson 2005, Real-Time Collision
   Detection, sec. 5.1.5), among the triangles with the nearest centroids. The sign is the
   voxel's own phase, so that particles keep their segmentation. The distance is capped by
   the distance to the nearest voxel centre of the other phase (the wall lies between them);
   where the smooth surface puts a voxel centre on the wrong side (a feature thinner than the
   smoothing), the magnitude is at most the half-way value; a centre keeps at least
   ``MIN_DEPTH`` from the wall. Farther than ``band`` from the
   wall the half-way distance stands (only the walls' neighbourhood is used).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

# Gaussian width (voxels) of the smoothed indicator. Measured against exact distances
# (docs/choices.md, "Walls on images"): a wider Gaussian leaves less of the staircase's aliasing
# on isolated smooth shapes (rms 0.10 voxel at 1.0, 0.07 at 1.5 on spheres of 10 voxels) but a
# larger bias where walls crowd (the pore side of a random pack of grains of 6 voxels, before
# the volume correction: +0.07 voxel at 1.0, +0.10 at 1.5, and k +3.7% against +5.1% from the
# run with the exact distance).
SIGMA = 1.0
# steps of the volume correction (_volume_consistent): measured on packs of grains of 4-6
# voxels, the pore-side bias goes from +0.07 to +0.04 voxel in 8 steps, 16 gain 0.005 more
ITERATIONS = 8
# nearest triangle centroids searched per voxel centre (triangles of marching cubes lie inside
# one voxel cube, so the nearest wall point's triangle is among the nearest few centroids)
CANDIDATES = 12
# voxel centres per batch of the nearest-triangle search
CHUNK = 1 << 18
# smallest distance (voxels) a voxel centre keeps from the wall, so that its sign is its phase
MIN_DEPTH = 1e-3


def smooth_signed_distance(solid: np.ndarray, halfway: np.ndarray, band: float,
                           sigma: float = SIGMA) -> np.ndarray:
    """Signed distance (voxels, positive in the pore) at the voxel centres of the periodic
    boolean volume ``solid`` to the smoothed surface; ``halfway`` is the distance transforms'
    half-way estimate (voxels), kept beyond ``band`` voxels of the wall."""
    from scipy import ndimage
    from scipy.spatial import cKDTree
    from skimage.measure import marching_cubes

    pore = (~solid).astype(np.float64)
    f = ndimage.gaussian_filter(pore, sigma, mode="wrap", truncate=4.0)
    del pore
    phi = _level_function(f, sigma)
    phi = _volume_consistent(phi, f, sigma, ITERATIONS)
    del f
    m = int(np.ceil(band)) + 2
    sd = halfway.copy()
    if np.all(phi > 0) or np.all(phi < 0):
        return sd                       # the smoothing removed every wall: half-way stands
    verts, faces, _, _ = marching_cubes(np.pad(phi, m, mode="wrap"), 0.0)
    # (triangles, corners, xyz) in voxel index coordinates (centre of voxel i at i)
    tri = np.ascontiguousarray(verts[faces] - m, dtype=np.float64)
    near = np.abs(halfway) <= band
    pts = np.argwhere(near).astype(np.float64)
    if len(pts) == 0 or len(tri) == 0:
        return sd
    k = min(CANDIDATES, len(tri))
    tree = cKDTree(tri.mean(axis=1))
    dist = np.empty(len(pts))
    for a in range(0, len(pts), CHUNK):          # the candidates' memory stays bounded
        _, cand = tree.query(pts[a:a + CHUNK], k=k)
        cand = np.ascontiguousarray(np.asarray(cand, dtype=np.int64).reshape(-1, k))
        dist[a:a + CHUNK] = _nearest_triangle_distance(pts[a:a + CHUNK], tri, cand)
    s = np.where(solid[near], -1.0, 1.0)
    other = np.abs(halfway[near]) + 0.5      # distance to the nearest centre of the other phase
    agree = np.sign(phi[near]) == s
    mag = np.minimum(dist, np.where(agree, other, other - 0.5))
    # a centre on the wall keeps its phase: a solid particle never reads a distance >= 0
    mag = np.maximum(mag, MIN_DEPTH)
    sd[near] = s * mag
    return sd


def _volume_consistent(phi, f, sigma, iterations):
    """Correct the level function ``phi`` (in place) so that the surface it draws holds, at
    the scale of the Gaussian, the pore volume the image holds. The volume fractions of the
    voxels that surface cuts, H = clip(phi + 1/2, 0, 1) (exact for a wall normal to an axis,
    and for any plane wall in the mean over its position inside a voxel), smoothed by the same
    Gaussian, must give the smoothed image ``f``: each step moves phi by the distance between
    the two smoothed walls where both are plane, sigma (Phi^-1(f) - Phi^-1(G * H)), itself
    smoothed by the Gaussian (a correction at the scale of the Gaussian, not of the voxels'
    aliasing). The heat-kernel term of _level_function holds for one wall; where walls crowd
    (throats, the creases between grains) it misplaces the surface by up to a tenth of a voxel,
    and these steps remove most of that (docs/choices.md, "Walls on images")."""
    from scipy import ndimage
    from scipy.special import ndtri
    far = 1e-6
    cut = (f > 1e-3) & (f < 1.0 - 1e-3)        # within about three sigma of a wall
    target = sigma * ndtri(np.clip(f, far, 1.0 - far))
    for _ in range(iterations):
        g = ndimage.gaussian_filter(np.clip(phi + 0.5, 0.0, 1.0), sigma, mode="wrap",
                                    truncate=4.0)
        np.clip(g, far, 1.0 - far, out=g)
        g = target - sigma * ndtri(g)
        g[~cut] = 0.0
        phi += ndimage.gaussian_filter(g, sigma, mode="wrap", truncate=4.0)
        del g
    return phi


def _level_function(f, sigma):
    """sigma Phi^-1(f) - sigma^2 kappa / 2 (voxels; Phi the standard normal distribution, the
    profile of a smoothed plane wall, so the first term is the exact distance to a plane);
    kappa by periodic central differences."""
    from scipy.special import ndtri
    g = [0.5 * (np.roll(f, -1, a) - np.roll(f, 1, a)) for a in range(3)]
    norm = np.sqrt(g[0] ** 2 + g[1] ** 2 + g[2] ** 2)
    kappa = np.zeros_like(f)
    for a in range(3):
        kappa += 0.5 * (np.roll(g[a] / np.maximum(norm, 1e-300), -1, a)
                        - np.roll(g[a] / np.maximum(norm, 1e-300), 1, a))
    del g, norm
    # |kappa| <= 1 / sigma: a level set of f is never sharper than the Gaussian itself, and
    # where |grad f| vanishes (deep in a phase) the normal, hence kappa, is noise
    np.clip(kappa, -1.0 / sigma, 1.0 / sigma, out=kappa)
    far = 1e-9                      # Phi^-1 within [-6, 6]: six sigma from any wall
    return sigma * ndtri(np.clip(f, far, 1.0 - far)) - 0.5 * sigma ** 2 * kappa


@njit(cache=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@njit(cache=True)
def _point_triangle(px, py, pz, t):
    """Squared distance from (px, py, pz) to the triangle t (rows: corners a, b, c), by the
    Voronoi regions of its corners, edges and face (Ericson 2005, sec. 5.1.5)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    d1 = _dot(abx, aby, abz, px - ax, py - ay, pz - az)
    d2 = _dot(acx, acy, acz, px - ax, py - ay, pz - az)
    d3 = _dot(abx, aby, abz, px - t[1, 0], py - t[1, 1], pz - t[1, 2])
    d4 = _dot(acx, acy, acz, px - t[1, 0], py - t[1, 1], pz - t[1, 2])
    d5 = _dot(abx, aby, abz, px - t[2, 0], py - t[2, 1], pz - t[2, 2])
    d6 = _dot(acx, acy, acz, px - t[2, 0], py - t[2, 1], pz - t[2, 2])
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    if d1 <= 0.0 and d2 <= 0.0:                       # corner a
        u, v = 0.0, 0.0
    elif d3 >= 0.0 and d4 <= d3:                      # corner b
        u, v = 1.0, 0.0
    elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:       # edge ab
        u, v = d1 / (d1 - d3), 0.0
    elif d6 >= 0.0 and d5 <= d6:                      # corner c
        u, v = 0.0, 1.0
    elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:       # edge ac
        u, v = 0.0, d2 / (d2 - d6)
    elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:   # edge bc
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        u, v = 1.0 - w, w
    else:                                             # the face
        den = 1.0 / (va + vb + vc)
        u, v = vb * den, vc * den
    ex = px - (ax + u * abx + v * acx)
    ey = py - (ay + u * aby + v * acy)
    ez = pz - (az + u * abz + v * acz)
    return ex * ex + ey * ey + ez * ez


@njit(cache=True, parallel=True)
def _nearest_triangle_distance(pts, tri, cand):
    out = np.empty(pts.shape[0])
    for i in prange(pts.shape[0]):
        best = np.inf
        for j in range(cand.shape[1]):
            d = _point_triangle(pts[i, 0], pts[i, 1], pts[i, 2], tri[cand[i, j]])
            if d < best:
                best = d
        out[i] = np.sqrt(best)
    return out
