"""porosph: intrinsic permeability of porous media by pore-scale SPH.

    import porosph as pph
    sim = pph.Simulation.from_config("examples/poiseuille.yaml")
    result = sim.run(out_dir="out/poiseuille")
    print(result.permeability, result.reynolds)
"""
from porosph.config import ConfigError, load_config
from porosph.fluid import Fluid
from porosph.geometry import Geometry
from porosph.geometry.plates import Plates
from porosph.hookspec import hookimpl
from porosph.plugins import get_manager, register
from porosph.scene import Scene
from porosph.result import Result
from porosph.simulation import Simulation, SimulationUnstable

__version__ = "0.1.0"

__all__ = ["ConfigError", "Fluid", "Geometry", "Plates", "Result", "Scene", "Simulation",
           "SimulationUnstable", "get_manager", "hookimpl", "load_config", "register", "run"]


def run(config, out_dir=None, overrides=None, **kw) -> Result:
    """Load a config (path or dict), run it and return the Result; with ``run.directions``
    one solve per axis and the permeability tensor (``result.tensor``)."""
    from porosph.tensor import solve
    return solve(config, out_dir=out_dir, overrides=overrides, **kw)
