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
    def __init__(self, geometry, resolution: int):
        self.resolution = int(resolution)
        self.dx = geometry.reference_length / self.resolution
        self.geometry = geometry.fitted(self.dx)
        self.dim = geometry.dim

    @classmethod
    def from_config(cls, cfg: dict):
        from porosph.plugins import get_manager
        gspec = get_manager().lookup("geometry", cfg["geometry"]["type"])
        return cls(gspec.cls.from_config(cfg), cfg["resolution"])

    def box(self, support_radius):
        lo, L, per = self.geometry.box(self.dx, support_radius)
        n = np.rint(L / self.dx).astype(int)
        if np.any(np.abs(n * self.dx - L) > 1e-9 * L):
            raise ConfigError(f"geometry box {L} is not a whole number of particle spacings "
                              f"dx = {self.dx:g}")
        return lo, L, per, n

    def lattice(self, support_radius):
        lo, L, per, n = self.box(support_radius)
        axes = [lo[d] + (np.arange(n[d]) + 0.5) * self.dx for d in range(self.dim)]
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grid], axis=1)

    def particles(self, support_radius: float, cull: bool = True) -> Particles:
        pts = self.lattice(support_radius)
        sd = self.geometry.signed_distance(pts)
        fluid = sd >= 0.0
        solid = ~fluid
        keep = solid & (sd > -support_radius) if cull else solid
        if not np.any(fluid):
            raise ConfigError("the geometry leaves no fluid particle at this resolution")
        return Particles(pts[fluid].copy(), pts[keep].copy(), self.dx, int(solid.sum()),
                         sd[fluid])

    def sdf_grid(self, support_radius, refine: int = 2):
        """Signed distance on a node grid of spacing dx/refine (periodic axes: nodes cover
        [lo, lo + L); other axes: [lo, lo + L] inclusive). Shape (n0, n1, n2 or 1)."""
        lo, L, per, n = self.box(support_radius)
        ng = np.where(per, n * refine, n * refine + 1)
        hg = np.where(per, L / ng, L / (ng - 1))
        axes = [lo[d] + np.arange(ng[d]) * hg[d] for d in range(self.dim)]
        sd = np.empty(tuple(int(v) for v in ng))
        # slabs along the first axis, about 2e5 nodes each: the node coordinates and the
        # geometry's temporaries never exist for the whole grid at once (peak memory)
        per_row = int(np.prod(ng[1:]))
        block = max(1, 200_000 // max(per_row, 1))
        for s in range(0, int(ng[0]), block):
            grid = np.meshgrid(axes[0][s:s + block], *axes[1:], indexing="ij")
            pts = np.stack([g.ravel() for g in grid], axis=1)
            sd[s:s + block] = self.geometry.signed_distance(pts).reshape(grid[0].shape)
        if self.dim == 2:
            sd = sd[:, :, None]
        return np.ascontiguousarray(sd, dtype=np.float64), lo, hg, ng
