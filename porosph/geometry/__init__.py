"""Geometry sources: the solid and the cell, and nothing of kernels, particles or flow.

A geometry gives, for a particle spacing dx (points are arrays of shape ``(n, dim)`` in m):

- :meth:`Geometry.domain`: the box the particles fill (periodic flags per axis) and the
  Darcy cell over which the superficial velocity is averaged, as a :class:`Domain`;
- :meth:`Geometry.signed_distance`: the distance to the wall, positive in the pore space;
- :meth:`Geometry.distance_field`: that distance tabulated once, at the resolution the
  geometry chooses, as a :class:`DistanceField` the engine interpolates (an analytic shape
  tabulates its exact distance at dx/2; a voxel image hands over its distance transform at
  voxel resolution, no finer);
- :attr:`Geometry.porosity` and :meth:`Geometry.permeability_estimate` (an a-priori k of
  the shape, which sets the flow scales in porosph.plan), and :meth:`Geometry.flow_scales`:
  the length and velocity of its Reynolds number;
- :meth:`Geometry.describe`: the config mapping that rebuilds it.

:meth:`Geometry.nearest_wall` (exact wall point and normal) is optional. Every other method is
required; ``tests/test_geometry_contract.py`` holds each registered geometry (a plugin's too)
to the contract.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class GeometrySpec:
    name: str
    cls: type
    params: dict = field(default_factory=dict)
    description: str = ""
    # a small case config of this geometry (dimension, geometry, resolution) for the
    # geometry contract test
    example: dict | None = None


@dataclass(frozen=True)
class Domain:
    """The box particles fill, ``[lo, lo + L)`` per axis (m; a whole number of spacings),
    with periodic flags, and the Darcy cell ``[cell_lo, cell_hi]`` whose volume defines the
    superficial velocity."""
    lo: np.ndarray
    L: np.ndarray
    periodic: np.ndarray
    cell_lo: np.ndarray
    cell_hi: np.ndarray

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.cell_hi - self.cell_lo))


@dataclass(frozen=True)
class DistanceField:
    """Signed wall distance (m, positive in the pore space) on a node grid: node
    ``(i, j, k)`` sits at ``lo + (i, j, k) * spacing``; periodic axes wrap (nodes cover
    ``[lo, lo + L)``), closed axes include both ends. ``values`` has shape (n0, n1, n2) (n2 = 1
    in 2D); the engine interpolates it multilinearly and takes the normal from its gradient."""
    values: np.ndarray
    lo: np.ndarray
    spacing: np.ndarray
    periodic: np.ndarray

    @property
    def shape(self):
        return self.values.shape

    @property
    def nbytes(self) -> int:
        return int(self.values.nbytes)


@dataclass(frozen=True)
class FlowScales:
    """How the flow through a shape is measured: the Reynolds number Re = u l / nu with
    ``length`` l and u the superficial velocity (``velocity = "superficial"``) or the peak
    speed (``"peak"``), and the ratio of the peak pore speed to the superficial velocity
    (``peak_factor``) for the a-priori velocity scale. ``definition`` is stated in results."""
    length: float
    velocity: str
    peak_factor: float
    definition: str


class Geometry:
    """Base class of geometry sources. Subclasses set their attributes in ``__init__``."""

    name = "geometry"

    def __init__(self, dim: int):
        self.dim = dim

    # --- configuration -----------------------------------------------------------------
    @classmethod
    def check_config(cls, cfg: dict, src: str | None) -> None:
        """Cross-key checks on a resolved case config (raise ConfigError)."""

    @classmethod
    def from_config(cls, cfg: dict) -> "Geometry":
        opts = {k: v for k, v in cfg["geometry"].items() if k != "type"}
        return cls(cfg["dimension"], **opts)

    def describe(self) -> dict:
        """The ``geometry`` config mapping that rebuilds this geometry."""
        raise NotImplementedError

    # whether the geometry depends on the body force's axis: then the directions of a
    # tensor cannot share one scene (porosph.tensor)
    flow_dependent = False

    def fitted(self, dx: float) -> "Geometry":
        """The geometry adapted to a particle spacing (e.g. a cell rounded to whole spacings);
        the default is the geometry itself."""
        return self

    # --- the solid and the cell ---------------------------------------------------------
    @property
    def reference_length(self) -> float:
        """The length that ``resolution`` particles span (dx = reference_length / resolution)."""
        raise NotImplementedError

    def domain(self, dx: float, margin: float) -> Domain:
        """The particle box and the Darcy cell for spacing dx; ``margin`` (m) is the
        thickness of solid a closed (non-periodic) face must carry behind the wall."""
        raise NotImplementedError

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the nearest wall point, positive in the pore space, negative in the
        solid (m)."""
        raise NotImplementedError

    def is_solid(self, points: np.ndarray) -> np.ndarray:
        return self.signed_distance(points) < 0.0

    def distance_field(self, domain: Domain, dx: float) -> DistanceField:
        """The signed distance tabulated once for the engine; this default evaluates
        :meth:`signed_distance` on nodes at dx/2 (exact shapes), in slabs so the node
        coordinates never exist for the whole grid at once."""
        return tabulate(self.signed_distance, domain, dx / 2, self.dim)

    def nearest_wall(self, points: np.ndarray):
        """Exact ``(signed_distance, normal)`` of the nearest wall point (unit normal into the
        pore space, shape (n, 3)), or None where the geometry has no closed form; then the
        distance field and its gradient stand in (wall models that need the wall point of a
        solid particle, such as ``mirror``)."""
        return None

    @property
    def porosity(self) -> float:
        """Porosity of the Darcy cell (exact for analytic shapes, counted for images)."""
        raise NotImplementedError

    def permeability_estimate(self) -> float | None:
        """A-priori permeability of the shape (m^2), for the flow scales (porosph.plan); None
        for a geometry without solid."""
        raise NotImplementedError

    def flow_scales(self) -> FlowScales:
        """The Reynolds number's length and velocity (FlowScales)."""
        raise NotImplementedError


def tabulate(signed_distance, domain: Domain, spacing: float, dim: int) -> DistanceField:
    """``signed_distance`` on the node grid of ``domain`` at about ``spacing`` (periodic axes:
    nodes cover [lo, lo + L); closed axes: [lo, lo + L] inclusive)."""
    lo, L, per = domain.lo, domain.L, domain.periodic
    n = np.rint(L / (2 * spacing)).astype(int) * 2          # L is a whole number of 2 spacings
    ng = np.where(per, n, n + 1)
    hg = np.where(per, L / ng, L / (ng - 1))
    axes = [lo[d] + np.arange(ng[d]) * hg[d] for d in range(dim)]
    sd = np.empty(tuple(int(v) for v in ng))
    per_row = int(np.prod(ng[1:]))
    block = max(1, 200_000 // max(per_row, 1))
    for s in range(0, int(ng[0]), block):
        grid = np.meshgrid(axes[0][s:s + block], *axes[1:], indexing="ij")
        pts = np.stack([g.ravel() for g in grid], axis=1)
        sd[s:s + block] = signed_distance(pts).reshape(grid[0].shape)
    if dim == 2:
        sd = sd[:, :, None]
    return DistanceField(np.ascontiguousarray(sd, dtype=np.float64), np.asarray(lo, float),
                         hg, np.asarray(per, bool))
