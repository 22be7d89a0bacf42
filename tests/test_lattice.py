"""Sphere lattices: exact porosity-radius relations (closed forms, reference table, Monte
Carlo), reachable range, and the SC permeability against Zick & Homsy (1982)."""
import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import porosph as pph
from porosph.geometry.lattice import (TOUCHING, Lattice, closing_radius, porosity_of,
                                      porosity_range, radius_for_porosity,
                                      solid_volume_quadrature)

REFDATA = Path(__file__).resolve().parent / "data" / "consolidated_geometry.csv"


@pytest.mark.parametrize("lattice,c_max", [("sc", math.pi / 6), ("bcc", math.pi * math.sqrt(3) / 8),
                                           ("fcc", math.pi * math.sqrt(2) / 6)])
def test_touching_porosity_closed_form(lattice, c_max):
    assert abs(porosity_of(lattice, TOUCHING[lattice]) - (1 - c_max)) < 1e-8


@settings(max_examples=20, deadline=None)
@given(lattice=st.sampled_from(["sc", "bcc", "fcc"]), f=st.floats(0.05, 0.999))
def test_non_overlapping_porosity_is_one_minus_sphere_volumes(lattice, f):
    x = f * TOUCHING[lattice]
    n = {"sc": 1, "bcc": 2, "fcc": 4}[lattice]
    assert abs(porosity_of(lattice, x) - (1 - n * 4 / 3 * math.pi * x**3)) < 1e-8
    # the quadrature (used above touching) agrees with the closed form below it
    assert abs(solid_volume_quadrature(lattice, x) - 4 / 3 * math.pi * x**3) < 1e-9


@settings(max_examples=20, deadline=None)
@given(x=st.floats(0.5, 1 / math.sqrt(2)))
def test_sc_overlap_formula(x):
    """SC consolidated: phi = 1 + pi/4 - 3 pi x^2 + (8/3) pi x^3 (refdata NOTES)."""
    assert abs(porosity_of("sc", x) - (1 + math.pi / 4 - 3 * math.pi * x**2
                                       + 8 / 3 * math.pi * x**3)) < 1e-10


def test_sc_overlap_table():
    n = 0
    with open(REFDATA) as fh:
        for row in csv.DictReader(fh):
            if row["lattice"] == "SC":
                assert abs(porosity_of("sc", float(row["R_over_L"])) - float(row["porosity"])) < 2e-6
                n += 1
    assert n >= 5


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
@pytest.mark.parametrize("x_frac", [0.6, 1.08, 1.2])
def test_porosity_against_monte_carlo(lattice, x_frac):
    """Overlapping spheres too: Monte Carlo on the union of balls agrees within 4 sigma."""
    x = min(x_frac * TOUCHING[lattice], 0.99 * closing_radius(lattice))
    g = Lattice(3, lattice, 1.0, radius_over_cell=x)
    rng = np.random.default_rng(3)
    n = 400_000
    mc = (g.signed_distance(rng.uniform(0, 1, (n, 3))) >= 0).mean()
    assert abs(mc - g.porosity) < 4 * math.sqrt(g.porosity * (1 - g.porosity) / n)


@given(st.floats(0.0, 1.0))
@settings(max_examples=20, deadline=None)
def test_wetted_area_against_spherical_caps(f):
    # the exposed sphere surface per cell against the closed form while only the first shell
    # of neighbours overlaps (its caps do not meet): 4 pi R^2 - z 2 pi R (R - D/2) per sphere
    from porosph.geometry.lattice import surface_area_in_cell
    for lat, z, D, n, rmax in (("sc", 6, 1.0, 1, 0.69),
                               ("bcc", 8, math.sqrt(3) / 2, 2, 0.5),
                               ("fcc", 12, math.sqrt(2) / 2, 4, 0.39)):
        R = 0.2 + f * (rmax - 0.2)
        cap = z * 2 * math.pi * R * max(R - D / 2, 0.0)
        assert surface_area_in_cell(lat, R) == pytest.approx(n * (4 * math.pi * R * R - cap),
                                                             rel=5e-4)


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_radius_from_porosity_inverts(lattice):
    lo, hi = porosity_range(lattice)
    for phi in np.linspace(lo + 0.01, 0.95, 7):
        x = radius_for_porosity(lattice, phi)
        assert abs(porosity_of(lattice, x) - phi) < 1e-10


def test_porosity_outside_reach_is_refused_naming_the_range():
    with pytest.raises(pph.ConfigError, match=r"porosity = 0.02.*SC lattice reaches.*0\.0349"):
        pph.load_config({"dimension": 3, "resolution": 16,
                         "geometry": {"type": "lattice", "lattice": "sc", "cell_size": 1e-3,
                                      "porosity": 0.02},
                         "fluid": {"body_force": [0, 0, 1e-3]}})


