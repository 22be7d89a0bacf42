"""The import rule of docs/architecture.md: each part of the package imports only the parts
below it, and porosph's own import graph (function-level imports included) has no cycle."""
from __future__ import annotations

import ast
from pathlib import Path

import porosph

PKG = Path(porosph.__file__).parent
FOUNDATION = {"schema", "hookspec"}
COMPONENT = FOUNDATION
# part -> the parts it may import (besides itself); docs/architecture.md, "What each module owns"
ALLOWED = {
    "schema": set(), "hookspec": set(), "fluid": set(), "result": {"plan"},
    "kernels": COMPONENT, "eos": COMPONENT, "integrators": COMPONENT, "schemes": COMPONENT,
    "boundaries": COMPONENT, "geometry": COMPONENT | {"io", "resources"}, "plugins": FOUNDATION,
    "config": {"schema", "plugins"},
    "scene": {"schema", "plugins"},
    "plan": {"schema", "fluid"},
    "resources": {"schema", "plan", "fluid"},
    "engine": {"schema"},
    "io": {"schema", "hookspec", "plugins"},
    "solvers": {"schema", "io"},
    "reference": {"schema", "geometry"},
    "analysis": {"schema", "io", "plugins", "scene", "geometry", "boundaries", "reference",
                 "config"},
}
TOP = {"__init__", "simulation", "tensor", "study", "report", "viz", "render", "inspect",
       "bench", "cli"}


def _modules():
    out = {}
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(["porosph"] + parts)] = p
    return out


def _imports(path, modules):
    """porosph modules imported anywhere in the file (``from porosph.x import y`` counts as
    porosph.x.y where that is a module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "porosph"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "porosph":
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in modules else node.module)
    return found


def _part(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _graph():
    modules = _modules()
    return {m: {i for i in _imports(p, modules) if i in modules and i != m}
            for m, p in modules.items()}


def test_each_part_imports_only_what_lies_below_it():
    bad = []
    for mod, deps in _graph().items():
        part = _part(mod)
        if part in TOP:
            continue
        assert part in ALLOWED, f"{mod}: part '{part}' has no row in ALLOWED (docs/architecture.md)"
        for dep in deps:
            dpart = _part(dep)
            if dpart != part and dpart not in ALLOWED[part]:
                bad.append(f"{mod} imports {dep}")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycles():
    graph = _graph()
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if d == "porosph":          # the package's own __init__ re-exports: not a layer
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2
    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_nothing_inside_imports_the_package_facade():
    """``import porosph`` runs porosph/__init__.py, which imports the Simulation: a module of
    the package that imported it would depend on everything."""
    bad = [m for m, deps in _graph().items() if "porosph" in deps and _part(m) not in TOP]
    assert not bad, bad
