"""Voxel images (``geometry: {type: ct}``): micro-CT scans and other segmented volumes.

The reading boundary (porosph.io.images) gives the image with axes (z, y, x), as scikit-image
and tifffile index it; here the image axes (z, y, x) map to the physical axes z, y, x, so that
``fluid.body_force`` and every reported vector and tensor use physical x, y, z: voxel
``image[k, j, i]`` is the cube with corner ``(i, j, k) * voxel_size``. From the image:

1. ``crop`` ([[z0, z1], [y0, y1], [x0, x1]], half-open voxel index ranges per image axis);
2. segmentation: ``solid_labels`` (the label values that are solid), or ``threshold`` (a grey
   value, or ``otsu``: Otsu's threshold of the cropped image) with ``solid: above`` (grey >=
   threshold is solid; for Otsu's threshold t of scikit-image, grey > t) or ``below``;
3. ``mirror``: the sample reflected along the listed physical axes (or along the flow axis,
   ``flow``), so that it is periodic there without a jump at the faces; the other faces stay
   periodic;
4. connectivity: the pore space is labelled with face connectivity, periodic along every
   axis; pores that percolate along no axis (closed pockets) are made solid for the
   simulation and reported (``connected_porosity``); a sample whose pores do not percolate
   along the flow axis is refused;
5. the wall: the signed distance at the voxel centres, handed to the engine at voxel
   resolution (no finer grid). ``surface: smooth`` (the default): the distance to the level
   set of the Gaussian-smoothed segmentation, a sub-voxel surface (porosph.geometry.surface);
   ``surface: halfway``: Euclidean distance transforms (scipy.ndimage) of both phases, the
   wall half-way between a pore and a solid voxel centre (the voxels' staircase, where
   halfway bounce-back puts it). Either way the sign is the voxel's phase. Particles sit at
   spacing ``voxels_per_particle`` x voxel_size; a particle is fluid where the trilinear
   interpolation of that distance at its centre is >= 0 (at one voxel per particle: the
   voxel's own phase).
"""
from __future__ import annotations

import math

import numpy as np

from porosph.geometry import DistanceField, Domain, FlowScales, Geometry, GeometrySpec
from porosph.hookspec import hookimpl
from porosph.schema import LENGTH, ConfigError, Field, in_range

AXES = "xyz"


class NotPercolating(ConfigError):
    """The pore space does not percolate along the flow axis (no flow along it)."""


