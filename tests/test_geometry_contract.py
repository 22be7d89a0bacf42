"""The geometry contract (porosph/geometry/__init__.py), held against every registered
geometry, a plugin's included: each gives a small example config in its GeometrySpec."""
from __future__ import annotations

import numpy as np
import pytest

from porosph.config import load_config
from porosph.geometry import Domain, DistanceField, FlowScales, Geometry, GeometrySpec
from porosph.hookspec import hookimpl
from porosph.schema import Field
from porosph.plugins import get_manager
from porosph.scene import Scene

class VoxelCylinder(Geometry):
    """A third party's geometry from a voxel image: a cylinder array rasterised at one voxel
    per particle spacing, its signed distance from Euclidean distance transforms of the image
    (scipy.ndimage; the wall half-way between pore and solid voxel centres) and handed to the
    engine at voxel resolution, no finer."""
    name = "voxel_cylinder"

    def __init__(self, dim, cell_size, radius, voxels):
        from scipy import ndimage
        super().__init__(dim)
        self.cell_size, self.radius, self.voxels = float(cell_size), float(radius), int(voxels)
        h = self.h = self.cell_size / self.voxels
        c = (np.arange(self.voxels) + 0.5) * h - 0.5 * self.cell_size
        X, Y = np.meshgrid(c, c, indexing="ij")
        solid = np.hypot(X, Y) < self.radius
        tiled = np.tile(solid, (3, 3))           # periodic: distances across the faces
        inside = ndimage.distance_transform_edt(tiled) * h
        outside = ndimage.distance_transform_edt(~tiled) * h
        n = self.voxels
        self.sd = (np.where(tiled, 0.5 * h - inside, outside - 0.5 * h))[n:2 * n, n:2 * n]
        self.solid_voxels = solid

    @property
    def reference_length(self):
        return self.cell_size

    def domain(self, dx, margin):
        lo, L = np.zeros(2), np.full(2, self.cell_size)
        return Domain(lo, L, np.ones(2, dtype=bool), lo, lo + L)

    def signed_distance(self, points):
        idx = np.floor(np.asarray(points)[:, :2] / self.h).astype(int) % self.voxels
        return self.sd[idx[:, 0], idx[:, 1]]

    def distance_field(self, domain, dx):
        return DistanceField(np.ascontiguousarray(self.sd[:, :, None]), np.full(2, 0.5 * self.h),
                             np.full(2, self.h), np.ones(2, dtype=bool))

    @property
    def porosity(self):
        return 1.0 - float(self.solid_voxels.mean())

    def permeability_estimate(self):
        c = 1 - self.porosity            # Gebart (1992) eq. 20, square arrays
        return 16 / (9 * np.pi * np.sqrt(2)) * (np.sqrt(np.pi / 4 / c) - 1) ** 2.5 * self.radius**2

    def flow_scales(self):
        return FlowScales(2 * self.radius, "superficial", 3.0 / self.porosity,
                          "Re = U d / nu (U superficial, d = 2a)")

    def describe(self):
        return {"type": self.name, "cell_size": self.cell_size, "radius": self.radius,
                "voxels": self.voxels}


class _VoxelPlugin:
    @hookimpl
    def porosph_geometries(self):
        pos = dict(check=lambda v: v > 0, allowed="> 0")
        return [GeometrySpec("voxel_cylinder", VoxelCylinder, params={
            "cell_size": Field(float, **pos), "radius": Field(float, **pos),
            "voxels": Field(int, **pos)},
            description="a cylinder array from a voxel image (test plugin)",
            example={"dimension": 2, "geometry": {"type": "voxel_cylinder", "cell_size": 1e-3,
                                                  "radius": 2.5e-4, "voxels": 16},
                     "resolution": 16})]


@pytest.fixture(scope="module", autouse=True)
def voxel_plugin():
    """The test plugin is registered for this module only."""
    pm = get_manager()
    plugin = _VoxelPlugin()
    pm.register(plugin, name="test-voxel-cylinder")
    yield
    pm.pm.unregister(plugin)
    pm._registry = None


NAMES = get_manager().names("geometry") + ["voxel_cylinder"]
_FOLDER = []


def _folder():
    import tempfile
    from pathlib import Path
    if not _FOLDER:
        _FOLDER.append(Path(tempfile.mkdtemp(prefix="porosph-contract-")))
    return _FOLDER[0]


def _geometry(name, resolution=None):
    spec = get_manager().lookup("geometry", name)
    assert spec.example is not None, f"geometry '{name}': GeometrySpec.example is missing"
    # an example may be a function of a folder that writes its input files there (ct)
    cfg = dict(spec.example(_folder()) if callable(spec.example) else spec.example)
    cfg["fluid"] = {"body_force": [1.0] + [0.0] * (cfg["dimension"] - 1)}
    if resolution:
        cfg["resolution"] = resolution
        if "voxels" in cfg["geometry"]:
            cfg["geometry"] = dict(cfg["geometry"], voxels=resolution)
        if cfg["geometry"]["type"] == "ct":          # the image sets the resolution
            cfg["resolution"] = None
    cfg = load_config(cfg)
    return cfg, Scene.from_config(cfg)


