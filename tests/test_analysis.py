"""porosph.analysis: Richardson extrapolation, the run store, the sphere-lattice table's cases,
references and summary."""
import json
import multiprocessing as mp

import pytest

from porosph.analysis.lattice_table import summarise
from porosph.analysis.lattices import (FORMAL_ORDER, TABLE_POROSITIES, TOUCHING_POROSITY,
                                       lattice_case, lattice_key)
from porosph.analysis.references import (dilute_reference, lattice_references,
                                         load_lbm_reference)
from porosph.analysis.richardson import observed_order, richardson
from porosph.analysis.runstore import RunStore
from porosph.reference import ZICK_HOMSY_SC, k_from_K


# -- Richardson --------------------------------------------------------------------------------
@pytest.mark.parametrize("ns", [(24, 32, 40), (16, 24, 40), (10, 20, 40, 80)])
@pytest.mark.parametrize("p", [0.8, 1.0, 1.7, 2.0, 3.2])
def test_richardson_recovers_an_exact_power_law(ns, p):
    k_inf, A = 2.5e-9, -4.0e-8
    ks = [k_inf + A * n**-p for n in ns]
    est = richardson(ns, ks, p_assumed=1.0)
    assert est.order_fitted
    assert est.order == pytest.approx(p, rel=1e-8)
    assert est.k_inf == pytest.approx(k_inf, rel=1e-10)
    assert observed_order(ns, ks) == pytest.approx(p, rel=1e-8)
    # the GCI bounds the distance of the finest value from the limit, with its factor 1.25
    assert est.error >= 1.25 * abs(ks[-1] - k_inf) * (1 - 1e-9)


def test_richardson_with_the_assumed_order_of_an_exact_series_is_exact():
    ns = (24, 32, 40)
    ks = [1.0 + 3.0 * n**-2.0 for n in ns]
    kinf, p, fitted, err = richardson(ns, ks, p_assumed=2.0)
    assert fitted and kinf == pytest.approx(1.0, rel=1e-12)
    r = ns[2] / ns[1]
    assert err == pytest.approx(1.25 * abs(ks[2] - ks[1]) / (r**2 - 1), rel=1e-6)


def test_richardson_fitted_order_error_covers_the_assumed_order_extrapolation():
    ns = (24, 32, 40)
    ks = [1.0 + 3.0 * n**-1.0 for n in ns]
    est = richardson(ns, ks, p_assumed=2.0)
    k_assumed = ks[2] + (ks[2] - ks[1]) / ((ns[2] / ns[1]) ** 2 - 1)
    assert est.error >= abs(est.k_inf - k_assumed)


def test_a_series_that_is_not_monotone_has_no_fitted_order():
    ns, ks = (24, 32, 40), (1.00, 1.20, 1.10)
    assert observed_order(ns, ks) is None
    est = richardson(ns, ks, p_assumed=2.0)
    # no order is fitted: the formal one is assumed and flagged, and the error is at least
    # the spread of the three values
    assert not est.order_fitted and est.order == 2.0
    assert est.error >= 0.2 - 1e-12


def test_an_order_outside_the_bracket_is_not_fitted():
    ns = (24, 32, 40)
    assert observed_order(ns, [1.0 + 1e3 * n**-6.0 for n in ns]) is None
    assert observed_order(ns, [1.0 + n**-0.2 for n in ns]) is None
    assert not richardson(ns, [1.0 + n**-0.2 for n in ns]).order_fitted


def test_richardson_needs_three_resolutions():
    with pytest.raises(ValueError):
        richardson((24, 32), (1.0, 1.1))


# -- run store ---------------------------------------------------------------------------------
def key(r):
    return (r["case"], r["n"])


