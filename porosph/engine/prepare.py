"""The prepared engine: the public seam between the scene and the solvers.

:func:`prepare` builds everything the compiled passes read for one case: the generated module
of its components, the fixed parameters (solid particles and their cell list, the periodic
box, the wall distance field, the boundary model's static data), the fluid state on the
particle lattice and, for the fixed-particle modes, the lattice stencil. It also measures the
largest viscous damping rate (walls included), which bounds the time step; the run plan is
made from it and handed back with :meth:`PreparedEngine.set_plan`.

Solvers (time marching, the steady solver), tests and benchmarks all start from here; none of
them needs a private method of the Simulation.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from porosph.schema import ConfigError
from porosph.engine.build import build_module
from porosph.engine.state import Params, State, Stencil


def pad3(a, dim, fill=0.0):
    """A length-3 vector from the first ``dim`` entries of ``a`` (the engine's layout)."""
    a = np.asarray(a)
    out = np.full(3, fill, dtype=a.dtype if a.dtype != bool else np.int64)
    out[:dim] = a
    return out


@dataclass
class PreparedEngine:
    """Module, parameters, state and stencil of one case, ready to step.

    ``module`` is the generated numba module (``interact``, ``run_chunk*``, ...), ``P`` the
    fixed :class:`~porosph.engine.state.Params`, ``S`` the fluid
    :class:`~porosph.engine.state.State`, ``ST`` the lattice
    :class:`~porosph.engine.state.Stencil` of the fixed-particle modes (else None)."""
    module: object
    P: Params
    S: State
    ST: Stencil | None
    dim: int
    dx: float
    h: float
    support: float
    lo: np.ndarray                 # box origin (dim)
    L: np.ndarray                  # box edges (dim)
    periodic: np.ndarray           # periodic flags (dim)
    lattice_shape: np.ndarray      # particles per box edge (dim)
    mass: float                    # particle mass rho0 dx^d, kg
    cell_volume: float             # volume of the Darcy cell, m^3
    force_direction: np.ndarray
    kernel: object
    boundary: object
    mode: str
    damping_rate: float            # largest viscous damping rate lambda_max, 1/s
    wall_model: dict | None = None  # the boundary model's own record (mirror: continuations)
    ghost_kind: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    plan: object = None
    # what engines redirected from this one (redirect) share with it: the steady solver's
    # preconditioner, built once for the directions of a tensor
    shared: dict = field(default_factory=dict)
    # every fluid particle's viscous damping rate at rest, walls included (where the plan
    # bounds dt by it; the steady solver's viscous preconditioner reads it too)
    rest_viscous_diagonal: np.ndarray | None = None
    # the transport velocity's p_b over rho0 c^2 (config transport_pressure; set_plan)
    transport_pressure: float = 1.0

    @property
    def transport(self) -> bool:
        """Whether the particles move with the transport velocity (Adami, Hu & Adams 2013)."""
        return self.S.vt.shape[0] > 0

    @property
    def n_fluid(self) -> int:
        return self.S.x.shape[0]

    def fluid_pairs(self, off):
        """Every (fluid i, fluid j, offset index) pair of the fixed lattice at the integer
        offsets off (within the stencil's reach), in the order of i and then of the offset
        (porosph.engine.stencil_pairs.lattice_pairs)."""
        from porosph.engine.stencil_pairs import lattice_pairs
        ST = self.ST
        ptr, cols, kks = lattice_pairs(ST.pad, ST.pn, ST.pw, ST.fsite,
                                       padded_offsets(off, ST.pn, ST.pw))
        rows = np.repeat(np.arange(self.n_fluid), np.diff(ptr))
        return rows, cols.astype(np.int64), kks.astype(np.int64)

    @property
    def n_solid(self) -> int:
        return self.P.xs.shape[0]

    @property
    def fixed(self) -> bool:
        return self.ST is not None

    # --- after the plan ----------------------------------------------------------------
    def set_plan(self, plan, eos, eos_options, rho0):
        """Hand over the run plan: the equation of state's parameters and the solid pressure
        follow from its sound speed."""
        self.plan = plan
        eos_params = eos.make_params(rho0, plan.sound_speed, eos_options)
        ps = float(eos.pressure(rho0, eos_params))
        n = max(self.P.xs.shape[0], 1)
        # the transport velocity's background pressure, p_b = transport_pressure rho0 c^2
        pb = self.transport_pressure * rho0 * plan.sound_speed ** 2
        self.P = self.P._replace(eos=eos_params, ps=ps, psol=np.full(n, ps), pb=float(pb))
        return ps

    def chunk_function(self):
        """The compiled step loop the plan's mode and step scheme use (compiled, or loaded
        from the disk cache, by a call with zero steps): ``advance(nsteps)``."""
        mod, S, P, ST, dt = self.module, self.S, self.P, self.ST, self.plan.dt
        if self.fixed:
            fn = mod.run_chunk_fixed_split if self.plan.split_step else mod.run_chunk_fixed
            fn(0, dt, S, P, ST)
            return lambda n: fn(n, dt, S, P, ST)
        fn = mod.run_chunk_split if self.plan.split_step else mod.run_chunk
        fn(0, dt, S, P)
        return lambda n: fn(n, dt, S, P)

    def interact(self):
        """One evaluation of the rates (density rate and acceleration) of the current state."""
        if self.fixed:
            self.module.interact_fixed(self.S, self.P, self.ST, True)
        else:
            if self.transport:
                # outside a step no background push is under way: vt = v
                self.S.vt[:] = self.S.v
            self.module.interact(self.S, self.P)

    def reorder(self):
        """Sort fluid particles by cell for memory locality (moving particles, between
        chunks only)."""
        S = self.S
        perm = np.argsort(S.cell_of, kind="stable")
        for arr in (S.x, S.v, S.rho, S.a, S.drho, S.p) + ((S.vt, S.at) if self.transport
                                                          else ()):
            arr[:] = arr[perm]
        self.module.build_cells(S, self.P)

    # --- measurements ------------------------------------------------------------------
    def superficial_velocity(self) -> float:
        """U = (1/V_cell) sum_fluid V_i v_i . f_hat, V_i = m / rho_i."""
        S = self.S
        vol = self.mass / S.rho.astype(np.float64, copy=False)
        v = S.v.astype(np.float64, copy=False)
        return float(np.sum(vol * (v @ self.force_direction)) / self.cell_volume)

    def superficial_velocity_vector(self) -> np.ndarray:
        """(1/V_cell) sum_fluid V_i v_i, every component (m/s)."""
        S = self.S
        vol = self.mass / S.rho.astype(np.float64, copy=False)
        return (vol @ S.v.astype(np.float64, copy=False)) / self.cell_volume

    def wall_distances(self, x) -> np.ndarray:
        """Signed wall distance (positive in the pore space) at the points x."""
        out = np.zeros(x.shape[0])
        self.module.fluid_wall_distances(np.ascontiguousarray(x), self.P, out)
        return out


def prepare(scene, particles, kernel, eos, boundary, integrator, cfg, fluid, lay) -> PreparedEngine:
    """Build the engine of one case for the layout ``lay`` (porosph.plan.layout)."""
    dim = scene.dim
    t0 = time.perf_counter()
    ns = particles.x_solid.shape[0]
    transport = transport_velocity(cfg, lay, integrator, kernel)
    mod = build_module(kernel, eos, boundary, integrator, dim, ns > 0,
                       solid_pressure=cfg["boundary"].get("pressure", "fixed"),
                       advect=lay.mode == "eulerian", transport=transport,
                       transport_correction=cfg.get("transport_correction", "none"))
    t_import = time.perf_counter() - t0
    dom = scene.domain(lay.support)
    lo, L, per = dom.lo, dom.L, dom.periodic
    nlat = np.rint(L / lay.dx).astype(int)
    P = _params(scene, particles, kernel, boundary, cfg, fluid, lay, lo, L, per)
    dtype = np.dtype(cfg["run"]["precision"])      # the engine specialises on it
    S = initial_state(particles.x_fluid, P.nc, fluid.density, dtype, transport)
    eng = PreparedEngine(
        module=mod, P=P, S=S, ST=None, dim=dim, dx=lay.dx, h=lay.h, support=lay.support,
        lo=lo, L=L, periodic=per, lattice_shape=nlat, mass=fluid.density * lay.dx**dim,
        cell_volume=dom.cell_volume, force_direction=fluid.force_direction,
        kernel=kernel, boundary=boundary, mode=lay.mode, damping_rate=0.0,
        timings={"module_import_s": t_import},
        transport_pressure=float(cfg.get("transport_pressure", 1.0)))
    tc = time.perf_counter()
    mod.fluid_wall_distances(S.x, P, np.zeros(S.x.shape[0]))
    _static_wall_data(eng, scene, damping=cfg["time_step"]["dt"] is None)
    mod.build_cells(S, eng.P)
    if lay.fixed:
        eng.ST = stencil(eng)
    eng.timings["static_setup_s"] = time.perf_counter() - tc
    return eng


def redirect(eng: PreparedEngine, particles, fluid) -> PreparedEngine:
    """An engine for the same particles, walls and fluid driven by another body force: the
    static data (solid cells, the boundary model's weights, the lattice stencil) and
    ``shared`` are the same objects, the state starts at rest again and the solid work
    arrays are its own. The directions of a permeability tensor differ only in the force."""
    import dataclasses
    t0 = time.perf_counter()
    P = eng.P
    P = P._replace(body=pad3(np.asarray(fluid.body_force, dtype=np.float64), eng.dim),
                   psol=P.psol.copy(), qsol=P.qsol.copy(), vsol=P.vsol.copy(), ds=P.ds.copy())
    S = initial_state(particles.x_fluid, P.nc, fluid.density, eng.S.v.dtype, eng.transport)
    eng.module.build_cells(S, P)
    new = dataclasses.replace(eng, P=P, S=S, force_direction=fluid.force_direction, plan=None,
                              timings={"module_import_s": 0.0, "static_setup_shared": True})
    new.timings["static_setup_s"] = time.perf_counter() - t0
    return new


def _params(scene, particles, kernel, boundary, cfg, fluid, lay, lo, L, per) -> Params:
    """The fixed parameters; the equation of state's and the solid pressure follow the plan
    (PreparedEngine.set_plan)."""
    dim, rc, h = scene.dim, lay.support, lay.h
    # Cell grid: cell edge >= support radius, at least 3 cells per periodic axis.
    nc = np.maximum(np.floor(L / rc).astype(np.int64), 1)
    for d in range(dim):
        if per[d] and nc[d] < 3:
            raise ConfigError(f"periodic box edge {L[d]:.4g} m along axis {d} is "
                              f"shorter than 3 kernel supports ({3 * rc:.4g} m)")
    cs = L / nc
    nc3 = pad3(nc, dim, 1).astype(np.int64)
    ncells = int(np.prod(nc3))
    field = scene.distance_field(rc)
    sdf, sdf_lo, sdf_h = field.values, field.lo, field.spacing
    sdf_n = np.array(field.shape[:dim])
    xs = np.ascontiguousarray(particles.x_solid, dtype=np.float64)
    if xs.shape[0] == 0:
        xs = np.zeros((0, dim))
    n1 = max(xs.shape[0], 1)
    return Params(
        xs=xs, ds=np.zeros(n1), psol=np.zeros(n1), qsol=np.zeros(n1), vsol=np.zeros((n1, 3)),
        g_ptr=np.zeros(xs.shape[0] + 1, np.int64), g_idx=np.zeros(1, np.int64),
        g_w=np.zeros(1), s_start=np.zeros(ncells, np.int64),
        s_count=np.zeros(ncells, np.int64), s_order=np.zeros(n1, np.int64),
        lo=pad3(lo, dim), L=pad3(L, dim, 1.0), cs=pad3(cs, dim, 1.0), nc=nc3,
        per=pad3(per.astype(np.int64), dim, 0).astype(np.int64),
        sdf=sdf, sdf_lo=pad3(sdf_lo, dim), sdf_h=pad3(sdf_h, dim, 1.0),
        sdf_n=pad3(sdf_n, dim, 1).astype(np.int64),
        m=float(fluid.density * lay.dx**dim), h=float(h),
        sigma_h=float(kernel.sigma[dim] / h**dim), mu=float(fluid.dynamic_viscosity),
        eta2=float(cfg["viscous_eta"] * h**2), rho0=float(fluid.density), ps=0.0, pb=0.0,
        eos=np.zeros(2), bnd=boundary.make_params(cfg["boundary"]),
        body=pad3(np.asarray(fluid.body_force, dtype=np.float64), dim))


def transport_velocity(cfg, lay, integrator, kernel) -> bool:
    """Whether the particles move with the transport velocity (Adami, Hu & Adams 2013):
    config key transport_velocity for moving particles (auto: with a kernel free of the
    pairing instability, which the background pressure triggers in the others); fixed
    particles never move."""
    want = cfg.get("transport_velocity", "auto")
    if lay.fixed or want == "off" or (want == "auto" and not kernel.pairing_free):
        return False
    if not getattr(integrator, "transport_velocity", False):
        if want == "on":
            raise ConfigError(f"transport_velocity = on: integrator '{integrator.name}' does "
                              "not drift the particles with the transport velocity (its "
                              "IntegratorSpec.transport_velocity is false); allowed: off, or "
                              "an integrator that does (verlet)")
        return False
    return True


def initial_state(x, nc3, rho0, dtype, transport: bool = False) -> State:
    """The fluid at rest at the positions x; ``transport``: with the transport velocity's
    arrays (else empty)."""
    nf = x.shape[0]
    dim = x.shape[1]
    ncells = int(np.prod(nc3))
    nt = nf if transport else 0
    return State(
        x=np.array(x, dtype=np.float64, order="C", copy=True),
        v=np.zeros((nf, dim), dtype), rho=np.full(nf, rho0, dtype),
        a=np.zeros((nf, dim), dtype), drho=np.zeros(nf, dtype), p=np.zeros(nf, dtype),
        cell_of=np.zeros(nf, np.int64), cell_start=np.zeros(ncells, np.int64),
        cell_count=np.zeros(ncells, np.int64), order=np.zeros(nf, np.int64),
        vt=np.zeros((nt, dim), dtype), at=np.zeros((nt, dim), dtype))


def _static_wall_data(eng: PreparedEngine, scene, damping: bool = True):
    """What the walls fix for the whole run, from the fluid at rest on its lattice: the solid
    cell list, the boundary model's static data (kernel-sum depths, mirror-ghost weights) and
    the largest viscous damping rate, which bounds the time step."""
    mod, P, S0 = eng.module, eng.P, eng.S
    mod.build_cells_arrays(P.xs, P, np.zeros(P.xs.shape[0], np.int64), P.s_start, P.s_count,
                           P.s_order)
    mod.build_cells(S0, P)
    if eng.n_solid and eng.boundary.static_data is not None:
        eng.P = eng.boundary.static_data(eng, scene)
    if damping:              # only where the plan bounds dt by it (dt not given)
        lam = np.zeros(eng.n_fluid)
        mod.viscous_diagonal(S0, eng.P, lam)
        eng.damping_rate = float(lam.max()) if lam.size else 0.0
        eng.rest_viscous_diagonal = lam


def stencil(eng: PreparedEngine) -> Stencil:
    """The lattice stencil of the fixed particles: every particle sits on the site
    lo + (g + 1/2) dx of the box lattice, and its neighbours are the sites at the integer
    offsets o with |o| dx inside the support; r = -o dx, so the kernel values are per-offset
    constants."""
    from porosph.engine.stencil_pairs import lattice_pairs
    dim, dx, lo, kernel, h, rc = eng.dim, eng.dx, eng.lo, eng.kernel, eng.h, eng.support
    n = pad3(eng.lattice_shape, dim, 1).astype(np.int64)

    def sites(x):
        g = np.zeros((x.shape[0], 3), np.int64)
        if x.shape[0]:
            g[:, :dim] = np.rint((x - lo) / dx - 0.5).astype(np.int64)
            if np.abs(lo + (g[:, :dim] + 0.5) * dx - x).max() > 1e-6 * dx:
                raise RuntimeError("fixed-particle modes need particles on the lattice sites")
        return g
    fsite, ssite = sites(eng.S.x), sites(eng.P.xs)
    site = np.full(int(np.prod(n)), -1, np.int64)
    flat = lambda g: g[:, 0] + n[0] * (g[:, 1] + n[1] * g[:, 2])
    site[flat(fsite)] = np.arange(eng.n_fluid)
    site[flat(ssite)] = -np.arange(eng.n_solid) - 2
    R = int(math.ceil(rc / dx))
    rng = np.arange(-R, R + 1)
    grids = np.meshgrid(*([rng] * dim), indexing="ij")
    off = np.zeros((grids[0].size, 3), np.int64)
    for d in range(dim):
        off[:, d] = grids[d].ravel()
    r = -off * dx
    rr2 = (r * r).sum(axis=1)
    keep = (rr2 > 0) & (rr2 < rc**2)
    off, r, rr2 = off[keep], np.ascontiguousarray(r[keep]), rr2[keep]
    rr = np.sqrt(rr2)
    sig = kernel.sigma[dim] / h**dim
    q = rr / h
    W = np.array([sig * kernel.f(v) for v in q])
    F = np.array([sig / h * kernel.dfdq(v) for v in q]) / rr
    if off.shape[0] > np.iinfo(np.int16).max:     # the lists store offsets as int16
        raise ConfigError(f"kernel support of {off.shape[0]} lattice offsets: the creeping "
                          f"mode's neighbour lists hold at most {np.iinfo(np.int16).max} "
                          "(lower h/dx or use run.mode: dynamic)")
    site, fsite, ssite = site.astype(np.int32), fsite.astype(np.int32), ssite.astype(np.int32)
    pad, pn, pw, poff = padded_sites(site, n, off, eng.P.per, dim)
    s_ptr, s_nbr, s_off = lattice_pairs(pad, pn, pw, ssite, poff)
    return Stencil(site=site, n=n, fsite=fsite, ssite=ssite, off=off, r=r, rr2=rr2, rr=rr,
                   F=F, W=W, s_ptr=s_ptr, s_nbr=s_nbr, s_off=s_off, pad=pad, pn=pn, pw=pw,
                   poff=poff)


def padded_sites(site, n, off, per, dim):
    """The site map widened by the stencil's reach on each side of each used axis: a periodic
    axis takes the sites of its image (wrapped as often as the reach needs), a closed one -1.
    A neighbour's entry is then pad[gp + poff[kk]], gp the particle's own site in the widened
    map; the pair loops need no wrap test. Returns (pad, pn, pw, poff)."""
    n = np.asarray(n, np.int64)
    pw = np.zeros(3, np.int64)
    pw[:dim] = np.abs(off[:, :dim]).max(axis=0) if off.size else 0
    grid = site.reshape(int(n[2]), int(n[1]), int(n[0]))          # (z, y, x): x fastest
    for d in range(dim):
        widths = [(0, 0)] * 3
        widths[2 - d] = (int(pw[d]), int(pw[d]))
        grid = (np.pad(grid, widths, mode="wrap") if per[d] else
                np.pad(grid, widths, mode="constant", constant_values=-1))
    pn = n + 2 * pw
    return np.ascontiguousarray(grid.ravel()), pn, pw, padded_offsets(off, pn, pw)


def padded_offsets(off, pn, pw):
    """Each offset's shift in the widened site map of shape pn, widths pw (padded_sites); an
    offset must stay within the widths."""
    off = np.asarray(off, np.int64)
    if off.size and np.any(np.abs(off) > pw[None, :]):
        raise ValueError(f"lattice offsets reach {np.abs(off).max(axis=0).tolist()} sites; the "
                         f"site map is widened by {pw.tolist()}")
    return (off[:, 0] + pn[0] * (off[:, 1] + pn[1] * off[:, 2])).astype(np.int64)
