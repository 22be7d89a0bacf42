"""The callbacks of time marching (porosph.solvers.march): stop criteria, the instability
check, snapshots, extrapolation, progress, checkpoints and the plugins' monitors."""
from __future__ import annotations

import math
import sys

import numpy as np

from porosph.solvers.march import Callback, Schedule, value_at


class SimulationUnstable(RuntimeError):
    """The run went unstable; the message says what, where and when, and what to try."""


class Reorder(Callback):
    """Moving particles: sort the fluid by cell every 50 chunks (memory locality)."""
    name = "reorder"
    on_state = True

    def __init__(self, every=50):
        self.schedule = Schedule(chunks=every)

    def __call__(self, loop):
        loop.engine.reorder()


class InstabilityCheck(Callback):
    """Stop with a diagnosis when the state went unstable: non-finite fields, a density
    deviation above run.max_density_deviation, particles through a wall or out of the box.
    About once a wall second, at max_steps and after the last chunk; the offending particles
    go to ``failure.vtu`` when the run has an output folder."""
    name = "instability_check"
    on_state = True

    def __init__(self, rho0, max_deviation, write_failure, hint):
        self.schedule = Schedule(chunks=None, seconds=1.0, final=True)
        self.rho0, self.max_deviation = rho0, max_deviation
        self.write_failure, self.hint = write_failure, hint

    def __call__(self, loop):
        bad = self._find(loop.engine)
        if bad is None:
            return
        mask, what = bad
        S, plan = loop.engine.S, loop.plan
        idx = np.flatnonzero(mask)
        where_file = self.write_failure(mask) if self.write_failure else None
        where = S.x[idx[0]] if np.isfinite(S.x[idx[0]]).all() else "unknown"
        raise SimulationUnstable(
            f"unstable at step {loop.step} (t = {loop.t:.6g} s): {what}; {idx.size} "
            f"particle(s), first at x = {where}. dt = {plan.dt:.4g} s (limited by "
            f"{plan.dt_limited_by}), c = {plan.sound_speed:.4g} m/s. Try a smaller "
            f"time_step.cfl/viscous, a larger fluid.sound_speed, or the wendland_c2 kernel."
            + self.hint()
            + (f" Offending particles: {where_file} (point data 'flag')." if where_file else ""))

    def finish(self, loop):
        if loop.step:
            self(loop)

    def _find(self, eng):
        S = eng.S
        finite = np.isfinite(S.v).all(axis=1) & np.isfinite(S.rho) & np.isfinite(S.x).all(axis=1)
        if not finite.all():
            return ~finite, "non-finite velocity, density or position (NaN/inf)"
        dev = np.abs(S.rho / self.rho0 - 1.0)
        if dev.max() > self.max_deviation:
            return dev > self.max_deviation, (f"density deviation {dev.max():.3g} above "
                                              f"run.max_density_deviation = {self.max_deviation}")
        through = eng.wall_distances(S.x) < -0.5 * eng.dx
        hi = eng.lo + eng.L
        esc = np.zeros(S.x.shape[0], bool)
        for d in range(eng.dim):
            if not eng.periodic[d]:
                esc |= (S.x[:, d] < eng.lo[d]) | (S.x[:, d] > hi[d])
        if esc.any():
            return esc, "particles left the box along a non-periodic axis"
        if through.any():
            return through, "fluid particles went through a wall (more than dx/2 inside the solid)"
        return None


class Snapshots(Callback):
    """Keep copies of the fluid state at requested times (run.snapshots)."""
    name = "snapshots"
    on_state = True

    def __init__(self, times, dt):
        self.requested = {max(1, int(round(t / dt))): t for t in times}
        self.schedule = Schedule(chunks=None, steps=tuple(sorted(self.requested)))
        self.taken = []

    def __call__(self, loop):
        S = loop.engine.S
        self.taken.append({"time": loop.t, "requested_time": self.requested[loop.step],
                           "step": loop.step, "x": S.x.copy(), "v": S.v.copy(),
                           "rho": S.rho.copy()})


