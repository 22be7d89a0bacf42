"""Simulation: the facade that composes a case and runs it.

    config ─> Scene + Fluid + components ─> layout ─> prepared engine ─> RunPlan ─> march ─> Result

Each step is a module of its own (porosph.plan, porosph.engine.prepare, porosph.solvers,
porosph.result; docs/architecture.md); this class only wires them together, writes the
outputs and keeps the run's objects for the caller (``sim.plan``, ``sim.engine``).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


from porosph.config import config_of_objects, load_config, resolve_component
from porosph.engine.prepare import prepare
from porosph.fluid import Fluid
from porosph.io.checkpoint import load_checkpoint, save_checkpoint
from porosph import resources
from porosph.plan import (FIXED_MODES, choose_components, layout, make_plan,
                          resolve_body_force, scale_permeability)
from porosph.schema import ConfigError
from porosph.plugins import get_manager
from porosph.result import Result, build_result, flow_warnings, time_averaged
from porosph.scene import Scene
from porosph.solvers import callbacks as cb
from porosph.solvers.callbacks import SimulationUnstable
from porosph.solvers.march import Loop, march

# the stability test's marches' checkpoint in the output folder (_test_stability)
STABILITY_CHECKPOINT = "stability_checkpoint.npz"

__all__ = ["FIXED_MODES", "Result", "Simulation", "SimulationUnstable"]


def _as_component(spec):
    if spec is None or isinstance(spec, (str, dict)):
        return spec
    name = getattr(spec, "name", None)
    if name is None:
        raise TypeError(f"component {spec!r}: give a registered name, a mapping or a spec")
    return name


def _peak_rss() -> int:
    """Peak resident set of this process so far, bytes (Linux: ru_maxrss in KiB)."""
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(r if sys.platform == "darwin" else r * 1024)


class _Unbuilt:
    """Stands for the particles of a dry run (porosph run --dry-run): their count only."""

    def __init__(self, n_solid_total):
        self.n_solid_total = n_solid_total


class Simulation:
    """A run of one case.

    Build it from a config (``Simulation.from_config(path_or_dict)``) or from objects::

        sim = Simulation(Scene(Plates(2, gap=1e-3), 40), Fluid(1000, 1e-3, (2e-4, 0)),
                         kernel="wendland_c2", boundary={"type": "morris", "cap": 6})

    ``sim.layout`` (spacing, support, mode) is known at once; ``sim.prepare()`` gives the
    prepared engine with its run plan (``sim.plan``); ``sim.run()`` marches it to the stop.
    """

    def __init__(self, scene: Scene, fluid: Fluid, kernel=None, boundary=None, eos=None,
                 integrator=None, scheme: str = "morris1997", run: dict | None = None,
                 time_step: dict | None = None, viscous_eta: float | None = None,
                 output: dict | None = None, _config: dict | None = None,
                 _dry_run: bool = False, _engine_from: "Simulation | None" = None):
        self.pm = get_manager()
        if _config is None:
            _config = config_of_objects(
                scene, fluid, scheme=scheme, run=run, time_step=time_step, output=output,
                viscous_eta=viscous_eta, **{k: _as_component(v) for k, v in (
                    ("kernel", kernel), ("boundary", boundary), ("eos", eos),
                    ("integrator", integrator))})
        self.scene = scene
        self.fluid = resolve_body_force(_config, scene.geometry, fluid)
        self.estimate = None
        built = {}

        def particles_for(cand, kernel, boundary, support):
            # the resources first: a case that cannot fit is refused before it allocates
            est = self._estimate(cand, kernel, boundary, support)
            if est is not None:
                self.estimate = est
                resources.require(est, cand)
            if _dry_run:
                return _Unbuilt(est.sites - est.n_fluid if est is not None else 1)
            if support not in built:
                built[support] = scene.particles(support, cull=_config["cull_solids"])
            return built[support]

        # components left to `auto`: the measured choice for the mode that runs
        cfg, self.particles, self.layout, self.defaults = choose_components(
            _config, scene, self.fluid, self.pm, particles_for, resolve_component)
        if self.estimate is not None and self.estimate.mode != self.layout.mode:
            self.estimate = self._estimate(cfg, None, None, self.layout.support, self.layout)
        self.config = cfg
        pm = self.pm
        self.kernel = pm.lookup("kernel", cfg["kernel"]["type"])
        self.eos = pm.lookup("eos", cfg["eos"]["type"])
        self.boundary = pm.lookup("boundary", cfg["boundary"]["type"])
        self.integrator = pm.lookup("integrator", cfg["integrator"]["type"])
        self.engine = self.plan = self.state = None
        self._engine_from = _engine_from

    def redirected(self, config) -> "Simulation":
        """The same case driven along another axis (``config`` differs from this one's only
        in fluid.body_force): it shares this case's scene, particles and prepared static
        data, and the steady solver's preconditioner, instead of building them again. What
        it cannot share (another layout, other particles) it builds. Raises the geometry's
        NotPercolating where the pore space does not percolate along the new force."""
        cfg = load_config(config)
        fluid = Fluid.from_config(cfg["fluid"])
        check = getattr(self.scene.geometry, "check_flow_axis", None)
        if check is not None:
            check(int(np.argmax(np.abs(np.asarray(cfg["fluid"]["body_force"], float)))))
        return Simulation(self.scene, fluid, _config=cfg, _engine_from=self)

    def _shares_engine_with(self, other) -> bool:
        if other is None or other.engine is None or other.particles is not self.particles:
            return False
        a, b = other.layout, self.layout
        if (a.mode, a.dx, a.h, a.support) != (b.mode, b.dx, b.h, b.support):
            return False

        def strip(cfg):
            c = {k: v for k, v in cfg.items() if k not in ("fluid", "run")}
            c["fluid"] = {k: v for k, v in cfg["fluid"].items() if k != "body_force"}
            c["run"] = {k: cfg["run"][k] for k in ("precision", "mode")}
            return c
        return strip(self.config) == strip(other.config) and \
            self.fluid.force_magnitude == other.fluid.force_magnitude

    @classmethod
    def from_config(cls, source, overrides: dict | None = None, dry_run: bool = False):
        """The case of a config file or dict. ``dry_run``: choose the components and the mode
        and estimate the resources (``sim.estimate``) without building particles; such a
        Simulation cannot run."""
        cfg = load_config(source, overrides)
        return cls(Scene.from_config(cfg), Fluid.from_config(cfg["fluid"]), _config=cfg,
                   _dry_run=dry_run)

    def _estimate(self, cfg, kernel, boundary, support, lay=None):
        """porosph.resources.estimate of a candidate, from its a-priori layout (None where
        that layout is refused: the real one then says why)."""
        scene = self.scene
        if lay is None:
            try:
                dom = scene.domain(support)
                open_box = scene.geometry.porosity >= 1 and bool(np.all(dom.periodic))
                lay = layout(cfg, scene, self.fluid, kernel, boundary, 0 if open_box else 1)
            except (ConfigError, NotImplementedError):
                return None
        return resources.estimate(cfg, scene, lay, self.fluid, support)

    @property
    def mode(self) -> str:
        return self.layout.mode

    # ---------------------------------------------------------------------------------
    def prepare(self):
        """The prepared engine of this case (porosph.engine.prepare) with its run plan: the
        public seam for solvers, tests and benchmarks. Built once per Simulation."""
        if isinstance(self.particles, _Unbuilt):
            raise RuntimeError("a dry-run Simulation (from_config(..., dry_run=True)) has no "
                               "particles and cannot run")
        if self.engine is None:
            cfg = self.config
            if self._shares_engine_with(self._engine_from):
                from porosph.engine.prepare import redirect
                eng = redirect(self._engine_from.engine, self.particles, self.fluid)
            else:
                eng = prepare(self.scene, self.particles, self.kernel, self.eos,
                              self.boundary, self.integrator, cfg, self.fluid, self.layout)
            self._engine_from = None
            self.plan = make_plan(self.layout, cfg, self.scene, self.fluid, eng.n_fluid, eng.L,
                                  eng.damping_rate, self.integrator,
                                  steady_fits=resources.steady_fits)
            eng.set_plan(self.plan, self.eos, cfg["eos"], self.fluid.density)
            self.engine = eng
        return self.engine

    def run(self, out_dir=None, resume: bool = False, progress: bool | None = None,
            quiet: bool = False, start_from=None, lock_wait: float = 0.0) -> Result:
        """Run to the configured stop (steady state, end time or step count).

        ``start_from``: a Result (or a run directory; default run.start_from) of the same
        geometry, usually at a coarser resolution, to start from instead of rest.
        ``out_dir`` is held (porosph.io.folder_lock) while the run writes there: a second run
        on the same folder waits ``lock_wait`` seconds for it, then is refused; every file is
        written atomically, and the temporaries of a killed run are removed. BLAS (numpy's
        and scipy's) runs on one thread while the run lasts, beside numba's run.threads; the
        caller's setting comes back after."""
        import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS: loaded now, the limit holds it)
        from threadpoolctl import threadpool_limits
        # BLAS on one thread while the run lasts: an OpenBLAS call leaves its threads
        # spinning beside numba's on the same cores (on SC at 24^3 the steady solve took
        # 2.82 s against 1.84 s with one BLAS thread; docs/benchmarks/blas_threads.md)
        with threadpool_limits(limits=1, user_api="blas"):
            if out_dir is None:
                return self._run(None, resume, progress, quiet, start_from)
            from porosph.io import OutputError, folder_lock, remove_stale_temporaries
            out = Path(out_dir)
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise OutputError(f"cannot create the output folder {out}: "
                                  f"{e.strerror or e}") from None
            with folder_lock(out, "run", lock_wait):
                remove_stale_temporaries(out)
                return self._run(out, resume, progress, quiet, start_from)

    def _run(self, out, resume, progress, quiet, start_from) -> Result:
        import numba
        cfg, rcfg = self.config, self.config["run"]
        if rcfg["threads"]:
            numba.set_num_threads(min(rcfg["threads"], numba.config.NUMBA_NUM_THREADS))
        log = (lambda *a: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
        wall0 = time.perf_counter()
        if self.state is not None:           # run before: start again from a fresh engine
            self.engine = self.plan = self.state = None
        eng = self.prepare()
        plan = self.plan
        if plan.reynolds_estimate > plan.resolved_reynolds:
            from porosph.result import under_resolved
            log(f"porosph: warning: {under_resolved(plan.reynolds_estimate, plan, 'a-priori')}")
        loop = Loop(eng, plan)
        ckpt = out / "checkpoint.npz" if out is not None else None
        if resume and ckpt is not None and ckpt.exists():
            loop.t, loop.step, loop.history = load_checkpoint(ckpt, eng.S, cfg)
            log(f"porosph: resumed from {ckpt} at step {loop.step}, t = {loop.t:.6g} s")
        start_from = start_from if start_from is not None else rcfg["start_from"]
        if start_from is not None and loop.step == 0:
            from porosph.solvers.start import start_from as interpolate
            interpolate(eng, plan, self.fluid, cfg["geometry"], start_from)
            log("porosph: started from " + (f"a run at dx = {start_from.dx:g} m"
                                           if isinstance(start_from, Result) else str(start_from)))
        tc = time.perf_counter()
        eng.module.build_cells(eng.S, eng.P)
        advance = eng.chunk_function() if plan.solver == "march" else None
        if loop.step == 0:
            eng.interact()
        compile_s = time.perf_counter() - tc
        log(self._header(numba.get_num_threads()))
        for line in self.default_lines():
            log(line)
        if plan.solver_reason.startswith("auto"):
            log(f"porosph: solver {plan.solver}: {plan.solver_reason}")
        if self.estimate is not None:
            for line in self.estimate.lines():
                log(line)
        self.pm.hook.porosph_run_start(simulation=self)
        loop.chunk_index = loop.step // plan.chunk_steps
        calls, snaps = self._callbacks(out, log, progress is not False and not quiet)
        loop.pending_steps = snaps.schedule.steps
        stop = rcfg["stop"]
        steady = stability = None
        if plan.solver == "steady":
            steady = self._solve_steady(loop, log)
            if rcfg["stability_periods"] > 0 and plan.mode == "eulerian":
                stability = self._test_stability(loop, log, progress is not False and not quiet,
                                                 out, resume)
        else:
            march(loop, advance, calls, rcfg["max_steps"],
                  end_time=rcfg["end_time"] if stop == "end_time" else float("inf"),
                  max_time=rcfg["max_time"])
        if stop == "steps":
            loop.converged = loop.step >= rcfg["max_steps"]
        timings = {**eng.timings, "compile_or_cache_load_s": compile_s,
                   "stepping_s": loop.stepping_s, "threads": numba.get_num_threads(),
                   "particle_steps_per_s": loop.step * eng.n_fluid / max(loop.stepping_s, 1e-12)
                   if loop.step else 0.0, "peak_rss_bytes": _peak_rss()}
        res = build_result(eng, plan, loop, self.fluid, self.scene.geometry, cfg,
                           self.particles.n_solid_total, time.perf_counter() - wall0, timings)
        res.snapshots = snaps.taken
        res.defaults = self.defaults
        res.resources = self.estimate.describe() if self.estimate is not None else None
        if steady is not None:
            res.steady = steady.describe()
        unsteady = (stability or {}).pop("unsteady", None)
        if stability is not None:
            res.stability = stability
        elif not loop.converged and plan.solver == "march" and stop == "steady":
            # a march that ended without its steady state: unsteady if its history says so
            # (Stokes flow has one steady solution: a creeping run is only still settling)
            from porosph.analysis.regimes import unsteady_summary
            unsteady = None if plan.mode == "creeping" else unsteady_summary(
                loop.history, self.scene.geometry.flow_scales().length,
                np.asarray(eng.force_direction, float)[:eng.dim])
        if unsteady is not None:
            time_averaged(res, unsteady, eng, self.fluid)
        res.warnings.extend(flow_warnings(res, plan, eng, self.fluid, rcfg))
        for w in res.warnings:
            log(f"porosph: warning: {w}")
        self.pm.hook.porosph_run_end(simulation=self, result=res)
        if out is not None:
            self.write_outputs(res, out)
            # the checkpoints go once the outputs are written (a kill before keeps them)
            ckpt.unlink(missing_ok=True)
            (out / STABILITY_CHECKPOINT).unlink(missing_ok=True)
        self.state = eng.S
        return res

    def _solve_steady(self, loop, log):
        """run.solver: steady (porosph.solvers.steady) in place of the march: the solution is
        left in the engine's state, its k checks become the history."""
        from porosph.solvers.steady import SteadySolver
        rcfg, eng = self.config["run"], self.engine
        t0 = time.perf_counter()
        rep = SteadySolver(eng, self.plan, self.fluid, self.scene.geometry,
                           scale_permeability(self.scene.geometry),
                           tolerance=rcfg["tolerance"],
                           max_iterations=rcfg["steady_max_iterations"],
                           check_every=rcfg["steady_check_every"],
                           restart=rcfg["steady_restart"], log=log).solve()
        mu, rho0, F = self.fluid.dynamic_viscosity, self.fluid.density, self.fluid.force_magnitude
        loop.history = [{"step": h["iteration"], "time": 0.0, "U": h["k"] * rho0 * F / mu,
                         "relative_change": h["relative_change"]} for h in rep.history]
        loop.converged = rep.converged
        loop.stepping_s = time.perf_counter() - t0
        if not rep.converged:
            log(f"porosph: warning: the steady solver stopped at run.steady_max_iterations = "
                f"{rcfg['steady_max_iterations']} before its criterion (error estimate "
                f"{rep.error_estimate} against run.tolerance {rcfg['tolerance']})")
        return rep

    def _test_stability(self, loop, log, progress, out=None, resume=False):
        """run.stability_periods (porosph.solvers.stability): march the perturbed steady state;
        a stable one is restored exactly and ``loop`` left as the steady solver left it; an
        unstable one is marched on for run.unsteady_periods advective times and ``loop``
        becomes that march. Returns the test's record (with the unsteady flow's averages under
        "unsteady" where the flow did not settle). With an output folder the march writes
        ``stability_checkpoint.npz`` every run.checkpoint_seconds; ``resume`` continues it
        from there (the steady state it tests is the checkpoint's); _run removes it with the
        march's checkpoint once the outputs are written."""
        from porosph.io.checkpoint import load_stability_checkpoint, save_stability_checkpoint
        from porosph.analysis.regimes import unsteady_summary
        from porosph.solvers import stability as stab
        rcfg, eng, plan = self.config["run"], self.engine, self.plan
        t0 = time.perf_counter()
        U = eng.superficial_velocity()
        length = float(self.scene.geometry.flow_scales().length)
        t_adv = length / abs(U)
        axis = int(np.argmax(np.abs(eng.force_direction)))
        vs, rs = eng.S.v.copy(), eng.S.rho.copy()
        cell_re = float(np.sqrt((vs ** 2).sum(axis=1)).max()) * plan.h / self.fluid.nu
        k_steady = self.fluid.dynamic_viscosity / (self.fluid.density
                                                   * self.fluid.force_magnitude) * U
        from porosph.plan import measured_reynolds
        re_steady = float(measured_reynolds(self.scene.geometry, vs @ eng.force_direction, U,
                                            self.fluid.nu)[0])
        limit = rcfg["eulerian_cell_reynolds"]
        if cell_re > limit:
            log(f"porosph: stability test skipped: the steady state's cell Reynolds number "
                f"{cell_re:.3g} is above run.eulerian_cell_reynolds = {limit:g}")
            return {"tested": False, "stable": None, "growth_rate": None,
                    "growth_rate_advective": None, "steady_permeability": k_steady,
                    "steady_reynolds": re_steady, "steady_cell_reynolds": cell_re,
                    "reason": f"the steady state's cell Reynolds number u_max h / nu = "
                              f"{cell_re:.3g} is above run.eulerian_cell_reynolds = {limit:g}: "
                              "outside the eulerian mode's validated range, the test finds "
                              "the discretisation's instability rather than the flow's (the "
                              "square cylinder array at 50 across turns unstable at Re 50, "
                              "where at 100 and 150 across it is stable, docs/validation/"
                              "regimes_onset.md); refine the resolution"}
        ck = out / STABILITY_CHECKPOINT if out is not None else None
        saved = load_stability_checkpoint(ck, eng.S, self.config) \
            if resume and ck is not None and ck.exists() else None
        sub = Loop(eng, plan)
        phase = {"phase": "test", "t_test": -1.0}
        if saved is None:
            eng.S.v[:] = stab.perturb(eng, vs, axis)
            eng.interact()
        else:
            # the march's state and rates, and the steady state it tests, from the checkpoint
            vs, rs = saved["v_steady"], saved["rho_steady"]
            sub.t, sub.step, sub.chunk_index = saved["t"], saved["step"], saved["chunk_index"]
            sub.history = saved["history"]
            phase.update(phase=saved["phase"], t_test=saved["t_test"])
        advance = eng.chunk_function()
        probe = stab.StabilityProbe(vs)
        if saved is None:
            probe.start(eng)
        else:
            rec = saved["probe"]
            probe.t, probe.rate, probe.deviation = rec["t"], rec["rate"], rec["deviation"]
            probe.verdict = rec["verdict"]
            probe.prev = (probe.t[-1], np.asarray(eng.S.v, float).copy())
            log(f"porosph: stability test resumed from {ck} at step {sub.step} "
                f"({phase['phase']} march)")
        check = self._instability_check(out)
        direction = np.asarray(eng.force_direction, float)[:eng.dim]
        calls = [check, probe, stab.VelocityRecord(), cb.Monitors(self.pm.hook, self)]
        if progress:
            calls.append(cb.Progress(rcfg["progress_seconds"], log))
        if ck is not None:
            calls.append(cb.Checkpoint(rcfg["checkpoint_seconds"], lambda lp: (
                save_stability_checkpoint(ck, eng.S, lp, probe, phase["phase"],
                                          phase["t_test"], vs, rs, self.config))))
        log(f"porosph: stability test: the steady state perturbed (eps {stab.EPS:g}) and "
            f"marched for at most {rcfg['stability_periods']:g} advective times "
            f"({rcfg['stability_periods'] * t_adv:.4g} s, dt = {plan.dt:.3g} s)")
        try:
            T = rcfg["stability_periods"] * t_adv
            if phase["phase"] == "test":
                march(sub, advance, calls, rcfg["max_steps"], end_time=T, max_time=T)
        except SimulationUnstable as e:
            err = SimulationUnstable(f"the stability test's march from the perturbed steady "
                                     f"state (k {k_steady:.6g} m^2, Re {re_steady:.3g}, cell "
                                     f"Reynolds number {cell_re:.3g}): {e}")
            err.stability = {"tested": True, "stable": None, "steady_permeability": k_steady,
                             "steady_reynolds": re_steady, "steady_cell_reynolds": cell_re,
                             "growth_rate": None, "growth_rate_advective": None,
                             "test_failed": str(e)}
            raise err from None
        sigma, _ = stab.growth_rate(probe.t, probe.rate)
        # where the test's march ended (resumed past it: the time the checkpoint kept)
        test_t = sub.t if phase["phase"] == "test" else phase["t_test"]
        test_step = sub.step if phase["phase"] == "test" else int(round(test_t / plan.dt))
        # unstable: the deviation grew tenfold, or R grows and the deviation ended above its
        # start (a rate at the floor of the march's own drift fits a slope of either sign)
        stable = probe.verdict != "grew" and not (
            sigma is not None and sigma > 0 and probe.deviation[-1] > probe.deviation[0])
        info = {"method": "the steady state perturbed by dv_t = eps U_peak sin(2 pi x_f / L_f) "
                          "on the transverse components and marched; sigma from a least-"
                          "squares fit of ln rms|dv/dt| (porosph.solvers.stability)",
                "eps": stab.EPS, "advective_time": t_adv, "periods": rcfg["stability_periods"],
                "growth_rate": sigma,
                "growth_rate_advective": None if sigma is None else sigma * t_adv,
                "tested": True, "stable": bool(stable), "stopped": probe.verdict or "periods",
                "steady_permeability": k_steady, "steady_reynolds": re_steady,
                "steady_cell_reynolds": cell_re,
                "steps": test_step, "simulated_time": test_t,
                "deviation_start": probe.deviation[0], "deviation_end": probe.deviation[-1],
                # a stable state whose deviation ended above its start: the march settled
                # near, not on, the solver's state (its own discrete steady state)
                "drifted": bool(stable and probe.deviation[-1] > probe.deviation[0])}
        sd = "n/a" if sigma is None else f"{sigma * t_adv:+.3g}"
        if stable:
            eng.S.v[:] = vs
            eng.S.rho[:] = rs
            eng.interact()
            info["wall_s"] = time.perf_counter() - t0
            log(f"porosph: stability test: stable (sigma l/U = {sd}, {sub.step} steps, "
                f"{info['wall_s']:.3g} s)")
            return info
        log(f"porosph: stability test: unstable (sigma l/U = {sd}): marching on for "
            f"{rcfg['unsteady_periods']:g} advective times")
        sub.done = False
        t_test = test_t
        phase.update(phase="unsteady", t_test=t_test)
        T = t_test + rcfg["unsteady_periods"] * t_adv
        # a new steady state counts only over the second half of the march past: while the
        # antisymmetric mode still grows, U changes at second order only
        settle = stab.After(cb.SteadyState(rcfg["tolerance"]), 0.5 * (t_test + T))
        calls = [check, settle, stab.VelocityRecord(), cb.Monitors(self.pm.hook, self)] \
            + calls[4:]
        info["unsteady_periods"] = rcfg["unsteady_periods"]
        try:
            march(sub, advance, calls, rcfg["max_steps"], end_time=T, max_time=T)
        except SimulationUnstable as e:
            # the steady state stands, restored and flagged: one point of a regime map
            # whose unsteady flow this resolution cannot march does not end the map
            vmax = float(np.sqrt((eng.S.v ** 2).sum(axis=1)).max()) if np.isfinite(
                eng.S.v).all() else float("nan")
            eng.S.v[:] = vs
            eng.S.rho[:] = rs
            eng.interact()
            info["march_failed"] = (
                f"{e} The steady state's cell Reynolds number u_max h / nu was {cell_re:.3g} "
                f"(last state {vmax * plan.h / self.fluid.nu:.3g}); refine the resolution")
            info["settled"] = False
            info["unsteady"] = None
            info["wall_s"] = time.perf_counter() - t0
            log(f"porosph: stability test: the march past the unstable steady state failed: "
                f"{e}")
            return info
        loop.history, loop.step, loop.t = sub.history, sub.step, sub.t
        loop.converged = sub.converged
        loop.stepping_s += sub.stepping_s
        info["settled"] = bool(sub.converged)
        past = [r for r in sub.history if r["time"] >= t_test]
        info["unsteady"] = None if sub.converged else unsteady_summary(past, length, direction)
        info["wall_s"] = time.perf_counter() - t0
        return info

    def _instability_check(self, out):
        """The march's instability check, with the failure file and the boundary's hint."""
        eng = self.engine
        hint = (lambda: self.boundary.instability_hint(eng, self.particles)) \
            if self.boundary.instability_hint else (lambda: "")
        return cb.InstabilityCheck(self.fluid.density,
                                   self.config["run"]["max_density_deviation"],
                                   self._failure_writer(out), hint)

    def _callbacks(self, out, log, progress):
        """The scheduled callbacks of the march, in the order they run."""
        rcfg, eng, plan = self.config["run"], self.engine, self.plan
        snaps = cb.Snapshots(rcfg["snapshots"], plan.dt)
        calls = [] if eng.fixed else [cb.Reorder()]
        calls += [self._instability_check(out), snaps]
        if rcfg["stop"] == "steady":
            if rcfg["extrapolate"]:
                calls.append(cb.Extrapolation(rcfg["tolerance"]))
            calls.append(cb.SteadyState(rcfg["tolerance"]))
        elif rcfg["stop"] == "end_time":
            calls.append(cb.EndTime(rcfg["end_time"]))
        from porosph.solvers.stability import VelocityRecord
        calls.append(VelocityRecord())
        calls.append(cb.Monitors(self.pm.hook, self))
        if progress:
            calls.append(cb.Progress(rcfg["progress_seconds"], log))
        if out is not None:
            calls.append(cb.Checkpoint(rcfg["checkpoint_seconds"], lambda loop: save_checkpoint(
                out / "checkpoint.npz", eng.S, loop.t, loop.step, loop.history, self.config)))
        return calls, snaps

    def default_lines(self) -> list[str]:
        """What `auto` chose, one line per reason (the run header, --dry-run)."""
        by_reason = {}
        for cat, d in self.defaults.items():
            by_reason.setdefault(d["reason"], []).append(f"{cat} {d['type']}")
        return [f"porosph: auto: {' and '.join(v)}: {r}" for r, v in by_reason.items()]

    def _failure_writer(self, out):
        if out is None:
            return None

        def write(mask):
            self._write_vtu(out / "failure.vtu", flag=mask)
            return out / "failure.vtu"
        return write

    def _header(self, threads) -> str:
        cfg, plan, p = self.config, self.plan, self.particles
        return (f"porosph: {self.scene.geometry.name} dim={self.scene.dim} "
                f"fluid={self.engine.n_fluid} solid={self.engine.n_solid} (culled "
                f"{p.n_solid_total - self.engine.n_solid}) kernel={self.kernel.name} "
                f"h/dx={cfg['kernel']['h_over_dx']} boundary={self.boundary.name} "
                f"eos={self.eos.name} dt={plan.dt:.4g}s ({plan.dt_limited_by}) "
                f"c={plan.sound_speed:.4g}m/s mode={plan.mode} solver={plan.solver}"
                f"{' (split step)' if plan.split_step else ''} threads={threads}")

    # ---------------------------------------------------------------------------------
    def write_outputs(self, res: Result, out):
        """final.vtu, final.vti (fixed particles), history.csv, profile.csv (plates) and
        summary.json, each atomically."""
        from porosph.analysis.poiseuille import write_profile
        from porosph.io import atomic_write_text
        out = Path(out)
        if self.config["output"]["vtu"]:
            self._write_vtu(out / "final.vtu")
        if self.config["output"]["vti"] and self.layout.fixed:
            from porosph.io import write_lattice_vti
            lo, _, _, n = self.scene.box(self.layout.support)
            S = self.engine.S
            write_lattice_vti(out / "final.vti", lo, self.layout.dx, n, S.x, S.v, S.p)
            if getattr(self.scene.geometry, "image_resolution", False):
                from porosph.render import speed_slices
                speed_slices(out / "slices.png", lo, self.layout.dx, n, S.x, S.v,
                             f"{self.config['geometry']['path']}: speed, k = "
                             f"{res.permeability:.4g} m^2 ({res.mode}, flow along "
                             f"{'xyz'[int(np.argmax(np.abs(self.fluid.body_force)))]})")
        hist = ["step,time,U,relative_change"] + [
            f"{r['step']},{r['time']:.10g},{r['U']:.10g},{r.get('relative_change')}"
            for r in res.history]
        atomic_write_text(out / "history.csv", "\n".join(hist) + "\n")
        if self.config["output"]["profile"] and hasattr(self.scene.geometry, "profile_axis"):
            write_profile(out / "profile.csv", self.scene.geometry, self.fluid, self.plan.dx,
                          res)
        atomic_write_text(out / "summary.json", json.dumps(res.summary(), indent=2) + "\n")

    def _write_vtu(self, path, flag=None):
        from porosph.io import write_particles_vtu
        S, P = self.engine.S, self.engine.P
        write_particles_vtu(path, S.x, S.v, S.rho, S.p, P.xs, self.fluid.density, P.ps,
                            flag=flag)
