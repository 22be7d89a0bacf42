"""The ct geometry source: readers, segmentation, crop, mirroring, percolation, isolated
pores, the axis convention and every bad input refused with one clear message."""
from __future__ import annotations

import numpy as np
import pytest
import tifffile

from porosph.config import load_config
from porosph.geometry.ct import CT, percolation, signed_distance_voxels
from porosph.hookspec import hookimpl
from porosph.io.images import ImageReaderSpec
from porosph.plugins import get_manager
from porosph.schema import ConfigError
from porosph.scene import Scene

H = 1e-5


def channel(n=16, axis="x", width=6, grey=(200, 20)):
    """Grey image (z, y, x): solid (grey[0]) with a square channel (grey[1]) along ``axis``."""
    img = np.full((n, n, n), grey[0], np.uint8)
    a, b = (n - width) // 2, (n + width) // 2
    if axis == "x":
        img[a:b, a:b, :] = grey[1]
    elif axis == "y":
        img[a:b, :, a:b] = grey[1]
    else:
        img[:, a:b, a:b] = grey[1]
    return img


def cfg(path, force=(1.0, 0.0, 0.0), **geo):
    g = {"type": "ct", "path": str(path), "voxel_size": H, "threshold": 100.0, **geo}
    return {"dimension": 3, "geometry": g, "fluid": {"body_force": list(force)}}


def build(path, force=(1.0, 0.0, 0.0), **geo):
    return Scene.from_config(load_config(cfg(path, force, **geo))).geometry


def test_multipage_tiff_folder_glob_npy_and_raw_read_the_same_volume(tmp_path):
    img = channel()
    tifffile.imwrite(str(tmp_path / "v.tif"), img)
    (tmp_path / "slices").mkdir()
    for k, s in enumerate(img):
        tifffile.imwrite(str(tmp_path / "slices" / f"s{k:03d}.tif"), s)
    np.save(tmp_path / "v.npy", img)
    img.astype(">u2").tofile(tmp_path / "v.raw")
    ref = build(tmp_path / "v.tif")
    for path, extra in ((tmp_path / "slices", {}), (tmp_path / "slices" / "s*.tif", {}),
                        (tmp_path / "v.npy", {}),
                        (tmp_path / "v.raw", {"shape": [16, 16, 16], "dtype": "uint16",
                                              "byte_order": "big"})):
        g = build(path, **extra)
        assert np.array_equal(g.solid, ref.solid), path
    assert ref.porosity == pytest.approx(36 / 256)


def test_raw_header_bytes_are_skipped(tmp_path):
    img = channel()
    (tmp_path / "h.raw").write_bytes(b"HEADER" + img.tobytes())
    g = build(tmp_path / "h.raw", shape=[16, 16, 16], dtype="uint8", header_bytes=6)
    assert np.array_equal(g.solid, build_npy(tmp_path, img).solid)


def build_npy(tmp_path, img, **geo):
    np.save(tmp_path / "x.npy", img)
    return build(tmp_path / "x.npy", **geo)


def test_axis_convention_image_zyx_to_physical_xyz(tmp_path):
    """A channel along the image's last axis (x) is open along physical x only: it percolates
    along x, and a force along y is refused as not percolating."""
    g = build_npy(tmp_path, channel(axis="x"))
    assert g.percolates == (True, False, False)
    assert g.shape == (16, 16, 16)
    # physical point (x, y, z) = (i, j, k) h reads image[k, j, i]
    img = channel(axis="x")
    pts = (np.array([[3, 8, 8], [8, 3, 8], [8, 8, 3]]) + 0.5) * H
    expect = [img[8, 8, 3] < 100, img[8, 3, 8] < 100, img[3, 8, 8] < 100]
    assert list(g.signed_distance(pts) >= 0) == expect
    with pytest.raises(ConfigError, match="does not percolate along the flow axis y"):
        build_npy(tmp_path, channel(axis="x"), force=(0.0, 1.0, 0.0))
    assert build_npy(tmp_path, channel(axis="z"), force=(0.0, 0.0, 1.0)).percolates == \
        (False, False, True)


