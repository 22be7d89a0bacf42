"""The golden set: small cases over every mode, boundary model and step scheme whose
permeability and step count are pinned to 1e-12 relative, so that a change of structure that
is meant to leave the numbers alone is shown to do so.

``python tests/test_golden.py --write`` regenerates ``tests/data/golden.json``; do that only
for a change that is meant to move the numbers, and say why in the commit message.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).parent / "data" / "golden.json"
RTOL = 1e-12

_PLATES = {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": 12,
           "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [2e-4, 0.0]},
           "run": {"tolerance": 1e-5}}
_CYL = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                     "cell_size": 1e-3}, "resolution": 16,
        "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}, "kernel": "wendland_c2",
        "run": {"tolerance": 1e-5}}


def _lattice(lattice, porosity, **kw):
    return {"dimension": 3, "geometry": {"type": "lattice", "lattice": lattice,
                                         "porosity": porosity, "cell_size": 1e-3},
            "resolution": 12, "fluid": {"body_force": [0.0, 0.0, 1.0], "reynolds": 0.01},
            "kernel": "wendland_c2", "boundary": "mirror", "run": {"tolerance": 1e-4}, **kw}


CASES = {
    "poiseuille_cubic_morris": dict(_PLATES, kernel="cubic_spline", boundary="morris"),
    "poiseuille_wendland_morris": dict(_PLATES, kernel="wendland_c2", boundary="morris"),
    "poiseuille_wendland_rigid": dict(_PLATES, kernel="wendland_c2", boundary="rigid"),
    "cylinders_morris": dict(_CYL, boundary="morris"),
    "cylinders_mirror": dict(_CYL, boundary="mirror"),
    "cylinders_holmes_extrapolate": dict(_CYL, boundary="holmes",
                                         run={"tolerance": 1e-5, "extrapolate": True}),
    "sc_mirror_creeping": _lattice("sc", 0.784),
    "fcc_mirror_creeping": _lattice("fcc", 0.5),
    "morris_lattice_eulerian": {
        "dimension": 2, "geometry": {"type": "cylinders", "arrangement": "square",
                                     "cell_size": 0.1, "radius": 0.02},
        "resolution": 20, "kernel": "wendland_c2", "boundary": "morris",
        "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [1e-6, 0.0]},
        "run": {"mode": "eulerian", "tolerance": 1e-4}},
    "poiseuille_dynamic": dict(_PLATES, resolution=10, kernel="wendland_c2", boundary="morris",
                               run={"mode": "dynamic", "tolerance": 1e-4}),
    "poiseuille_dynamic_plain": dict(_PLATES, resolution=10, kernel="wendland_c2",
                                     boundary="morris", transport_velocity="off",
                                     run={"mode": "dynamic", "tolerance": 1e-4}),
    # the transport velocity under each of its momentum terms (the default's none above)
    **{f"cylinders_dynamic_transport_{c}": dict(
        _CYL, resolution=12, boundary="morris", transport_correction=c,
        fluid={"body_force": [1.0, 0.0], "reynolds": 1.0},
        run={"mode": "dynamic", "stop": "steps", "max_steps": 3000})
       for c in ("none", "stress", "advective")},
}

STUDY = {"name": "golden_study",
         "base": dict(_lattice("sc", 0.6), resolution=10),
         "sweep": {"product": {"geometry.porosity": [0.6, 0.875]}},
         "case_name": "phi{geometry.porosity}", "executor": {"workers": 1, "threads": 1}}


def run_case(name):
    import porosph as pph
    r = pph.Simulation.from_config(CASES[name]).run(quiet=True)
    return {"permeability": r.permeability, "steps": r.steps, "converged": r.converged,
            "mode": r.mode, "step_scheme": r.step_scheme}


def run_study(out):
    from porosph.study import Study
    rows = Study(STUDY).run(Path(out), quiet=True)
    return {row["case"]: {"permeability": float(row["permeability"]),
                          "steps": int(row["steps"])} for row in rows}


def _expected():
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_case(name):
    want = _expected()["cases"][name]
    got = run_case(name)
    assert got["steps"] == want["steps"], (got, want)
    assert got["mode"] == want["mode"] and got["step_scheme"] == want["step_scheme"]
    assert got["converged"] == want["converged"]
    assert got["permeability"] == pytest.approx(want["permeability"], rel=RTOL, abs=0)


def test_golden_study(tmp_path):
    want = _expected()["study"]
    got = run_study(tmp_path / "study")
    assert sorted(got) == sorted(want)
    for case, w in want.items():
        assert got[case]["steps"] == w["steps"], (case, got[case], w)
        assert got[case]["permeability"] == pytest.approx(w["permeability"], rel=RTOL, abs=0)


def test_thread_count_does_not_change_the_numbers():
    """Every particle sums its own pairs in a fixed order, so the thread count changes nothing;
    the kernel-sum walls (holmes) once read a variable that the previous particle of the same
    thread had overwritten."""
    import numba
    import porosph as pph
    cfg = dict(CASES["cylinders_holmes_extrapolate"], run={"stop": "steps", "max_steps": 300})
    before = numba.get_num_threads()
    try:
        got = []
        for t in (1, 2):
            numba.set_num_threads(t)
            got.append(pph.Simulation.from_config(cfg).run(quiet=True).v_fluid)
    finally:
        numba.set_num_threads(before)
    assert (got[0] == got[1]).all()


if __name__ == "__main__":
    if "--write" not in sys.argv:
        sys.exit("usage: python tests/test_golden.py --write   (regenerates tests/data/golden.json)")
    import tempfile
    import numba
    numba.set_num_threads(1)
    data = {"note": "permeability (m^2) and steps of tests/test_golden.py's cases",
            "cases": {}, "study": None}
    for name in sorted(CASES):
        data["cases"][name] = run_case(name)
        print(name, data["cases"][name], flush=True)
    with tempfile.TemporaryDirectory() as d:
        data["study"] = run_study(d)
    print("study", data["study"])
    GOLDEN.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {GOLDEN}")
