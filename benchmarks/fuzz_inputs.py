"""Benchmark: mutated case configs and study files are accepted or refused with ConfigError,
never another exception (issue 19).

The seeds are the YAML files in examples/: every case config, every study, and (as case
seeds too) the inline ``base`` of every study. Each mutant applies one to three mutations to a
seed: delete a key; replace a value with any YAML type (null, booleans, integers, floats:
zero, negative, huge, tiny, nan, inf; strings: empty, numeric, names, paths to a folder or a
missing file or a device; lists, nested mappings, dates, binary, sets); add an unknown key;
move a key to another nesting level; change the ``type`` of a component or the geometry
(another registered name of any category, an unknown one, a list, a mapping, ...); scale a
number by powers of ten; set a key of the schema (a component's or the geometry's option too)
to one of its choices, its default or a number near it, so that valid-looking cases reach the
cross-key checks and the Simulation; for studies also the sweep (keys from the base, unknown
or nested keys, non-string keys, values, lengths), ``base`` (paths of every kind, a mutated
case file, other types), ``case_name``, ``executor`` and ``report``; and, for a few, the YAML
text itself (truncated, a line dropped, a NUL or an invalid UTF-8 byte).

Each mutant is written to a temporary YAML file and passed through what the command line does
before anything runs:

- a case config: ``porosph.config.load_config(path)``, then
  ``porosph.simulation.Simulation.from_config(cfg)`` (it builds the particles) where the case
  is small (resolution at most 64, the particle box at most 300,000 sites, not a ``ct``
  volume; otherwise the step is skipped and counted);
- a study: ``porosph.study.Study.from_yaml(path)`` (it expands the sweep and resolves and
  validates every case's config), ``porosph.study.plan_workers`` with its executor and each
  case's config hash (what a resume compares), no case run.

Outcome per mutant: accepted, ConfigError, or another exception (its type, message, the
porosph frame it came from and the mutant YAML are kept). The JSON also counts the
ConfigErrors whose message does not name the mutant's file (those raised by
``Simulation.from_config``, which is given a dict; ``porosph run`` adds the file to them) and
which key each refusal names (``refused_at``: which checks the mutants reached). Writes
benchmarks/results/fuzz_inputs.json (atomically) and prints a table.

    python benchmarks/fuzz_inputs.py [--configs 10000] [--studies 10000] [--seed 0]

It runs under an address-space limit of 8,000,000 KiB (as ``ulimit -v 8000000``; set by the
script unless a lower one is set, ``--address-space-kib``) so that an extreme value cannot take
the machine down; a MemoryError would count as another exception.
"""
from __future__ import annotations

import argparse
import copy
import datetime
import json
import math
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
OUT = Path(__file__).resolve().parent / "results" / "fuzz_inputs.json"

MAX_RESOLUTION = 64          # Simulation.from_config only up to this resolution ...
MAX_SITES = 300_000          # ... and this many lattice sites in the particle box
MAX_EXAMPLES = 20

COMPONENTS = ("kernel", "boundary", "integrator", "eos")


# --------------------------------------------------------------------------------------------
# Seeds
# --------------------------------------------------------------------------------------------

def load_seeds():
    """(case seeds, study seeds): lists of (label, data) from examples/."""
    cases, studies = [], []
    for p in sorted(EXAMPLES.glob("*.y*ml")):
        data = yaml.safe_load(p.read_text())
        if not isinstance(data, dict):
            continue
        rel = str(p.relative_to(ROOT))
        if "sweep" in data or "base" in data:
            studies.append((rel, data))
            if isinstance(data.get("base"), dict):
                cases.append((rel + ":base", data["base"]))
        elif "geometry" in data:
            cases.append((rel, data))
    return cases, studies


# --------------------------------------------------------------------------------------------
# Values of every YAML type
# --------------------------------------------------------------------------------------------

