"""Output: particle VTU files (meshio; ParaView reads them), atomic result files, checkpoints."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def _tmp_near(path: Path):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def atomic_write_text(path, text: str):
    """Write a whole file or nothing: temporary file in the same folder, then rename."""
    path = Path(path)
    tmp = _tmp_near(path)
    tmp.write_text(text)
    os.replace(tmp, path)


def atomic_save_npz(path, **arrays):
    path = Path(path)
    tmp = _tmp_near(path)
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)


def write_particles_vtu(path, xf, vf, rhof, pf, xs, rho0, ps, flag=None):
    """Particles as VTK vertices: point data velocity (3 components), density, pressure,
    kind (0 fluid, 1 solid), and flag where given (failure output)."""
    import meshio
    path = Path(path)
    dim = xf.shape[1]
    nf, ns = xf.shape[0], xs.shape[0]
    pts = np.zeros((nf + ns, 3))
    pts[:nf, :dim] = xf
    pts[nf:, :dim] = xs
    vel = np.zeros((nf + ns, 3))
    vel[:nf, :dim] = vf
    data = {
        "velocity": vel,
        "density": np.concatenate([rhof, np.full(ns, rho0)]),
        "pressure": np.concatenate([pf, np.full(ns, ps)]),
        "kind": np.concatenate([np.zeros(nf, np.int32), np.ones(ns, np.int32)]),
    }
    if flag is not None:
        data["flag"] = np.concatenate([np.asarray(flag, np.int32), np.zeros(ns, np.int32)])
    cells = [("vertex", np.arange(nf + ns, dtype=np.int64).reshape(-1, 1))]
    mesh = meshio.Mesh(pts, cells, point_data=data)
    tmp = _tmp_near(path).with_suffix(".vtu")
    meshio.write(tmp, mesh, file_format="vtu")
    os.replace(tmp, path)