@pytest.mark.parametrize("name", NAMES)
def test_required_methods_are_implemented(name):
    _, scene = _geometry(name)
    g = scene.geometry
    for method in ("describe", "reference_length", "domain", "signed_distance", "porosity",
                   "permeability_estimate", "flow_scales"):
        owner = next(c for c in type(g).__mro__ if method in c.__dict__)
        assert owner is not Geometry, f"{name}: {method} is required"
    assert isinstance(g.flow_scales(), FlowScales)
    s = g.flow_scales()
    assert s.velocity in ("peak", "superficial") and s.length > 0 and s.peak_factor >= 1
    k = g.permeability_estimate()
    assert (k is None and g.porosity == 1.0) or (np.isfinite(k) and k > 0)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("resolution", [9, 16])
def test_box_is_a_whole_number_of_spacings(name, resolution):
    _, scene = _geometry(name, resolution)
    dom = scene.geometry.domain(scene.dx, 2 * scene.dx)
    assert isinstance(dom, Domain)
    n = dom.L / scene.dx
    assert np.allclose(n, np.rint(n), rtol=0, atol=1e-9 * n.max())
    # the Darcy cell lies in the box
    assert np.all(dom.cell_lo >= dom.lo - 1e-12) and np.all(dom.cell_hi <= dom.lo + dom.L + 1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_describe_round_trips_through_the_config(name):
    cfg, scene = _geometry(name)
    desc = scene.geometry.describe()
    again = Scene.from_config(load_config(dict(cfg, geometry=desc))).geometry.describe()
    assert again == desc


@pytest.mark.parametrize("name", NAMES)
def test_distance_signs_agree_with_the_solid_mask_and_the_field(name):
    _, scene = _geometry(name)
    g = scene.geometry
    dom = g.domain(scene.dx, 2 * scene.dx)
    rng = np.random.default_rng(3)
    pts = dom.lo + rng.uniform(0, 1, (2000, g.dim)) * dom.L
    sd = g.signed_distance(pts)
    assert np.array_equal(g.is_solid(pts), sd < 0)
    field = g.distance_field(dom, scene.dx)
    assert isinstance(field, DistanceField) and field.values.ndim == 3
    # the tabulated field at its own nodes is the signed distance there (same sign)
    idx = [rng.integers(0, field.shape[d], 200) for d in range(g.dim)]
    nodes = np.stack([field.lo[d] + idx[d] * field.spacing[d] for d in range(g.dim)], axis=1)
    vals = field.values[tuple(idx) + ((np.zeros(200, int),) if g.dim == 2 else ())]
    exact = g.signed_distance(nodes)
    assert np.all(np.sign(vals) == np.sign(exact)) or np.allclose(vals, exact, atol=1e-12)
    # the field is no finer than half a particle spacing
    assert np.all(field.spacing >= 0.5 * scene.dx * (1 - 1e-12))


@pytest.mark.parametrize("name", NAMES)
def test_particle_porosity_matches_the_exact_porosity(name):
    """The share of fluid lattice sites in the Darcy cell converges to the porosity."""
    _, scene = _geometry(name, 32)
    g = scene.geometry
    dom = g.domain(scene.dx, 2 * scene.dx)
    pts = scene.lattice(2 * scene.dx)
    inside = np.all((pts >= dom.cell_lo) & (pts <= dom.cell_hi), axis=1)
    phi = float(np.mean(g.signed_distance(pts[inside]) >= 0))
    assert abs(phi - g.porosity) < 0.03, (phi, g.porosity)


@pytest.mark.slow
def test_a_voxel_geometry_runs_like_the_analytic_one():
    """The voxel plugin's cylinder array at 32 voxels (one per particle) gives the k of the
    analytic array at the same resolution within 5% (measured -4.3% at 32, -1.8% at 64: the
    staircase of the voxels, whose porosity is 0.797 against 0.804)."""
    import porosph as pph
    run = {"tolerance": 1e-5}
    fluid = {"body_force": [1.0, 0.0], "reynolds": 0.01}
    vox = pph.run({"dimension": 2, "resolution": 32, "fluid": fluid, "kernel": "wendland_c2",
                   "boundary": "morris", "run": run,
                   "geometry": {"type": "voxel_cylinder", "cell_size": 1e-3, "radius": 2.5e-4,
                                "voxels": 32}}, quiet=True)
    ana = pph.run({"dimension": 2, "resolution": 32, "fluid": fluid, "kernel": "wendland_c2",
                   "boundary": "morris", "run": run,
                   "geometry": {"type": "cylinders", "cell_size": 1e-3, "radius": 2.5e-4}},
                  quiet=True)
    assert vox.converged and ana.converged
    assert abs(vox.permeability / ana.permeability - 1) < 0.05, (vox.permeability,
                                                                 ana.permeability)