class Env:
    """Files and folders a mutant's paths point to (in the temporary folder)."""

    def __init__(self, tmp: Path, case_seeds):
        self.tmp = tmp
        (tmp / "a_folder").mkdir()
        (tmp / "empty.yaml").write_text("")
        (tmp / "list.yaml").write_text("[1, 2, 3]\n")
        (tmp / "scalar.yaml").write_text("3.5\n")
        (tmp / "broken.yaml").write_text("a: [1, 2\nb: {c\n")
        (tmp / "binary.yaml").write_bytes(b"dimension: 2\n\xff\xfe\x00geometry: \x81\n")
        self.case_files = []
        for i, (_, data) in enumerate(case_seeds):
            p = tmp / f"case{i}.yaml"
            p.write_text(yaml.safe_dump(data, sort_keys=False))
            self.case_files.append(p)
        self.paths = ["", ".", "..", "/", "a_folder", str(tmp / "a_folder"), "missing.yaml",
                      str(tmp / "missing" / "x.yaml"), "empty.yaml", "list.yaml",
                      "scalar.yaml", "broken.yaml", "binary.yaml", "/dev/null", "/dev/zero",
                      "/proc/self", "mutant.yaml", str(EXAMPLES),
                      *[p.name for p in self.case_files], *map(str, self.case_files)]


NAMES = None


def registered_names():
    global NAMES
    if NAMES is None:
        from porosph.plugins import CATEGORIES, get_manager
        pm = get_manager()
        NAMES = {cat: pm.names(cat) for cat in CATEGORIES}
    return NAMES


INTS = [0, 1, -1, 2, 3, 4, 5, 7, 8, 16, 63, 64, 65, 100, 1000, 10**6, 10**9, 2**31, 2**63,
        2**64, 10**30, 10**400, -10**400, -2**63]
FLOATS = [0.0, -0.0, 1.0, -1.0, 0.5, 0.1, 0.9, 0.99, 1.5, 2.0, 1e-3, 1e-5, 1e-12, 1e-100,
          1e-300, 5e-324, 2.2250738585072014e-308, 1e30, 1e100, 1e300, 1.7976931348623157e308,
          -1e300, -1e-300, math.nan, math.inf, -math.inf, 3.14159, 0.785, 0.9069]
WORDS = ["", " ", "abc", "auto", "none", "null", "true", "yes", "no", "on", "off", "x", "y",
         "z", "flow", "otsu", "above", "below", "steady", "steps", "end_time", "creeping",
         "eulerian", "dynamic", "march", "float32", "local", "dask", "square", "hexagonal",
         "sc", "bcc", "fcc", "1e-3", "1.0e-3", "-1", "0", "1e999", "nan", "inf", "-inf",
         "1_000", "0x10", "  3  ", "3,5", "{resolution}", "{", "}", "{}", "{x}", "%s", "\t",
         "\n", "a\nb: c", "a\x00b", "é\u00fc\u4e2d", "x" * 300,
         "geometry.type", "fluid.density", "tcp://127.0.0.1:1", "../..", "~"]


def rand_word(rng, env):
    r = rng.random()
    if r < 0.35:
        return rng.choice(WORDS)
    if r < 0.6:
        names = registered_names()
        return rng.choice(names[rng.choice(list(names))])
    if r < 0.8:
        return rng.choice(env.paths)
    return "".join(rng.choice("abcxyz_.-{}0123456789 éß") for _ in range(rng.randint(0, 12)))


def rand_scalar(rng, env):
    r = rng.random()
    if r < 0.1:
        return None
    if r < 0.2:
        return rng.choice([True, False])
    if r < 0.4:
        return rng.choice(INTS)
    if r < 0.65:
        return rng.choice(FLOATS)
    if r < 0.7:
        return rng.choice([datetime.date(2001, 12, 14),
                           datetime.datetime(2001, 12, 14, 21, 59, 43), b"\x00\xffbin"])
    return rand_word(rng, env)


