"""Build (or load from the user cache) the compiled engine module of one combination of
components: kernel, equation of state, boundary model, integrator, dimension and flags.

Structural choices become compile-time constants of a generated module, whose file name is a
hash of its full source (which names the component functions), the component functions' own
sources, and the numba version. numba's ``cache=True`` then caches safely on disk; a warm start
imports the module and loads machine code without compiling.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path

import numba

from porosph.engine import codegen
from porosph.engine.template import TEMPLATE

_LOADED: dict = {}


def cache_dir() -> Path:
    d = os.environ.get("POROSPH_CACHE_DIR")
    if d:
        p = Path(d)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        p = Path(base) / "porosph"
    p = p / "engine"
    p.mkdir(parents=True, exist_ok=True)
    return p


def _ref(fn):
    """Module and name of a top-level jitted function (required for safe caching)."""
    py = getattr(fn, "py_func", fn)
    mod, name = py.__module__, py.__name__
    if "<locals>" in py.__qualname__:
        raise TypeError(f"{mod}.{py.__qualname__}: component functions must be top-level "
                        "numba.njit functions of an importable module (no closures)")
    try:
        src = inspect.getsource(py)
    except (OSError, TypeError):
        src = repr(py.__code__.co_code)
    return mod, name, src


# boundary.pressure -> the engine's SOLID_PRESSURE constant (codegen: 0 p(rho0), 1 extrapolated,
# 2 extrapolated with its adjoint in the continuity equation)
_SOLID_PRESSURE = {"fixed": 0, "extrapolated": 1, "adjoint": 2}
# boundary.wall_distance -> the engine's WALL_DISTANCE constant: which wall distance the
# fused pass computes for a fluid particle near solids
WALL_DISTANCE = {"none": 0, "geometry": 1, "kernel_sum": 2}
# transport_correction -> the engine's TVF_CORRECTION constant (codegen FLUID_PAIR)
TRANSPORT_CORRECTION = {"none": 0, "stress": 1, "advective": 2}


def build_module(kernel, eos, boundary, integrator, dim: int, has_solids: bool,
                 fastmath: bool = False, solid_pressure: str = "fixed", advect: bool = False,
                 transport: bool = False, transport_correction: str = "none"):
    """Return the engine module for this combination (generated, imported, cached)."""
    if has_solids and solid_pressure not in _SOLID_PRESSURE:
        raise ValueError(f"boundary {boundary.name}: pressure = {solid_pressure!r}; allowed: "
                         + ", ".join(_SOLID_PRESSURE))
    kmod, kf, ksrc = _ref(kernel.f)
    _, kdf, kdsrc = _ref(kernel.dfdq)
    emod, ef, esrc = _ref(eos.pressure)
    terms = boundary.pass_terms
    imports, bsrcs = [], []
    for alias, fn in sorted(terms.functions.items()):
        bmod, bf, bsrc = _ref(fn)
        imports.append(f"from {bmod} import {bf} as {alias}")
        bsrcs.append(bsrc)
    wall_distance = WALL_DISTANCE[boundary.wall_distance] if has_solids else 0
    source = TEMPLATE
    subs = {
        "$DESCRIPTION": f"kernel={kernel.name} eos={eos.name} boundary={boundary.name} "
                        f"integrator={integrator.name} dim={dim} solids={has_solids} "
                        f"advect={bool(advect)} transport={bool(transport)}"
                        f"{' (' + transport_correction + ')' if transport else ''}",
        "$KERNEL_MODULE": kmod, "$KERNEL_F": kf, "$KERNEL_DFDQ": kdf,
        "$EOS_MODULE": emod, "$EOS_FN": ef,
        "$BOUNDARY_IMPORTS": "\n".join(imports),
        "$DIM": str(int(dim)), "$SUPPORT": repr(float(kernel.support)),
        "$HAS_SOLIDS": str(bool(has_solids)), "$WALL_DISTANCE": str(wall_distance),
        "$ADVECT": str(bool(advect)),
        "$TVF": str(bool(transport)),
        "$TVF_CORRECTION": str(TRANSPORT_CORRECTION[transport_correction] if transport else 0),
        "$SOLID_PRESSURE": str(_SOLID_PRESSURE[solid_pressure] if has_solids else 0),
        "$INTERACT_SOURCE": codegen.interact_source(
            bool(fastmath), one_walk=has_solids and wall_distance != 2, terms=terms)
        + codegen.viscous_diagonal_source(terms),
        "$FASTMATH": str(bool(fastmath)),
        "$INTEGRATOR_SOURCE": integrator.source,
    }
    for k in sorted(subs, key=len, reverse=True):
        source = source.replace(k, subs[k])
    from porosph.engine import state as _state
    digest = hashlib.sha256("\n".join([
        source, ksrc, kdsrc, esrc, *bsrcs, inspect.getsource(_state),
        numba.__version__, sys.version]).encode()).hexdigest()[:16]
    modname = f"porosph_engine_{digest}"
    if modname in _LOADED:
        return _LOADED[modname]
    path = cache_dir() / f"{modname}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        os.replace(tmp, path)            # atomic: concurrent builders see a whole file
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    _LOADED[modname] = mod
    return mod
