"""Every example in examples/ runs, at a reduced resolution set through overrides, and gives
numbers near its reference: an example that stops working fails here, not in a user's hands."""
from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

import porosph as pph
from porosph.study import Study

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# reduced resolution per example, and the error against its reference it must stay within
# there (measured at these resolutions: poiseuille +3.4%, lattices within 16%, cylinders 5%)
REDUCED = {"poiseuille.yaml": (12, 0.05), "lattice_sweep.yaml": (10, 0.25),
           "cylinder_sweep.yaml": (16, 0.10)}


def test_every_example_is_covered():
    assert sorted(p.name for p in EXAMPLES.glob("*.yaml")) == sorted(REDUCED)


def test_poiseuille_example():
    n, tol = REDUCED["poiseuille.yaml"]
    r = pph.run(EXAMPLES / "poiseuille.yaml", overrides={"resolution": n}, quiet=True)
    gap = yaml.safe_load((EXAMPLES / "poiseuille.yaml").read_text())["geometry"]["gap"]
    assert r.converged
    assert abs(r.permeability / (gap**2 / 12) - 1) < tol


@pytest.mark.parametrize("name", ["lattice_sweep.yaml", "cylinder_sweep.yaml"])
def test_study_example(name, tmp_path):
    """The study at the reduced resolution, two values of each swept key."""
    n, tol = REDUCED[name]
    spec = yaml.safe_load((EXAMPLES / name).read_text())
    spec = copy.deepcopy(spec)
    spec["base"]["resolution"] = n
    for part in ("product", "zip"):
        for key, values in spec["sweep"].get(part, {}).items():
            spec["sweep"][part][key] = [n] if key == "resolution" else values[:2]
    spec["executor"] = {"workers": 1, "threads": "auto"}
    rows = Study(spec, src=str(EXAMPLES / name)).run(tmp_path / "study", quiet=True)
    assert rows and all(r["converged"] in (True, "True") for r in rows)
    errors = [float(r["error"]) for r in rows if r["error"] not in ("", None)]
    assert errors, "the example's cases have a reference"
    assert max(abs(e) for e in errors) < tol, errors
    for plot in spec.get("report", []):
        assert list((tmp_path / "study").glob("*.png")), plot
