"""porosph inspect: the record of a case before it runs (porosity, percolation, thin pores,
resources, pictures) and its refusals."""
import json
from pathlib import Path

import numpy as np
import pytest

from porosph.inspect import inspect, thin_fraction
from porosph.schema import ConfigError

H = 1e-5
FIBERFORM = Path(__file__).resolve().parents[2] / "shared" / "ct" / "fiberform_100.tif"


def _slab(width, n=24):
    pore = np.zeros((n, n, n), bool)
    pore[:, :, :width] = True          # a slab of `width` voxels along the last axis
    return pore


def test_thin_fraction_of_a_slab_follows_its_width():
    """A slab `width` voxels wide has local thickness `width` everywhere: none of it is under
    2 r for r < width / 2, all of it for r > width / 2."""
    pore = _slab(10)
    assert thin_fraction(pore, 4.0) == 0.0
    assert thin_fraction(pore, 5.5) == 1.0
    # two slabs, 4 and 12 voxels wide: at r = 3 only the narrow one is thin
    two = np.zeros((24, 24, 24), bool)
    two[:, :, 0:4] = True
    two[:, :, 8:20] = True
    assert thin_fraction(two, 3.0) == pytest.approx(4 / 16)


def _write(tmp_path, img):
    p = tmp_path / "img.npy"
    np.save(p, img)
    return p


def _cfg(path, force=(1.0, 0.0, 0.0), **geo):
    return {"dimension": 3, "geometry": {"type": "ct", "path": str(path), "voxel_size": H,
                                         "threshold": 100.0, **geo},
            "fluid": {"body_force": list(force), "reynolds": 0.01}}


def _tube(n=24, width=8):
    img = np.full((n, n, n), 200, np.uint8)       # solid
    a, b = (n - width) // 2, (n + width) // 2
    img[a:b, a:b, :] = 20                          # a square tube along x (image axis 2)
    img[2:4, 2:4, 2:4] = 20                        # a closed pocket
    return img


def test_inspect_reports_porosity_percolation_pockets_and_resources(tmp_path):
    p = _write(tmp_path, _tube())
    lines = []
    rec = inspect(_cfg(p), tmp_path / "out", log=lines.append)
    assert rec["percolates"] == [True, False, False]
    assert rec["isolated_voxels"] == 8
    assert rec["porosity"] == pytest.approx((64 * 24 + 8) / 24**3)
    assert rec["connected_porosity"] == pytest.approx(64 * 24 / 24**3)
    assert rec["mode"] == "creeping" and rec["boundary"] == "mirror"
    assert rec["resources"]["sites"] == 24**3 and rec["resources"]["fits"]
    # the tube is 8 voxels (8 spacings) wide; only its 4 corner voxels per section lie outside every inscribed ball of radius 1 voxel
    assert rec["thin_fraction"] == pytest.approx(4 / 64)
    saved = json.loads((tmp_path / "out" / "inspect.json").read_text())
    assert saved["percolates"] == rec["percolates"]
    assert any("percolates: x yes, y no, z no" in l for l in lines)
    for name in ("inspect_slices.png", "inspect_pores.png"):
        if name == "inspect_pores.png":
            pytest.importorskip("pyvista")
        assert (tmp_path / "out" / name).stat().st_size > 10_000


def test_thin_pores_warn_with_the_fraction(tmp_path):
    """A tube 2 voxels wide at one voxel per particle is all under 2 spacings; one 6 voxels
    wide at 2 voxels per particle (3 spacings) only in its corners (ball centres sit on voxel
    centres, so a corner voxel is outside every inscribed ball of radius 2 voxels)."""
    rec = inspect(_cfg(_write(tmp_path, _tube(width=2))), tmp_path / "o2", pictures=False,
                  log=lambda m: None)
    assert rec["thin_fraction"] == 1.0
    assert "100.0% of the pore volume is thinner than 2 particle spacings" in rec["warnings"][0]
    rec = inspect(_cfg(_write(tmp_path, _tube(width=6)), voxels_per_particle=2),
                  tmp_path / "o6", pictures=False, log=lambda m: None)
    assert rec["thin_fraction"] == pytest.approx(12 / 36)


def test_inspect_refuses_a_sample_that_does_not_percolate_along_the_flow(tmp_path):
    p = _write(tmp_path, _tube())
    with pytest.raises(ConfigError, match="does not percolate along the flow axis y"):
        inspect(_cfg(p, force=(0.0, 1.0, 0.0)), tmp_path / "out", log=lambda m: None)


def test_inspect_refuses_a_case_too_large_before_it_allocates(tmp_path):
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc", "porosity": 0.7,
                                        "cell_size": 1e-3},
           "resolution": 900, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}
    with pytest.raises(ConfigError, match="largest resolution that fits"):
        inspect(cfg, tmp_path / "out", log=lambda m: None)


@pytest.mark.skipif(not FIBERFORM.exists(), reason="the FiberForm scan of ../shared/ct is absent")
def test_inspect_fiberform(tmp_path):
    cfg = {"dimension": 3, "geometry": {"type": "ct", "path": str(FIBERFORM),
                                        "voxel_size": 1.3e-6, "threshold": 90},
           "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}
    rec = inspect(cfg, tmp_path, pictures=False, log=lambda m: None)
    assert rec["porosity"] == pytest.approx(0.833, abs=0.002)      # ../shared/ct/README.md
    assert all(rec["percolates"]) and rec["connected_porosity"] > 0.83


def test_inspect_command(tmp_path, capsys):
    import yaml
    from porosph.cli import main
    cfgp = tmp_path / "c.yaml"
    cfgp.write_text(yaml.safe_dump(_cfg(_write(tmp_path, _tube()))))
    assert main(["inspect", str(cfgp), "--out", str(tmp_path / "o"), "--no-pictures"]) == 0
    assert "percolates: x yes, y no, z no" in capsys.readouterr().out
    assert main(["inspect", str(cfgp), "--out", str(tmp_path / "o"),
                 "--set", "fluid.body_force=[0, 0, 1]"]) == 2
    assert "does not percolate along the flow axis z" in capsys.readouterr().err