class CT(Geometry):
    name = "ct"
    image_resolution = True          # the image sets the resolution (config key not needed)

    def __init__(self, dim, path, voxel_size, threshold=None, solid="above", solid_labels=None,
                 crop=None, mirror=None, voxels_per_particle=1, reader=None, shape=None,
                 dtype=None, byte_order="little", header_bytes=0, surface="smooth",
                 flow_axis=None, src=None):
        super().__init__(dim)
        self.options = {"path": str(path), "voxel_size": float(voxel_size),
                        "threshold": threshold, "solid": solid, "solid_labels": solid_labels,
                        "crop": crop, "mirror": mirror,
                        "voxels_per_particle": int(voxels_per_particle), "reader": reader,
                        "shape": shape, "dtype": dtype, "byte_order": byte_order,
                        "header_bytes": header_bytes, "surface": surface}
        self.where = f"{src}: " if src else ""
        self.h = float(voxel_size)
        self.k = int(voxels_per_particle)
        from porosph.io.images import read_volume
        grey = read_volume(path, self.options, reader, src)
        grey = self._crop(grey, crop)
        self.mirrored = _mirror_axes(mirror, flow_axis, self.where)
        # refused here, before the segmentation, labels and distance transforms allocate
        from porosph.resources import require_image
        require_image(grey.size * 2 ** len(self.mirrored), self.k, path, self.where)
        solid = self._segment(grey, threshold, solid, solid_labels)
        self.grey_shape = grey.shape
        mask = np.ascontiguousarray(solid.transpose(2, 1, 0))        # (x, y, z)
        for a in self.mirrored:
            mask = np.concatenate([mask, np.flip(mask, axis=a)], axis=a)
        self._check_fits(mask.shape)
        if mask.all():
            raise ConfigError(f"{self.where}geometry: the segmented volume '{path}' is all "
                              "solid: no pore space (check threshold, solid and solid_labels)")
        if not mask.any():
            raise ConfigError(f"{self.where}geometry: the segmented volume '{path}' is all "
                              "pore: no solid (check threshold, solid and solid_labels)")
        self.porosity_total = 1.0 - float(mask.mean())
        self.percolates, isolated = percolation(~mask)
        if not any(self.percolates):
            raise ConfigError(f"{self.where}geometry: the pore space of '{path}' percolates "
                              "along no axis (closed pockets only): no flow is possible")
        if flow_axis is not None:
            self.check_flow_axis(flow_axis)
        self.isolated_voxels = int(isolated.sum())
        self.solid = mask | isolated
        self.connected_porosity = 1.0 - float(self.solid.mean())
        margin = 6 * self.k + 2
        sd = signed_distance_voxels(self.solid, 1.0, margin=margin)      # voxels
        if surface == "smooth":
            # the solid particles a wall model reads lie within a kernel support (3
            # spacings at most) of the wall: the smooth surface's distance there
            from porosph.geometry.surface import smooth_signed_distance
            sd = smooth_signed_distance(self.solid, sd, band=min(3 * self.k + 2, margin))
        sd *= self.h
        self.sd = sd

    @property
    def flow_dependent(self) -> bool:
        """Whether the volume depends on the force's axis (``mirror: flow``): then the
        directions of a tensor cannot share it."""
        return self.options["mirror"] == "flow"

    def check_flow_axis(self, axis: int):
        """Raise NotPercolating where the pore space does not percolate along ``axis``."""
        if not self.percolates[axis]:
            ok = [AXES[a] for a in range(3) if self.percolates[a]]
            raise NotPercolating(f"{self.where}geometry: the pore space of "
                                 f"'{self.options['path']}' does not percolate along the flow "
                                 f"axis {AXES[axis]} (fluid.body_force); it percolates along "
                                 f"{', '.join(ok)}")

    # --- configuration -----------------------------------------------------------------
    @classmethod
    def check_config(cls, cfg, src):
        where = f"{src}: " if src else ""
        g = cfg["geometry"]
        if cfg["dimension"] != 3:
            raise ConfigError(f"{where}dimension = {cfg['dimension']}: ct volumes are 3D")
        if (g["threshold"] is None) == (g["solid_labels"] is None):
            raise ConfigError(f"{where}geometry: give exactly one of threshold (a grey value "
                              "or otsu) and solid_labels (the label values that are solid)")
        t = g["threshold"]
        if isinstance(t, str) and t != "otsu":
            raise ConfigError(f"{where}geometry.threshold = {t!r}: a grey value or 'otsu'")
        if g["crop"] is not None:
            c = g["crop"]
            if len(c) != 3 or any(not isinstance(r, list) or len(r) != 2 for r in c) or any(
                    isinstance(v, bool) or not isinstance(v, int) for r in c for v in r):
                raise ConfigError(f"{where}geometry.crop = {c!r}: three [start, stop] voxel "
                                  "index ranges, [[z0, z1], [y0, y1], [x0, x1]]")

    @classmethod
    def from_config(cls, cfg, src=None):
        opts = {k: v for k, v in cfg["geometry"].items() if k != "type"}
        f = np.abs(np.asarray(cfg["fluid"]["body_force"], float))
        return cls(cfg["dimension"], **opts, flow_axis=int(np.argmax(f)), src=src)

    def describe(self):
        return {"type": self.name, **self.options}

    # --- the solid and the cell ---------------------------------------------------------
    @property
    def shape(self):
        """Voxels along physical x, y, z (after crop and mirroring)."""
        return self.solid.shape

    @property
    def resolution(self) -> int:
        return self.shape[0] // self.k

    @property
    def reference_length(self):
        return self.resolution * self.k * self.h

    def domain(self, dx, margin):
        lo, L = np.zeros(3), np.asarray(self.shape, float) * self.h
        return Domain(lo, L, np.ones(3, dtype=bool), lo, lo + L)

    def distance_field(self, domain, dx):
        return DistanceField(self.sd, np.full(3, 0.5 * self.h), np.full(3, self.h),
                             np.ones(3, dtype=bool))

    def signed_distance(self, points):
        return trilinear_periodic(self.sd, self.h, np.asarray(points, float))

    @property
    def porosity(self):
        return self.porosity_total

    def specific_surface(self) -> float:
        """Wetted area per unit volume (1/m) from the pore-solid voxel faces, times 2/3: the
        mean ratio of a voxelised surface's face area to the true area of a smooth, randomly
        oriented surface (Cauchy's projection formula)."""
        s = self.solid
        faces = sum(int(np.count_nonzero(s != np.roll(s, 1, axis=a))) for a in range(3))
        return (2.0 / 3.0) * faces * self.h**2 / (s.size * self.h**3)

    def permeability_estimate(self):
        """Kozeny-Carman from the porosity and the specific surface S: k = phi^3 / (5 S^2)
        (Carman 1937; Bear 1972, eq. 5.10.19 with the Kozeny constant 5)."""
        phi, S = self.connected_porosity, self.specific_surface()
        return phi**3 / (5.0 * S * S)

    def flow_scales(self):
        d = 6.0 * (1.0 - self.connected_porosity) / self.specific_surface()
        return FlowScales(d, "superficial", 3.0 / self.connected_porosity,
                          "Re = U d / nu (U superficial, d = 6 (1 - phi) / S, S the specific "
                          "surface of the voxels)")

    # --- reading ----------------------------------------------------------------------
    def _crop(self, grey, crop):
        if crop is None:
            return grey
        for ax, (r, n) in enumerate(zip(crop, grey.shape)):
            if not 0 <= r[0] < r[1] <= n:
                raise ConfigError(f"{self.where}geometry.crop[{ax}] = {r}: outside the "
                                  f"volume's {n} voxels along image axis {'zyx'[ax]} "
                                  f"(allowed 0 <= start < stop <= {n}; volume shape (z, y, x) "
                                  f"= {grey.shape})")
        return grey[crop[0][0]:crop[0][1], crop[1][0]:crop[1][1], crop[2][0]:crop[2][1]]

    def _segment(self, grey, threshold, side, labels):
        if labels is not None:
            present = set(np.unique(grey).tolist())
            missing = [v for v in labels if v not in present]
            if missing:
                raise ConfigError(f"{self.where}geometry.solid_labels = {labels}: "
                                  f"{missing} not in the image (its labels: "
                                  f"{sorted(present)[:20]})")
            return np.isin(grey, labels)
        if threshold == "otsu":
            from skimage.filters import threshold_otsu
            t = float(threshold_otsu(grey))
            if np.issubdtype(grey.dtype, np.integer):
                t = math.floor(t) + 1.0                  # grey > t_otsu as grey >= t
        else:
            t = float(threshold)
        self.threshold_used = t
        return grey >= t if side == "above" else grey < t

    def _check_fits(self, shape):
        bad = [f"{AXES[a]}: {n}" for a, n in enumerate(shape) if n % self.k]
        if bad:
            raise ConfigError(f"{self.where}geometry.voxels_per_particle = {self.k}: the "
                              f"volume's voxels ({', '.join(bad)}) are not a multiple of it "
                              "along every axis; crop the image to multiples")
        if min(shape) // self.k < 4:
            raise ConfigError(f"{self.where}geometry: {shape} voxels at "
                              f"voxels_per_particle = {self.k} leave fewer than 4 particles "
                              "along an axis")


