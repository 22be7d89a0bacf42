"""What a case will cost, known before it allocates: lattice sites, particles, peak memory and
the run time, and the refusal of a case that cannot fit in the memory this process may use.

The estimate is a model fitted to measured whole runs (``benchmarks/resources.py``, data in
``benchmarks/results/resources.json``, this machine class: x86_64, 2 cores): the peak resident
set of a run is

    bytes = base + per_site * sites  (+ the steady solver's preconditioner and basis per fluid particle)

with ``sites`` the lattice sites of the particle box: the particle build evaluates the
geometry on all of them, the distance field is tabulated at dx/2, and the engine's
per-particle arrays, the stencil and the wall weights follow the particles. The run time is
the measured time per fluid particle-step of the mode times the expected steps: for a march to steady state the relaxation time of the
slowest mode (docs/theory.md: the Brinkman time k / (nu phi) or the Darcy pressure diffusion
time L^2 nu phi / (4 pi^2 k c^2), whichever is longer) times the number of e-foldings that
the steady test needs (ln(window / (tau * tolerance))); for ``stop: steps`` and ``end_time``
the steps asked for; for the steady solver its iteration bound. How close both come to
measured runs is in ``benchmarks/results/resources.json`` ("checks", "time_checks"); it is an
estimate for planning (the steps to steady state come out up to 5 times low where the walls'
damping bound, which only the prepared engine measures, shortens dt); the memory refusal
takes 1.3 times the estimate against 90% of what is available.
"""
from __future__ import annotations

import math
import os
import resource as _resource
from dataclasses import asdict, dataclass

import numpy as np

from porosph.schema import ConfigError
from porosph.plan import expected_steps

# Fitted by benchmarks/resources.py (benchmarks/results/resources.json, "fits"): peak bytes =
# base + per_site * lattice sites, for (dimension, family, source); family: fixed (creeping,
# eulerian) or dynamic; source: analytic shapes or images (geometry ct, whose label and distance
# volumes add per voxel). Measured at porosity about 0.6 (the checks in that file compare other
# porosities: the model is 22% low to 43% high there, so the refusal takes UNDER = 1.3 times
# it). The 3D dynamic image family is not measured: it takes the fixed one, the larger.
MEMORY = {
    (3, "fixed", "analytic"): (193e6, 1569.0),
    (3, "dynamic", "analytic"): (178e6, 237.0),
    (2, "fixed", "analytic"): (190e6, 184.0),
    (2, "dynamic", "analytic"): (176e6, 147.0),
    (3, "fixed", "image"): (211e6, 3494.0),
    (3, "dynamic", "image"): (211e6, 3494.0),
}
# images: the geometry's own volumes per voxel (grey, phase, labels, two distance transforms and
# the signed distance: 40 bytes; the smooth wall's smoothed indicator, level function, gradient,
# curvature and one temporary while it is built, porosph.geometry.surface: 64 more), inside the
# fitted per-site bytes at one voxel per particle and added for the voxels beyond one per
# particle (voxels_per_particle > 1)
IMAGE_BYTES_PER_VOXEL = 104.0
# run.solver: steady, beyond the march's arrays, per fluid particle: the preconditioner with
# the transients of its setup (AMG on the viscous operator, the Fourier symbol), the largest
# excess of a steady run's peak memory over the march's, less the basis, in
# benchmarks/results/steady_scaling.json (SC 24^3 to 40^3: at most 2.7 kB), and the GMRES basis,
# min(restart, iterations) + 1 vectors of d + 1 values
STEADY_SETUP_BYTES_PER_FLUID = 3300.0
# the eulerian steady solver's incomplete LU fill bound, porosph.solvers.steady.ILU_FILL_FACTOR
# (the layers keep resources below the solvers; tests/test_steady.py checks they are equal)
OSEEN_FILL_FACTOR = 10.0
# seconds per fluid particle-step at 2 threads, the engine benchmark's stepping alone
# (docs/benchmarks/engine.md: sc_40 creeping 1.33, dynamic 0.51; the Morris lattice creeping
# 7.84, dynamic 3.30 M particle-steps/s)
SPEED = {(2, "fixed"): 1.3e-7, (2, "dynamic"): 3.0e-7,
         (3, "fixed"): 7.5e-7, (3, "dynamic"): 2.0e-6}
MARGIN = 0.9          # refuse above 90% of the memory available ...
UNDER = 1.3           # ... by the estimate times the largest under-estimate measured (22%)


