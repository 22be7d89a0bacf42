"""Cylinder arrays: geometry against closed forms, FEM reference against Sangani & Acrivos,
each boundary model on Poiseuille flow, and an SPH permeability at a resolution that runs in
seconds (the full study: benchmarks/validate_cylinders.py, docs/validation/cylinders.md)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import porosph as pph
from porosph.analysis.fem import fem_reference
from porosph.geometry.cylinders import Cylinders
from porosph.reference import cylinders_square_sa


@settings(max_examples=30, deadline=None)
@given(c=st.floats(0.01, 0.7), arrangement=st.sampled_from(["square", "hexagonal"]),
       seed=st.integers(0, 2**31 - 1))
def test_signed_distance_and_porosity_closed_forms(c, arrangement, seed):
    g = Cylinders(2, 0.1, arrangement, solid_fraction=c)
    assert abs(g.porosity - (1 - c)) < 1e-12
    ncyl = 1 if arrangement == "square" else 2
    assert abs(ncyl * math.pi * g.a**2 / (g.L * g.Ly) - c) < 1e-12
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 1, (500, 2)) * [g.L, g.Ly]
    sd = g.signed_distance(pts)
    # brute force over 3 x 3 periodic images of every cylinder
    best = np.full(len(pts), np.inf)
    for cx, cy in g.centres:
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                best = np.minimum(best, np.hypot(pts[:, 0] - cx - sx * g.L,
                                                 pts[:, 1] - cy - sy * g.Ly))
    np.testing.assert_allclose(sd, best - g.a, atol=1e-14)
    # Monte Carlo porosity agrees with the exact value
    mc = rng.uniform(0, 1, (200_000, 2)) * [g.L, g.Ly]
    assert abs((g.signed_distance(mc) >= 0).mean() - g.porosity) < 5 * math.sqrt(c * (1 - c) / 2e5)


def test_overlapping_cylinders_refused():
    with pytest.raises(pph.ConfigError, match="touching"):
        Cylinders(2, 0.1, "square", solid_fraction=0.8)


@pytest.mark.parametrize("c", [0.1, 0.4])
def test_fem_reference_against_sangani_acrivos(c):
    """Taylor-Hood P2-P1 on a periodic cell: within 0.3% of Sangani & Acrivos (1982)."""
    pytest.importorskip("skfem")
    pytest.importorskip("gmsh")
    g = Cylinders(2, 1.0, "square", solid_fraction=c)
    fem = fem_reference(g, 1e-3, 1000.0, (1e-4, 0.0), mesh_size=1 / 30)
    assert abs(fem.permeability / (cylinders_square_sa(c) * g.a**2) - 1) < 3e-3


POIS = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 20,
        "fluid": {"body_force": [2e-4, 0.0], "dynamic_viscosity": 1e-3},
        "kernel": "wendland_c2", "run": {"tolerance": 1e-6}}


@pytest.mark.parametrize("boundary,tol", [("morris", 0.012), ("holmes", 0.08), ("rigid", 0.25)])
def test_each_boundary_model_on_poiseuille(boundary, tol):
    """Measured at 20 across (docs/validation): morris +1.0%, holmes +6%, rigid +19%."""
    r = pph.run({**POIS, "boundary": boundary}, quiet=True)
    assert r.converged
    assert abs(r.permeability / (1e-6 / 12) - 1) < tol


def test_cylinder_array_permeability_quick():
    """Square array c = 0.2 at 30 across, Morris walls: within 5% of Sangani & Acrivos
    (measured +2.5% at 30 across, +0.5% at 100: docs/validation/cylinders.md)."""
    cfg = {"dimension": 2, "resolution": 30,
           "geometry": {"type": "cylinders", "cell_size": 0.1, "solid_fraction": 0.2},
           "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
           "kernel": "wendland_c2", "boundary": "morris", "run": {"tolerance": 1e-5}}
    r = pph.run(cfg, quiet=True)
    g = Cylinders(2, 0.1, "square", solid_fraction=0.2)
    err = r.permeability / (cylinders_square_sa(0.2) * g.a**2) - 1
    assert r.converged and 0 < err < 0.05
    assert abs(r.reynolds - 0.01) < 0.005           # the target Reynolds number, measured
    assert abs(r.porosity - 0.8) < 1e-12


def test_hexagonal_cell_is_fitted_to_the_lattice():
    cfg = {"dimension": 2, "resolution": 20,
           "geometry": {"type": "cylinders", "cell_size": 0.1, "solid_fraction": 0.3,
                        "arrangement": "hexagonal"},
           "fluid": {"body_force": [1e-9, 0.0]}}
    sim = pph.Simulation.from_config(cfg)
    g = sim.scene.geometry
    assert round(g.Ly / sim.layout.dx) == 35 and abs(g.Ly / sim.layout.dx - 35) < 1e-9
    assert abs(g.Ly / (math.sqrt(3) * g.L) - 1) < 0.5 / 34
    assert abs(g.solid_fraction - 0.3) < 1e-12
