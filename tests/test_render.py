"""porosph render: a PNG of the speed in the pore space of a finished run (pyvista off-screen)."""
import numpy as np
import pytest

import porosph as pph
from porosph.render import RenderError, lattice_image, render

pv = pytest.importorskip("pyvista")


def test_lattice_image_places_particles_in_their_cells():
    dx = 0.1
    pts = np.array([[0.05, 0.05], [0.15, 0.05], [0.05, 0.25]])
    lo, shape, val, knd = lattice_image(pts, dx, np.array([1.0, 2.0, 3.0]), np.zeros(3, int))
    assert np.allclose(lo, 0.0) and tuple(shape) == (2, 3)
    img = val.reshape(tuple(shape), order="F")
    assert img[0, 0] == 1.0 and img[1, 0] == 2.0 and img[0, 2] == 3.0
    assert np.isnan(img[1, 1]) and knd.reshape(tuple(shape), order="F")[1, 1] == 1


@pytest.mark.parametrize("cfg", [
    {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.3, "cell_size": 1e-3},
     "resolution": 16, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}},
    {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc", "porosity": 0.784,
                                  "cell_size": 1e-3},
     "resolution": 10, "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}],
    ids=["cylinders", "sc"])
def test_render_draws_the_speed_in_the_pores(tmp_path, cfg):
    pph.Simulation.from_config(dict(cfg, run={"tolerance": 1e-3})).run(out_dir=tmp_path,
                                                                        quiet=True)
    png = render(tmp_path)
    assert png == tmp_path / "render.png"
    from PIL import Image
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape[0] >= 600 and img.shape[1] >= 800
    colours = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert len(colours) > 50            # a colour map, not a blank or single-colour picture
    # viridis runs from dark violet to yellow: both ends appear where the flow is slow and fast
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert np.any((r > 200) & (g > 180) & (b < 100))          # yellow (fast)
    assert np.any((r < 90) & (g < 60) & (b > 60))             # violet (slow)


def test_render_of_a_folder_without_a_run_says_so(tmp_path):
    with pytest.raises(RenderError, match="no finished run here"):
        render(tmp_path)