class Extrapolation(Callback):
    """Transient extrapolation (Aitken's delta-squared process) of the approach to steady
    state (run.extrapolate). In the creeping regime the flow relaxes as a sum of decaying
    modes; once the slowest dominates, U(t) = U_inf + A exp(-t/tau) and three samples one
    window w apart give r = exp(-w/tau) = (U3 - U2)/(U2 - U1) and
    U_inf = U3 + (U3 - U2) r/(1 - r). The estimate is trusted once the decay time and U_inf
    agree with the estimates one and two windows earlier; the run is done when U_inf changes
    by less than run.tolerance (and after four windows)."""
    name = "extrapolation"

    def __init__(self, tol):
        self.tol = tol

    def __call__(self, loop):
        rec, t, w = loop.record, loop.t, loop.plan.window
        est = extrapolate(loop.history, t, w)
        if est is None:
            return
        rec["U_inf"], rec["tau"] = est
        ch = None
        for back in (1, 2):
            pu = value_at(loop.history[:-1], t - back * w, "U_inf")
            pt = value_at(loop.history[:-1], t - back * w, "tau")
            if pu is None or pt is None or est[0] == 0.0 or abs(pt - est[1]) > 0.05 * est[1]:
                ch = None
                break
            ch = max(ch or 0.0, abs(est[0] - pu) / abs(est[0]))
        rec["U_inf_change"] = ch
        if ch is not None and ch < self.tol and t >= 4 * w and not _ahead(loop):
            loop.converged = True


def extrapolate(history, t, w):
    """(U_inf, tau) from three samples one window apart, or None while the samples are not a
    monotone decay (Extrapolation)."""
    if t < 2 * w:
        return None
    u3 = history[-1]["U"]
    u2 = value_at(history, t - w)
    u1 = value_at(history, t - 2 * w)
    if u1 is None or u2 is None:
        return None
    d1, d2 = u2 - u1, u3 - u2
    if d1 == 0.0:
        return (u3, 0.0) if d2 == 0.0 else None
    r = d2 / d1
    if not 0.0 <= r < 0.95:
        return None
    return u3 + d2 * r / (1.0 - r), (-w / math.log(r) if r > 0 else 0.0)


def steady_over_window(history, t, tol, window):
    """Steady when the change over a window stays below tol at every sample of the last
    window, not at one sample: a single sample can meet it at a turning point of an
    oscillating approach (a pressure wave in a tight medium), where U(t) = U(t - w)."""
    n = 0
    for rec in reversed(history):
        if rec["time"] < t - window * (1 + 1e-9):
            break
        rel = rec.get("relative_change")
        if rel is None or rel >= tol:
            return False
        n += 1
    return n >= 2


def _ahead(loop):
    return any(s > loop.step for s in loop.pending_steps)


class SteadyState(Callback):
    """run.stop: steady. Done when the change of U over a window stays below run.tolerance
    over the whole last window, after at least two windows and every snapshot taken."""
    name = "steady_state"

    def __init__(self, tol):
        self.tol = tol

    def __call__(self, loop):
        w = loop.plan.window
        if steady_over_window(loop.history, loop.t, self.tol, w) and loop.t >= 2 * w \
                and not _ahead(loop):
            loop.converged = True


class EndTime(Callback):
    """run.stop: end_time."""
    name = "end_time"

    def __init__(self, end_time):
        self.end_time = end_time

    def __call__(self, loop):
        if loop.t >= self.end_time * (1 - 1e-12):
            loop.converged = True


class Monitors(Callback):
    """The plugins' ``porosph_chunk_end(simulation, record)`` hooks."""
    name = "monitors"

    def __init__(self, hook, simulation):
        self.hook, self.simulation = hook, simulation

    def __call__(self, loop):
        self.hook.porosph_chunk_end(simulation=self.simulation, record=loop.record)


class Progress(Callback):
    """A progress line every run.progress_seconds of wall time."""
    name = "progress"

    def __init__(self, seconds, log=None):
        self.schedule = Schedule(chunks=None, seconds=seconds)
        self.log = log or (lambda m: print(m, file=sys.stderr, flush=True))

    def __call__(self, loop):
        rel = loop.record.get("relative_change")
        rate = loop.step * loop.engine.n_fluid / max(loop.stepping_s, 1e-12)
        self.log(f"  step {loop.step:>8d}  t = {loop.t:.5g} s  U = {loop.record['U']:.6g} m/s  "
                 f"change/window = {rel if rel is not None else float('nan'):.2e}  "
                 f"{rate / 1e6:.2f} M particle-steps/s")


class Checkpoint(Callback):
    """A checkpoint every run.checkpoint_seconds of wall time (``save(loop)``)."""
    name = "checkpoint"

    def __init__(self, seconds, save):
        self.schedule = Schedule(chunks=None, seconds=seconds)
        self.save = save

    def __call__(self, loop):
        self.save(loop)