def test_threshold_sides_otsu_and_labels(tmp_path):
    img = channel()
    below = build_npy(tmp_path, img, solid="below")
    above = build_npy(tmp_path, 255 - img)
    assert np.array_equal(below.solid, above.solid)     # the same segmentation either way
    otsu = build_npy(tmp_path, img, threshold="otsu")
    assert np.array_equal(otsu.solid, build_npy(tmp_path, img).solid)
    assert 20 < otsu.threshold_used <= 200
    lab = np.where(img > 100, 3, 1).astype(np.uint8)
    np.save(tmp_path / "lab.npy", lab)
    g = Scene.from_config(load_config({**cfg(tmp_path / "lab.npy"), "geometry": {
        "type": "ct", "path": str(tmp_path / "lab.npy"), "voxel_size": H,
        "solid_labels": [3]}})).geometry
    assert np.array_equal(g.solid, otsu.solid)


def test_crop_and_voxels_per_particle(tmp_path):
    g = build_npy(tmp_path, channel(), crop=[[2, 14], [2, 14], [0, 16]])
    assert g.shape == (16, 12, 12)                      # (x, y, z)
    g2 = build_npy(tmp_path, channel(), voxels_per_particle=2)
    assert g2.resolution == 8 and Scene(g2, None).dx == pytest.approx(2 * H)
    with pytest.raises(ConfigError, match="not a multiple of it"):
        build_npy(tmp_path, channel(), voxels_per_particle=3)


def test_mirror_doubles_the_sample_along_the_flow_axis(tmp_path):
    img = channel()
    img[:, :, 12:] = 200                                # the channel is closed at x >= 12
    with pytest.raises(ConfigError, match="percolates along no axis"):
        build_npy(tmp_path, img)
    # mirrored along x, the sample is still closed there; open the other end instead
    img = channel()
    img[:, :, :2] = 200
    img[4:12, 4:12, :2] = 20
    g = build_npy(tmp_path, img, mirror="flow")
    assert g.shape == (32, 16, 16)
    assert np.array_equal(g.solid[:16], g.solid[16:][::-1])
    assert build_npy(tmp_path, img, mirror=["y"]).shape == (16, 32, 16)


def test_isolated_pores_are_removed_and_reported(tmp_path):
    img = channel()
    img[1:3, 1:3, 1:3] = 20                             # a closed pocket in the solid
    g = build_npy(tmp_path, img)
    assert g.isolated_voxels == 8
    assert g.connected_porosity == pytest.approx(g.porosity - 8 / 16**3)
    assert g.solid[1:3, 1:3, 1:3].all()


def test_percolation_wraps_the_periodic_box():
    """A pore path that leaves through one face and re-enters through the opposite one
    percolates; a pocket that straddles a face does not."""
    pore = np.zeros((10, 10, 10), bool)
    pore[:, 4, 4] = True                                 # a line along x, wraps
    pore[0, 0, 0] = pore[9, 0, 0] = True                 # a pocket across the x faces
    along, isolated = percolation(pore)
    assert along == (True, False, False)
    assert isolated[0, 0, 0] and isolated[9, 0, 0] and not isolated[:, 4, 4].any()
    diag = np.zeros((8, 8, 8), bool)                     # a staircase that wraps along y
    for j in range(8):
        diag[j % 8, j, 3] = diag[(j + 1) % 8, j, 3] = True
    assert percolation(diag)[0][1]


def test_signed_distance_halfway_between_voxel_centres():
    solid = np.zeros((12, 12, 12), bool)
    solid[6:, :, :] = True
    sd = signed_distance_voxels(solid, 1.0, margin=8)
    assert sd[5, 0, 0] == 0.5 and sd[6, 0, 0] == -0.5 and sd[3, 0, 0] == 2.5
    assert sd[0, 0, 0] == 0.5                           # periodic: the solid wraps at x = 0


