"""Image readers for voxel geometries (``geometry: {type: ct}``): a path -> an ndarray of axes
(z, y, x) (plane, row, column, as scikit-image and tifffile index them).

Readers are plugins (hook ``porosph_image_readers``); the built-in ones read multi-page TIFF,
a folder or glob of 2D TIFF slices (sorted by name), ``.npy`` and headerless raw volumes.
Every failure is a ConfigError naming the file, the key and what is allowed, never a
traceback from the library underneath.
"""
from __future__ import annotations

import glob as _glob
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from porosph.hookspec import hookimpl
from porosph.schema import ConfigError


GREY_KINDS = "biuf"      # numpy dtype kinds a grey value may have: bool, int, uint, float


@dataclass(frozen=True)
class ImageReaderSpec:
    """A reader: ``read(path, options, where) -> ndarray (z, y, x)``; ``suffixes`` it claims
    (lower case, with the dot); ``options`` the geometry keys it uses."""
    name: str
    read: object
    suffixes: tuple = ()
    description: str = ""
    params: dict = field(default_factory=dict)


def _tiff_pages(path, where):
    import tifffile
    try:
        arr = tifffile.imread(str(path))
    except Exception as e:       # tifffile raises many types for broken files
        raise ConfigError(f"{where}geometry.path = '{path}': not a readable TIFF "
                          f"({type(e).__name__}: {e})") from None
    return np.asarray(arr)


def read_tiff(path, options, where):
    """Multi-page TIFF (one page per z plane), or a folder or glob of 2D slices."""
    p = Path(path)
    if p.is_dir() or any(ch in str(path) for ch in "*?["):
        files = sorted(p.glob("*.tif")) + sorted(p.glob("*.tiff")) if p.is_dir() \
            else sorted(Path(f) for f in _glob.glob(str(path)))
        if not files:
            raise ConfigError(f"{where}geometry.path = '{path}': no TIFF slices found")
        slices = []
        for f in files:
            s = _tiff_pages(f, where)
            if s.ndim != 2:
                raise ConfigError(f"{where}geometry.path: slice '{f}' has shape {s.shape}; "
                                  "each slice must be one 2D image")
            if slices and s.shape != slices[0].shape:
                raise ConfigError(f"{where}geometry.path: slice '{f}' has shape {s.shape}, "
                                  f"'{files[0]}' has {slices[0].shape}: slices must all have "
                                  "the same shape")
            slices.append(s)
        return np.stack(slices)
    return _tiff_pages(p, where)


def read_npy(path, options, where):
    try:
        return np.load(str(path), allow_pickle=False)
    except Exception as e:
        raise ConfigError(f"{where}geometry.path = '{path}': not a readable .npy array "
                          f"({type(e).__name__}: {e})") from None


def read_raw(path, options, where):
    """A headerless volume: ``shape`` [nz, ny, nx], ``dtype``, ``byte_order`` (little, big)
    and ``header_bytes`` (skipped) from the geometry keys."""
    shape, dtype = options.get("shape"), options.get("dtype")
    if shape is None or dtype is None:
        raise ConfigError(f"{where}geometry: a raw volume ('{path}') needs geometry.shape "
                          "[nz, ny, nx] and geometry.dtype (e.g. uint8, uint16, float32)")
    try:
        dt = np.dtype(dtype).newbyteorder("<" if options.get("byte_order", "little") == "little"
                                          else ">")
    except TypeError:
        raise ConfigError(f"{where}geometry.dtype = {dtype!r}: not a numpy dtype (e.g. uint8, "
                          "uint16, int16, float32)") from None
    if dt.kind not in GREY_KINDS:
        raise ConfigError(f"{where}geometry.dtype = {dtype!r}: grey values must be numbers: "
                          "a bool, integer or float dtype (e.g. uint8, uint16, float32)")
    header = int(options.get("header_bytes") or 0)
    need = header + int(np.prod(shape)) * dt.itemsize
    size = Path(path).stat().st_size
    if size != need:
        raise ConfigError(f"{where}geometry.path = '{path}': {size} bytes, but shape {shape} of "
                          f"{dt.name} ({dt.itemsize} bytes each) after a {header}-byte header "
                          f"needs {need}; check geometry.shape, dtype and header_bytes")
    data = np.fromfile(str(path), dtype=dt, offset=header)
    return data.reshape(shape).astype(dt.newbyteorder("="))


@hookimpl
def porosph_image_readers():
    return [
        ImageReaderSpec("tiff", read_tiff, (".tif", ".tiff"),
                        "multi-page TIFF, or a folder or glob of 2D TIFF slices (tifffile)"),
        ImageReaderSpec("npy", read_npy, (".npy",), "numpy .npy array"),
        ImageReaderSpec("raw", read_raw, (".raw", ".bin", ".vol", ".dat"),
                        "headerless raw volume (geometry.shape, dtype, byte_order, "
                        "header_bytes)"),
    ]


def read_volume(path, options: dict, reader: str | None = None, src: str | None = None):
    """The image at ``path`` as an array (z, y, x), by the named reader or by its suffix."""
    from porosph.plugins import get_manager
    where = f"{src}: " if src else ""
    p = Path(path)
    wildcard = any(ch in str(path) for ch in "*?[")
    if not wildcard and not p.exists():
        raise ConfigError(f"{where}geometry.path = '{path}': file not found")
    pm = get_manager()
    if reader is None:
        suffix = ".tif" if p.is_dir() or wildcard else p.suffix.lower()
        for name in pm.names("image_reader"):
            spec = pm.lookup("image_reader", name)
            if suffix in spec.suffixes:
                reader = name
                break
        else:
            raise ConfigError(f"{where}geometry.path = '{path}': no image reader for "
                              f"'{p.suffix}'; give geometry.reader (registered: "
                              f"{', '.join(pm.names('image_reader'))})")
    spec = pm.lookup("image_reader", reader, src=src, key="geometry.reader")
    arr = spec.read(path, options, where)
    arr = np.asarray(arr)
    if arr.dtype.kind not in GREY_KINDS:
        raise ConfigError(f"{where}geometry.path = '{path}': an image of {arr.dtype} values; "
                          "grey values must be numbers (bool, integer or float)")
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3:
        raise ConfigError(f"{where}geometry.path = '{path}': an image of shape {arr.shape}; "
                          "a volume has axes (z, y, x)")
    return arr