def _mirror_axes(mirror, flow_axis, where):
    if mirror is None:
        return ()
    if mirror == "flow":
        if flow_axis is None:
            raise ConfigError(f"{where}geometry.mirror = 'flow' needs fluid.body_force")
        return (flow_axis,)
    if isinstance(mirror, str) or any(a not in tuple(AXES) for a in mirror):
        raise ConfigError(f"{where}geometry.mirror = {mirror!r}: a list of physical axes "
                          "(x, y, z) or 'flow'")
    return tuple(sorted({AXES.index(a) for a in mirror}))


def percolation(pore):
    """Which axes the pore space percolates along (periodic box, face connectivity), and the
    mask of pore voxels in components that percolate along none (closed pockets).

    A component of the periodic box percolates along axis a when it wraps around it: it holds
    a closed path whose images are displaced by a box length along a. The components of the
    unwrapped volume are joined across each pair of opposite faces with that displacement
    (union-find with offsets, as in Newman & Ziff 2001's wrapping test); a join of two voxels
    already in one component with a different net offset is such a path."""
    from scipy import ndimage
    lab, n = ndimage.label(pore)
    parent = np.arange(n + 1)
    offset = np.zeros((n + 1, 3), np.int64)        # offset of a label from its root
    wraps = np.zeros((n + 1, 3), bool)

    def find(a):
        """Root of a and a's offset from it (with path compression)."""
        path = []
        while parent[a] != a:
            path.append(a)
            a = parent[a]
        root, off = a, np.zeros(3, np.int64)
        for b in reversed(path):                 # nearest the root first
            off = off + offset[b]
            offset[b] = off
            parent[b] = root
        return root, (offset[path[0]].copy() if path else off)

    for ax in range(3):
        lo = np.take(lab, 0, axis=ax)
        hi = np.take(lab, -1, axis=ax)
        pairs = np.unique(np.stack([hi[(hi > 0) & (lo > 0)], lo[(hi > 0) & (lo > 0)]], 1),
                          axis=0)
        step = np.zeros(3, np.int64)
        step[ax] = 1                                 # crossing the face: +1 box along ax
        for a, b in pairs:
            ra, oa = find(a)
            rb, ob = find(b)
            if ra == rb:
                d = oa + step - ob
                if d.any():
                    wraps[ra] |= d != 0
            else:
                parent[rb] = ra
                offset[rb] = oa + step - ob
                wraps[ra] |= wraps[rb]
    roots = np.array([find(a)[0] for a in range(n + 1)])
    comp_wraps = wraps[roots]
    percolating = comp_wraps.any(axis=1)
    percolating[0] = False
    isolated = pore & ~percolating[lab]
    along = tuple(bool(comp_wraps[1:, a].any()) for a in range(3))
    return along, isolated


