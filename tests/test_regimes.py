"""The regime map (porosph.analysis.regimes) from points of known laws: the intrinsic k, the
regimes, the weak-inertia coefficient, the Forchheimer beta, the transitions and the
unsteady signature of a history, and points it refuses."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from porosph.analysis.regimes import (Point, RegimeError, classify, intrinsic_permeability,
                                      unsteady_signature)

K, L, RHO, MU = 2.0e-10, 1.0e-4, 1000.0, 1.0e-3


def law(re, b, re_t):
    """k / k_app - 1: b Re^2 up to re_t (weak inertia), continued linearly above it
    (Forchheimer: 1/k_app = 1/k + beta rho U / mu with beta = b re_t L / k)."""
    return b * re * re if re <= re_t else b * re_t * re


def points(res, b=0.01, re_t=3.0):
    out = []
    for re in res:
        U = re * MU / (RHO * L)
        out.append(Point(re=re, k_app=K / (1.0 + law(re, b, re_t)), superficial_velocity=U,
                         case=f"re{re:g}"))
    return out


def test_regimes_fits_and_transitions_of_known_laws():
    res = list(np.geomspace(1e-3, 100.0, 26))
    m = classify(points(res), L, RHO, MU)
    assert m["intrinsic_permeability"] == pytest.approx(K, rel=1e-6)
    reg = {p["re"]: p["regime"] for p in m["points"]}
    for re, r in reg.items():
        d = 1 - 1 / (1 + law(re, 0.01, 3.0))
        if d <= 0.0099:
            assert r == "creeping", (re, r)
        elif 1.05 * math.sqrt(0.01 / 0.01) < re < 3.0 / 1.5:
            assert r == "weak_inertia", (re, r)
        elif re > 3.0 * 1.6:
            assert r == "forchheimer", (re, r)
    assert m["weak_inertia"]["b"] == pytest.approx(0.01, rel=0.05)
    fo = m["forchheimer"]
    assert fo["beta"] == pytest.approx(0.01 * 3.0 * L / K, rel=0.02)
    assert fo["beta_times_length"] == pytest.approx(fo["beta"] * L)
    kinds = [(t["from"], t["to"]) for t in m["transitions"]]
    assert kinds == [("creeping", "weak_inertia"), ("weak_inertia", "forchheimer")]
    # creeping ends where b Re^2 = 1%: Re = 1
    assert 0.6 < m["transitions"][0]["re"] < 1.6


def test_intrinsic_k_from_points_already_off_by_a_little():
    """The lowest point at Re 0.5 is 0.25% low; the Re^2 fit recovers k within 1e-6."""
    k, se = intrinsic_permeability(points([0.5, 0.7, 1.0, 1.4], b=0.01, re_t=100.0))
    assert k == pytest.approx(K, rel=1e-6) and se is not None


def test_unsteady_history_periodic_chaotic_and_settling():
    t = np.linspace(0.0, 100.0, 4001)
    per = unsteady_signature(t, 1.0 + 0.05 * np.sin(2 * np.pi * 1.3 * t))
    assert per["kind"] == "periodic" and per["frequency"] == pytest.approx(1.3, abs=0.03)
    assert per["fluctuation"] == pytest.approx(0.05 / math.sqrt(2), rel=0.05)
    rng = np.random.default_rng(3)
    noise = unsteady_signature(t, 1.0 + 0.02 * rng.standard_normal(t.size))
    assert noise["kind"] == "chaotic"
    assert unsteady_signature(t, 1.0 - np.exp(-t / 5.0)) is None          # settling
    assert unsteady_signature(t, np.full(t.size, 2.0)) is None            # steady


def test_an_unsteady_run_is_not_reported_as_steady():
    pts = points([1e-3, 1e-2, 0.1, 1.0])
    t = np.linspace(0.0, 50.0, 2001)
    U = pts[-1].superficial_velocity
    pts.append(Point(re=30.0, k_app=0.5 * K, superficial_velocity=U, converged=False,
                     history=(t, U * (1 + 0.1 * np.sin(2 * np.pi * 0.4 * t))), case="re30"))
    m = classify(pts, L, RHO, MU)
    last = m["points"][-1]
    assert last["regime"] == "unsteady" and last["unsteady"]["kind"] == "periodic"
    assert m["unsteady"]["strouhal"][0] == pytest.approx(0.4 * L / U, rel=0.05)
    assert m["transitions"][-1]["to"] == "unsteady"


@settings(max_examples=20, deadline=None)
@given(st.sampled_from([0.0, -1.0, math.nan, math.inf]))
def test_bad_points_are_refused_with_the_case_named(bad):
    pts = points([0.01, 0.1])
    pts[1].re = bad
    with pytest.raises(RegimeError, match="case re0.1: Reynolds number"):
        classify(pts, L, RHO, MU)
    with pytest.raises(RegimeError, match="at least two"):
        classify(points([0.01]), L, RHO, MU)


CYL = ("dimension: 2\n"
       "geometry: {type: cylinders, arrangement: square, cell_size: 1.0e-3, "
       "solid_fraction: 0.2}\nresolution: 16\n"
       "fluid: {body_force: [1.0, 0.0], reynolds: 0.01}\n")


def _regimes(tmp_path, run, res):
    import csv
    import json
    from porosph.cli import main
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CYL + run)
    out = tmp_path / "r"
    assert main(["regimes", str(cfg), "--out", str(out), "--re", *res, "--quiet",
                 "--workers", "1"]) == 0
    rows = list(csv.DictReader(open(out / "regimes.csv")))
    return rows, json.loads((out / "regimes.json").read_text()), out


def test_porosph_regimes_on_creeping_points(tmp_path):
    """Two creeping runs of a square array: both creeping, k the creeping limit (their k_app
    differ by 5e-7), the files written."""
    rows, m, out = _regimes(tmp_path, "run: {stop: steady, tolerance: 1.0e-5, "
                                      "stability_periods: 3e1}\n", ["0.001", "0.01"])
    assert [r["regime"] for r in rows] == ["creeping", "creeping"]
    import json
    s = json.loads((out / "cases" / "re0.001" / "summary.json").read_text())
    # the config's run.stability_periods, read by its schema (YAML reads 3e1 as a string);
    # creeping points are not tested
    assert s["config"]["run"]["stability_periods"] == 30.0 and s["stability"] is None
    assert all(abs(float(r["k_app_over_k"]) - 1) < 1e-5 for r in rows)
    assert m["transitions"] == [] and "Re = U d / nu" in m["reynolds_definition"]
    assert (out / "regimes.png").stat().st_size > 0 and (out / "regimes.md").exists()


@pytest.mark.slow
def test_porosph_regimes_maps_a_cylinder_array(tmp_path):
    """`porosph regimes` on a 2D square array at 16 across, eulerian by Newton's method:
    measured k_app / k 1.000, 1.000, 0.990 at Re 3.0 and 0.945 at Re 7.6; creeping, then
    weak inertia, with b fitted. Re 7 is the highest the particles resolve here (7.2)."""
    rows, m, out = _regimes(tmp_path, "run: {stop: steady, tolerance: 1.0e-5, mode: eulerian, "
                                      "solver: steady}\n", ["0.001", "0.01", "3", "7"])
    assert [r["regime"] for r in rows][:2] == ["creeping", "creeping"]
    ratio = [float(r["k_app_over_k"]) for r in rows]
    assert abs(ratio[0] - 1) < 1e-4 and ratio[-1] < ratio[-2] < 1.0
    assert rows[-1]["regime"] == "weak_inertia" and m["weak_inertia"]["b"] > 0
    assert m["transitions"][0]["from"] == "creeping"
    assert all(r["mode"] == "eulerian" for r in rows)


def test_porosph_regimes_refuses_bad_reynolds_numbers(tmp_path, capsys):
    from porosph.cli import main
    cfg = tmp_path / "c.yaml"
    cfg.write_text("dimension: 2\ngeometry: {type: cylinders, cell_size: 1.0e-3, "
                   "solid_fraction: 0.2}\nresolution: 16\nfluid: {body_force: [1.0, 0.0]}\n")
    assert main(["regimes", str(cfg), "--re", "0.1", "-1"]) == 2
    assert "allowed at least two Reynolds numbers, each > 0" in capsys.readouterr().err
    assert main(["regimes", str(tmp_path / "missing.yaml"), "--re", "0.1", "1"]) == 2


def test_the_resolution_limit_is_the_wall_layer_against_the_kernel_support():
    """Re <= (l / rc)^2: the square array at 16 across has d = 8.07 dx; Wendland C2 at
    h = 1.5 dx has rc = 3 dx, with fixed and with moving particles (the modes' default
    kernel), and run.mode: auto takes the stricter; quintic at h = 1.2 dx has rc = 3.6 dx."""
    import math
    import porosph as pph
    from porosph.plan import resolved_reynolds_for
    from porosph.plugins import get_manager
    from porosph.scene import Scene
    import yaml
    for mode, rc in (("eulerian", 3.0), ("dynamic", 3.0), ("auto", 3.0)):
        cfg = pph.load_config(dict(yaml.safe_load(CYL), run={"mode": mode}))
        scene = Scene.from_config(cfg)
        d = 2 * scene.geometry.a
        limit = resolved_reynolds_for(cfg, scene, get_manager())
        assert math.isclose(limit, (d / (rc * scene.dx)) ** 2, rel_tol=1e-12), (mode, limit)
    cfg = pph.load_config(dict(yaml.safe_load(CYL), kernel={"type": "quintic_spline",
                                                            "h_over_dx": 1.2}))
    scene = Scene.from_config(cfg)
    limit = resolved_reynolds_for(cfg, scene, get_manager())
    assert math.isclose(limit, (2 * scene.geometry.a / (3.6 * scene.dx)) ** 2, rel_tol=1e-12)


def test_porosph_regimes_refuses_or_leaves_out_unresolved_reynolds_numbers(tmp_path, capsys):
    """Re 50 at 16 across is refused before anything runs, with the spacing it needs; with
    --skip-unresolved the resolved points run alone."""
    from porosph.cli import main
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CYL + "run: {stop: steady, tolerance: 1.0e-5}\n")
    out = tmp_path / "r"
    assert main(["regimes", str(cfg), "--out", str(out), "--re", "0.001", "0.01", "50"]) == 2
    err = capsys.readouterr().err
    assert "fluid.reynolds 50 above 7.24" in err and "Re 50: dx <= 2.38e-05 m" in err, err
    assert not (out / "cases").exists()
    assert main(["regimes", str(cfg), "--out", str(out), "--re", "0.001", "50",
                 "--skip-unresolved"]) == 2
    assert "fewer than two resolved Reynolds numbers" in capsys.readouterr().err
    assert main(["regimes", str(cfg), "--out", str(out), "--re", "0.001", "0.01", "50",
                 "--skip-unresolved", "--quiet", "--workers", "1"]) == 0
    assert "left out" in capsys.readouterr().err
    import csv
    rows = list(csv.DictReader(open(out / "regimes.csv")))
    assert [r["case"] for r in rows] == ["re0.001", "re0.01"], rows


def test_a_run_above_the_resolution_limit_is_flagged_before_it_runs(capsys):
    """The a-priori Re 50 on 16 across (limit 7.2 with fixed particles) is named in the run's
    log before the first step, with the spacing that would resolve it."""
    import porosph as pph
    import yaml
    cfg = dict(yaml.safe_load(CYL), run={"mode": "eulerian", "solver": "march",
                                         "stop": "steps", "max_steps": 2})
    cfg["fluid"]["reynolds"] = 50.0
    pph.run(cfg)
    err = capsys.readouterr().err
    assert "warning: a-priori Reynolds number 50 above 7.24" in err, err
    assert "times finer than" in err


def test_weak_inertia_coefficient_from_creeping_points_when_the_law_turns_linear_early():
    """The drag's Re^2 correction reaches only 0.9% before it turns linear (Forchheimer), as
    on the 40^3 sphere lattices: no point is labelled weak inertia, yet b comes from the
    creeping points whose deviation is measurable and grows as Re^2; the intrinsic k is not
    biased by the linear points (the creeping fit stops within 2% of the lowest k_app)."""
    b, re_t = 5e-4, 4.3                       # b re_t^2 = 0.92%: still creeping at re_t
    res = [0.004, 0.4, 1.3, 4.3, 12.6, 24.0, 46.0]
    m = classify(points(res, b=b, re_t=re_t), L, RHO, MU)
    assert m["intrinsic_permeability"] == pytest.approx(K, rel=1e-6)
    assert not any(p["regime"] == "weak_inertia" for p in m["points"])
    wi = m["weak_inertia"]
    assert wi["b"] == pytest.approx(b, rel=1e-6) and wi["creeping_points"] == wi["points"] >= 2
    assert m["forchheimer"]["beta"] == pytest.approx(b * re_t * L / K, rel=1e-6)
