"""Validation primitives of porosph's configuration: the error every bad input raises and the
typed field that checks one value.

Every error names the source (file), the dotted key path, the value and what is allowed, e.g.::

    examples/bad.yaml: fluid.dynamic_viscosity = -0.001: must be in [1e-10, 1e+10] (dynamic viscosity mu, Pa s)

Components declare their options as :class:`Field` values; ``porosph.config`` assembles the
case schema from them.
"""
from __future__ import annotations

import copy
import difflib
import math
from dataclasses import dataclass
from typing import Any, Callable


class ConfigError(ValueError):
    """Invalid configuration; the message names the source, key, value and what is allowed."""


_REQUIRED = object()


@dataclass
class Field:
    """One configuration value: its type(s), default, optional check and documentation."""
    type: Any
    default: Any = _REQUIRED
    check: Callable[[Any], bool] | None = None
    allowed: str = ""
    doc: str = ""
    choices: tuple | None = None
    length: int | None = None        # for list-valued fields (type=list): required length
    item_type: Any = float

    @property
    def required(self):
        return self.default is _REQUIRED

    def validate(self, value, path, src):
        types = self.type if isinstance(self.type, tuple) else (self.type,)
        v = value
        if float in types and isinstance(v, int) and not isinstance(v, bool):
            v = _as_float(v, path, src)
        if isinstance(v, bool) and bool not in types:
            _fail(src, path, value, f"must be of type {_tname(types)}, not bool")
        if not isinstance(v, types):
            # YAML reads 1e-3 (no dot) as a string; accept numeric strings for floats.
            if float in types and isinstance(v, str):
                try:
                    v = float(v)
                except ValueError:
                    _fail(src, path, value, f"must be a number ({_tname(types)})")
            else:
                _fail(src, path, value, f"must be of type {_tname(types)}, "
                                        f"not {type(value).__name__}")
        if list in types and isinstance(v, list):
            if self.length is not None and len(v) != self.length:
                _fail(src, path, value, f"must be a list of {self.length} numbers")
            out = []
            for k, item in enumerate(v):
                if self.item_type is float:
                    if isinstance(item, bool) or not isinstance(item, (int, float)):
                        _fail(src, f"{path}[{k}]", item, "must be a number")
                    item = _as_float(item, f"{path}[{k}]", src)
                    if not math.isfinite(item):
                        _fail(src, f"{path}[{k}]", item, "must be a finite number")
                elif not isinstance(item, self.item_type) or (
                        isinstance(item, bool) and self.item_type is not bool):
                    _fail(src, f"{path}[{k}]", item, f"must be a {_tname((self.item_type,))}")
                out.append(item)
            v = out
        if isinstance(v, float) and not math.isfinite(v):
            _fail(src, path, value, "must be finite")
        if self.choices is not None and v not in self.choices:
            _fail(src, path, value, f"allowed: {', '.join(map(str, self.choices))}"
                  + _did_you_mean(v, self.choices))
        if self.check is not None and v is not None:
            try:
                ok = self.check(v)
            except (TypeError, ValueError, ArithmeticError):   # a value the check cannot judge
                ok = False
            if not ok:
                _fail(src, path, value, f"must be {self.allowed}"
                      + (f" ({self.doc})" if self.doc else ""))
        return v


def _as_float(v, path, src):
    """An int (or float) as a float; an integer beyond the float range is refused."""
    try:
        return float(v)
    except OverflowError:
        _fail(src, path, v, "must be a finite number (this integer exceeds the float range, "
                            "about 1.8e308)")


def _tname(types):
    names = {float: "number", int: "integer", str: "string", bool: "boolean", list: "list",
             dict: "mapping", type(None): "null"}
    return " or ".join(names.get(t, t.__name__) for t in types)


def _did_you_mean(v, options):
    close = difflib.get_close_matches(str(v), [str(o) for o in options], n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _fail(src, path, value, msg):
    where = f"{src}: " if src else ""
    raise ConfigError(f"{where}{path} = {short_repr(value)}: {msg}")


def short_repr(value, limit=200) -> str:
    """repr of a value for a message: at most ``limit`` characters (an integer of any size,
    a long list or text is shortened, never an error)."""
    try:
        r = repr(value)
    except ValueError:           # an integer beyond Python's digit limit for str()
        r = f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    return r if len(r) <= limit else r[:limit] + " ..."


def validate_mapping(data, schema: dict, path: str, src: str | None):
    """Validate ``data`` (a dict) against ``schema`` (name -> Field or nested dict schema)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        _fail(src, path or "<top>", data, "must be a mapping")
    out = {}
    for key in data:
        if key not in schema:
            full = f"{path}.{key}" if path else key
            where = f"{src}: " if src else ""
            raise ConfigError(f"{where}unknown key '{full}'; allowed here: "
                              f"{', '.join(sorted(schema))}" + _did_you_mean(key, list(schema)))
    for key, fld in schema.items():
        full = f"{path}.{key}" if path else key
        if isinstance(fld, dict):
            out[key] = validate_mapping(data.get(key), fld, full, src)
        elif key in data:
            out[key] = fld.validate(data[key], full, src)
        elif fld.required:
            where = f"{src}: " if src else ""
            raise ConfigError(f"{where}missing required key '{full}'"
                              + (f" ({fld.doc})" if fld.doc else ""))
        else:
            out[key] = copy.deepcopy(fld.default)
    return out


def positive(doc=""):
    return dict(check=lambda v: v > 0, allowed="> 0", doc=doc)


def in_range(lo, hi, doc=""):
    """A number in [lo, hi]. The bounds of porosph's dimensional inputs (lengths, fluid
    properties, times, the force) keep every derived scale (spacing, a-priori permeability and
    velocity, sound speed, time step, step counts) inside the floating-point range, so a value
    that validates never overflows or divides by zero later."""
    return dict(check=lambda v: lo <= v <= hi, allowed=f"in [{lo:g}, {hi:g}]", doc=doc)


# the range of every length a geometry takes (m): nanometre pores to metre-sized cells
LENGTH = (1e-9, 1e3)
