"""The stability test of a steady state (porosph.solvers.stability, run.stability_periods):
the growth rate from a rate history, the unsteady flow's averages and frequency, the onset
from the growth rates in a regime map, and the test on a stable steady state."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from porosph.analysis.regimes import Point, classify, dominant_frequency, unsteady_summary
from porosph.solvers.stability import RATE_FLOOR, growth_rate


@settings(max_examples=30, deadline=None)
@given(st.floats(-40.0, 40.0).filter(lambda s: abs(s) > 0.5), st.floats(1e-8, 1e-2))
def test_growth_rate_of_an_exponential_with_an_acoustic_start_and_a_floor(sigma, a):
    """R = a e^{sigma t} + a fast transient (the perturbation's sound waves) + a floor 1e-6 of
    the start: sigma within 2% from the second half of the records above RATE_FLOOR."""
    t = np.linspace(0.0, 0.5, 801)
    R = a * np.exp(sigma * t) + 100 * a * np.exp(-200 * t) + 1e-6 * a
    s, used = growth_rate(t, R)
    assert s == pytest.approx(sigma, rel=0.02, abs=0.05), (s, sigma)
    assert used.sum() >= 3


def test_growth_rate_needs_three_records():
    assert growth_rate([0.0, 1.0], [1.0, 2.0])[0] is None
    assert growth_rate([0.0, 1.0, 2.0, 3.0], [math.nan] * 4)[0] is None


def _history(f, T=40.0, n=4001, U0=0.2, lift=0.05, axis_ratio=0.01):
    t = np.linspace(0.0, T, n)
    U = U0 * (1 + axis_ratio * np.sin(2 * np.pi * 2 * f * t))      # the drag at 2 f
    V = lift * U0 * np.sin(2 * np.pi * f * t + 0.3)                 # the lift-like part at f
    return [{"time": float(a), "U": float(b), "U_vector": [float(b), float(c)]}
            for a, b, c in zip(t, U, V)]


def test_unsteady_summary_takes_the_shedding_frequency_from_the_transverse_velocity():
    """A shedding-like history: U oscillates at 2 f, the transverse superficial velocity at
    f; the frequency is f, St = f l / <U>, the mean vector has the flow axis's mean in
    place."""
    f, length = 0.7, 1e-3
    u = unsteady_summary(_history(f), length, direction=[1.0, 0.0])
    assert u["frequency"] == pytest.approx(f, abs=0.03)
    assert u["frequency_from"] == "superficial velocity across the force"
    assert u["strouhal"] == pytest.approx(f * length / 0.2, rel=0.05)
    assert u["mean_velocity"] == pytest.approx(0.2, rel=1e-3)
    assert u["kind"] == "periodic" and u["fluctuation"] == pytest.approx(0.01 / math.sqrt(2),
                                                                        rel=0.05)
    assert len(u["mean_velocity_vector"]) == 2
    assert u["mean_velocity_vector"][0] == pytest.approx(u["mean_velocity"], rel=1e-12)
    assert abs(u["mean_velocity_vector"][1]) < 1e-3 * 0.2
    # without a transverse record the frequency is U's own (2 f)
    bare = [{"time": r["time"], "U": r["U"]} for r in _history(f)]
    assert unsteady_summary(bare, length)["frequency"] == pytest.approx(2 * f, abs=0.03)
    # a steady history is not unsteady
    flat = [{"time": float(t), "U": 0.2, "U_vector": [0.2, 0.0]} for t in np.linspace(0, 9, 99)]
    assert unsteady_summary(flat, length) is None


def test_a_saturated_shedding_mode_that_barely_moves_U_is_unsteady():
    """Just past a Hopf onset the transverse velocity oscillates at f with a small saturated
    amplitude while U moves at second order (below UNSTEADY_FLUCTUATION of itself): the
    march is periodic, detected from the transverse part, at f. The same mode still growing
    (amplitude e-folding every 5 periods) is not yet unsteady, nor is the drift of a steady
    march."""
    f, length = 0.7, 1e-3
    u = unsteady_summary(_history(f, lift=0.01, axis_ratio=1e-4), length,
                         direction=[1.0, 0.0])
    assert u is not None and u["kind"] == "periodic"
    assert u["detected_from"] == "superficial velocity across the force"
    assert u["fluctuation"] < 1e-3 and u["transverse_fluctuation"] == pytest.approx(
        0.01 / math.sqrt(2), rel=0.05)
    assert u["frequency"] == pytest.approx(f, abs=0.03)
    assert u["transverse_amplitude_growth"] == pytest.approx(1.0, abs=0.05)
    growing = _history(f, lift=0.01, axis_ratio=1e-4)
    for r in growing:
        r["U_vector"][1] *= 1e-3 * math.exp(f * r["time"] / 5.0)
    assert unsteady_summary(growing, length, direction=[1.0, 0.0]) is None
    drift = [{"time": float(t), "U": 0.2, "U_vector": [0.2, 1e-3 * t]}
             for t in np.linspace(0, 9, 99)]
    assert unsteady_summary(drift, length, direction=[1.0, 0.0]) is None


def test_dominant_frequency_of_a_tone():
    t = np.linspace(0.0, 10.0, 2001)
    f, rms = dominant_frequency(t, 3.0 + 0.5 * np.sin(2 * np.pi * 1.7 * t))
    assert f == pytest.approx(1.7, abs=0.1) and rms == pytest.approx(0.5 / math.sqrt(2), rel=0.05)


def test_the_regime_map_places_the_onset_where_the_growth_rate_crosses_zero():
    """Tested points at Re 30, 45, 60 with sigma l/U -0.6, -0.3, +0.3: onset at Re 52.5; the
    unsteady point carries its own averages (from its summary), which the map keeps. A
    stable point whose rate sat at the floor (sigma +2 l/U at Re 1) does not place it."""
    K, L, RHO, MU = 2e-10, 1e-4, 1000.0, 1e-3

    def pt(re, sigma, converged=True, k=K, stable=None):
        U = re * MU / (RHO * L)
        return Point(re=re, k_app=k, superficial_velocity=U, converged=converged,
                     case=f"re{re:g}", growth_rate=sigma,
                     stable=(None if sigma is None else sigma < 0) if stable is None
                     else stable)
    pts = [pt(0.01, None), pt(0.1, -5.0), pt(1.0, 2.0, stable=True),
           pt(30.0, -0.6, k=0.9 * K), pt(45.0, -0.3, k=0.85 * K)]
    last = pt(60.0, 0.3, converged=False, k=0.8 * K)
    last.unsteady = {"mean_velocity": last.superficial_velocity, "fluctuation": 0.02,
                     "frequency": 3.0, "kind": "periodic", "peak_share": 0.9}
    m = classify(pts + [last], L, RHO, MU)
    un = m["unsteady"]
    assert un["onset_re"] == pytest.approx(52.5) and un["onset_between"] == [45.0, 60.0]
    assert m["points"][-1]["regime"] == "unsteady"
    assert m["points"][-1]["k_app_over_k"] == pytest.approx(0.8)
    assert un["strouhal"] == [pytest.approx(3.0 * L / last.superficial_velocity)]
    assert m["transitions"][-1]["to"] == "unsteady"
    assert m["transitions"][-1]["re"] == pytest.approx(52.5)
    assert m["points"][3]["growth_rate_advective"] == -0.6
    assert [p["regime"] for p in m["points"]][:3] == ["creeping"] * 3
    # a steady state found unstable whose flow the run could not march: "unstable", left
    # out of the fits
    failed = pt(50.0, 0.1, k=0.5 * K, stable=False)
    m2 = classify(pts + [failed], L, RHO, MU)
    assert m2["points"][-1]["regime"] == "unstable"
    assert m2["unsteady"]["onset_between"] == [45.0, 50.0]


def test_a_stable_steady_state_stands_after_its_test():
    """Square array at 16 across, Re 3 (eulerian, steady solver): the perturbed state decays
    (sigma < 0), the steady state is restored exactly, so k equals the run without the test
    to the last bit; summary.json records the test."""
    import porosph as pph
    cfg = {"dimension": 2,
           "geometry": {"type": "cylinders", "arrangement": "square", "cell_size": 1e-3,
                        "solid_fraction": 0.2},
           "resolution": 16, "fluid": {"body_force": [1.0, 0.0], "reynolds": 3.0},
           "run": {"mode": "eulerian", "solver": "steady", "tolerance": 1e-6}}
    plain = pph.Simulation.from_config(cfg).run(quiet=True)
    cfg["run"]["stability_periods"] = 30
    tested = pph.Simulation.from_config(cfg).run(quiet=True)
    s = tested.stability
    assert s["stable"] and s["growth_rate_advective"] < 0 and s["stopped"] in ("decayed",
                                                                                "periods")
    assert s["deviation_end"] < s["deviation_start"]
    assert s["simulated_time"] <= 30 * s["advective_time"] + 2 * tested.dt
    assert tested.permeability == plain.permeability and tested.converged
    assert tested.unsteady is None and not s["drifted"]
    import json
    assert json.loads(json.dumps(tested.summary()))["stability"]["stable"] is True
    # the creeping mode's Stokes flow is not tested: its steady state is unique and stable
    cfg["fluid"]["reynolds"] = 0.01
    cfg["run"]["mode"] = "creeping"
    assert pph.Simulation.from_config(cfg).run(quiet=True).stability is None


def test_an_unstable_steady_state_whose_march_fails_is_kept_and_flagged():
    """Square array at 16 across, target Re 40, 5.5 times above the resolution limit (7.2):
    the steady state's cell Reynolds number is above run.eulerian_cell_reynolds (8), outside
    the eulerian mode's validated range, so by default the test is skipped and says why.
    With the limit raised, the test finds the state unstable (sigma > 0) and the march
    into the flow it leads to blows up: the run keeps the steady state, flagged, with the
    march's diagnosis (so one such point does not end a regime map), not NaN."""
    import porosph as pph
    cfg = {"dimension": 2,
           "geometry": {"type": "cylinders", "arrangement": "square", "cell_size": 1e-3,
                        "solid_fraction": 0.2},
           "resolution": 16, "fluid": {"body_force": [1.0, 0.0], "reynolds": 40.0},
           "run": {"mode": "eulerian", "solver": "steady", "tolerance": 1e-6,
                   "stability_periods": 30, "unsteady_periods": 40, "threads": 1}}
    r = pph.Simulation.from_config(cfg).run(quiet=True)
    s = r.stability
    assert s["tested"] is False and s["stable"] is None and s["steady_cell_reynolds"] > 8
    assert "above run.eulerian_cell_reynolds = 8" in s["reason"] and r.steps == 0
    assert any("stability was not tested" in w for w in r.warnings), r.warnings
    cfg["run"]["eulerian_cell_reynolds"] = 100.0
    r2 = pph.Simulation.from_config(cfg).run(quiet=True)
    s2 = r2.stability
    assert s2["tested"] and s2["stable"] is False and s2["growth_rate_advective"] > 0
    assert "density deviation" in s2["march_failed"] or "non-finite" in s2["march_failed"]
    assert "cell Reynolds number u_max h / nu was" in s2["march_failed"]
    # the steady state stands, restored, and the run says what it is
    assert r2.permeability == r.permeability and r2.unsteady is None
    assert any(w.startswith("the steady state is unstable") and "unstable steady state's" in w
               for w in r2.warnings), r2.warnings


def test_the_probe_stops_on_growth_only_while_the_rate_grows():
    """A deviation that grows tenfold while the rate of change decays (a drift towards
    another state) does not stop the test as unstable; one whose rate grows does; a rate
    that decays below the floor stops it as decayed."""
    from types import SimpleNamespace
    from porosph.solvers.stability import StabilityProbe

    def run(v_of_t, n=200, T=1.0):
        vs = np.zeros((4, 2))
        S = SimpleNamespace(v=v_of_t(0.0))
        probe = StabilityProbe(vs)
        probe.start(SimpleNamespace(S=S))
        loop = SimpleNamespace(engine=SimpleNamespace(S=S), t=0.0, done=False)
        for t in np.linspace(T / n, T, n):
            S.v, loop.t = v_of_t(t), t
            probe(loop)
            if loop.done:
                break
        return probe.verdict, loop.t
    one = np.ones((4, 2))
    # drift: the deviation saturates at 20x its start, its rate decays
    assert run(lambda t: one * (1e-3 + 19e-3 * (1 - np.exp(-8 * t)))) == (None, 1.0)
    # growth: e^{5 t}, tenfold at t = 0.46
    verdict, t = run(lambda t: one * 1e-3 * np.exp(5 * t))
    assert verdict == "grew" and 0.45 < t < 0.5
    # decay at -30: the rate falls below 1e-4 of its largest value before t = 0.35
    verdict, t = run(lambda t: one * 1e-3 * np.exp(-30 * t))
    assert verdict == "decayed" and t < 0.35


def test_an_unsteady_runs_time_average_is_counted_once():
    """time_averaged puts the mean U into the Result; the regime map built from that Result's
    summary (as porosph.report does) gives k_app / k of the mean, not of the mean scaled
    again by mean / last."""
    from types import SimpleNamespace
    from porosph.result import Result, time_averaged
    mu, rho, F, k_ref = 1e-3, 1000.0, 2.0, 1e-9
    last_U, mean_U = 2.4e-3, 2.0e-3
    res = Result(permeability=mu / (rho * F) * last_U, porosity=0.8, reynolds=60.0,
                 reynolds_definition="Re", steps=1, simulated_time=1.0, wall_seconds=1.0,
                 converged=False, n_fluid=1, n_solid=0, n_solid_culled=0,
                 superficial_velocity=last_U, intrinsic_velocity=last_U / 0.8, dt=1e-3,
                 dt_limited_by="cfl", sound_speed=1.0, h=1.0, dx=1.0, timings={}, history=[],
                 config={})
    fluid = SimpleNamespace(dynamic_viscosity=mu, density=rho, force_magnitude=F,
                            body_force=[F, 0.0])
    time_averaged(res, {"mean_velocity": mean_U, "fluctuation": 0.01, "frequency": 5.0,
                        "kind": "periodic", "peak_share": 0.9, "strouhal": 0.1,
                        "averaged_over_s": 1.0, "mean_velocity_vector": [mean_U, 0.0]},
                  SimpleNamespace(dim=2), fluid)
    assert res.permeability == pytest.approx(mu / (rho * F) * mean_U, rel=1e-12)
    assert res.reynolds == pytest.approx(60.0 * mean_U / last_U)
    assert res.unsteady["permeability_last"] == pytest.approx(mu / (rho * F) * last_U)
    assert res.tensor["permeability_tensor"][0][0] == pytest.approx(res.permeability)
    L = 1e-4
    pts = [Point(re=r, k_app=k_ref, superficial_velocity=r * mu / (rho * L)) for r in
           (0.01, 0.1)]
    pts.append(Point(re=res.reynolds, k_app=res.permeability,
                     superficial_velocity=res.superficial_velocity, converged=False,
                     unsteady=res.unsteady, case="u"))
    m = classify(pts, L, rho, mu)
    assert m["points"][-1]["k_app_over_k"] == pytest.approx(res.permeability / k_ref,
                                                           rel=1e-9)


class _Interrupt:
    """A run-time plugin that kills the run (as a SIGKILL would) once a march passes a step."""

    def __init__(self, at):
        self.at = at

    from porosph.hookspec import hookimpl

    @hookimpl
    def porosph_chunk_end(self, simulation, record):
        if record["step"] >= self.at:
            raise KeyboardInterrupt


class _Steps:
    """A run-time plugin that records (step, U) at the end of every chunk of a march."""

    def __init__(self):
        self.steps = []

    from porosph.hookspec import hookimpl

    @hookimpl
    def porosph_chunk_end(self, simulation, record):
        self.steps.append((record["step"], record["U"]))


def _interrupted_then_resumed(cfg, at, out):
    """Kill the run once a march passes step ``at``, resume it; (the resumed Result, the
    (step, U) records of the chunks its march went on with)."""
    import porosph as pph
    pm = pph.get_manager()
    stopper, seen = _Interrupt(at), _Steps()
    pm.register(stopper, name="interrupt")
    try:
        with pytest.raises(KeyboardInterrupt):
            pph.Simulation.from_config(cfg).run(out_dir=out, quiet=True)
    finally:
        pm.pm.unregister(stopper)
    assert (out / "stability_checkpoint.npz").exists() and not (out / "summary.json").exists()
    pm.register(seen, name="steps")
    try:
        resumed = pph.Simulation.from_config(cfg).run(out_dir=out, resume=True, quiet=True)
    finally:
        pm.pm.unregister(seen)
    assert not (out / "stability_checkpoint.npz").exists()     # gone with the outputs written
    return resumed, seen.steps


def test_a_killed_stability_test_resumes_where_it_was(tmp_path):
    """The stability test's march checkpoints (stability_checkpoint.npz, every
    run.checkpoint_seconds): killed halfway and resumed, it ends as the uninterrupted test
    does, to the last bit (the same growth rate, steps and restored steady state)."""
    import numpy as np
    import porosph as pph
    cfg = {"dimension": 2,
           "geometry": {"type": "cylinders", "arrangement": "square", "cell_size": 1e-3,
                        "solid_fraction": 0.2},
           "resolution": 16, "fluid": {"body_force": [1.0, 0.0], "reynolds": 3.0},
           "run": {"mode": "eulerian", "solver": "steady", "tolerance": 1e-6,
                   "stability_periods": 30, "checkpoint_seconds": 1e-9, "threads": 1}}
    full = pph.Simulation.from_config(cfg).run(quiet=True)
    s = full.stability
    assert s["stable"] and s["steps"] > 2000
    half = s["steps"] // 2
    resumed, steps = _interrupted_then_resumed(cfg, half, tmp_path / "o")
    assert steps[0][0] > half / 2                # went on from the checkpoint, not from 0
    r = resumed.stability
    for key in ("growth_rate", "steps", "simulated_time", "deviation_start", "deviation_end",
                "stopped"):
        assert r[key] == s[key], key
    assert resumed.permeability == full.permeability
    np.testing.assert_array_equal(resumed.v_fluid, full.v_fluid)


def test_a_killed_march_past_an_unstable_state_resumes_where_it_was(tmp_path):
    """Killed in the march past an unstable steady state (square array at 16 across, Re 40,
    the cell Reynolds number limit raised), the resumed run goes on in that march and fails
    as the uninterrupted one: the same superficial velocity at every chunk both reach."""
    import numpy as np
    import porosph as pph
    cfg = {"dimension": 2,
           "geometry": {"type": "cylinders", "arrangement": "square", "cell_size": 1e-3,
                        "solid_fraction": 0.2},
           "resolution": 16, "fluid": {"body_force": [1.0, 0.0], "reynolds": 40.0},
           "run": {"mode": "eulerian", "solver": "steady", "tolerance": 1e-6,
                   "stability_periods": 30, "unsteady_periods": 40, "threads": 1,
                   "eulerian_cell_reynolds": 100.0, "checkpoint_seconds": 1e-9}}
    pm, seen = pph.get_manager(), _Steps()
    pm.register(seen, name="steps")
    try:
        full = pph.Simulation.from_config(cfg).run(quiet=True).stability
    finally:
        pm.pm.unregister(seen)
    assert full["stable"] is False and "unstable at step" in full["march_failed"]
    failed_at = int(full["march_failed"].split("unstable at step ")[1].split()[0])
    assert failed_at > full["steps"] + 1000
    # in the march past the test, halfway to its first non-finite chunk (the failure is
    # caught up to a wall second later)
    blown = min(k for k, U in seen.steps if k > full["steps"] and not np.isfinite(U))
    at = (full["steps"] + blown) // 2
    resumed, steps = _interrupted_then_resumed(cfg, at, tmp_path / "o")
    assert steps[0][0] > full["steps"]
    r = resumed.stability
    assert r["stable"] is False and r["march_failed"]
    assert r["growth_rate"] == full["growth_rate"] and r["steps"] == full["steps"]
    # the same march: the instability check runs once a wall second, so where the failure
    # is caught varies; the states before it are the same to the last bit
    before = dict(seen.steps)
    common = [(k, U) for k, U in steps if k in before and np.isfinite(U)]
    assert len(common) >= 3
    assert all(U == before[k] for k, U in common)
