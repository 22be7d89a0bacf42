"""Every pluggy hook of porosph, documented in one place.

porosph's own kernels, equations of state, boundary models, integrators, geometry sources and
schemes are plugins that implement these hooks, exactly as a third-party package does through the
``porosph`` entry-point group (see ``docs/plugins.md``).

Hooks run in Python: at start-up (registration), and between compiled chunks of time steps
(monitors). Nothing here is ever called from inside jitted code.
"""
from __future__ import annotations

import pluggy

PROJECT = "porosph"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


# --------------------------------------------------------------------------------------------
# Registration: each hook returns a list of component specs of one category.
# --------------------------------------------------------------------------------------------

@hookspec
def porosph_kernels():
    """Return a list of :class:`porosph.kernels.KernelSpec`.

    A kernel spec names a smoothing kernel, its support radius in units of h, its normalisation
    constants in 2D and 3D, and two top-level numba-jitted functions ``f(q)`` and ``dfdq(q)`` of
    the dimensionless distance ``q = r / h`` (``W = sigma_d / h**d * f(q)``).
    """


@hookspec
def porosph_equations_of_state():
    """Return a list of :class:`porosph.eos.EOSSpec` (jitted ``p = pressure(rho, params)``)."""


@hookspec
def porosph_boundaries():
    """Return a list of :class:`porosph.boundaries.BoundarySpec`.

    A boundary model says how a fluid-solid pair forms the velocity difference used by the
    viscous term: a jitted ``factor(d_fluid, d_solid, params)`` that multiplies the fluid
    particle's velocity relative to the (static) wall, and whether it needs wall distances.
    """


@hookspec
def porosph_integrators():
    """Return a list of :class:`porosph.integrators.IntegratorSpec` (source of a step loop)."""


@hookspec
def porosph_geometries():
    """Return a list of :class:`porosph.geometry.GeometrySpec` (config name -> geometry class)."""


@hookspec
def porosph_image_readers():
    """Return a list of :class:`porosph.io.images.ImageReaderSpec`: readers of voxel images
    for ``geometry: {type: ct}`` (a path and the geometry options -> an array (z, y, x))."""


@hookspec
def porosph_schemes():
    """Return a list of :class:`porosph.schemes.Scheme`: named recipes of default components."""


# --------------------------------------------------------------------------------------------
# Run-time hooks: called by Simulation between compiled chunks of steps.
# --------------------------------------------------------------------------------------------

@hookspec
def porosph_run_start(simulation):
    """Called once before the first step of :meth:`porosph.Simulation.run`."""


@hookspec
def porosph_chunk_end(simulation, record):
    """Called after every chunk of steps with the history record just appended (a dict)."""


@hookspec
def porosph_run_end(simulation, result):
    """Called once with the :class:`porosph.Result` when a run ends (converged or not)."""