@dataclass
class Estimate:
    """A case's resources, before anything is allocated."""
    sites: int                  # lattice sites of the particle box
    n_fluid: int                # fluid particles (estimated from the porosity)
    n_solid_max: int            # solid sites (the simulated ones are those within the support)
    mode: str
    solver: str
    bytes: float                # peak resident memory of the run, estimated
    available_bytes: float | None   # what this process may use (None: unknown)
    available_source: str
    steps: float | None         # expected steps (march) or iterations bound (steady)
    steps_basis: str
    seconds: float | None       # expected wall time of the stepping
    threads: int

    @property
    def fits(self) -> bool:
        return _within(self.bytes, self.available_bytes)

    def describe(self) -> dict:
        return {**asdict(self), "fits": self.fits,
                "model": "benchmarks/resources.py (porosph.resources); time to a factor of "
                         "about 2"}

    def lines(self) -> list[str]:
        avail = ("unknown" if self.available_bytes is None else
                 f"{_gb(self.available_bytes)} available ({self.available_source})")
        t = ("unknown" if self.seconds is None else
             f"about {_duration(self.seconds)} ({self.steps_basis}; {self.threads} threads)")
        return [f"porosph: resources: {self.sites:,} lattice sites, about {self.n_fluid:,} fluid "
                f"particles, mode {self.mode}, solver {self.solver}",
                f"porosph: resources: memory about {_gb(self.bytes)} of {avail}",
                f"porosph: resources: run time {t}"]


def _within(estimate, available) -> bool:
    """An estimate fits when 1.3 times it stays within 90% of what is available (or that is
    unknown)."""
    return available is None or UNDER * estimate <= MARGIN * available


def _gb(b):
    return f"{b / 2**30:.2f} GiB" if b >= 2**28 else f"{b / 2**20:.0f} MiB"


def _duration(s):
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def available_memory() -> tuple[float | None, str]:
    """The memory this process may still take: the smallest of the kernel's MemAvailable (plus
    what the process holds now), the address-space and data limits (ulimit -v, -d) and the
    cgroup's memory.max less its current use."""
    cands = []
    try:
        with open("/proc/meminfo") as fh:
            info = {l.split(":")[0]: float(l.split()[1]) * 1024 for l in fh if ":" in l}
        if "MemAvailable" in info:
            cands.append((info["MemAvailable"] + _rss(), "MemAvailable"))
    except OSError:
        pass
    for name, lim in (("ulimit -v", _resource.RLIMIT_AS), ("ulimit -d", _resource.RLIMIT_DATA)):
        soft = _resource.getrlimit(lim)[0]
        if soft not in (_resource.RLIM_INFINITY, -1) and soft > 0:
            cands.append((float(soft), name))
    for maxf, curf in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                       ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                        "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            mx = open(maxf).read().strip()
            if mx != "max" and float(mx) < 2**60:
                cur = float(open(curf).read().strip())
                cands.append((float(mx) - cur + _rss(), "cgroup memory limit"))
        except (OSError, ValueError):
            pass
    if not cands:
        return None, "unknown"
    return min(cands)


