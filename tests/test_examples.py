"""Every example in examples/ runs, at a reduced resolution set through overrides, and gives
numbers near its reference: an example that stops working fails here, not in a user's hands."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

import porosph as pph
from porosph.study import Study

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# reduced resolution per example, and the error against its reference it must stay within
# there (measured at these resolutions: poiseuille +3.4%, lattices within 16%, cylinders 5%)
REDUCED = {"poiseuille.yaml": (12, 0.05), "lattice_sweep.yaml": (10, 0.25),
           "cylinder_sweep.yaml": (16, 0.10),
           # ct examples: two voxels per particle (voxels_per_particle, not resolution)
           "ct_tensor.yaml": (2, 0.40), "ct_rev.yaml": (1, None),
           "ct_sensitivity.yaml": (1, None),
           # porosph regimes: the resolution, two creeping Reynolds numbers
           "regimes_cylinders.yaml": (16, None)}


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


def test_regimes_example(tmp_path):
    """`porosph regimes` on the example at 16 across and two creeping Reynolds numbers: both
    creeping, the intrinsic k their creeping limit within 1e-5, Sangani & Acrivos' square
    array within 10% (k_app / a^2 at solid fraction 0.2 and 16 across)."""
    import csv
    import json
    from porosph.analysis.references import reference_permeability
    from porosph.cli import main
    n, _ = REDUCED["regimes_cylinders.yaml"]
    cfg = yaml.safe_load((EXAMPLES / "regimes_cylinders.yaml").read_text())
    cfg["resolution"] = n
    path = tmp_path / "regimes_cylinders.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    assert main(["regimes", str(path), "--out", str(out), "--re", "0.001", "0.01",
                 "--quiet", "--workers", "1"]) == 0
    rows = list(csv.DictReader(open(out / "regimes.csv")))
    assert [r["regime"] for r in rows] == ["creeping", "creeping"]
    m = json.loads((out / "regimes.json").read_text())
    assert abs(float(rows[0]["k_app"]) / m["intrinsic_permeability"] - 1) < 1e-5
    ref = reference_permeability(pph.load_config(cfg))
    assert abs(m["intrinsic_permeability"] / ref[0] - 1) < 0.10, (m["intrinsic_permeability"], ref)


def test_ct_tensor_example():
    """The scanned pack at two voxels per particle, along x: converged, the velocity nearly
    along the force (the tensor's off-diagonal column entries under a fifth of k_xx), and
    k_xx within 40% of lbmpy's on the binary pack it was scanned from, at one voxel per
    lattice site (benchmarks/results/validate_ct_pack.json; measured +32%: the coarser
    spacing, the blur and noise of the scan, and the wall estimate, +6.6% at one voxel per
    particle on the binary pack)."""
    import json
    vpp, tol = REDUCED["ct_tensor.yaml"]
    r = pph.run(EXAMPLES / "ct_tensor.yaml", quiet=True,
                overrides={"geometry.voxels_per_particle": vpp, "run.directions": ["x"]})
    K = np.array([[v if v is not None else np.nan for v in row]
                  for row in r.tensor["permeability_tensor"]])
    assert r.converged
    assert np.all(np.abs(K[1:, 0]) < 0.2 * K[0, 0])
    data = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "validate_ct_pack.json"
    lb = np.array(json.loads(data.read_text())["rows"]["pack"]["lbmpy_tensor"])
    assert abs(K[0, 0] / lb[0, 0] - 1) < tol, (K[0, 0], lb[0, 0])


def test_ct_rev_example(tmp_path):
    """The REV study, small: a 32^3 corner of the image as the whole and two of its 16^3 tiles
    (periodic, one voxel per particle): rev.md and rev.png written, the two sizes grouped, and
    the whole's k between a third and three times the tiles' mean."""
    from porosph.report import rev_table
    spec = yaml.safe_load((EXAMPLES / "ct_rev.yaml").read_text())
    spec["sweep"]["zip"]["geometry.crop"] = [[[0, 32]] * 3, [[0, 16], [0, 16], [0, 16]],
                                             [[0, 16], [0, 16], [16, 32]]]
    spec["sweep"]["product"]["geometry.mirror"] = [None]
    spec["executor"] = {"workers": 1, "threads": "auto"}
    rows = Study(spec, src=str(EXAMPLES / "ct_rev.yaml"), base_dir=EXAMPLES).run(
        tmp_path / "rev", quiet=True)
    assert all(r["converged"] in (True, "True") for r in rows)
    groups = rev_table(rows)
    assert sorted(groups) == [16.0, 32.0] and len(groups[16.0]) == 2
    whole = float(groups[32.0][0]["permeability"])
    tiles = np.mean([float(r["permeability"]) for r in groups[16.0]])
    assert 1 / 3 < whole / tiles < 3.0
    assert (tmp_path / "rev" / "rev.png").exists()
    assert "Largest sub-volume" in (tmp_path / "rev" / "rev.md").read_text()


def test_ct_sensitivity_example(tmp_path):
    """The sensitivity study at two thresholds on a 24^3 corner: grey >= threshold is solid,
    so the lower threshold makes more solid, a lower porosity and a lower k."""
    spec = yaml.safe_load((EXAMPLES / "ct_sensitivity.yaml").read_text())
    spec["sweep"]["product"].update({"geometry.threshold": [118, 138],
                                     "geometry.voxels_per_particle": [1],
                                     "geometry.mirror": [None],
                                     "geometry.crop": [[[0, 24]] * 3]})
    spec["executor"] = {"workers": 1, "threads": "auto"}
    rows = Study(spec, src=str(EXAMPLES / "ct_sensitivity.yaml"), base_dir=EXAMPLES).run(
        tmp_path / "sens", quiet=True)
    by = {int(r["geometry.threshold"]): r for r in rows}
    assert float(by[118]["porosity"]) < float(by[138]["porosity"])
    assert float(by[118]["permeability"]) < float(by[138]["permeability"])
    assert (tmp_path / "sens" / "permeability_vs_key.png").exists()
