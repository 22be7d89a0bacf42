"""The periodic-Stokeslet reference solver for sphere lattices (porosph.reference.periodic_stokes)
against what is known independently of it."""

import numpy as np
import pytest

from porosph.reference import C_MAX, HASIMOTO_B, SA_BCC_Q, ZICK_HOMSY_SC, spheres_sa, spheres_sc_sa
from porosph.geometry.lattice import radius_for_porosity
from porosph.reference.periodic_stokes import PRIMITIVE, PeriodicStokeslet, sphere_lattice_drag


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_ewald_sum_does_not_depend_on_the_splitting(lattice):
    # the real/reciprocal split is a computational device: the periodic Stokeslet is one
    # function (a wrong real-space kernel shows up here at the 10% level)
    d = np.array([[0.1, 0.2, -0.05], [0.3, 0.01, 0.2], [-0.02, 0.15, 0.11]])
    g = [PeriodicStokeslet(PRIMITIVE[lattice], xi=x)(d) for x in (2.0, 3.5, 6.0)]
    scale = np.abs(g[0]).max()
    assert np.abs(g[1] - g[0]).max() < 1e-10 * scale
    assert np.abs(g[2] - g[0]).max() < 1e-10 * scale


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_periodic_stokeslet_is_symmetric_and_divergence_free(lattice):
    G = PeriodicStokeslet(PRIMITIVE[lattice])
    x = np.array([0.13, -0.07, 0.21])
    g = G(x[None, :])[0]
    assert np.allclose(g, g.T, atol=1e-12 * np.abs(g).max())
    assert np.allclose(G(-x[None, :])[0], g, atol=1e-12 * np.abs(g).max())   # even in x
    h = 1e-4                                   # div G = 0, by central differences
    div = sum(G((x + h * e)[None, :])[0][i] - G((x - h * e)[None, :])[0][i]
              for i, e in enumerate(np.eye(3))) / (2 * h)
    assert np.abs(div).max() < 1e-5 * np.abs(g).max() / np.linalg.norm(x)


@pytest.mark.parametrize("lattice", ["sc", "bcc", "fcc"])
def test_dilute_limit_of_hasimoto(lattice):
    # 1/K = 1 - b c^(1/3) + c + O(c^2) (Hasimoto 1959; Sangani & Acrivos 1982): at c = 0.001
    # the neglected terms are ~2e-6; b is each lattice's own constant
    c = 0.001
    r = sphere_lattice_drag(lattice, c, n_sources=150)
    assert r.K == pytest.approx(1 / (1 - HASIMOTO_B[lattice] * c ** (1 / 3) + c), rel=2e-5)


def test_simple_cubic_against_zick_homsy_and_sangani_acrivos():
    for c, n in ((0.125, 200), (0.343, 400)):
        r = sphere_lattice_drag("sc", c, n_sources=n)
        # Zick & Homsy give 4 and 3 significant figures
        assert r.K == pytest.approx(ZICK_HOMSY_SC[c], rel=5e-4 if c < 0.2 else 2e-3)
    r = sphere_lattice_drag("sc", 0.064, n_sources=150)
    assert r.K == pytest.approx(spheres_sc_sa(0.064), rel=2e-4)


def test_body_centred_cubic_against_sangani_acrivos():
    # the transcribed BCC series: its first coefficient is the lattice's Hasimoto constant,
    # q_1 = b c_max^(1/3) (an independent lattice sum), and at c = 0.25 the series (truncation
    # below 1e-5 there) and the periodic-Stokeslet solution agree
    assert SA_BCC_Q[1] == pytest.approx(HASIMOTO_B["bcc"] * C_MAX["bcc"] ** (1 / 3), rel=1e-5)
    r = sphere_lattice_drag("bcc", 0.25, n_sources=300)
    assert r.K == pytest.approx(spheres_sa("bcc", 0.25), rel=2e-4)
    with pytest.raises(ValueError, match="fcc"):
        spheres_sa("fcc", 0.2)
    with pytest.raises(ValueError, match="separate spheres"):
        spheres_sa("bcc", 0.7)


def test_permeability_identity_and_overlap_refused():
    r = sphere_lattice_drag("bcc", 0.1, n_sources=100)
    a = radius_for_porosity("bcc", 0.9)
    assert r.k_over_d2 == pytest.approx(2 * a * a / (9 * 0.1 * r.K) / (2 * a) ** 2, rel=1e-12)
    with pytest.raises(ValueError, match="reaches porosities"):     # beyond pore closure
        sphere_lattice_drag("fcc", 0.97)
    with pytest.raises(ValueError, match="lattice"):
        sphere_lattice_drag("hcp", 0.1)


def test_flux_route_returns_the_cell_mean_for_separate_spheres():
    # the superficial velocity of consolidated packings is a flux through planes; for separate
    # spheres it must equal the cell mean U of the represented field (a check on the planes,
    # the quadrature and the no-slip solution)
    a = sphere_lattice_drag("sc", 0.3, n_sources=200)
    b = sphere_lattice_drag("sc", 0.3, n_sources=200, flux=True, plane_points=48)
    assert b.K == pytest.approx(a.K, rel=5e-4)
    assert b.flux_mismatch < 1e-3


@pytest.mark.slow
def test_consolidated_simple_cubic_against_lattice_boltzmann():
    # SC at porosity 0.25 (R/L = 0.58, overlapping): the independent LBM value of
    # benchmarks/peers/lbmpy_lattices.py (benchmarks/peers/results/lbmpy_lattices.json:
    # k/d^2 = 3.025e-4, Richardson 24/32/48^3, +-5.9%)
    r = sphere_lattice_drag("sc", 0.75, n_sources=400, source_radius=0.6, plane_points=64)
    assert r.flux_mismatch < 0.01
    assert r.k_over_d2 == pytest.approx(3.025e-4, rel=0.059)


def test_committed_table_agrees_with_zick_homsy_and_is_used():
    # porosph/reference/stokes_spheres.csv (benchmarks/stokes_reference.py) where Zick & Homsy
    # tabulate SC, and porosph.reference hands its BCC values out as the reference
    from porosph.analysis.references import reference_permeability
    from porosph.reference import stokes_table
    table = stokes_table()
    shared = [(c, K) for c, K in ZICK_HOMSY_SC.items() if ("sc", round(c, 6)) in table]
    assert len(shared) >= 5
    for c, K in shared:
        assert table[("sc", round(c, 6))]["K"] == pytest.approx(K, rel=1e-3)
    cfg = {"dimension": 3, "resolution": 16,
           "geometry": {"type": "lattice", "lattice": "bcc", "porosity": 0.6, "cell_size": 1e-3}}
    k, source = reference_permeability(cfg)
    d = 2 * radius_for_porosity("bcc", 0.6) * 1e-3
    assert "Stokes solution" in source
    assert k == pytest.approx(table[("bcc", 0.4)]["k_over_d2"] * d * d, rel=1e-9)
    # between the table's points the series, where it holds (BCC to c = 0.45), else none
    cfg["geometry"]["porosity"] = 0.7
    k, source = reference_permeability(cfg)
    a = radius_for_porosity("bcc", 0.7) * 1e-3
    assert "Sangani & Acrivos" in source
    assert k == pytest.approx(2 * a * a / (9 * 0.3 * spheres_sa("bcc", 0.3)), rel=1e-12)
    cfg["geometry"]["porosity"] = 0.5
    assert reference_permeability(cfg) is None
