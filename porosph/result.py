"""The result of a run: permeability, porosity, Reynolds number, convergence history,
timings and the final fluid state; ``summary()`` is what ``summary.json`` holds."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MILLIDARCY_M2 = 9.869233e-16     # 1 mD in m^2 (1 darcy = 9.869233e-13 m^2)


@dataclass
class Result:
    permeability: float                  # m^2, along the body force
    porosity: float | None
    reynolds: float
    reynolds_definition: str
    steps: int
    simulated_time: float
    wall_seconds: float
    converged: bool
    n_fluid: int
    n_solid: int
    n_solid_culled: int
    superficial_velocity: float          # m/s, mean over the whole cell, solid counted as zero
    intrinsic_velocity: float            # m/s, mean over the pore space
    dt: float
    dt_limited_by: str
    sound_speed: float
    h: float
    dx: float
    timings: dict
    history: list
    config: dict
    x_fluid: np.ndarray = field(repr=False, default=None)
    v_fluid: np.ndarray = field(repr=False, default=None)
    rho_fluid: np.ndarray = field(repr=False, default=None)
    p_fluid: np.ndarray = field(repr=False, default=None)
    x_solid: np.ndarray = field(repr=False, default=None)
    solid_pressure: float = 0.0
    snapshots: list = field(repr=False, default_factory=list)   # [{time, step, x, v, rho}]
    # Transient extrapolation (run.extrapolate): k is then mu/(rho0 f) U_inf; the marched k
    # is the one of the final field.
    permeability_marched: float | None = None
    extrapolation: dict | None = None
    mode: str = "dynamic"                # dynamic, creeping or eulerian (auto resolved)
    step_scheme: str = ""                # the integrator's, or the fixed modes' one_pass/split
    # moving particles with the transport velocity (Adami, Hu & Adams 2013): its background
    # pressure p_b in Pa; None where the particles move with the velocity or do not move
    transport_velocity: dict | None = None
    warnings: list = field(default_factory=list)
    # the wall model's own record (mirror: how many solid particles' ghost velocities come
    # from each continuation, porosph.boundaries.mirror.KIND_NAMES)
    wall_model: dict | None = None
    plan: dict | None = None             # the run plan (porosph.plan.RunPlan.describe)
    superficial_velocity_vector: list | None = None   # m/s, per physical axis
    connected_porosity: float | None = None           # pore space that carries flow (images)
    reynolds_length: float | None = None              # m, the length of reynolds_definition
    tensor: dict | None = None           # porosph.tensor.tensor_summary
    steady: dict | None = None           # the steady solver's record (run.solver: steady)
    # components the config left to `auto`: category -> {"type", "reason"} (plan.choose_components)
    defaults: dict = field(default_factory=dict)
    resources: dict | None = None        # porosph.resources.Estimate.describe (before the run)
    # the steady state's stability test (run.stability_periods, porosph.solvers.stability)
    stability: dict | None = None
    # an unsteady run: the averages of its last half, which permeability, superficial_velocity
    # and reynolds then report (porosph.result.time_averaged)
    unsteady: dict | None = None

    @property
    def permeability_mD(self):
        return self.permeability / MILLIDARCY_M2

    def summary(self) -> dict:
        cfg = self.config
        return {
            "permeability": self.permeability,
            "permeability_mD": self.permeability_mD,
            "permeability_formula": "k = mu / (rho0 |f|) * U, U = (1/V_cell) sum_fluid "
                                    "(m_i/rho_i) v_i . f/|f| (Darcy's law for force-driven flow)",
            "porosity": self.porosity,
            "reynolds": self.reynolds,
            "reynolds_definition": self.reynolds_definition,
            "reynolds_length": self.reynolds_length,
            "superficial_velocity": self.superficial_velocity,
            "intrinsic_velocity": self.intrinsic_velocity,
            "superficial_velocity_vector": self.superficial_velocity_vector,
            "connected_porosity": self.connected_porosity,
            **(self.tensor or {"permeability_tensor": None}),
            "permeability_marched": self.permeability_marched,
            "extrapolation": self.extrapolation,
            "steady_solver": self.steady,
            "stability": self.stability,
            "unsteady": self.unsteady,
            "mode": self.mode,
            "step_scheme": self.step_scheme,
            "transport_velocity": self.transport_velocity,
            "warnings": self.warnings,
            "steps": self.steps,
            "simulated_time": self.simulated_time,
            "wall_seconds": self.wall_seconds,
            "converged": self.converged,
            "n_fluid": self.n_fluid,
            "n_solid": self.n_solid,
            "n_solid_culled": self.n_solid_culled,
            "wall_model": self.wall_model,
            "kernel": cfg["kernel"]["type"],
            "boundary": cfg["boundary"]["type"],
            "integrator": cfg["integrator"]["type"],
            "eos": cfg["eos"]["type"],
            "defaults": self.defaults,
            "resources": self.resources,
            "dt": self.dt,
            "dt_limited_by": self.dt_limited_by,
            "sound_speed": self.sound_speed,
            "h": self.h,
            "dx": self.dx,
            "timings": self.timings,
            "plan": self.plan,
            "config": cfg,
        }


def build_result(engine, plan, loop, fluid, geometry, config, n_solid_total, wall_seconds,
                 timings) -> Result:
    """The Result of a finished march: k from Darcy's law for force-driven flow (Bear 1972),
    from the transient extrapolation where the run stopped on it."""
    S = engine.S
    U = engine.superficial_velocity()
    mu, rho0, F = fluid.dynamic_viscosity, fluid.density, fluid.force_magnitude
    k = mu / (rho0 * F) * U
    k_marched, extra = None, None
    last = loop.history[-1] if loop.history else {}
    run = config["run"]
    if (run["extrapolate"] and loop.converged and last.get("U_inf_change") is not None
            and run["stop"] == "steady"):
        k_marched = k
        U = last["U_inf"]
        k = mu / (rho0 * F) * U
        extra = {"method": "Aitken delta^2 on U(t) samples one window apart, "
                           "U = U_inf + A exp(-t/tau)",
                 "U_inf": U, "tau": last["tau"], "window": plan.window,
                 "error_estimate": last["U_inf_change"],
                 "error_estimate_definition": "max over the last two windows of "
                                              "|U_inf(t) - U_inf(t - n window)| / |U_inf|"}
    vol_fluid = float(np.sum(engine.mass / S.rho))
    u_vec = engine.superficial_velocity_vector()
    from porosph.plan import measured_reynolds
    re, redef = measured_reynolds(geometry, S.v @ engine.force_direction, U, fluid.nu)
    fixed = plan.mode in ("creeping", "eulerian")
    return Result(
        permeability=k, porosity=geometry.porosity, reynolds=re, reynolds_definition=redef,
        reynolds_length=float(geometry.flow_scales().length),
        steps=loop.step, simulated_time=loop.t, wall_seconds=wall_seconds,
        converged=loop.converged, n_fluid=engine.n_fluid, n_solid=engine.n_solid,
        n_solid_culled=n_solid_total - engine.n_solid, superficial_velocity=U,
        intrinsic_velocity=U * engine.cell_volume / vol_fluid, dt=plan.dt,
        dt_limited_by=plan.dt_limited_by, sound_speed=plan.sound_speed, h=plan.h, dx=plan.dx,
        timings=timings, history=loop.history, config=config,
        x_fluid=S.x.copy(), v_fluid=S.v.copy(), rho_fluid=S.rho.copy(), p_fluid=S.p.copy(),
        x_solid=engine.P.xs.copy(), solid_pressure=engine.P.ps,
        permeability_marched=k_marched, extrapolation=extra, mode=plan.mode,
        wall_model=engine.wall_model, plan=plan.describe(),
        superficial_velocity_vector=[float(u) for u in u_vec],
        connected_porosity=getattr(geometry, "connected_porosity", None),
        tensor=_one_column(u_vec, engine.dim, fluid),
        step_scheme=(("split" if plan.split_step else "one_pass") if fixed else
                     config["integrator"]["type"] + (" (split)" if plan.split_step else "")),
        transport_velocity=({"background_pressure": float(engine.P.pb)}
                            if engine.transport else None))


def time_averaged(res: Result, unsteady: dict, engine, fluid) -> None:
    """An unsteady run (porosph.analysis.regimes.unsteady_summary of its history) reports
    the time averages of its last half: k = mu <U> / (rho0 |f|), the superficial and
    intrinsic velocities, the Reynolds number and the tensor column from the mean superficial
    velocity; the final state's values are kept under ``unsteady`` as ``*_last``."""
    U = float(unsteady["mean_velocity"])
    scale = U / res.superficial_velocity if res.superficial_velocity else 1.0
    res.unsteady = {**unsteady, "permeability_last": res.permeability,
                    "superficial_velocity_last": res.superficial_velocity,
                    "reynolds_last": res.reynolds,
                    "permeability_definition": "k = mu <U> / (rho0 |f|), <U> the mean "
                                               "superficial velocity over the last half"}
    res.permeability = fluid.dynamic_viscosity / (fluid.density * fluid.force_magnitude) * U
    res.superficial_velocity = U
    res.intrinsic_velocity *= scale
    res.reynolds *= abs(scale)
    vec = unsteady.get("mean_velocity_vector")
    if vec is not None:
        res.superficial_velocity_vector = [float(u) for u in vec]
        res.tensor = _one_column(np.asarray(vec, float), engine.dim, fluid)