@pytest.mark.parametrize("bad,match", [
    ({"path": "missing.tif"}, "file not found"),
    ({"voxel_size": None}, "missing required key 'geometry.voxel_size'"),
    ({"voxel_size": -1e-6}, "voxel_size = -1e-06: must be in \\[1e-09, 1000\\]"),
    ({"threshold": "median"}, "a grey value or 'otsu'"),
    ({"threshold": None}, "give exactly one of threshold"),
    ({"crop": [[0, 40], [0, 16], [0, 16]]}, r"crop\[0\] = \[0, 40\]: outside"),
    ({"threshold": 255.0}, "all pore"),
    ({"threshold": 0.0}, "all solid"),
    ({"mirror": ["w"]}, "mirror"),
    ({"surface": "marching"}, "geometry.surface = 'marching'"),
])
def test_bad_input_is_refused_with_one_clear_message(tmp_path, bad, match):
    np.save(tmp_path / "v.npy", channel())
    c = cfg(tmp_path / "v.npy")
    g = dict(c["geometry"])
    for k, v in bad.items():
        if v is None:
            g.pop(k)
        else:
            g[k] = str(tmp_path / v) if k == "path" else v
    with pytest.raises(ConfigError, match=match):
        Scene.from_config(load_config(dict(c, geometry=g)))


def test_broken_files_are_refused(tmp_path):
    tifffile.imwrite(str(tmp_path / "v.tif"), channel())
    data = (tmp_path / "v.tif").read_bytes()
    (tmp_path / "cut.tif").write_bytes(data[:200])
    (tmp_path / "junk.tif").write_bytes(b"not a tiff at all" * 10)
    for name in ("cut.tif", "junk.tif"):
        with pytest.raises(ConfigError, match="not a readable TIFF"):
            build(tmp_path / name)
    channel().tofile(tmp_path / "v.raw")
    with pytest.raises(ConfigError, match="bytes, but shape"):
        build(tmp_path / "v.raw", shape=[16, 16, 15], dtype="uint8")
    (tmp_path / "mixed").mkdir()
    tifffile.imwrite(str(tmp_path / "mixed" / "a.tif"), np.zeros((16, 16), np.uint8))
    tifffile.imwrite(str(tmp_path / "mixed" / "b.tif"), np.zeros((16, 15), np.uint8))
    with pytest.raises(ConfigError, match="same shape"):
        build(tmp_path / "mixed")
    with pytest.raises(ConfigError, match="solid_labels = \\[7\\]: \\[7\\] not in the image"):
        np.save(tmp_path / "v.npy", channel())
        Scene.from_config(load_config({**cfg(tmp_path / "v.npy"), "geometry": {
            "type": "ct", "path": str(tmp_path / "v.npy"), "voxel_size": H,
            "solid_labels": [7]}}))


class _TextReader:
    """A plugin's reader: a text file of 0/1 digits, one z plane per block."""
    @hookimpl
    def porosph_image_readers(self):
        def read(path, options, where):
            planes = [np.array([[int(c) for c in row] for row in block.split()], np.uint8)
                      for block in open(path).read().strip().split("\n\n")]
            return np.stack(planes)
        return [ImageReaderSpec("digits", read, (".digits",), "0/1 text planes")]


def test_a_plugin_reader(tmp_path):
    img = (channel() < 100).astype(np.uint8) ^ 1        # 1 solid, 0 pore
    text = "\n\n".join("\n".join("".join(str(v) for v in row) for row in plane) for plane in img)
    (tmp_path / "v.digits").write_text(text)
    pm = get_manager()
    plugin = _TextReader()
    pm.register(plugin, name="test-digits-reader")
    try:
        g = build(tmp_path / "v.digits", threshold=1.0)
        assert np.array_equal(g.solid, build_npy(tmp_path, channel()).solid)
    finally:
        pm.pm.unregister(plugin)
        pm._registry = None