def rand_value(rng, env, depth=0):
    r = rng.random()
    if depth > 2 or r < 0.6:
        return rand_scalar(rng, env)
    if r < 0.8:
        return [rand_value(rng, env, depth + 1) for _ in range(rng.choice([0, 1, 2, 3, 3, 4]))]
    if r < 0.97:
        keys = [rand_key(rng, env) for _ in range(rng.choice([0, 1, 2, 3]))]
        if rng.random() < 0.4:
            keys.append("type")
        return {k: (rand_word(rng, env) if k == "type" and rng.random() < 0.6
                    else rand_value(rng, env, depth + 1)) for k in keys}
    return set(rng.sample([1, 2, "a", 3.5], rng.randint(0, 3)))


SCHEMA_KEYS = None


def schema_keys():
    """Every key name of the case and study schemas and of every component's options."""
    global SCHEMA_KEYS
    if SCHEMA_KEYS is None:
        from porosph.config import case_schema
        from porosph.plugins import get_manager
        from porosph.study import STUDY_SCHEMA
        keys = set()

        def walk(s):
            for k, v in s.items():
                keys.add(k)
                if isinstance(v, dict):
                    walk(v)
        walk(case_schema())
        walk(STUDY_SCHEMA)
        pm = get_manager()
        for cat in ("kernel", "boundary", "integrator", "eos", "geometry"):
            for n in pm.names(cat):
                keys.update(pm.lookup(cat, n).params)
        keys.update(["type", "h_over_dx", "file", "group"])
        SCHEMA_KEYS = sorted(keys)
    return SCHEMA_KEYS


def rand_key(rng, env):
    r = rng.random()
    if r < 0.55:
        return rng.choice(schema_keys())
    if r < 0.7:
        k = rng.choice(schema_keys())
        return k[:-1] if len(k) > 1 and rng.random() < 0.5 else k + "s"
    if r < 0.8:
        return rng.choice([0, 1, -1, 2.5, True, None])
    return rand_word(rng, env)


def plausible_number(rng, v):
    """A number near the kinds of values the key takes: scaled by powers of ten, negated,
    zero, non-finite, int <-> float."""
    r = rng.random()
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**300:
        v = 10**300                               # beyond the float range: start below it
    if r < 0.45 and isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return type(v)(v * 10.0 ** rng.choice([-300, -30, -12, -6, -3, -1, 1, 3, 6, 12, 30,
                                              300])) if isinstance(v, float) else \
            v * rng.choice([0, -1, 2, 10, 100, 10**6, 10**20])
    if r < 0.6:
        return -v if isinstance(v, (int, float)) and not isinstance(v, bool) else 0
    if r < 0.75:
        return rng.choice([0, 0.0, math.nan, math.inf, -math.inf])
    if r < 0.85 and isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v) if isinstance(v, int) else int(v) if math.isfinite(v) else 1
    return rng.choice(INTS + FLOATS)


# --------------------------------------------------------------------------------------------
# Trees
# --------------------------------------------------------------------------------------------

def nodes(tree, path=()):
    """(parent, key, path) for every entry of every mapping and list in ``tree``."""
    out = []
    if isinstance(tree, dict):
        for k in list(tree):
            out.append((tree, k, path + (k,)))
            out += nodes(tree[k], path + (k,))
    elif isinstance(tree, list):
        for i in range(len(tree)):
            out.append((tree, i, path + (i,)))
            out += nodes(tree[i], path + (i,))
    return out


def mappings(tree):
    out = [tree] if isinstance(tree, dict) else []
    for parent, k, _ in nodes(tree):
        if isinstance(parent[k], dict):
            out.append(parent[k])
    return out


def _name(path):
    return ".".join(str(p) for p in path)


def op_delete(rng, tree, env):
    cands = [n for n in nodes(tree) if isinstance(n[0], dict)]
    if not cands:
        return "delete (nothing)"
    parent, k, path = rng.choice(cands)
    del parent[k]
    return f"delete {_name(path)}"


def op_replace(rng, tree, env):
    cands = nodes(tree)
    if not cands:
        return "replace (nothing)"
    parent, k, path = rng.choice(cands)
    old = parent[k]
    if isinstance(old, (int, float)) and not isinstance(old, bool) and rng.random() < 0.5:
        parent[k] = plausible_number(rng, old)
    else:
        parent[k] = rand_value(rng, env)
    return f"replace {_name(path)} = {parent[k]!r:.60}"


