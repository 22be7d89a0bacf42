"""The sub-voxel wall of segmented images (porosph.geometry.surface) against exact distances:
voxelised spheres, cavities and tilted slabs at random offsets, and the guards that keep
every voxel's sign its phase."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from porosph.geometry.ct import signed_distance_voxels
from porosph.geometry.surface import MIN_DEPTH, smooth_signed_distance

N = 40


def _shape(kind, offset, size, tilt):
    """Exact signed distance (voxels, positive in the pore) at the voxel centres of a box of
    N^3, and the segmentation it gives (a voxel is solid when its centre is in the solid)."""
    x = np.indices((N, N, N)).astype(float)
    c = (N / 2 + np.asarray(offset))[:, None, None, None]
    r = np.sqrt(((x - c) ** 2).sum(0))
    if kind == "sphere":                    # a grain in the pore space
        ex = r - size
    elif kind == "cavity":                  # a pore in the solid
        ex = size - r
    else:                                   # a tilted slab of fluid, half-width ``size``
        n = np.asarray(tilt, float) / np.linalg.norm(tilt)
        ex = size - np.abs(np.tensordot(n, x - c, 1))
    return ex, ex < 0


def _errors(kind, offset, size, tilt=(1.0, 0.3, 0.2)):
    ex, solid = _shape(kind, offset, size, tilt)
    halfway = signed_distance_voxels(solid, 1.0, margin=8)
    smooth = smooth_signed_distance(solid, halfway, band=4.0)
    inner = np.zeros(solid.shape, bool)
    inner[8:-8, 8:-8, 8:-8] = True          # away from the box faces, where the shapes wrap
    band = inner & (np.abs(ex) < 2.5)
    return (smooth - ex)[band], (halfway - ex)[band], smooth, solid


@pytest.mark.parametrize("kind,size", [("sphere", 10.0), ("cavity", 12.0), ("slab", 7.0)])
def test_smooth_wall_is_three_times_closer_than_the_staircase(kind, size):
    """Measured rms 0.06-0.10 voxel (smooth) against 0.23-0.25 (half-way), mean within 0.04."""
    e, h, _, _ = _errors(kind, (0.31, 0.17, 0.43), size)
    rms, rms_h = np.sqrt(np.mean(e * e)), np.sqrt(np.mean(h * h))
    assert rms < 0.11 and rms < rms_h / 2.2, (rms, rms_h)
    assert abs(e.mean()) < 0.05, e.mean()


@settings(max_examples=6, deadline=None)
@given(st.tuples(*[st.floats(0.0, 1.0)] * 3), st.floats(7.0, 12.0))
def test_sign_is_the_voxel_phase_and_distances_are_bounded(offset, radius):
    """Every pore centre keeps a distance > 0 and every solid centre one < 0 (the particles
    keep their segmentation); no magnitude exceeds the distance to the nearest centre of the
    other phase (the wall lies between them)."""
    ex, solid = _shape("sphere", offset, radius, None)
    halfway = signed_distance_voxels(solid, 1.0, margin=8)
    sd = smooth_signed_distance(solid, halfway, band=4.0)
    assert np.all(sd[~solid] >= MIN_DEPTH) and np.all(sd[solid] <= -MIN_DEPTH)
    assert np.all(np.abs(sd) <= np.abs(halfway) + 0.5 + 1e-12)


def test_a_solid_thinner_than_the_smoothing_keeps_its_half_way_depth():
    """A one-voxel plate vanishes from the smoothed indicator; its voxels fall back to the
    half-way depth (0.5) and stay solid, and the fluid beside it keeps a positive distance."""
    solid = np.zeros((16, 16, 16), bool)
    solid[8] = True
    halfway = signed_distance_voxels(solid, 1.0, margin=8)
    sd = smooth_signed_distance(solid, halfway, band=4.0)
    assert np.all(sd[8] < 0) and np.all(sd[8] >= -0.5)
    assert np.all(sd[~solid] > 0)


def test_walls_that_crowd_keep_their_place(monkeypatch):
    """On a pack of overlapping grains of 5 voxels (throats, creases) the heat-kernel level set
    alone puts the pore-side distance +0.07 voxel too far from the wall (measured); the volume
    correction brings it to +0.04 and the rms from 0.14 to 0.12."""
    from porosph.analysis.samples import pack_signed_distance, sphere_pack
    from porosph.geometry import surface
    img = sphere_pack(40, 0.4, 5.0, seed=3)
    solid = (img > 128).transpose(2, 1, 0).copy()          # (x, y, z), as pack_signed_distance
    ex = pack_signed_distance(40, 0.4, 5.0, seed=3)
    halfway = signed_distance_voxels(solid, 1.0, margin=8)
    pore = (ex > 0) & (ex < 2.5)                             # exact on the pore side
    corrected = (smooth_signed_distance(solid, halfway, band=4.0) - ex)[pore]
    monkeypatch.setattr(surface, "ITERATIONS", 0)
    plain = (smooth_signed_distance(solid, halfway, band=4.0) - ex)[pore]
    assert abs(corrected.mean()) < 0.05 and abs(corrected.mean()) < 0.75 * abs(plain.mean()), (
        corrected.mean(), plain.mean())
    assert np.sqrt(np.mean(corrected ** 2)) < np.sqrt(np.mean(plain ** 2))
