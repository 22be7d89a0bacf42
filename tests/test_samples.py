"""Synthetic voxel samples (porosph.analysis.samples) and what the ct source does with them:
a voxelised lattice has the analytic lattice's particles, a Boolean pack has the porosity of
its model and is periodic, and a pack stretched along z is most permeable along z."""
from __future__ import annotations

import math

import numpy as np
import pytest

import porosph as pph
from porosph.analysis.samples import PORE, SOLID, lattice_voxels, sphere_pack, write_tiff

FLUID = {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [0.0, 0.0, 1.0],
         "reynolds": 0.01}


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_voxelised_lattice_has_the_analytic_lattices_particles(lattice, tmp_path):
    """At one voxel per particle the ct run of a voxelised cell and the lattice run at the same
    resolution place the same fluid particles: they differ only in the wall."""
    n = 16
    write_tiff(tmp_path / "cell.tif", lattice_voxels(lattice, n, 0.657))
    a = pph.Simulation.from_config({"dimension": 3, "resolution": n, "fluid": FLUID,
                                    "geometry": {"type": "lattice", "lattice": lattice,
                                                 "cell_size": 1e-3, "porosity": 0.657}})
    c = pph.Simulation.from_config({"dimension": 3, "fluid": FLUID,
                                    "geometry": {"type": "ct", "path": str(tmp_path / "cell.tif"),
                                                 "voxel_size": 1e-3 / n, "threshold": 128}})
    ea, ec = a.prepare(), c.prepare()
    assert a.layout.dx == pytest.approx(c.layout.dx)
    assert ea.n_fluid == ec.n_fluid
    key = lambda x: np.lexsort(np.round(x / a.layout.dx, 6).T)
    xa, xc = ea.S.x[:ea.n_fluid], ec.S.x[:ec.n_fluid]
    assert np.allclose(xa[key(xa)], xc[key(xc)], atol=1e-9 * a.layout.dx)


def test_voxelised_lattice_porosity_converges_to_the_lattices():
    for lat in ("sc", "bcc", "fcc"):
        img = lattice_voxels(lat, 48, 0.657)
        assert set(np.unique(img)) <= {SOLID, PORE}
        assert float(np.mean(img == PORE)) == pytest.approx(0.657, abs=0.01)


def test_sphere_pack_follows_the_boolean_model_and_is_reproducible():
    a = sphere_pack(48, 0.4, 4.0, seed=3)
    b = sphere_pack(48, 0.4, 4.0, seed=3)
    c = sphere_pack(48, 0.4, 4.0, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # the porosity of a Boolean model is exp(-rho V); one realisation is near it
    assert float(np.mean(a == PORE)) == pytest.approx(0.4, abs=0.04)


def test_sphere_pack_is_periodic():
    """One grain (the target porosity for a single ellipsoid): the image equals the ellipsoid
    drawn with minimum-image distances around the centre the seeded generator draws, so a
    grain that crosses a face continues on the opposite one."""
    n, r, axes = 16, 3.0, np.array([1.0, 1.0, 1.7])
    phi = math.exp(-(4 / 3) * math.pi * r**3 * axes.prod() / n**3)
    for seed in range(4):
        img = sphere_pack(n, phi, r, seed=seed, semi_axes=tuple(axes))
        c = np.random.default_rng(seed).random((1, 3))[0] * n
        g = np.arange(n) + 0.5
        X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
        d2 = 0.0
        for d, P in enumerate((X, Y, Z)):
            t = np.abs(P - c[d])
            t = np.minimum(t, n - t) / (r * axes[d])
            d2 = d2 + t * t
        assert np.array_equal(img == SOLID, (d2 < 1.0).transpose(2, 1, 0)), seed


def test_bad_sample_parameters_are_refused():
    with pytest.raises(ValueError, match="porosity"):
        sphere_pack(16, 1.2, 3.0)


@pytest.mark.slow
def test_pack_stretched_along_z_is_most_permeable_along_z(tmp_path):
    """Ellipsoids 2.5x longer along z (porosity about 0.5): the largest principal value of the
    tensor is k_zz's, its direction within 15 degrees of z, and k_zz exceeds k_xx and k_yy."""
    img = sphere_pack(24, 0.5, 2.0, seed=2, semi_axes=(1.0, 1.0, 2.5))
    write_tiff(tmp_path / "aniso.tif", img)
    r = pph.run({"dimension": 3, "fluid": FLUID,
                 "geometry": {"type": "ct", "path": str(tmp_path / "aniso.tif"),
                              "voxel_size": 1e-5, "threshold": 128},
                 "run": {"directions": ["x", "y", "z"]}}, quiet=True)
    K = np.array(r.tensor["permeability_tensor"])
    assert r.converged
    assert K[2, 2] > 1.5 * max(K[0, 0], K[1, 1])
    d = np.array(r.tensor["principal_directions"][0])
    assert abs(d[2]) > math.cos(math.radians(15))
    assert r.tensor["tensor_symmetry_error"] < 0.02


def test_pack_signed_distance_is_the_image_and_exact_in_the_pore():
    """Its sign is the pack's image; in the pore it equals the least distance to any grain of
    the periodic pack, by brute force over every grain and its 27 images."""
    from porosph.analysis.samples import pack_centres, pack_signed_distance
    n, phi, r = 24, 0.5, 3.0
    sd = pack_signed_distance(n, phi, r, seed=4)
    img = sphere_pack(n, phi, r, seed=4)
    assert np.array_equal(sd < 0, img.transpose(2, 1, 0) == SOLID)
    c = pack_centres(n, phi, np.full(3, r), seed=4)
    shifts = np.array([[i, j, k] for i in (-n, 0, n) for j in (-n, 0, n) for k in (-n, 0, n)])
    allc = (c[:, None, :] + shifts[None]).reshape(-1, 3)
    pts = np.indices((n, n, n)).reshape(3, -1).T + 0.5
    brute = np.sqrt(((pts[:, None, :] - allc[None]) ** 2).sum(-1)).min(axis=1) - r
    pore = brute > 0
    assert np.allclose(sd.ravel()[pore], brute[pore], atol=1e-12)