def op_number(rng, tree, env):
    cands = [n for n in nodes(tree) if isinstance(n[0][n[1]], (int, float))
             and not isinstance(n[0][n[1]], bool)]
    if not cands:
        return op_replace(rng, tree, env)
    parent, k, path = rng.choice(cands)
    parent[k] = plausible_number(rng, parent[k])
    return f"number {_name(path)} = {parent[k]!r:.60}"


def op_unknown_key(rng, tree, env):
    m = rng.choice(mappings(tree))
    k = rand_key(rng, env)
    m[k] = rand_value(rng, env)
    return f"add key {k!r:.40}"


def op_move(rng, tree, env):
    """A key moved to another mapping (another nesting level), a value wrapped one level
    deeper, or a sub-mapping's entries lifted to its parent."""
    cands = [n for n in nodes(tree) if isinstance(n[0], dict)]
    if not cands:
        return "move (nothing)"
    parent, k, path = rng.choice(cands)
    r = rng.random()
    if r < 0.5:
        v = parent.pop(k)
        dest = rng.choice(mappings(tree))
        dest[k] = v
        return f"move {_name(path)} elsewhere"
    if r < 0.75:
        parent[k] = {rng.choice([k, rand_key(rng, env)]): parent[k]}
        return f"wrap {_name(path)}"
    if isinstance(parent[k], dict):
        sub = parent.pop(k)
        for kk, vv in sub.items():
            parent.setdefault(kk, vv)
        return f"lift {_name(path)}"
    parent[k] = [parent[k]]
    return f"listify {_name(path)}"


def op_type(rng, tree, env):
    """The ``type`` of the geometry or a component (or a component given as a name)."""
    places = [m for m in (tree, tree.get("base") if isinstance(tree, dict) else None)
              if isinstance(m, dict)]
    where = rng.choice(places) if places else None
    if where is None:
        return op_replace(rng, tree, env)
    names = registered_names()
    key = rng.choice(("geometry",) + COMPONENTS)
    cat = key
    r = rng.random()
    if r < 0.45:
        new = rng.choice(names[rng.choice([cat] * 3 + list(names))])
    elif r < 0.6:
        new = rng.choice([[rng.choice(names[cat])], {"type": rng.choice(names[cat])}, [], {},
                          None, 1, 2.5, True, "", "unknown_thing"])
    else:
        new = rand_value(rng, env)
    spec = where.get(key)
    from porosph.plugins import get_manager
    pm = get_manager()
    if isinstance(spec, dict) and rng.random() < 0.7:
        spec["type"] = new
        if rng.random() < 0.4 and isinstance(new, str) and new in names.get(cat, ()):
            # the new type's own options, with values from its defaults or its example
            gspec = pm.lookup(cat, new)
            ex = getattr(gspec, "example", None)
            if isinstance(ex, dict) and rng.random() < 0.6:
                where[key] = copy.deepcopy(ex["geometry"])
                if rng.random() < 0.5:
                    where["dimension"] = ex["dimension"]
            else:
                for pk, f in list(gspec.params.items())[:rng.randint(0, 3)]:
                    spec[pk] = f.default if not f.required else rand_value(rng, env)
    elif rng.random() < 0.5:
        where[key] = new
    else:
        where[key] = {"type": new, **({rand_key(rng, env): rand_value(rng, env)}
                                      if rng.random() < 0.5 else {})}
    return f"type {key} -> {new!r:.40}"


def _schema_fields(tree):
    """(dotted path, Field) of every case key, the geometry's options (of its current type)
    and the named components' options."""
    from porosph.config import case_schema
    from porosph.plugins import get_manager
    pm = get_manager()
    out = []

    def walk(s, prefix):
        for k, f in s.items():
            if isinstance(f, dict):
                walk(f, prefix + k + ".")
            else:
                out.append((prefix + k, f))
    walk(case_schema(), "")
    for cat in ("geometry",) + COMPONENTS:
        spec = tree.get(cat) if isinstance(tree, dict) else None
        name = spec.get("type") if isinstance(spec, dict) else spec
        if isinstance(name, str) and name in pm.names(cat):
            for k, f in pm.lookup(cat, name).params.items():
                out.append((f"{cat}.{k}", f))
    return out


