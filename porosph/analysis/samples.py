"""Synthetic voxel samples for validating the ``ct`` geometry source: voxelised sphere lattices
and periodic packs of overlapping spheres or ellipsoids, written as the images a scanner
would give (axes (z, y, x), 8-bit, solid 255 and pore 0), so that they go through the same
reader, segmentation and walls as a micro-CT scan.

Every sample is periodic: a voxel is solid when its centre lies inside a grain or one of the
grain's periodic images.
"""
from __future__ import annotations

import math

import numpy as np

SOLID, PORE = 255, 0


def lattice_voxels(lattice: str, n: int, porosity: float) -> np.ndarray:
    """One cell of an SC, BCC or FCC sphere lattice, ``n`` voxels per edge: the cell that
    ``geometry: {type: lattice}`` builds (same sphere centres, same radius for the porosity),
    so that at one voxel per particle both runs have the same particles and differ only in
    the wall (exact spheres against the voxels' staircase)."""
    from porosph.geometry.lattice import Lattice
    geo = Lattice(3, lattice, 1.0, porosity=porosity)
    c = (np.arange(n) + 0.5) / n
    Z, Y, X = np.meshgrid(c, c, c, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    solid = (geo.signed_distance(pts) < 0.0).reshape(n, n, n)
    return np.where(solid, SOLID, PORE).astype(np.uint8)


def pack_centres(n: int, porosity: float, semi_axes_voxels, seed: int = 0) -> np.ndarray:
    """The grain centres of :func:`sphere_pack` (voxels, physical x, y, z)."""
    volume = 4.0 / 3.0 * math.pi * float(np.prod(semi_axes_voxels))
    count = max(1, int(round(-math.log(porosity) * n ** 3 / volume)))
    return np.random.default_rng(seed).random((count, 3)) * n


def pack_signed_distance(n: int, porosity: float, radius: float, seed: int = 0) -> np.ndarray:
    """The signed distance (voxels, positive in the pore) at the voxel centres of a pack of
    spheres (:func:`sphere_pack` with semi_axes 1), axes (x, y, z). In the pore it is exact:
    the distance to a union of balls is the least distance to one of them. In the solid it is
    the depth below the surface of the deepest ball containing the centre, a lower bound of the
    depth (exact away from the rims where balls overlap)."""
    from scipy.spatial import cKDTree
    c = pack_centres(n, porosity, np.full(3, float(radius)), seed)
    pts = np.indices((n, n, n)).reshape(3, -1).T + 0.5
    k = min(16, len(c))
    d, _ = cKDTree(c, boxsize=n).query(pts, k=k)
    d = np.asarray(d).reshape(len(pts), k) - radius
    out = np.where(d[:, 0] < 0, -np.max(np.where(d < 0, -d, 0.0), axis=1), d[:, 0])
    return out.reshape(n, n, n)


def sphere_pack(n: int, porosity: float, radius: float, seed: int = 0,
                semi_axes=(1.0, 1.0, 1.0)) -> np.ndarray:
    """A periodic Boolean model: grains with centres uniform in the cube of ``n`` voxels
    (``numpy.random.default_rng(seed)``), each an ellipsoid with semi-axes ``radius`` x
    ``semi_axes`` along physical (x, y, z), in voxels; the number of grains is the Poisson
    mean for the target porosity, N = -ln(porosity) n^3 / V (Serra 1982, Image Analysis and
    Mathematical Morphology, ch. XIII: the porosity of a Boolean model is exp(-rho V)), so the
    image's porosity is near ``porosity``, not equal to it. Returns the image, axes (z, y, x)."""
    if not 0.0 < porosity < 1.0:
        raise ValueError(f"porosity = {porosity}: must lie in (0, 1)")
    ax = np.asarray(semi_axes, float) * float(radius)
    if np.any(2 * (np.ceil(ax) + 1) + 1 > n):
        raise ValueError(f"grain semi-axes {ax.tolist()} voxels: too large for a box of {n} "
                         "voxels (a grain must not wrap onto itself)")
    centres = pack_centres(n, porosity, ax, seed)
    solid = np.zeros((n, n, n), bool)            # (x, y, z) while drawing
    reach = np.ceil(ax).astype(int) + 1
    for c in centres:
        idx, d2 = [], 0.0
        for d in range(3):
            i = np.arange(int(np.floor(c[d])) - reach[d], int(np.floor(c[d])) + reach[d] + 1)
            idx.append(i % n)
            t = ((i + 0.5) - c[d]) / ax[d]
            d2 = d2 + (t * t).reshape([-1 if e == d else 1 for e in range(3)])
        solid[np.ix_(*idx)] |= d2 < 1.0
    return np.where(solid.transpose(2, 1, 0), SOLID, PORE).astype(np.uint8)


def scanned(image: np.ndarray, blur: float = 1.0, noise: float = 12.0, seed: int = 0):
    """A binary sample as a scanner would give it: the partial-volume blur of the point-spread
    function (a periodic Gaussian of ``blur`` voxels) and Gaussian noise of ``noise`` grey
    levels, 8-bit. Thresholding at 128 (or Otsu's threshold) recovers the grains up to about
    a voxel, and the threshold then matters as in a real scan."""
    from scipy import ndimage
    g = ndimage.gaussian_filter(image.astype(np.float64), blur, mode="wrap")
    g += np.random.default_rng(seed).normal(0.0, noise, image.shape)
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def write_tiff(path, image: np.ndarray, compress: bool = False) -> None:
    """A multi-page TIFF, one page per z slice (tifffile; zlib-compressed if asked)."""
    import tifffile
    tifffile.imwrite(str(path), np.ascontiguousarray(image), photometric="minisblack",
                     compression="zlib" if compress else None)


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog="python -m porosph.analysis.samples",
                                 description="Write a synthetic periodic sample as a TIFF stack.")
    ap.add_argument("kind", choices=("pack", "sc", "bcc", "fcc"))
    ap.add_argument("out", help="the .tif to write")
    ap.add_argument("--n", type=int, default=64, help="voxels per edge")
    ap.add_argument("--porosity", type=float, default=0.4)
    ap.add_argument("--radius", type=float, default=6.0, help="pack: grain radius, voxels")
    ap.add_argument("--semi-axes", type=float, nargs=3, default=(1.0, 1.0, 1.0))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--grey", action="store_true", help="blur and noise, as scanned")
    a = ap.parse_args(argv)
    img = (sphere_pack(a.n, a.porosity, a.radius, a.seed, tuple(a.semi_axes))
           if a.kind == "pack" else lattice_voxels(a.kind, a.n, a.porosity))
    if a.grey:
        img = scanned(img, seed=a.seed)
    write_tiff(a.out, img, compress=True)
    print(f"wrote {a.out}: {img.shape[::-1]} voxels (x, y, z), "
          f"{'grey' if a.grey else 'binary'}")


if __name__ == "__main__":
    main()
