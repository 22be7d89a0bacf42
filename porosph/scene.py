"""Scene: a geometry, a particle spacing and the kernel support -> particles.

Particles sit on the lattice ``lo + (i + 1/2) dx`` of the periodic box. Solid particles farther
than the kernel support from the pore space (signed distance <= -support) can never interact
with a fluid particle and are not simulated ("model only what a scene needs"); the Darcy average
still runs over the whole cell volume.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from porosph.schema import ConfigError


@dataclass
class Particles:
    """Structure of arrays of the initial particle set."""
    x_fluid: np.ndarray          # (nf, dim)
    x_solid: np.ndarray          # (ns, dim), culled
    dx: float
    n_solid_total: int           # solid lattice sites before culling
    wall_distance_fluid: np.ndarray


class Scene:
    def __init__(self, geometry, resolution: int | None):
        if getattr(geometry, "image_resolution", False):
            if resolution is not None and int(resolution) != geometry.resolution:
                raise ConfigError(
                    f"resolution = {resolution}: a {geometry.name} volume sets its own, its "
                    f"voxels along x over voxels_per_particle = {geometry.resolution}; leave "
                    "resolution out")
            resolution = geometry.resolution
        self.resolution = int(resolution)
        self.dx = geometry.reference_length / self.resolution
        self.geometry = geometry.fitted(self.dx)
        self.dim = geometry.dim
        self._particles = {}

    @classmethod
    def from_config(cls, cfg: dict):
        from porosph.plugins import get_manager
        gspec = get_manager().lookup("geometry", cfg["geometry"]["type"])
        return cls(gspec.cls.from_config(cfg), cfg["resolution"])

    def domain(self, support_radius):
        """The geometry's Domain at this spacing, with a support of solid behind closed faces;
        its box must be a whole number of spacings."""
        dom = self.geometry.domain(self.dx, support_radius)
        n = np.rint(dom.L / self.dx).astype(int)
        if np.any(np.abs(n * self.dx - dom.L) > 1e-9 * dom.L):
            raise ConfigError(f"geometry box {dom.L} is not a whole number of particle spacings "
                              f"dx = {self.dx:g}")
        return dom

    def box(self, support_radius):
        """(lo, L, periodic, particles per edge) of the particle box."""
        dom = self.domain(support_radius)
        return dom.lo, dom.L, dom.periodic, np.rint(dom.L / self.dx).astype(int)

    def lattice(self, support_radius):
        lo, L, per, n = self.box(support_radius)
        axes = [lo[d] + (np.arange(n[d]) + 0.5) * self.dx for d in range(self.dim)]
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grid], axis=1)

    def particles(self, support_radius: float, cull: bool = True) -> Particles:
        """The fluid and (culled) solid particles at this support, built once per scene:
        the directions of a tensor share them."""
        key = (float(support_radius), bool(cull))
        if key not in self._particles:
            self._particles[key] = self._build_particles(support_radius, cull)
        return self._particles[key]

    def _build_particles(self, support_radius: float, cull: bool) -> Particles:
        pts = self.lattice(support_radius)
        sd = self.geometry.signed_distance(pts)
        fluid = sd >= 0.0
        solid = ~fluid
        keep = solid & (sd > -support_radius) if cull else solid
        if not np.any(fluid):
            raise ConfigError("the geometry leaves no fluid particle at this resolution")
        return Particles(pts[fluid].copy(), pts[keep].copy(), self.dx, int(solid.sum()),
                         sd[fluid])

    def distance_field(self, support_radius):
        """The geometry's DistanceField for this spacing (built once per run)."""
        return self.geometry.distance_field(self.domain(support_radius), self.dx)