def op_schema_value(rng, tree, env):
    """A key of the schema set to one of its choices, its default, a number near it or
    anything: valid-looking cases that reach the cross-key checks and the Simulation."""
    if not isinstance(tree, dict):
        return op_replace(rng, tree, env)
    key, f = rng.choice(_schema_fields(tree))
    r = rng.random()
    if f.choices and r < 0.6:
        v = rng.choice(f.choices)
    elif r < 0.3 and not f.required:
        v = copy.deepcopy(f.default)
    elif r < 0.8:
        d = f.default if not f.required else 1.0
        v = plausible_number(rng, d if isinstance(d, (int, float)) and not isinstance(d, bool)
                             and d else rng.choice([1, 1.0, 1e-3, 0.5]))
    else:
        v = rand_value(rng, env)
    parts = key.split(".")
    d = tree
    for p in parts[:-1]:
        if isinstance(d.get(p), str):
            d[p] = {"type": d[p]}
        if not isinstance(d.get(p), dict):
            d[p] = {}
        d = d[p]
    d[parts[-1]] = v
    return f"schema {key} = {v!r:.60}"


def op_text(rng, text):
    """A mutation of the YAML text itself."""
    r = rng.random()
    lines = text.splitlines(True)
    if r < 0.3:
        return text[:rng.randint(0, len(text))].encode(), "truncate"
    if r < 0.5 and lines:
        del lines[rng.randrange(len(lines))]
        return "".join(lines).encode(), "drop a line"
    if r < 0.65 and lines:
        i = rng.randrange(len(lines))
        lines[i] = ("  " if rng.random() < 0.5 else "\t") + lines[i]
        return "".join(lines).encode(), "indent a line"
    if r < 0.8:
        i = rng.randint(0, len(text))
        junk = rng.choice(["\x00", "\x07", ":", "- ", "{", "[", "&a ", "*a", "!!python/none ",
                           "!!binary ", "%YAML 1.1\n---\n", "---\n", "? "])
        return (text[:i] + junk + text[i:]).encode(), f"insert {junk!r}"
    if r < 0.9:
        b = bytearray(text.encode())
        if b:
            b[rng.randrange(len(b))] = rng.choice([0xff, 0xfe, 0x80, 0xc3])
        return bytes(b), "invalid utf-8 byte"
    if lines:
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
        return "".join(lines).encode(), "duplicate a line (duplicate key)"
    return text.encode(), "nothing"


# --- study-specific mutations ---------------------------------------------------------------

def _leaf_paths(tree, prefix=""):
    out = []
    if isinstance(tree, dict):
        for k, v in tree.items():
            p = f"{prefix}{k}"
            out.append(p)
            out += _leaf_paths(v, p + ".")
    return out


def op_sweep(rng, tree, env):
    if not isinstance(tree, dict):
        return op_replace(rng, tree, env)
    sw = tree.get("sweep")
    if not isinstance(sw, dict):
        sw = tree["sweep"] = {} if rng.random() < 0.7 else rand_value(rng, env)
        if not isinstance(sw, dict):
            return f"sweep = {sw!r:.40}"
    part = rng.choice(["product", "zip", "product", rand_key(rng, env)])
    lst = sw.get(part)
    if not isinstance(lst, dict):
        lst = sw[part] = {}
    base = tree.get("base")
    r = rng.random()
    if r < 0.45:
        paths = _leaf_paths(base) if isinstance(base, dict) else []
        key = rng.choice(paths) if paths and rng.random() < 0.7 else rng.choice(
            [*schema_keys(), "fluid.density", "geometry.type", "kernel.h_over_dx",
             "boundary.cap", "run.tolerance", "geometry.porosity.x", "fluid.body_force.0",
             "a.b.c", "", ".", "fluid.", ".fluid", "geometry..gap", 1, None, True, 2.5])
    elif lst:
        key = rng.choice(list(lst))
    else:
        key = rng.choice(schema_keys())
    # the values: variations of the base's value at that key, or anything
    cur = base
    for p in str(key).split("."):
        cur = cur.get(p) if isinstance(cur, dict) else None
    n = rng.choice([0, 1, 2, 3])
    if rng.random() < 0.85:
        vals = []
        for _ in range(n):
            if isinstance(cur, (int, float)) and not isinstance(cur, bool) and rng.random() < 0.7:
                vals.append(plausible_number(rng, cur))
            elif cur is not None and rng.random() < 0.3:
                vals.append(copy.deepcopy(cur))
            else:
                vals.append(rand_value(rng, env))
    else:
        vals = rand_value(rng, env)
    lst[key] = vals
    return f"sweep.{part}.{key!r:.30} = {vals!r:.60}"