def signed_distance_voxels(solid, h, margin):
    """Signed distance at the voxel centres (positive in the pore space): the distance to the
    nearest voxel centre of the other phase less half a voxel, so that the surface lies
    half-way between a pore and a solid voxel centre. Periodic along every axis through a
    wrapped margin of ``margin`` voxels (distances beyond it are not needed by the walls)."""
    from scipy import ndimage
    m = [min(margin, n) for n in solid.shape]
    padded = np.pad(solid, [(a, a) for a in m], mode="wrap")
    to_solid = ndimage.distance_transform_edt(~padded)
    to_pore = ndimage.distance_transform_edt(padded)
    core = tuple(slice(a, a + n) for a, n in zip(m, solid.shape))
    sd = np.where(padded[core], -(to_pore[core] - 0.5), to_solid[core] - 0.5) * h
    return np.ascontiguousarray(sd, dtype=np.float64)


def trilinear_periodic(values, h, pts):
    """Trilinear interpolation of ``values`` given at the voxel centres (i + 1/2) h, periodic."""
    n = np.asarray(values.shape)
    t = pts / h - 0.5
    i0 = np.floor(t).astype(np.int64)
    f = t - i0
    out = np.zeros(pts.shape[0])
    for c in range(8):
        o = np.array([(c >> 0) & 1, (c >> 1) & 1, (c >> 2) & 1])
        idx = (i0 + o) % n
        w = np.prod(np.where(o == 1, f, 1.0 - f), axis=1)
        out += w * values[idx[:, 0], idx[:, 1], idx[:, 2]]
    return out


