"""Pictures of a finished run (``porosph render DIR``): the velocity magnitude in the pore space,
drawn off-screen with pyvista (the ``viz`` extra).

The particles of ``final.vtu`` sit on the lattice ``lo + (i + 1/2) dx``; each becomes a cell of
a VTK image of spacing dx (lattice sites without a particle, the culled solid inside grains,
count as solid). 2D runs are drawn as that image seen from above, the solid grey; 3D runs as the
pore space cut open: the fluid cells coloured by |v| with one octant of the box removed, so the
flow inside the cell shows, over the solid drawn translucent grey.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


class RenderError(RuntimeError):
    """The folder holds no finished run to draw, or pyvista cannot draw here."""


def lattice_image(points, dx, values, kind):
    """Particles on a lattice of spacing dx -> (origin, shape, cell values, cell kind) of the
    image whose cells they centre; sites without a particle get kind 1 (solid), value NaN."""
    from porosph.io import lattice_indices
    lo = points.min(axis=0) - dx / 2
    idx = lattice_indices(points, lo, dx)
    shape = idx.max(axis=0) + 1
    flat = np.ravel_multi_index(tuple(idx.T), tuple(shape), order="F")
    val = np.full(int(np.prod(shape)), np.nan)
    knd = np.ones(int(np.prod(shape)), np.int8)
    val[flat] = values
    knd[flat] = kind
    return lo, shape, val, knd


def render(run_dir, out=None, window=(1000, 800)) -> Path:
    """PNG of |v| in the pore space of the run in ``run_dir`` (default ``run_dir/render.png``)."""
    run_dir = Path(run_dir)
    vtu, summ = run_dir / "final.vtu", run_dir / "summary.json"
    if not vtu.exists() or not summ.exists():
        sub = sorted(run_dir.glob("direction_*/final.vtu"))
        if sub:       # a tensor run: draw its first direction
            return render(sub[0].parent, out if out is not None else run_dir / "render.png",
                          window)
        raise RenderError(f"{run_dir}: no finished run here (final.vtu and summary.json are "
                          "written when a run ends)")
    try:
        import pyvista as pv
    except ImportError:
        raise RenderError("porosph render needs pyvista: pip install 'porosph[viz]'") from None
    import meshio
    s = json.loads(summ.read_text())
    dim, dx = int(s["config"]["dimension"]), float(s["dx"])
    m = meshio.read(vtu)
    pts = m.points[:, :dim]
    v = m.point_data["velocity"][:, :dim]
    kind = m.point_data["kind"].astype(np.int8)
    speed = np.linalg.norm(v, axis=1)
    speed[kind == 1] = np.nan
    lo, shape, val, knd = lattice_image(pts, dx, speed, kind)
    dims = np.ones(3, int)
    dims[:dim] = shape + 1
    origin = np.zeros(3)
    origin[:dim] = lo
    sp = np.full(3, dx)
    grid = pv.ImageData(dimensions=dims, spacing=sp, origin=origin)
    grid.cell_data["speed (m/s)"] = val
    grid.cell_data["kind"] = knd
    out = Path(out) if out is not None else run_dir / "render.png"
    pv.OFF_SCREEN = True
    p = pv.Plotter(off_screen=True, window_size=window)
    p.set_background("white")
    title = (f"{s['config']['geometry']['type']}: k = {s['permeability']:.4g} m^2, "
             f"porosity {s['porosity']:.4g}, Re {s['reynolds']:.3g}, mode {s['mode']}")
    bar = dict(title="speed (m/s)", color="black", fmt="%.2e", position_x=0.2, width=0.6)
    fluid = grid.threshold(0.5, scalars="kind", invert=True)
    solid = grid.threshold(0.5, scalars="kind")
    if dim == 2:
        p.add_mesh(fluid, scalars="speed (m/s)", cmap="viridis", scalar_bar_args=bar)
        if solid.n_cells:
            p.add_mesh(solid, color=[0.55, 0.55, 0.55])
        p.view_xy()
    else:
        b = grid.bounds
        mid = [(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2]
        octant = (mid[0], b[1], mid[1], b[3], mid[2], b[5])     # the corner facing the camera
        cut = fluid.clip_box(octant, invert=True)
        p.add_mesh(cut, scalars="speed (m/s)", cmap="viridis", scalar_bar_args=bar)
        if solid.n_cells:
            p.add_mesh(solid.clip_box(octant, invert=True), color=[0.6, 0.6, 0.6], opacity=0.35)
        p.view_isometric()
        p.add_axes(color="black")
    p.add_text(title, font_size=10, color="black")
    out.parent.mkdir(parents=True, exist_ok=True)
    from porosph.io import atomic_path
    img = p.screenshot(None, return_img=True)
    p.close()
    from PIL import Image
    with atomic_path(out, suffix=".png") as tmp:
        Image.fromarray(img).save(tmp, format="PNG")
    return out


def speed_slices(path, lo, dx, shape, x_fluid, v_fluid, title="") -> Path | None:
    """The speed on the three orthogonal mid planes of a 3D fixed-particle run (matplotlib;
    the solid grey), written atomically as ``path``; None without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    n = np.asarray(shape, np.int64)[:3]
    from porosph.io import lattice_indices
    idx = lattice_indices(x_fluid, lo, dx)
    speed = np.full(tuple(n), np.nan)
    speed[tuple(idx.T)] = np.linalg.norm(v_fluid, axis=1)
    vmax = np.nanmax(speed) if np.isfinite(speed).any() else 1.0
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.6")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    planes = [("z", speed[:, :, n[2] // 2].T, "x", "y"), ("y", speed[:, n[1] // 2, :].T, "x", "z"),
              ("x", speed[n[0] // 2, :, :].T, "y", "z")]
    im = None
    for ax, (name, img, hx, vy) in zip(axes, planes):
        im = ax.imshow(np.ma.masked_invalid(img), origin="lower", cmap=cmap, vmin=0, vmax=vmax,
                       interpolation="nearest")
        ax.set_title(f"{name} mid plane")
        ax.set_xlabel(f"{hx} (particles)")
        ax.set_ylabel(f"{vy} (particles)")
    fig.colorbar(im, ax=axes, shrink=0.8, label="speed (m/s)")
    fig.suptitle(title, fontsize=10)
    from porosph.io import atomic_savefig
    try:
        atomic_savefig(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)
