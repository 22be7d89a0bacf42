"""Output: particle VTU files (meshio; ParaView reads them), atomic result files, checkpoints."""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:                       # pragma: no cover (not POSIX)
    fcntl = None

import numpy as np


_UMASK = os.umask(0)
os.umask(_UMASK)


class OutputError(RuntimeError):
    """An output could not be written (full disk, read-only folder, a folder in use); what
    was written before is kept."""


def _describe(e: OSError) -> str:
    import errno
    name = errno.errorcode.get(e.errno, "") if e.errno else ""
    return f"{e.strerror or e}" + (f" ({name})" if name else "")


@contextmanager
def atomic_path(path, suffix=""):
    """Write a whole file or nothing: the body writes the yielded temporary path (in the same
    folder, hidden, ``.tmp``), which is then flushed to disk (fsync), renamed over ``path``
    and the folder entry synced; on any error the temporary file is removed, ``path`` keeps
    its previous content and an OSError becomes one OutputError naming the file."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix + ".tmp",
                                   dir=path.parent)
        os.fchmod(fd, 0o666 & ~_UMASK)          # as open() would create it, not 0600
        os.close(fd)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {_describe(e)}; files written before are "
                          "kept") from None
    tmp = Path(tmp)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {_describe(e)}; its previous content and "
                          "the files written before are kept") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _fsync_dir(folder):
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path, text: str):
    """Write a whole text file or nothing (atomic_path)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_save_npz(path, **arrays):
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)


def atomic_savefig(fig, path, **kw):
    """matplotlib's savefig, atomically (atomic_path); the format from path's suffix."""
    path = Path(path)
    with atomic_path(path, suffix=path.suffix) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kw)


def remove_stale_temporaries(folder):
    """Remove the temporary files of writes that a kill interrupted (``.NAME.*.tmp``); call
    only while holding the folder's lock."""
    for f in Path(folder).glob(".*.tmp"):
        try:
            f.unlink()
        except OSError:
            pass


@contextmanager
def folder_lock(folder, what: str, wait_seconds: float = 0.0):
    """Hold ``folder/.porosph.lock`` (an advisory flock, released by the kernel when the
    process dies, even by SIGKILL) while the body runs. A folder already held by another
    process is waited for up to ``wait_seconds``, then refused with one OutputError naming
    the holder's pid."""
    import time
    folder = Path(folder)
    try:
        fh = open(folder / ".porosph.lock", "a+")
    except OSError as e:
        raise OutputError(f"cannot write in {folder}: {_describe(e)}") from None
    try:
        if fcntl is not None:
            t0 = time.monotonic()
            while True:
                try:
                    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() - t0 >= wait_seconds:
                        fh.seek(0)
                        holder = fh.read().strip() or "unknown"
                        raise OutputError(
                            f"{folder} is in use by another porosph {what} ({holder}); wait "
                            "for it to finish or choose another output folder") from None
                    time.sleep(0.2)
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"pid {os.getpid()}")
            fh.flush()
        except OSError:
            pass
        yield
    finally:
        fh.close()              # releases the lock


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
    with atomic_path(path, suffix=".vtu") as tmp:
        meshio.write(tmp, mesh, file_format="vtu")


def lattice_indices(points, lo, dx):
    """Integer lattice indices of particles at ``lo + (i + 1/2) dx`` (one row per particle,
    one column per axis of ``points``)."""
    dim = points.shape[1]
    return np.rint((points - np.asarray(lo, float)[:dim]) / dx - 0.5).astype(np.int64)


def write_lattice_vti(path, lo, dx, shape, x_fluid, v_fluid, p_fluid):
    """The fluid fields of a fixed-particle run on its lattice as a VTK image (.vti), one point
    per lattice site ``lo + (i + 1/2) dx``: ``velocity`` (3 components, m/s), ``speed`` (m/s),
    ``pressure`` (Pa) and ``pore`` (1 fluid, 0 solid: velocity and pressure 0 there). ParaView
    volume-renders, slices and traces streamlines on it directly. For a voxel image at one
    voxel per particle the lattice is the voxel grid."""
    import base64
    path = Path(path)
    dim = x_fluid.shape[1]
    n = np.ones(3, np.int64)
    n[:dim] = np.asarray(shape, np.int64)[:dim]
    idx = lattice_indices(x_fluid, lo, dx)
    if np.any(idx < 0) or np.any(idx >= n[:dim]):
        raise ValueError("a fluid particle lies outside the lattice box")
    flat = idx[:, 0] + n[0] * (idx[:, 1] + (n[1] * idx[:, 2] if dim == 3 else 0))
    N = int(np.prod(n))
    vel = np.zeros((N, 3))
    vel[flat, :dim] = v_fluid
    pres = np.zeros(N)
    pres[flat] = p_fluid
    pore = np.zeros(N, np.uint8)
    pore[flat] = 1

    def arr(name, a, vtype, comps=1):
        raw = np.ascontiguousarray(a).tobytes()
        blob = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
        return (f'        <DataArray type="{vtype}" Name="{name}" NumberOfComponents="{comps}" '
                f'format="binary">{blob}</DataArray>')
    origin = np.zeros(3)
    origin[:dim] = np.asarray(lo, float)[:dim] + dx / 2
    ext = " ".join(f"0 {int(v) - 1}" for v in n)
    sp = f"{dx!r} {dx!r} {dx!r}"
    text = "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">',
        f'  <ImageData WholeExtent="{ext}" Origin="{" ".join(map(repr, origin.tolist()))}" '
        f'Spacing="{sp}">',
        f'    <Piece Extent="{ext}">',
        '      <PointData Scalars="speed" Vectors="velocity">',
        arr("velocity", vel.astype("<f8"), "Float64", 3),
        arr("speed", np.linalg.norm(vel, axis=1).astype("<f8"), "Float64"),
        arr("pressure", pres.astype("<f8"), "Float64"),
        arr("pore", pore, "UInt8"),
        "      </PointData>", "    </Piece>", "  </ImageData>", "</VTKFile>", ""])
    atomic_write_text(path, text)