def _sc(**kw):
    g = {"type": "lattice", "lattice": "sc", "cell_size": 1e-3, "porosity": 0.6}
    g.update(kw.pop("geometry", {}))
    cfg = {"dimension": 3, "resolution": 12, "geometry": g,
           "fluid": {"body_force": [0.0, 0.0, 1.0], "reynolds": 0.01},
           "kernel": "wendland_c2", "boundary": "morris", "run": {"tolerance": 1e-4}}
    cfg.update(kw)
    return cfg


@pytest.mark.slow
def test_culling_leaves_permeability_unchanged():
    """Culled solid particles are beyond every fluid particle's support: same numbers."""
    a = pph.run(_sc(), quiet=True)
    b = pph.run(_sc(cull_solids=False), quiet=True)
    assert a.n_solid < b.n_solid and a.n_solid_culled == b.n_solid - a.n_solid
    assert a.permeability == pytest.approx(b.permeability, rel=1e-12)


def test_translated_lattice_same_permeability():
    """Moving the spheres by a random vector against the particle lattice changes only the
    discretisation: the permeability agrees within the resolution's error (12^3 here)."""
    rng = np.random.default_rng(11)
    a = pph.run(_sc(), quiet=True)
    b = pph.run(_sc(geometry={"offset": [float(v) for v in rng.uniform(0, 1, 3)]}), quiet=True)
    assert a.permeability == pytest.approx(b.permeability, rel=0.05)


def _free_surface_check(g, pts):
    """The exact nearest wall point of each point in the grains: on a sphere, inside no ball,
    at the distance and direction the geometry reports; and no sampled free-surface point
    nearer (brute force on a golden spiral of each ball near the cell)."""
    from porosph.geometry.balls import periodic_images
    from porosph.geometry.lattice import golden_spiral
    from scipy.spatial import cKDTree
    d, n = g.nearest_wall(pts)
    inside = d < 0
    p = pts[inside] + (-d[inside])[:, None] * n[inside]
    imgs = periodic_images(g.centres, g.L, g.R)
    near = cKDTree(imgs).query(p)[0]
    assert np.allclose(near, g.R, rtol=1e-9)                 # on a sphere, in no other ball
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    m = 40000
    u = golden_spiral(m)
    close = imgs[np.all((imgs > -g.R) & (imgs < g.L + g.R), axis=1)]
    surf = (close[:, None, :] + g.R * u[None]).reshape(-1, 3)
    free = surf[cKDTree(imgs).query(surf)[0] >= g.R * (1 - 1e-9)]
    brute = cKDTree(free).query(pts[inside])[0]
    spacing = g.R * np.sqrt(4 * np.pi / m)
    assert (brute >= -d[inside] - 1e-9 * g.L).all()          # nothing on the surface nearer
    assert (brute <= -d[inside] + 2 * spacing).all()         # and the sampling finds it
    return d, inside


@settings(max_examples=12, deadline=None)
@given(lattice=st.sampled_from(["sc", "bcc", "fcc"]), f=st.floats(0.0, 0.97),
       seed=st.integers(0, 2**16))
def test_nearest_wall_is_exact_inside_fused_grains(lattice, f, seed):
    """Consolidated lattices: the per-ball depth is only a lower bound inside the lens of two
    fused grains, where its wall point lies inside the neighbour; nearest_wall finds the free
    sphere patch or the neck circle (porosph.geometry.balls)."""
    x = TOUCHING[lattice] + f * (closing_radius(lattice) - TOUCHING[lattice])
    g = Lattice(3, lattice, 1e-3, radius_over_cell=x)
    pts = np.random.default_rng(seed).random((400, 3)) * g.L
    d, inside = _free_surface_check(g, pts)
    # outside the grains the nearest sphere, as before; inside never nearer than the bound
    best = np.full(len(pts), np.inf)
    for c in g.centres:
        r = pts - c
        r -= g.L * np.round(r / g.L)
        best = np.minimum(best, np.linalg.norm(r, axis=1))
    lower = best - g.R
    assert np.allclose(d[~inside], lower[~inside], atol=1e-15)
    assert (d[inside] <= lower[inside] + 1e-15).all()


def test_nearest_wall_separate_spheres_is_the_radial_projection():
    g = Lattice(3, "fcc", 1e-3, porosity=0.5)
    pts = np.random.default_rng(3).random((3000, 3)) * g.L
    d, n = g.nearest_wall(pts)
    best = np.full(len(pts), np.inf)
    for c in g.centres:
        r = pts - c
        r -= g.L * np.round(r / g.L)
        best = np.minimum(best, np.linalg.norm(r, axis=1))
    assert np.allclose(d, best - g.R, atol=1e-15)