def test_resolution_comes_from_the_image(tmp_path):
    np.save(tmp_path / "v.npy", channel())
    c = load_config(cfg(tmp_path / "v.npy"))
    assert c["resolution"] is None and Scene.from_config(c).resolution == 16
    with pytest.raises(ConfigError, match="leave resolution out"):
        Scene.from_config(load_config(dict(cfg(tmp_path / "v.npy"), resolution=20)))
    assert isinstance(Scene.from_config(c).geometry, CT)


def voxel_lattice(tmp_path, lattice, porosity, n):
    """The analytic lattice rasterised at n voxels per cell (voxel centres), as a TIFF."""
    from porosph.geometry.lattice import Lattice
    g = Lattice(3, lattice, 1e-3, porosity=porosity)
    c = (np.arange(n) + 0.5) * 1e-3 / n
    Z, Y, X = np.meshgrid(c, c, c, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    img = np.where(g.signed_distance(pts) < 0, 255, 0).astype(np.uint8).reshape(n, n, n)
    tifffile.imwrite(str(tmp_path / f"{lattice}.tif"), img)
    return tmp_path / f"{lattice}.tif"


def test_voxelised_lattice_runs_like_the_analytic_one(tmp_path):
    """SC at porosity 0.784 rasterised at 20 voxels per cell (one per particle) through ct,
    against the analytic lattice at the same 20^3 particles (creeping, mirror walls): the
    smooth wall (the default) within 3% (measured +0.1%); the half-way wall, the staircase,
    is measured -5.6% and fails this bound."""
    import porosph as pph
    common = {"dimension": 3, "kernel": "wendland_c2", "boundary": "mirror",
              "fluid": {"body_force": [0.0, 0.0, 1.0], "reynolds": 0.01},
              "run": {"tolerance": 1e-4}}
    path = voxel_lattice(tmp_path, "sc", 0.784, 20)
    vox = pph.run(dict(common, geometry={"type": "ct", "path": str(path),
                                         "voxel_size": 1e-3 / 20, "threshold": 128.0}),
                  quiet=True)
    ana = pph.run(dict(common, resolution=20, geometry={
        "type": "lattice", "lattice": "sc", "porosity": 0.784, "cell_size": 1e-3}), quiet=True)
    assert vox.converged and ana.converged and vox.mode == "creeping"
    assert abs(vox.permeability / ana.permeability - 1) < CT_LATTICE_TOL, (
        vox.permeability, ana.permeability)


CT_LATTICE_TOL = 0.03


def test_tensor_of_a_channel_open_only_along_x(tmp_path):
    """run.directions [x, y, z] on a duct along x: k_xx > 0, the y and z columns are zero and
    reported as not percolating; the tensor is diagonal."""
    import porosph as pph
    np.save(tmp_path / "duct.npy", channel(n=16, axis="x", width=8))
    # the duct's walls are the voxel faces themselves: the half-way wall is exact here (the
    # smooth one rounds the corners of a shape that has sharp ones)
    r = pph.run({**cfg(tmp_path / "duct.npy", surface="halfway"), "kernel": "wendland_c2", "boundary": "mirror",
                 "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
                 "run": {"directions": ["x", "y", "z"], "tolerance": 1e-4}}, quiet=True)
    K = np.array(r.summary()["permeability_tensor"])
    assert K[0, 0] > 0 and np.all(K[1:, 1:] == 0) and np.all(K[:, 1:] == 0)
    assert abs(K[1, 0]) < 1e-6 * K[0, 0] and abs(K[2, 0]) < 1e-6 * K[0, 0]
    assert sum("does not percolate along y" in w for w in r.warnings) == 1
    assert r.tensor["directions"]["z"]["percolates"] is False
    # a square duct of side a = 8 voxels: k = 0.0351 a^2 phi (Shah & London 1978, square
    # duct, fRe = 56.91 with D_h = a), phi = 64/256; the staircase walls sit on voxel faces
    a = 8 * H
    k_duct = a * a / 28.455 * 0.25
    assert K[0, 0] == pytest.approx(k_duct, rel=0.1)