def _one_column(u_vec, dim, fluid):
    """A single solve along a coordinate axis gives that column of the tensor."""
    f = np.asarray(fluid.body_force, float)
    axis = np.flatnonzero(f)
    if axis.size != 1:
        return None
    col = fluid.dynamic_viscosity * u_vec / (fluid.density * fluid.force_magnitude)
    return tensor_summary({int(axis[0]): col}, dim, {})


def under_resolved(reynolds: float, plan, which: str) -> str:
    """The warning for a Reynolds number above plan.resolved_reynolds
    (porosph.plan.resolved_reynolds_limit), with the spacing that would resolve it."""
    dx = plan.spacing_for(reynolds)
    return (f"{which} Reynolds number {reynolds:.3g} above {plan.resolved_reynolds:.3g}, the "
            f"largest whose wall layer (thickness l Re^-1/2) spans one kernel support "
            f"(rc = {plan.support:.3g} m): the drag, hence k_app, is under-resolved; a "
            f"particle spacing of at most {dx:.3g} m ({plan.dx / dx:.2g} times finer than "
            f"{plan.dx:.3g} m) resolves it")


def flow_warnings(res: Result, plan, engine, fluid, run: dict) -> list:
    """What the reader of a result must know: the flow left the creeping regime, the
    eulerian mode's advection may oscillate, the run stopped before steady state."""
    out = []
    lim = run["creeping_reynolds"]
    if res.reynolds > lim:
        what = ("the creeping mode neglects inertia: run with run.mode: eulerian or dynamic"
                if plan.mode == "creeping"
                else "the permeability is no longer the intrinsic (Darcy) one")
        out.append(f"measured {res.reynolds_definition.split('=')[0].strip()} = "
                   f"{res.reynolds:.3g} above run.creeping_reynolds = {lim}: the flow left "
                   f"the creeping regime; {what}. Lower the force or set fluid.reynolds.")
    if res.reynolds > plan.resolved_reynolds:
        out.append(under_resolved(res.reynolds, plan, "measured"))
    if plan.mode == "eulerian":
        S = engine.S
        vmax = float(np.sqrt((S.v**2).sum(axis=1)).max()) if engine.n_fluid else 0.0
        pe = vmax * plan.h / fluid.nu
        if pe > run["eulerian_cell_reynolds"]:
            out.append(
                f"measured cell Reynolds number u_max h / nu = {pe:.3g} above "
                f"run.eulerian_cell_reynolds = {run['eulerian_cell_reynolds']}: central "
                "SPH advection on fixed particles may oscillate; refine or run with "
                "run.mode: dynamic."
                + (" The steady state's stability was not tested (run.stability_periods): "
                   "above that cell Reynolds number the test finds the discretisation's "
                   "instability rather than the flow's." if res.stability
                   and res.stability.get("tested") is False else ""))
    if res.unsteady is not None:
        u = res.unsteady
        unstable = (" past its unstable steady state (growth rate sigma l/U = "
                    f"{res.stability['growth_rate_advective']:+.3g})"
                    if res.stability and res.stability.get("growth_rate_advective") is not None
                    else "")
        out.append(
            f"the flow is unsteady ({u['kind']}){unstable}: its superficial velocity "
            f"fluctuates by {u['fluctuation']:.3g} of its mean, dominant frequency "
            f"{u['frequency']:.4g} Hz (Strouhal number {u['strouhal']:.3g}); the permeability "
            f"is the apparent one of the mean over the last {u['averaged_over_s']:.4g} s")
    elif res.stability and res.stability.get("stable") is False \
            and not res.stability.get("settled"):
        st = res.stability
        what = (f"the march into the flow it leads to failed ({st['march_failed']}); the "
                "permeability is the unstable steady state's" if st.get("march_failed") else
                f"the march past it neither settled nor became periodic or chaotic within "
                f"run.unsteady_periods = {st.get('unsteady_periods')} advective times; the "
                "permeability is its final state's: raise run.unsteady_periods")
        out.append(f"the steady state is unstable (its stability test's growth rate sigma l/U "
                   f"= {st['growth_rate_advective']}): {what}")
    elif not res.converged and res.steady is not None:
        out.append(
            f"the steady solver stopped at run.steady_max_iterations = "
            f"{run['steady_max_iterations']} before its criterion was met (error estimate "
            f"{res.steady['error_estimate']} against run.tolerance {run['tolerance']}): the "
            "permeability is not the steady one; raise run.steady_max_iterations")
    elif not res.converged:
        last = res.history[-1].get("relative_change") if res.history else None
        out.append(
            f"stopped at step {res.steps} (run.max_steps {run['max_steps']}, run.max_time "
            f"{run['max_time']}) before the steady-state criterion was met (last "
            f"change/window {last if last is None else f'{last:.2e}'} against "
            f"run.tolerance {run['tolerance']}): the permeability is not the steady one; "
            f"raise run.max_steps or resume from the checkpoint")
    return out


def tensor_summary(columns: dict, dim: int, per_direction: dict) -> dict:
    """The tensor (dim x dim, None where the column is not solved), its symmetry error and
    principal values and directions where every column is solved."""
    K = [[None] * dim for _ in range(dim)]
    for j, col in columns.items():
        for i in range(dim):
            K[i][j] = float(col[i])
    out = {"permeability_tensor": K, "tensor_symmetry_error": None,
           "principal_permeabilities": None, "principal_directions": None,
           "directions": per_direction,
           "tensor_definition": "K_ij = mu U_i / (rho0 |f|) with f = |f| e_j; rows and "
                                "columns physical x, y, z"}
    if len(columns) == dim:
        A = np.array(K, float)
        out["tensor_symmetry_error"] = float(np.linalg.norm(A - A.T) / np.linalg.norm(A))
        w, v = np.linalg.eigh(0.5 * (A + A.T))
        order = np.argsort(w)[::-1]
        out["principal_permeabilities"] = [float(x) for x in w[order]]
        out["principal_directions"] = [[float(x) for x in v[:, k]] for k in order]
    return out
