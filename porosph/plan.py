"""The run plan: every number that says how a case is run, decided in one place.

From the resolved config, the scene (geometry and spacing), the fluid and the components,
this module decides, once, what the engine, the solvers, the outputs and ``summary.json`` all
read:

- :func:`layout` (before the engine exists): the smoothing length h, the kernel support, the
  a-priori Reynolds numbers and the mode (creeping, eulerian or dynamic), which fixes the
  terms the engine is generated with;
- :func:`make_plan` (after the engine has measured the largest viscous damping rate of the
  walls): the sound speed c, the time step dt and what limits it, the step scheme, the
  steady-state window and the chunking.

Nothing here allocates particles or touches compiled code; the flow scales of a geometry (its
a-priori velocity, the force for a target Reynolds number) are here too, from what the
geometry says of its shape.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from porosph.schema import ConfigError
from porosph.fluid import time_step

# modes whose particles stay at their lattice sites (pairs from the stencil)
FIXED_MODES = ("creeping", "eulerian")


# --------------------------------------------------------------------------------------------
# Flow scales of a geometry
# --------------------------------------------------------------------------------------------

def scale_permeability(geometry) -> float:
    """The a-priori k that sets the velocity scale; a geometry without solid (k None) takes
    that of a slit as wide as its Reynolds length, k = l^2 / 12."""
    k = geometry.permeability_estimate()
    return geometry.flow_scales().length ** 2 / 12.0 if k is None else float(k)


def velocity_scale(geometry, fluid) -> float:
    """A-priori peak fluid speed, for the sound-speed rule and the cell Reynolds number: the
    geometry's peak factor times the superficial velocity of Darcy's law, U = k f / nu."""
    return (geometry.flow_scales().peak_factor * scale_permeability(geometry)
            * fluid.force_magnitude / fluid.nu)


def reynolds_estimate(geometry, fluid) -> float:
    """A-priori Re in the geometry's own definition (FlowScales), the one a target
    ``fluid.reynolds`` sets: from the peak speed or from U = k f / nu."""
    s = geometry.flow_scales()
    u = velocity_scale(geometry, fluid)
    if s.velocity == "superficial":
        u = u / s.peak_factor
    return u * s.length / fluid.nu


def force_for_reynolds(geometry, reynolds: float, nu: float) -> float:
    """|f| that gives the target Reynolds number, from the geometry's a-priori permeability
    (U = k f / nu) and its Reynolds definition (u l / nu, u superficial or peak)."""
    k = geometry.permeability_estimate()
    if k is None:
        raise ConfigError(f"fluid.reynolds: a {geometry.name} geometry has no solid, so no "
                          "a-priori permeability sets the force; give fluid.body_force alone")
    s = geometry.flow_scales()
    u = reynolds * nu / s.length
    U = u / s.peak_factor if s.velocity == "peak" else u
    return U * nu / k


def measured_reynolds(geometry, u_along, superficial: float, nu: float):
    """The Reynolds number of a finished run and its definition: u l / nu with u the largest
    speed along f (``peak``) or the superficial velocity."""
    s = geometry.flow_scales()
    if s.velocity == "peak":
        u = float(np.max(np.abs(u_along))) if u_along.size else 0.0
    else:
        u = abs(superficial)
    return u * s.length / nu, s.definition


def resolve_body_force(cfg: dict, geometry, fluid):
    """``fluid.reynolds`` given: |f| from the geometry's a-priori permeability, f's direction
    from ``fluid.body_force``. Returns the fluid with that force and writes it into ``cfg``
    (the resolved config records the force that ran)."""
    fc = cfg["fluid"]
    re = fc.get("reynolds")
    if re is None:
        return fluid
    mag = force_for_reynolds(geometry, re, fluid.nu)
    f = mag * np.asarray(fc["body_force"], float) / np.linalg.norm(fc["body_force"])
    fc["body_force"] = [float(x) for x in f]
    return dataclasses.replace(fluid, body_force=tuple(fc["body_force"]))


# --------------------------------------------------------------------------------------------
# Layout: spacing, support and mode (what the engine is generated for)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Layout:
    dim: int
    dx: float                       # particle spacing, m
    h: float                        # smoothing length, m
    support: float                  # kernel support radius rc = support(kernel) h, m
    mode: str                       # creeping, eulerian or dynamic (auto resolved)
    reynolds_estimate: float        # a-priori Re (definition of fluid.reynolds)
    cell_reynolds_estimate: float   # a-priori U_peak h / nu
    velocity_scale: float           # a-priori peak speed, m/s
    resolved_reynolds: float = math.inf   # the largest Re whose wall layer spans the support

    @property
    def fixed(self) -> bool:
        return self.mode in FIXED_MODES

    def spacing_for(self, reynolds: float) -> float:
        """The particle spacing (m) at which the wall layer of ``reynolds`` spans one kernel
        support (resolved_reynolds_limit; the support scales with the spacing)."""
        return resolving_spacing(self.dx, self.resolved_reynolds, reynolds)


def resolving_spacing(dx: float, limit: float, reynolds: float) -> float:
    """The spacing that moves the resolution limit ``limit`` of spacing ``dx`` to
    ``reynolds`` (the limit goes as 1 / dx^2: resolved_reynolds_limit)."""
    return dx * math.sqrt(limit / reynolds)


def resolved_reynolds_limit(length: float, support: float) -> float:
    """The largest Reynolds number (on the geometry's flow length l) whose viscous wall layer
    the particles resolve. The layer that forms on the solid at high Re has the thickness
    delta ~ l Re^(-1/2) (Schlichting & Gersten 2017, Boundary-Layer Theory, 9th ed., sec. 1.3);
    it must span at least one kernel support rc, the distance over which SPH resolves a
    gradient at all: Re <= (l / rc)^2. Below it the momentum, pressure and wall terms see the
    layer with at least the particles a kernel sums over; above it they smear the layer and
    the drag, hence k_app, is wrong by an amount no run can tell."""
    return (length / support) ** 2


def resolved_reynolds_for(cfg: dict, scene, pm) -> float:
    """resolved_reynolds_limit of a config before any particle exists: with the kernel it
    names; for ``kernel: auto`` the scheme's kernel for the mode run.mode names (fixed or
    moving particles), or with ``run.mode: auto`` the wider support of the two (the
    stricter limit, since the mode follows the Reynolds number)."""
    scheme = pm.lookup("scheme", cfg["scheme"])
    family = {"auto": None, "dynamic": "dynamic"}.get(cfg["run"]["mode"], "fixed")
    kernels = scheme.mode_defaults["kernel"]
    names = ([cfg["kernel"]["type"]] if cfg["kernel"]["type"] != "auto"
             else [kernels[family]] if family else sorted(set(kernels.values())))
    rc = 0.0
    for name in names:
        k = pm.lookup("kernel", name)
        h = cfg["kernel"].get("h_over_dx") if cfg["kernel"]["type"] != "auto" else None
        h = h or scheme.h_over_dx.get(name, k.h_over_dx)
        rc = max(rc, k.support * h * scene.dx)
    return resolved_reynolds_limit(scene.geometry.flow_scales().length, rc)


def layout(cfg: dict, scene, fluid, kernel, boundary, n_solid_total: int) -> Layout:
    """Spacing, support and mode. ``n_solid_total``: solid lattice sites before culling."""
    dx = scene.dx
    h = cfg["kernel"]["h_over_dx"] * dx
    geo = scene.geometry
    vscale = velocity_scale(geo, fluid)
    re = reynolds_estimate(geo, fluid)
    cell_re = vscale * h / fluid.nu
    mode = choose_mode(cfg, re, cell_re, n_solid_total, boundary)
    limit = resolved_reynolds_limit(geo.flow_scales().length, kernel.support * h)
    return Layout(scene.dim, dx, h, kernel.support * h, mode, re, cell_re, vscale, limit)


AUTO_CATEGORIES = ("kernel", "boundary")


def choose_components(cfg: dict, scene, fluid, pm, particles_for, resolve_component):
    """Components named ``auto`` (or not named): the scheme's measured choice for the mode
    that runs (``Scheme.mode_defaults``; morris1997: mirror walls and wendland_c2 with fixed
    particles, morris walls and wendland_c2 with moving ones, docs/choices.md).

    The mode depends on the kernel (the cell Reynolds number U h / nu), so the fixed-particle
    choice is tried first and kept when the mode it gives is creeping or eulerian; else the
    moving-particle choice decides (a larger h can only raise the cell Reynolds number, so it
    stays dynamic). Components the config names always win. ``particles_for(cfg, kernel,
    boundary, support)`` builds the scene's particles for a candidate (or refuses it);
    ``resolve_component`` is porosph.config's (this module stays below the config).

    Returns (config with every component concrete, particles, layout, defaults record:
    category -> {"type", "reason"}, empty when nothing was ``auto``)."""
    auto = [c for c in AUTO_CATEGORIES if cfg[c]["type"] == "auto"]
    families = ("fixed", "dynamic") if auto else (None,)
    scheme = pm.lookup("scheme", cfg["scheme"])
    for family in families:
        cand = dict(cfg)
        for c in auto:
            cand[c] = resolve_component(pm, c, scheme.mode_defaults[c][family], None, scheme)
        kernel = pm.lookup("kernel", cand["kernel"]["type"])
        boundary = pm.lookup("boundary", cand["boundary"]["type"])
        particles = particles_for(cand, kernel, boundary,
                                  kernel.support * cand["kernel"]["h_over_dx"] * scene.dx)
        try:
            lay = layout(cand, scene, fluid, kernel, boundary, particles.n_solid_total)
        except ConfigError:
            if family != "fixed":
                raise
            continue                    # e.g. a named mirror wall at a Re that moves particles
        if family == "fixed" and not lay.fixed:
            continue
        chosen = {c: {"type": cand[c]["type"], "reason": scheme.mode_reasons[family]}
                  for c in auto}
        return cand, particles, lay, chosen
    raise AssertionError("unreachable: the moving-particle family always returns or raises")


def choose_mode(cfg, re, cell_re, n_solid_total, boundary) -> str:
    """The cheapest mode that models the scene (docs/theory.md, "Modes"): creeping (Stokes,
    fixed particles) up to run.creeping_reynolds; eulerian (fixed particles with the
    advection terms) while the a-priori cell Reynolds number U h / nu stays at most
    run.eulerian_cell_reynolds, where central (SPH) advection is free of wiggles (Patankar
    1980, sec. 5.2: |Pe_h| <= 2); dynamic (Lagrangian, particles move) above."""
    run = cfg["run"]
    mode = run["mode"]
    if mode == "auto":
        if not n_solid_total:
            mode = "dynamic"
        elif re <= run["creeping_reynolds"]:
            mode = "creeping"
        elif cell_re <= run["eulerian_cell_reynolds"]:
            mode = "eulerian"
        else:
            mode = "dynamic"
    if mode in FIXED_MODES and not n_solid_total:
        raise ConfigError(f"run.mode: {mode} needs a geometry with solid walls (a body "
                          "force in a periodic box without solid has no steady state)")
    if boundary.needs_fixed_particles and mode not in FIXED_MODES:
        raise ConfigError(
            f"boundary: {boundary.name} interpolates at fixed mirror images, so it "
            f"needs fixed particles (run.mode: creeping or eulerian), not run.mode: {mode}"
            + (" (chosen by run.mode: auto from the Reynolds number)"
               if run["mode"] == "auto" else "")
            + "; for moving particles use boundary: morris")
    return mode


# --------------------------------------------------------------------------------------------
# The run plan: sound speed, time step, step scheme, window and chunks
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunPlan:
    layout: Layout
    sound_speed: float              # c, m/s
    dt: float                       # s
    dt_limited_by: str              # cfl, viscous, force, given, damping (walls), ...
    split_step: bool                # density advanced from the new velocities
    window: float                   # steady-state window, s
    chunk_steps: int                # steps per compiled chunk
    viscous_time: float             # l^2 / nu, s
    damping_rate: float | None      # largest viscous damping rate lambda_max, 1/s
    solver: str = "march"           # march (time marching) or steady (porosph.solvers.steady)
    solver_reason: str = ""         # why (run.solver named, or auto's measured rule)

    def __getattr__(self, name):        # the layout's fields read as the plan's own
        if name == "layout":
            raise AttributeError(name)
        return getattr(self.layout, name)

    def describe(self) -> dict:
        """The plan as summary.json records it."""
        lay = self.layout
        return {"mode": lay.mode, "dx": lay.dx, "h": lay.h, "support": lay.support,
                "sound_speed": self.sound_speed, "dt": self.dt,
                "dt_limited_by": self.dt_limited_by, "split_step": self.split_step,
                "window": self.window, "chunk_steps": self.chunk_steps,
                "reynolds_estimate": lay.reynolds_estimate,
                "cell_reynolds_estimate": lay.cell_reynolds_estimate,
                "resolved_reynolds": lay.resolved_reynolds,
                "damping_rate": self.damping_rate, "solver": self.solver,
                "solver_reason": self.solver_reason}


def make_plan(lay: Layout, cfg: dict, scene, fluid, n_fluid: int, box_edges,
              damping_rate: float | None, integrator=None, steady_fits=None) -> RunPlan:
    """Sound speed, time step, step scheme, window and chunking.

    ``box_edges``: the periodic box's edge lengths (m); ``damping_rate``: the largest viscous
    damping rate of the prepared engine (its walls included), which bounds dt where dt is not
    given; ``integrator``: its spec, for moving particles (whether it has a split step)."""
    geo = scene.geometry
    ts = cfg["time_step"]
    # The pressure that balances the body force builds up over the cell, so Morris' rule
    # takes the cell's reference length (plates: the gap).
    c = fluid.sound_speed_for(lay.velocity_scale, geo.reference_length)
    if ts["dt"] is not None:
        dt, limit = ts["dt"], "given"
        dt_undamped = dt
    else:
        dt, limit = time_step(lay.h, c, fluid.nu, fluid.force_magnitude, ts["cfl"],
                              ts["viscous"], ts["force"])
        c = _raised_sound_speed(c, dt, limit, lay, fluid, ts)
        c, dt, limit = _balanced_pressure_relaxation(c, dt, limit, lay, geo, fluid, ts,
                                                     box_edges)
        dt_undamped = dt
        if damping_rate is not None and damping_rate > 0:
            dt_damp = ts["damping"] / damping_rate
            if dt_damp < dt:
                # c stays at the value the viscous limit allows: raising it to the damping
                # limit too puts the acoustic and the wall-damping modes both at their
                # bounds, which is unstable (measured: cubic spline, Morris without cap).
                dt, limit = dt_damp, "damping (walls)"
    viscous_time = geo.flow_scales().length ** 2 / fluid.nu
    window = cfg["run"]["window"] or 0.05 * viscous_time
    # The one-pass step advances the acoustic pair (v, rho) as forward Euler, stable while
    # viscous damping outweighs it (measured: dt c^2 / nu up to about 1); past 0.75 the
    # split step, stable to the CFL limit (docs/theory.md, "The split step")
    split = ts["split_step"]
    split_step = split == "on" or (split == "auto" and dt * c**2 / fluid.nu > 0.75)
    if split_step and not lay.fixed and integrator is not None and not integrator.has_split:
        if split == "on":
            raise ConfigError(f"time_step.split_step = on: integrator '{integrator.name}' has "
                              "no split step (run_chunk_split); use split_step: off or auto")
        split_step = False
    chunk = cfg["run"]["chunk_steps"] or default_chunk(window, dt, n_fluid)
    solver, why = choose_solver(cfg, lay, scene, fluid, n_fluid, box_edges, dt_undamped, c,
                                window, steady_fits)
    return RunPlan(lay, c, dt, limit, split_step, window, chunk, viscous_time,
                   damping_rate if ts["dt"] is None else None, solver, why)


# the steady solver's iterations for the time estimate (docs/benchmarks/steady_scaling.md:
# 210 to 320 on SC from 24^3 to 64^3, 820 on FCC touching at 24^3)
STEADY_EXPECTED_ITERATIONS = 300


def expected_steps(cfg, lay, geometry, fluid, dt, sound_speed, window, box_edges,
                   solver="march"):
    """Expected steps of a march (or the steady solver's iteration bound) and what they rest
    on (porosph.resources' docs)."""
    run = cfg["run"]
    if solver == "steady":
        return (float(min(STEADY_EXPECTED_ITERATIONS, run["steady_max_iterations"])),
                f"{STEADY_EXPECTED_ITERATIONS} steady iterations (measured 110 to 820 on the "
                f"lattices of docs/benchmarks/steady_scaling.md), at most "
                f"run.steady_max_iterations = {run['steady_max_iterations']}")
    if run["stop"] == "steps":
        return float(run["max_steps"]), "run.max_steps"
    if run["stop"] == "end_time":
        return min(run["end_time"] / dt, run["max_steps"]), "run.end_time / dt"
    k = geometry.permeability_estimate()
    phi = float(geometry.porosity) if geometry.porosity else 1.0
    if k is None:
        return None, "no a-priori permeability"
    k = float(k)
    L = float(np.max(box_edges[:lay.dim]))
    t_v = k / (fluid.nu * phi)
    t_p = L**2 * fluid.nu * phi / (4 * math.pi**2 * k * sound_speed**2)
    tau = max(t_v, t_p)
    efold = max(math.log(max(window / (tau * run["tolerance"]), math.e)), 1.0)
    steps = max(tau * efold, 2 * window) / dt
    return min(steps, run["max_steps"]), "a-priori relaxation time of the slowest mode"


# run.solver: auto takes the steady solver for a creeping run to steady state whose march is
# expected to need at least this many steps (expected_steps above, the a-priori
# relaxation time with the time step before the walls' damping limit, so that the estimate
# before a run and the run choose alike). One steady iteration costs about 2 (SC at 40^3) to 6
# (24^3) march steps and a solve takes 100 to 300 iterations (docs/benchmarks/
# steady_scaling.md: SC at 24^3, where the estimate is 2,107 steps and the march took 1,513 in
# 6.3 s, the steady solver took 2.9 s; at 32^3 and 40^3 it was 3.6 and 9.0 times faster; the
# estimate runs low at low porosity, where the march needs many more steps than it says).
AUTO_STEADY_MIN_STEPS = 1250.0
# ... or that has at least this many fluid particles: the a-priori count runs 10 times low at
# low porosity (SC with touching spheres at 40^3: 569 steps expected, 7,200 marched in 219 s;
# docs/benchmarks/time_to_k.md), while the steady solver's iterations stay near 200 to 800.
AUTO_STEADY_MIN_FLUID = 5000
# ... and whose steady solver takes at most this share of the memory the process may use.
AUTO_STEADY_MEMORY_SHARE = 0.5
# ... and whose walls are of a model the steady solver is validated with (tests/test_steady.py,
# docs/benchmarks/steady_scaling.md; with morris walls the solve broke down on a cylinder array).
AUTO_STEADY_BOUNDARIES = ("mirror",)


def choose_solver(cfg: dict, lay: Layout, scene, fluid, n_fluid: int, box_edges, dt: float,
                  c: float, window: float, steady_fits=None) -> tuple[str, str]:
    """The solver and why. run.solver: steady solves the creeping mode's equations linearised
    about rest (porosph.solvers.steady); march steps them in time; auto takes steady where
    the march is expected to be slower (AUTO_STEADY_MIN_STEPS or AUTO_STEADY_MIN_FLUID) or
    the geometry is an image (whose a-priori permeability does not bound the march's steps),
    with walls it is validated with, and the steady solver fits in memory (``steady_fits``,
    porosph.resources.steady_fits), and marches otherwise."""
    run = cfg["run"]
    if run["solver"] == "march":
        return "march", "run.solver: march"
    if run["solver"] == "auto":
        return _auto_solver(cfg, lay, scene, fluid, n_fluid, box_edges, dt, c, window,
                            steady_fits)
    if lay.mode not in ("creeping", "eulerian"):
        raise ConfigError(f"run.solver: steady solves the fixed-particle modes (creeping, and "
                          f"eulerian by Newton's method); this case runs "
                          f"mode {lay.mode!r}" + (" (chosen by run.mode: auto from the "
                                                  "Reynolds number)" if run["mode"] == "auto"
                                                  else "") + "; use run.solver: march")
    if run["stop"] != "steady":
        raise ConfigError(f"run.solver: steady finds the steady state; run.stop: "
                          f"{run['stop']!r} needs run.solver: march")
    if run["precision"] != "float64":
        raise ConfigError("run.solver: steady needs run.precision: float64 (its Krylov "
                          "products are differences of rate evaluations)")
    return "steady", "run.solver: steady"


def _auto_solver(cfg, lay, scene, fluid, n_fluid, box_edges, dt, c, window, steady_fits):
    run = cfg["run"]
    if lay.mode != "creeping":
        return "march", f"auto: the steady solver solves the creeping mode only (mode {lay.mode})"
    if run["stop"] != "steady":
        return "march", f"auto: run.stop {run['stop']} (the steady solver finds the steady state)"
    if run["precision"] != "float64":
        return "march", "auto: the steady solver needs run.precision float64"
    if run["extrapolate"]:
        return "march", "auto: run.extrapolate is a march's (the steady solver has its own stop)"
    walls = cfg["boundary"]["type"]
    if walls not in AUTO_STEADY_BOUNDARIES:
        return "march", (f"auto: boundary {walls} (the steady solver's preconditioner "
                         "is validated with " + ", ".join(AUTO_STEADY_BOUNDARIES) + " walls)")
    steps, _ = expected_steps(cfg, lay, scene.geometry, fluid, dt, c, window, box_edges)
    est = "an unknown number of" if steps is None else f"{steps:,.0f}"
    long = steps is not None and steps >= AUTO_STEADY_MIN_STEPS
    image = getattr(scene.geometry, "image_resolution", False)
    if not long and n_fluid < AUTO_STEADY_MIN_FLUID and not image:
        return "march", (f"auto: the march is expected to take {est} steps, under "
                         f"{AUTO_STEADY_MIN_STEPS:,.0f}, with {n_fluid:,} fluid particles, "
                         f"under {AUTO_STEADY_MIN_FLUID:,}: it is as fast as the steady solver")
    # an image's a-priori permeability (Kozeny-Carman from its voxel faces) does not bound
    # the march's steps: a 16^3 tile of examples/data/pack64.tif was expected to take 849
    # and took 17,523
    why = (f"the march is expected to take {est} steps (at least "
           f"{AUTO_STEADY_MIN_STEPS:,.0f})" if long else
           f"{n_fluid:,} fluid particles (at least {AUTO_STEADY_MIN_FLUID:,})" if
           n_fluid >= AUTO_STEADY_MIN_FLUID else
           "an image, whose a-priori permeability does not bound the march's steps")
    vectors = min(run["steady_restart"], run["steady_max_iterations"]) + 1
    if steady_fits is not None:
        ok, how = steady_fits(lay.dim, n_fluid, vectors, AUTO_STEADY_MEMORY_SHARE)
        if not ok:
            return "march", (f"auto: {why}, but {how}: more than "
                             f"{AUTO_STEADY_MEMORY_SHARE:.0%}")
    return "steady", (f"auto: {why}: the steady solver is faster "
                      "(docs/benchmarks/steady_scaling.md)")


def default_chunk(window: float, dt: float, n_fluid: int) -> int:
    """Steps per compiled chunk: 20 per steady-state window, but at least about 2e5
    particle-steps (a few ms of work, so Python between chunks stays negligible) while
    keeping two samples per window."""
    per_window = window / dt
    n = max(per_window / 20, min(2e5 / max(n_fluid, 1), per_window / 2), 10)
    # never fewer than two samples per window: the steady test needs them (a window of
    # under 20 steps, e.g. a dilute lattice at a coarse resolution, ran to max_steps)
    if n > per_window / 2:
        n = max(math.floor(per_window / 2), 1)
    return int(min(2000, round(n)))


def _raised_sound_speed(c, dt, limit, lay, fluid, ts):
    """With fluid.sound_speed null, Morris' rule gives the smallest c that keeps the density
    variation near delta. Where another limit (viscous, body force) sets a smaller time step
    than the acoustic one, c is raised until the acoustic limit meets it (the wall-damping
    bound lowers dt further and leaves c alone): the same steps, a stiffer (more nearly
    incompressible) fluid, and a pressure field that relaxes through the pores c^2 times
    faster (its diffusivity in a porous medium is k rho c^2 / mu). At low Reynolds number this
    is what sets the time to steady state (docs/theory.md)."""
    if fluid.sound_speed is not None or limit in ("cfl", "given"):
        return c
    return max(c, ts["cfl"] * lay.h / dt)


def _balanced_pressure_relaxation(c, dt, limit, lay, geo, fluid, ts, box_edges):
    """Fixed modes, fluid.sound_speed null: in a tight medium Morris' rule sets dt by the
    acoustic limit, and the pressure then relaxes by Darcy diffusion (diffusivity
    k c^2 / (nu phi)) over the cell in T_p = L^2 nu phi / (4 pi^2 k c^2), far slower than the
    flow in the pores relaxes (T_v = k / (nu phi), the Brinkman time). Steps to steady state
    go as max(T_p, T_v) / dt with dt = cfl h / c, so T_p / dt falls as 1/c: c is raised until
    T_p = T_v, c = L nu phi / (2 pi k) with the geometry's a-priori k (docs/theory.md). Same
    CFL (same stability), a stiffer fluid, fewer steps; nothing changes where the viscous
    limit already sets dt with the c that meets it (open media)."""
    if not lay.fixed or fluid.sound_speed is not None:
        return c, dt, limit
    k = geo.permeability_estimate()
    if k is None:
        return c, dt, limit
    k = float(k)
    phi = float(geo.porosity)
    c_bal = float(np.max(box_edges[: lay.dim])) * fluid.nu * phi / (2 * math.pi * k)
    if not math.isfinite(c_bal) or c_bal <= c:
        return c, dt, limit
    dt_ac = ts["cfl"] * lay.h / c_bal
    if dt_ac < dt:
        return c_bal, dt_ac, "cfl (c raised to balance pressure relaxation)"
    return c_bal, dt, limit
