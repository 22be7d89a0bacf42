"""``porosph inspect CONFIG``: what a case is, in seconds, before anything is simulated.

For any geometry: the porosity, the components and mode ``auto`` chooses, the lattice sites,
particles, memory and run time (porosph.resources), and the refusal of a case that cannot fit.
For voxel images (``geometry: {type: ct}``) also: the connected porosity and the closed pockets
removed, whether each axis percolates, the pore sizes against the particle spacing (the
fraction of the pore volume whose local thickness is under two spacings, where SPH cannot
resolve the flow), and two pictures a person checks before a long run: orthogonal slices of
the grey image with the segmentation outline (``inspect_slices.png``) and the connected pore
space in 3D (``inspect_pores.png``, pyvista off-screen). Everything goes to
``DIR/inspect.json`` as well.

The local thickness at a pore point is the diameter of the largest ball inside the pore space
that contains it (Hildebrand & Ruegsegger 1997). It is at least 2 s exactly where the point
lies in the opening of the pore space by a ball of radius s: within s of a centre whose
distance to the solid is at least s. Both distances are Euclidean distance transforms
(scipy.ndimage) on the periodic image, the surface half-way between voxel centres as the
geometry puts it, the ball centres on voxel centres (so the measure errs by up to half a voxel
towards "thin", and the corners of square voxel channels count as thin).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

THIN_SPACINGS = 2.0          # local thickness below this many particle spacings is unresolved
THIN_WARN = 0.05             # warn when more than this fraction of the pore volume is thin


def thin_fraction(pore: np.ndarray, radius_voxels: float) -> float:
    """Fraction of the pore voxels whose local thickness is under 2 * radius_voxels voxels
    (periodic image; the wall half-way between voxel centres)."""
    from scipy import ndimage
    pad = int(np.ceil(radius_voxels)) + 2
    p = np.pad(pore, pad, mode="wrap")
    # distance of a pore voxel centre to the wall: to the nearest solid centre less half a voxel
    dt = ndimage.distance_transform_edt(p) - 0.5
    centres = dt >= radius_voxels
    if not centres.any():
        return 1.0
    covered = ndimage.distance_transform_edt(~centres) <= radius_voxels
    core = (slice(pad, -pad),) * pore.ndim
    n = int(pore.sum())
    return 1.0 - float(np.count_nonzero(covered[core] & pore)) / max(n, 1)


def inspect(config, out_dir, overrides=None, pictures=True, log=print) -> dict:
    """Inspect a case (a config path or dict); writes DIR/inspect.json (and the pictures of an
    image) and returns the record. Raises ConfigError where the case would be refused."""
    from porosph.config import load_config
    from porosph.io import atomic_write_text
    from porosph.simulation import Simulation
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(config, overrides)
    sim = Simulation.from_config(cfg, dry_run=True)
    geo, lay, est = sim.scene.geometry, sim.layout, sim.estimate
    rec = {"config": str(config) if isinstance(config, (str, Path)) else None,
           "geometry": cfg["geometry"]["type"], "dimension": cfg["dimension"],
           "porosity": float(geo.porosity), "spacing": lay.dx, "mode": lay.mode,
           "kernel": sim.config["kernel"]["type"], "boundary": sim.config["boundary"]["type"],
           "defaults": sim.defaults, "reynolds_estimate": lay.reynolds_estimate,
           "permeability_estimate": geo.permeability_estimate(),
           "resources": est.describe() if est is not None else None, "warnings": []}
    log(f"porosph inspect: {rec['geometry']} dim={rec['dimension']} porosity "
        f"{rec['porosity']:.4f} spacing {lay.dx:.4g} m mode {lay.mode} kernel {rec['kernel']} "
        f"boundary {rec['boundary']}")
    if getattr(geo, "image_resolution", False):
        rec.update(_image_record(geo, lay, cfg))
        per = ", ".join(f"{a} {'yes' if p else 'no'}" for a, p in zip("xyz", rec["percolates"]))
        log(f"porosph inspect: connected porosity {rec['connected_porosity']:.4f} (closed "
            f"pockets removed: {rec['isolated_voxels']} voxels, "
            f"{100 * rec['isolated_fraction_of_pores']:.2f}% of the pore space); percolates: "
            f"{per}")
        log(f"porosph inspect: {100 * rec['thin_fraction']:.1f}% of the pore volume has a local "
            f"thickness under {THIN_SPACINGS:g} particle spacings "
            f"({THIN_SPACINGS * lay.dx:.3g} m)")
        if rec["thin_fraction"] > THIN_WARN:
            w = (f"{100 * rec['thin_fraction']:.1f}% of the pore volume is thinner than "
                 f"{THIN_SPACINGS:g} particle spacings: SPH cannot resolve the flow there "
                 "(lower geometry.voxels_per_particle, or expect k to depend on it)")
            rec["warnings"].append(w)
            log(f"porosph inspect: warning: {w}")
        if pictures:
            rec["pictures"] = [str(p) for p in _pictures(geo, cfg, out, log)]
    if est is not None:
        for line in est.lines():
            log(line.replace("porosph: resources:", "porosph inspect:"))
    atomic_write_text(out / "inspect.json", json.dumps(rec, indent=1, default=float) + "\n")
    log(f"porosph inspect: wrote {out / 'inspect.json'}")
    return rec


def _image_record(geo, lay, cfg) -> dict:
    pore_all = 1.0 - geo.porosity_total
    n_pore = geo.solid.size * geo.porosity_total
    spacing_vox = lay.dx / geo.h
    return {"connected_porosity": geo.connected_porosity,
            "isolated_voxels": geo.isolated_voxels,
            "isolated_fraction_of_pores": geo.isolated_voxels / max(n_pore, 1),
            "percolates": [bool(p) for p in geo.percolates],
            "voxel_size": geo.h, "voxels": list(geo.shape),
            "mirrored_axes": ["xyz"[a] for a in geo.mirrored],
            "threshold_used": getattr(geo, "threshold_used", None),
            "solid_fraction": pore_all,
            "thin_fraction": thin_fraction(~geo.solid, THIN_SPACINGS / 2 * spacing_vox),
            "thin_definition": f"local thickness < {THIN_SPACINGS:g} particle spacings"}


def _grey(cfg):
    """The cropped grey image (z, y, x) as the geometry read it."""
    from porosph.io.images import read_volume
    g = cfg["geometry"]
    grey = read_volume(g["path"], g, g.get("reader"), None)
    c = g.get("crop")
    if c:
        grey = grey[c[0][0]:c[0][1], c[1][0]:c[1][1], c[2][0]:c[2][1]]
    return grey


def _pictures(geo, cfg, out, log):
    """Orthogonal mid slices of the grey image with the segmentation outline; the connected
    pore space in 3D."""
    paths = []
    grey = _grey(cfg)
    nz, ny, nx = grey.shape
    solid = geo.solid.transpose(2, 1, 0)[:nz, :ny, :nx]      # back to image axes (z, y, x)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("porosph inspect: the slice picture needs matplotlib: pip install 'porosph[viz]'")
    else:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
        cuts = [("z", grey[nz // 2], solid[nz // 2], "x", "y"),
                ("y", grey[:, ny // 2, :], solid[:, ny // 2, :], "x", "z"),
                ("x", grey[:, :, nx // 2], solid[:, :, nx // 2], "y", "z")]
        for ax, (name, g, s, hx, vy) in zip(axes, cuts):
            ax.imshow(g, cmap="gray", origin="lower", interpolation="nearest")
            ax.contour(s.astype(float), levels=[0.5], colors="tab:orange", linewidths=0.6)
            ax.set_title(f"{name} = mid plane (voxel {dict(z=nz, y=ny, x=nx)[name] // 2})")
            ax.set_xlabel(f"{hx} (voxels)")
            ax.set_ylabel(f"{vy} (voxels)")
        fig.suptitle(f"{cfg['geometry']['path']}: grey image, segmentation outline (orange); "
                     f"solid fraction {1 - geo.porosity_total:.3f}", fontsize=10)
        fig.tight_layout()
        from porosph.io import atomic_savefig
        p = out / "inspect_slices.png"
        try:
            atomic_savefig(fig, p, dpi=110)
        finally:
            plt.close(fig)
        paths.append(p)
        log(f"porosph inspect: wrote {p}")
    try:
        import pyvista as pv
    except ImportError:
        log("porosph inspect: the 3D picture needs pyvista: pip install 'porosph[viz]'")
        return paths
    pore = (~geo.solid).astype(np.float32)                   # (x, y, z), connected pores
    grid = pv.ImageData(dimensions=pore.shape, spacing=(geo.h,) * 3,
                        origin=(0.5 * geo.h,) * 3)
    grid.point_data["pore"] = pore.ravel(order="F")
    surf = grid.contour([0.5], scalars="pore")
    pv.OFF_SCREEN = True
    pl = pv.Plotter(off_screen=True, window_size=(900, 800))
    pl.set_background("white")
    if surf.n_points:
        pl.add_mesh(surf, color=[0.35, 0.6, 0.85], smooth_shading=True)
    pl.add_mesh(grid.outline(), color="black")
    pl.add_axes(color="black")
    pl.add_text(f"wall of the connected pore space: porosity {geo.connected_porosity:.3f}",
                font_size=10,
                color="black")
    pl.view_isometric()
    img = pl.screenshot(None, return_img=True)
    pl.close()
    from PIL import Image
    from porosph.io import atomic_path
    p = out / "inspect_pores.png"
    with atomic_path(p, suffix=".png") as tmp:
        Image.fromarray(img).save(tmp, format="PNG")
    paths.append(p)
    log(f"porosph inspect: wrote {p}")
    return paths