def test_run_store_round_trip_sorted_and_atomic(tmp_path):
    path = tmp_path / "table.json"
    s = RunStore(path, key)
    assert len(s) == 0 and not path.exists()
    s.put({"case": "b", "n": 2, "k": 2.0})
    s.put({"case": "a", "n": 1, "k": 1.0})
    s.save()
    data = json.loads(path.read_text())
    assert [r["case"] for r in data["runs"]] == ["a", "b"] and data["superseded"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.json"]   # no temporary left
    t = RunStore(path, key)
    assert ("a", 1) in t and t[("b", 2)]["k"] == 2.0 and len(t) == 2


def test_run_store_rerun_keeps_the_old_row_as_superseded(tmp_path):
    path = tmp_path / "table.json"
    s = RunStore(path, key)
    s.put({"case": "a", "n": 1, "k": 1.0})
    s.save()
    s.put({"case": "a", "n": 1, "k": 1.0})            # the same row again: nothing superseded
    s.save()
    assert RunStore(path, key).superseded == []
    s.put({"case": "a", "n": 1, "k": 1.5})
    s.save()
    t = RunStore(path, key)
    assert t[("a", 1)]["k"] == 1.5
    assert [r["k"] for r in t.history(("a", 1))] == [1.0, 1.5]


def test_run_store_merges_two_writers(tmp_path):
    path = tmp_path / "table.json"
    a, b = RunStore(path, key), RunStore(path, key)
    a.put({"case": "a", "n": 1, "k": 1.0})
    b.put({"case": "b", "n": 1, "k": 2.0})
    a.save()
    b.save()                                          # b never read a's row: it is kept
    assert set(RunStore(path, key)) == {("a", 1), ("b", 1)}
    # a row that a store only read is not written back over a newer one
    b.put({"case": "a", "n": 1, "k": 1.1})
    b.save()
    a.put({"case": "c", "n": 1, "k": 3.0})
    a.save()
    t = RunStore(path, key)
    assert t[("a", 1)]["k"] == 1.1 and set(t) == {("a", 1), ("b", 1), ("c", 1)}
    assert a[("a", 1)]["k"] == 1.1                    # a holds the merged table after saving


def _append(path, name, count):
    s = RunStore(path, key)
    for i in range(count):
        s.put({"case": name, "n": i, "k": float(i)})
        s.save()


def test_run_store_two_processes_appending_lose_nothing(tmp_path):
    path = tmp_path / "table.json"
    ctx = mp.get_context("fork")
    ps = [ctx.Process(target=_append, args=(path, name, 25)) for name in ("p", "q")]
    for p in ps:
        p.start()
    for p in ps:
        p.join(30)
        assert p.exitcode == 0
    assert len(RunStore(path, key)) == 50


# -- the sphere-lattice table ------------------------------------------------------------------
def test_lattice_case_and_key():
    cfg = lattice_case("fcc", 0.4, 24, boundary={"type": "mirror", "pressure": "adjoint"})
    assert cfg["geometry"] == {"type": "lattice", "lattice": "fcc", "porosity": 0.4,
                               "cell_size": 1e-3}
    assert cfg["resolution"] == 24 and cfg["boundary"]["type"] == "mirror"
    assert lattice_case("sc", 0.5, 16)["boundary"] == "mirror"
    row = {"lattice": "sc", "porosity": TOUCHING_POROSITY["sc"], "resolution": 24}
    assert lattice_key(row) == ("sc", 0.476401, 24, "morris")
    assert lattice_key({**row, "boundary": "mirror"})[3] == "mirror"
    assert all(TOUCHING_POROSITY[lat] in TABLE_POROSITIES[lat] for lat in TABLE_POROSITIES)
    assert FORMAL_ORDER["mirror"] == 2.0


def test_dilute_reference():
    assert dilute_reference("sc", 0.1, 1.0) is None
    # at c = 0.027 the two dilute terms are within 0.5% of Zick & Homsy's K
    a = (3 * 0.027 / (4 * 3.141592653589793)) ** (1 / 3)
    k, src = dilute_reference("sc", 0.027, a)
    assert k == pytest.approx(k_from_K(ZICK_HOMSY_SC[0.027], a, 0.027), rel=5e-3)
    assert "Hasimoto" in src


def _lbm(lat, phi, rel_err):
    return {(lat, round(phi, 6)): {"lattice": lat, "porosity": phi, "ns": [32, 48, 64],
                                   "k_inf_over_d2": 1e-4, "error_estimate": rel_err * 1e-4}}


def test_lattice_references_choose_in_order(tmp_path):
    d = 1e-3
    sc = lattice_references("sc", TOUCHING_POROSITY["sc"], d / 2, d, {})
    assert sc["reference_source"].startswith("Zick & Homsy") and sc["kozeny_carman"] > 0
    # a consolidated point without a Stokes value: the LBM value if its error is <= 10%
    good = lattice_references("fcc", 0.1, 0.6e-3, 1.2e-3, _lbm("fcc", 0.1, 0.05))
    assert good["reference"] == pytest.approx(1e-4 * 1.2e-3**2)
    assert good["reference_source"].startswith("LBM here") and "+-5.0%" in good["reference_source"]
    poor = lattice_references("fcc", 0.1, 0.6e-3, 1.2e-3, _lbm("fcc", 0.1, 0.2))
    assert poor["reference"] is None and poor["lbm"] > 0
    # dilute, between the tabulated points: the dilute limit
    dil = lattice_references("fcc", 0.97, 0.1e-3, 0.2e-3, {})
    assert dil["reference"] == dil["dilute_limit"] and "Hasimoto" in dil["reference_source"]
    assert load_lbm_reference(tmp_path / "missing.json") == {}


def test_summarise_a_synthetic_series():
    from porosph.geometry.lattice import radius_for_porosity
    from porosph.analysis.references import reference_permeability
    lat, phi = "sc", 0.784
    R = radius_for_porosity(lat, phi) * 1e-3
    ref = reference_permeability(lattice_case(lat, phi, 16))[0]
    rows = {}
    for n in (24, 32, 40):
        k = ref * (1 + 5.0 * n**-2.0)
        r = {"lattice": lat, "porosity": phi, "resolution": n, "boundary": "mirror",
             "radius": R, "diameter": 2 * R, "overlapping": False, "k": k,
             "k_over_d2": k / (2 * R) ** 2, "n_fluid": n**3, "n_solid": 100,
             "n_solid_culled": 10, "wall_s": 1.0, "converged": True}
        rows[lattice_key(r)] = r
    (e,) = summarise(rows, (24, 32, 40), "mirror", {})
    assert e["resolution"] == 40 and e["solid_pressure"] == ["extrapolated"]
    assert e["order_fitted"] and e["order"] == pytest.approx(2.0, rel=1e-6)
    assert abs(e["error_richardson"]) < 1e-9
    assert e["error"] == pytest.approx(5.0 / 1600, rel=1e-9)
    assert set(e["errors_by_n"]) == {24, 32, 40} and e["cost"][40][2] == 1.0
    assert summarise(rows, (24, 32, 40), "morris", {}) == []