def op_base(rng, tree, env):
    if not isinstance(tree, dict):
        return op_replace(rng, tree, env)
    r = rng.random()
    if r < 0.5:
        tree["base"] = rng.choice(env.paths)
    elif r < 0.7:
        # a path to a mutated case file
        src = yaml.safe_load(rng.choice(env.case_files).read_text())
        for _ in range(rng.randint(1, 2)):
            rng.choice(CASE_OPS)(rng, src, env)
        p = env.tmp / "case_mut.yaml"
        p.write_text(yaml.safe_dump(src, sort_keys=False))
        tree["base"] = rng.choice([p.name, str(p)])
    else:
        tree["base"] = rand_value(rng, env)
    return f"base = {tree['base']!r:.60}"


def op_study_misc(rng, tree, env):
    if not isinstance(tree, dict):
        return op_replace(rng, tree, env)
    key = rng.choice(["case_name", "executor", "report", "name", "reference"])
    r = rng.random()
    if key == "case_name":
        tree[key] = rng.choice(["{resolution}", "{unknown}", "{}", "{{x}}", "", ".", "..", "/",
                                "a/b", "{geometry.lattice}", "{geometry.porosity}",
                                "c{geometry.solid_fraction}", "{resolution}-{resolution}",
                                3, None, ["x"]]) if r < 0.8 else rand_value(rng, env)
    elif key == "executor":
        tree[key] = {"type": rng.choice(["local", "dask", "other", 1, None]),
                     "workers": rng.choice(["auto", 0, -1, 1, 2, 10**30, "two", 1.5, None]),
                     "threads": rng.choice(["auto", 0, -3, 1, "many", 2.0, None])} \
            if r < 0.8 else rand_value(rng, env)
    elif key == "report":
        tree[key] = [rng.choice([{"type": t, "group": g} for t in
                                 ["permeability_vs_porosity", "error_vs_wall_time",
                                  "convergence", "scatter", 1, None, ["x"]]
                                 for g in ["resolution", "geometry.lattice", None, 3, "nope"]]
                                + [None, 1, "convergence", []])
                     for _ in range(rng.randint(0, 3))] if r < 0.8 else rand_value(rng, env)
    else:
        tree[key] = rand_value(rng, env)
    return f"{key} = {tree[key]!r:.60}"


def on_base(op):
    """The case mutations applied inside a study's base (where it is a mapping)."""
    def f(rng, tree, env):
        if isinstance(tree, dict) and isinstance(tree.get("base"), dict):
            return "base: " + op(rng, tree["base"], env)
        return op(rng, tree, env)
    f.__name__ = op.__name__
    return f


CASE_OPS = ([op_delete] * 2 + [op_replace] * 3 + [op_number] * 3 + [op_unknown_key]
            + [op_move] * 2 + [op_type] * 2 + [op_schema_value] * 5)
STUDY_OPS = (CASE_OPS + [on_base(op) for op in CASE_OPS] + [op_sweep] * 5 + [op_base] * 3
             + [op_study_misc] * 2)