def _ct_example(folder):
    """A 24^3 binary volume of a channel along x (the geometry contract's example)."""
    import tifffile
    img = np.zeros((24, 24, 24), np.uint8)
    img[:, :, :] = 1
    img[6:18, 6:18, :] = 0
    path = folder / "ct_example.tif"
    tifffile.imwrite(str(path), img)
    return {"dimension": 3, "geometry": {"type": "ct", "path": str(path),
                                         "voxel_size": 1e-5, "threshold": 1},
            "resolution": 24}


def _list_of_axes(v):
    return v == "flow" or (isinstance(v, list) and all(a in tuple(AXES) for a in v))


@hookimpl
def porosph_geometries():
    nonneg = dict(check=lambda v: v >= 0, allowed=">= 0")
    return [GeometrySpec("ct", CT, params={
        "path": Field(str, doc="image file: multi-page TIFF, a folder or glob of TIFF slices, "
                               ".npy, or a headerless raw volume; relative to the config "
                               "file's folder (or the study's, for a study's base)"),
        "voxel_size": Field(float, **in_range(*LENGTH, "voxel edge, m (no default: the "
                                                       "scanner's value; a wrong unit moves k "
                                                       "by its square)")),
        "threshold": Field((float, str, type(None)), None,
                           doc="grey value that separates solid from pore, or otsu"),
        "solid": Field(str, "above", choices=("above", "below"),
                       doc="which side of the threshold is solid (above: grey >= threshold)"),
        "solid_labels": Field((list, type(None)), None, item_type=int,
                              doc="label values that are solid (label images), instead of a "
                                  "threshold"),
        "crop": Field((list, type(None)), None, item_type=list,
                      doc="voxel index ranges per image axis, [[z0, z1], [y0, y1], [x0, x1]]"),
        "mirror": Field((list, str, type(None)), None, item_type=str, check=_list_of_axes,
                        allowed="a list of physical axes (x, y, z) or flow",
                        doc="reflect the sample along these axes (flow: the force's axis) so "
                            "that it is periodic there without a jump"),
        "voxels_per_particle": Field(int, 1, check=lambda v: v >= 1, allowed=">= 1",
                                     doc="particle spacing in voxels"),
        "reader": Field((str, type(None)), None, doc="image reader; null: by the suffix"),
        "shape": Field((list, type(None)), None, item_type=int,
                       check=lambda v: len(v) in (2, 3) and all(n >= 1 for n in v),
                       allowed="[nz, ny, nx] (or [ny, nx]): positive integers",
                       doc="raw volumes: [nz, ny, nx]"),
        "dtype": Field((str, type(None)), None, doc="raw volumes: numpy dtype (uint8, ...)"),
        "byte_order": Field(str, "little", choices=("little", "big"), doc="raw volumes"),
        "header_bytes": Field(int, 0, **nonneg, doc="raw volumes: bytes before the data"),
        "surface": Field(str, "smooth", choices=("smooth", "halfway"),
                         doc="where the wall lies between a pore and a solid voxel centre: "
                             "smooth, the level set of the Gaussian-smoothed segmentation "
                             "(sub-voxel, porosph.geometry.surface); halfway, the staircase "
                             "half-way between the centres (as halfway bounce-back)"),
    }, description="voxel images (micro-CT): segmentation, periodic percolation, sub-voxel "
                   "walls from the smoothed segmentation (or the half-way staircase)",
        example=_ct_example)]
