"""Time integrators.

An integrator plugin gives the Python source of a function ``run_chunk`` that advances the
state by ``nsteps`` steps. The engine pastes it into the generated module of each component
combination, where it can call the module's ``interact`` (the fused density-rate and
acceleration pass), ``wrap`` (periodic wrap) and ``build_cells`` helpers; see
``porosph/engine/template.py`` for the names and arguments it may use.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class IntegratorSpec:
    name: str
    source: str
    description: str = ""
    reference: str = ""
    params: dict = field(default_factory=dict)
    # whether its steps drift the particles with the transport velocity S.vt (set from S.v
    # and the background pressure's S.at, Adami, Hu & Adams 2013) where the engine's TVF is on
    transport_velocity: bool = False

    @property
    def has_split(self) -> bool:
        """Whether the source defines the split step ``run_chunk_split`` (density advanced
        from the half-step velocities)."""
        return "def run_chunk_split(" in self.source