def mutate(rng, seed, ops, env, text_rate=0.05):
    """(bytes of the mutant YAML, list of what was done)."""
    tree = copy.deepcopy(seed)
    done = [rng.choice(ops)(rng, tree, env) for _ in range(rng.choice([1, 1, 2, 2, 3]))]
    try:
        text = yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)
    except yaml.YAMLError as e:                       # not representable: fall back to repr
        text = repr(tree)
        done.append(f"(not representable: {e})")
    if rng.random() < text_rate:
        data, what = op_text(rng, text)
        done.append(what)
        return data, done
    return text.encode(), done


# --------------------------------------------------------------------------------------------
# The entry points
# --------------------------------------------------------------------------------------------

def check_case(path):
    """What `porosph run` does before the first step: "accepted", "skipped" (valid, but too
    large or a ct volume for the Simulation step here), or raises."""
    from porosph.config import load_config
    from porosph.scene import Scene
    from porosph.simulation import Simulation
    cfg = load_config(path)
    res = cfg.get("resolution")
    if cfg["geometry"]["type"] == "ct" or (res is not None and res > MAX_RESOLUTION):
        return "skipped"
    # the particle box with the widest support any kernel has (3 h at h = 4 dx): an upper
    # bound of the sites Simulation will build, without building them
    scene = Scene.from_config(cfg)
    n = scene.box(12 * scene.dx)[3]
    if float(sum(math.log10(max(int(v), 1)) for v in n)) > math.log10(MAX_SITES):
        return "skipped"
    Simulation.from_config(cfg)
    return "accepted"


def check_study(path):
    from porosph.study import Study, plan_workers
    st = Study.from_yaml(path)
    ex = st.spec["executor"]
    plan_workers(len(st.cases), ex["workers"], ex["threads"])
    for c in st.cases:                       # what resuming compares: the config hash
        c.hash
    return "accepted"


def run_one(kind, path):
    """(outcome, exception or None, frame)."""
    from porosph.schema import ConfigError
    try:
        out = check_case(path) if kind == "config" else check_study(path)
        return out, None, None
    except ConfigError as e:
        return "config_error", e, None
    except Exception as e:                         # noqa: BLE001 - what the benchmark counts
        return "other", e, _frame(e)


def _refused_key(msg, path):
    """The key a ConfigError names (its first ``key = value`` or ``key 'x'``), for the
    coverage table: which checks the mutants reached."""
    import re
    msg = msg.replace(str(path) + ": ", "")
    m = re.match(r"(?:case '[^']*' \([^)]*\): )?(?:(?:unknown|missing required) key '([^']+)'"
                 r"|([\w.\[\]]+) =|([\w.\[\]]+):|(sweep key '[^']*'))", msg)
    if not m:
        return msg[:40]
    key = next(g for g in m.groups() if g)
    return re.sub(r"\[\d+\]", "[i]", key)


def _frame(e):
    tb = traceback.extract_tb(e.__traceback__)
    own = [f for f in tb if "porosph" in f.filename and "fuzz_inputs" not in f.filename]
    f = (own or tb)[-1]
    return f"{Path(f.filename).name}:{f.lineno} ({f.name})"