def _rss() -> float:
    try:
        with open("/proc/self/statm") as fh:
            return float(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0.0


def _family(mode):
    return "fixed" if mode in ("creeping", "eulerian") else "dynamic"


def steady_bytes(dim, n_fluid, basis_vectors) -> float:
    """The steady solver's memory beyond the march's: its preconditioner and basis."""
    return (STEADY_SETUP_BYTES_PER_FLUID + 8.0 * (dim + 1) * basis_vectors) * n_fluid


def steady_fits(dim, n_fluid, basis_vectors, share):
    """Whether the steady solver's memory is at most ``share`` of what the process may still
    take, and a sentence saying how much of what (for run.solver: auto)."""
    need = steady_bytes(dim, n_fluid, basis_vectors)
    avail, source = available_memory()
    ok = avail is None or need <= share * avail
    where = "unknown" if avail is None else f"{avail / 2**30:.1f} GiB ({source})"
    return ok, f"the steady solver needs {need / 2**30:.1f} GiB of the {where} available"


def oseen_bytes(dim, support_cells=3.0) -> float:
    """The eulerian steady solver's Oseen velocity block per fluid particle
    (porosph.solvers.steady.advection_operator and its incomplete LU): the operator and the
    factors, at most OSEEN_FILL_FACTOR times its nonzeros (measured 9.5 times on the square
    cylinder array at 100 across), 12 bytes per nonzero, one row per stencil offset within
    the kernel's support plus the diagonal."""
    n = int(math.ceil(support_cells))
    axes = np.meshgrid(*[np.arange(-n, n + 1)] * dim, indexing="ij")
    r2 = sum(a.astype(float) ** 2 for a in axes)
    # at the support radius the kernel vanishes: those offsets are not pairs
    offsets = int(np.count_nonzero((r2 > 0) & (r2 < support_cells ** 2 * (1.0 - 1e-9))))
    return (OSEEN_FILL_FACTOR + 1.0) * (offsets + 1) * 12.0


def memory_bytes(dim, mode, solver, sites, n_fluid, basis_vectors=0, image=False,
                 voxels=0, support_cells=3.0) -> float:
    base, per_site = MEMORY[(dim, _family(mode), "image" if image else "analytic")]
    b = base + per_site * sites + IMAGE_BYTES_PER_VOXEL * max(voxels - sites, 0)
    if solver == "steady":
        b += steady_bytes(dim, n_fluid, basis_vectors)
        if mode == "eulerian":
            b += oseen_bytes(dim, support_cells) * n_fluid
    return b


def estimate(cfg, scene, lay, fluid, support) -> Estimate:
    """The resources of a case from its layout, without building particles."""
    from porosph.plan import make_plan
    import numba
    dom = scene.domain(support)
    n = np.rint(dom.L / scene.dx).astype(np.int64)
    sites = int(np.prod(n))
    cell = max(int(np.prod(np.rint((dom.cell_hi - dom.cell_lo)[:scene.dim] / scene.dx))), 1)
    try:
        phi = float(scene.geometry.porosity)
    except (NotImplementedError, AttributeError):
        phi = 1.0
    phi_flow = getattr(scene.geometry, "connected_porosity", None) or phi
    n_fluid = int(round(min(phi_flow, 1.0) * cell))
    plan = make_plan(lay, cfg, scene, fluid, max(n_fluid, 1), dom.L, None,
                     steady_fits=steady_fits)
    solver = plan.solver
    steps, basis = expected_steps(cfg, lay, scene.geometry, fluid, plan.dt, plan.sound_speed,
                                  plan.window, dom.L, solver)
    threads = cfg["run"]["threads"] or numba.config.NUMBA_NUM_THREADS
    run = cfg["run"]
    vectors = min(run["steady_restart"], run["steady_max_iterations"]) + 1 \
        if solver == "steady" else 0
    image = bool(getattr(scene.geometry, "image_resolution", False))
    voxels = int(np.prod(scene.geometry.shape)) if image else 0
    b = memory_bytes(scene.dim, lay.mode, solver, sites, n_fluid, vectors, image, voxels,
                     float(support) / float(scene.dx))
    per = SPEED[(scene.dim, _family(lay.mode))] * 2.0 / max(min(threads, 2), 1)
    if solver == "steady":
        # one rate evaluation, the preconditioner and the Gram-Schmidt products: about 4.5
        # march steps per iteration (SC at 32^3: 99 ms per iteration, 24 ms per step)
        per *= 4.5
    seconds = None if steps is None else per * steps * n_fluid
    avail, source = available_memory()
    return Estimate(sites, n_fluid, sites - n_fluid, lay.mode, solver, b, avail, source,
                    steps, basis, seconds, threads)


def require(est: Estimate, cfg, src=None):
    """Refuse, before anything is allocated, a case that cannot fit in the memory available;
    the message names the largest resolution that fits."""
    if est.fits:
        return
    where = f"{src}: " if src else ""
    base = min(v[0] for v in MEMORY.values())
    room = max(MARGIN * est.available_bytes / UNDER - base, 0.0)
    scale = (room / max(est.bytes - base, 1.0)) ** (1.0 / max(cfg["dimension"], 1))
    if cfg["geometry"]["type"] == "ct":
        hint = ("crop the image (geometry.crop) or raise geometry.voxels_per_particle "
                f"(about {math.ceil(1 / max(scale, 1e-9))} would fit)")
    else:
        fit = int(cfg["resolution"] * scale)
        hint = (f"the largest resolution that fits is about {fit}" if fit >= 4 else
                "not even the coarsest resolution (4) fits: the interpreter and the compiled "
                "engine alone need about " + _gb(base))
    raise ConfigError(
        f"{where}resolution = {cfg['resolution']}: the case needs about {_gb(est.bytes)} "
        f"({est.sites:,} lattice sites, about {est.n_fluid:,} fluid particles, mode "
        f"{est.mode}) and this process may use {_gb(est.available_bytes)} "
        f"({est.available_source}); {hint}")


def require_image(voxels: int, voxels_per_particle: int, path, where=""):
    """Refuse an image whose run cannot fit, before its segmentation and distance transforms
    allocate (the creeping-mode estimate of an image run, porosity taken as 1: the upper
    bound)."""
    sites = voxels // max(voxels_per_particle, 1) ** 3
    b = memory_bytes(3, "creeping", "march", sites, sites, image=True, voxels=voxels)
    avail, source = available_memory()
    if _within(b, avail):
        return
    base, per = MEMORY[(3, "fixed", "image")]
    k = voxels_per_particle
    while k < 64 and not _within(memory_bytes(3, "creeping", "march", voxels // k**3,
                                              voxels // k**3, image=True, voxels=voxels), avail):
        k += 1
    fit_voxels = int(max(MARGIN * avail / UNDER - base, 0) / per)
    raise ConfigError(
        f"{where}geometry.path = '{path}': {voxels:,} voxels at voxels_per_particle = "
        f"{voxels_per_particle} need about {_gb(b)} and this process may use {_gb(avail)} "
        f"({source}); crop it (geometry.crop) to about {fit_voxels:,} voxels"
        + (f", or take voxels_per_particle = {k}" if k < 64 else ""))
