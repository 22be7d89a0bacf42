"""Schemes: named recipes bundling default components and their settings (PySPH's idea).
A config picks one with ``scheme:`` and overrides any part."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Scheme:
    name: str
    defaults: dict            # category -> component name
    h_over_dx: dict = field(default_factory=dict)     # kernel name -> default h/dx
    options: dict = field(default_factory=dict)       # category -> {option: default}
    description: str = ""
    # category -> {"fixed": name, "dynamic": name}: what a component named ``auto`` (or not
    # named) becomes for the mode that runs (fixed particles: creeping and eulerian; moving:
    # dynamic), with the reason recorded in summary.json's ``defaults``
    mode_defaults: dict = field(default_factory=dict)
    mode_reasons: dict = field(default_factory=dict)   # "fixed" / "dynamic" -> why