def fuzz(kind, n, seeds, ops, env, seed, log_every=1000):
    counts = Counter()
    per_seed = {label: Counter() for label, _ in seeds}
    examples, signatures = [], Counter()
    messages_without_file, without_file, refused_at, kinds = 0, [], Counter(), Counter()
    path = env.tmp / "mutant.yaml"
    t0 = time.perf_counter()
    for i in range(n):
        rng = random.Random(f"{seed}/{kind}/{i}")
        label, data = seeds[i % len(seeds)]
        text, done = mutate(rng, data, ops, env)
        path.write_bytes(text)
        outcome, exc, frame = run_one(kind, path)
        counts[outcome] += 1
        per_seed[label][outcome] += 1
        if outcome == "config_error":
            msg = str(exc)
            refused_at[_refused_key(msg, path)] += 1
            if str(path) not in msg:
                messages_without_file += 1
                kinds[msg[:60]] += 1
                if len(without_file) < MAX_EXAMPLES and kinds[msg[:60]] <= 2:
                    without_file.append({"index": i, "seed_file": label, "message": msg[:300]})
        if outcome == "other":
            sig = f"{type(exc).__name__} at {frame}"
            signatures[sig] += 1
            if len(examples) < MAX_EXAMPLES and signatures[sig] <= 3:
                examples.append({"index": i, "seed_file": label, "mutations": done,
                                 "exception": type(exc).__name__, "message": str(exc)[:500],
                                 "at": frame,
                                 "yaml": text.decode("utf-8", "backslashreplace")[:3000]})
        if log_every and (i + 1) % log_every == 0:
            print(f"  {kind}: {i + 1}/{n} ({time.perf_counter() - t0:.0f} s): "
                  + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())), flush=True)
    return {"mutants": n, "counts": dict(sorted(counts.items())),
            "other_exceptions": counts["other"],
            "config_errors_without_the_file": messages_without_file,
            "config_errors_without_the_file_examples": without_file,
            "refused_at": dict(refused_at.most_common(60)),
            "refused_at_elsewhere": sum(refused_at.values())
            - sum(v for _, v in refused_at.most_common(60)),
            "per_seed": {k: dict(sorted(v.items())) for k, v in per_seed.items()},
            "signatures": dict(signatures.most_common()),
            "examples": examples, "seconds": round(time.perf_counter() - t0, 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", type=int, default=10000, help="case config mutants")
    ap.add_argument("--studies", type=int, default=10000, help="study file mutants")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(OUT), help="JSON file to write")
    ap.add_argument("--address-space-kib", type=int, default=8_000_000,
                    help="RLIMIT_AS of this process where none as low is set (ulimit -v), so "
                         "that an extreme value cannot take the machine down; 0: leave it")
    a = ap.parse_args(argv)
    _set_limit(a.address_space_kib)
    import warnings
    warnings.simplefilter("ignore")
    case_seeds, study_seeds = load_seeds()
    result = {"seed": a.seed, "seeds": {"configs": [s for s, _ in case_seeds],
                                        "studies": [s for s, _ in study_seeds]},
              "simulation_step": f"Simulation.from_config where resolution <= {MAX_RESOLUTION}, "
                                 f"at most {MAX_SITES} lattice sites and not ct",
              "address_space_limit": _limit()}
    with tempfile.TemporaryDirectory(prefix="porosph-fuzz-") as tmp:
        env = Env(Path(tmp), case_seeds)
        if a.configs:
            result["configs"] = fuzz("config", a.configs, case_seeds, CASE_OPS, env, a.seed)
        if a.studies:
            result["studies"] = fuzz("study", a.studies, study_seeds, STUDY_OPS, env, a.seed)
    print()
    print(f"{'inputs':<10s}{'mutants':>9s}{'accepted':>10s}{'skipped':>9s}{'ConfigError':>13s}"
          f"{'other':>7s}{'s':>7s}")
    for kind in ("configs", "studies"):
        r = result.get(kind)
        if not r:
            continue
        c = r["counts"]
        print(f"{kind:<10s}{r['mutants']:>9d}{c.get('accepted', 0):>10d}{c.get('skipped', 0):>9d}"
              f"{c.get('config_error', 0):>13d}{c.get('other', 0):>7d}{r['seconds']:>7.0f}")
        for sig, k in r["signatures"].items():
            print(f"    {k:5d}  {sig}")
    from porosph.io import atomic_write_text
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps(result, indent=1, default=repr) + "\n")
    print(f"wrote {out}")
    return 1 if any(result.get(k, {}).get("other_exceptions") for k in ("configs", "studies")) \
        else 0


def _set_limit(kib):
    try:
        import resource
    except ImportError:                      # pragma: no cover - not POSIX
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    want = kib * 1024
    if kib and (soft == resource.RLIM_INFINITY or soft > want):
        resource.setrlimit(resource.RLIMIT_AS, (want, hard))


def _limit():
    try:
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        return None if soft == resource.RLIM_INFINITY else soft
    except (ImportError, ValueError):
        return None


if __name__ == "__main__":
    sys.exit(main())
