"""The steady solver (run.solver: steady) solves the equations the creeping mode marches: its k
equals the marched steady k, it says when it stops short, and it refuses what it cannot solve."""
from __future__ import annotations

import pytest

from porosph.schema import ConfigError


def _plates(n=12, **run):
    return {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3}, "resolution": n,
            "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [2e-4, 0.0]},
            "kernel": "wendland_c2", "boundary": "mirror", "run": run}


def _cylinders(n=16, **run):
    return {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                         "cell_size": 1e-3},
            "resolution": n, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
            "kernel": "wendland_c2", "boundary": "mirror", "run": run}


def _run(cfg):
    import porosph as pph
    return pph.Simulation.from_config(cfg).run(quiet=True)


def test_plates_steady_equals_marched():
    march = _run(_plates(solver="march", tolerance=1e-9))
    steady = _run(_plates(solver="steady", tolerance=1e-9))
    assert march.converged and steady.converged
    assert steady.permeability == pytest.approx(march.permeability, rel=1e-6)
    assert steady.steady["iterations"] < 20          # a channel: a few Krylov steps
    # and both are the plane Poiseuille value to the discretisation error
    assert steady.permeability == pytest.approx((1e-3) ** 2 / 12, rel=0.05)


def test_cylinders_steady_equals_marched():
    """Square array, solid fraction 0.2, 12 across: the march to 1e-8 against the steady
    solver to 1e-8 (measured 2.4e-5 apart at 16 across)."""
    march = _run(_cylinders(12, solver="march", tolerance=1e-8, max_steps=400_000))
    steady = _run(_cylinders(12, solver="steady", tolerance=1e-8, steady_max_iterations=1500))
    assert march.converged and steady.converged
    assert steady.permeability == pytest.approx(march.permeability, rel=1e-4)


def test_steady_record_and_stop_short(tmp_path):
    import json

    import porosph as pph
    sim = pph.Simulation.from_config(_cylinders(solver="steady", tolerance=1e-9,
                                                steady_max_iterations=12))
    res = sim.run(out_dir=tmp_path, quiet=True)
    assert not res.converged
    assert any("steady_max_iterations" in w for w in res.warnings)
    summary = json.loads((tmp_path / "summary.json").read_text())
    rec = summary["steady_solver"]
    assert rec["iterations"] == 12 and rec["converged"] is False
    assert summary["plan"]["solver"] == "steady"
    assert rec["momentum_residual"] > 0 and rec["stored_bytes_per_particle"] > 0


@pytest.mark.parametrize("run,match", [
    ({"solver": "steady", "mode": "dynamic"}, "fixed-particle modes"),
    ({"solver": "steady", "stop": "end_time", "end_time": 1.0}, "run.stop"),
    ({"solver": "steady", "precision": "float32"}, "float64"),
])
def test_steady_refuses(run, match):
    import porosph as pph
    cfg = _cylinders(**run)
    if run.get("mode") == "dynamic":
        cfg["boundary"] = "morris"
    with pytest.raises(ConfigError, match=match):
        pph.Simulation.from_config(cfg).prepare()


def test_auto_takes_the_steady_solver_where_the_march_is_long(tmp_path):
    """auto: the march where it is short (plates 12 across: about 500 steps expected), the
    steady solver where it is long (cylinders 40 across: about 1,500); never for walls the
    steady solver is not validated with, nor with a march's own extrapolation. The estimate
    before the run and the run choose alike, and the reason is recorded."""
    import json

    import porosph as pph
    from porosph.plan import AUTO_STEADY_MIN_STEPS
    short = pph.Simulation.from_config(_plates())
    short.prepare()
    assert short.plan.solver == "march" and short.estimate.solver == "march"
    assert short.estimate.steps < AUTO_STEADY_MIN_STEPS
    assert "expected to take" in short.plan.solver_reason
    long = pph.Simulation.from_config(_cylinders(40))
    assert long.estimate.solver == "steady" and long.estimate.steps <= 300
    res = long.run(out_dir=tmp_path, quiet=True)
    assert long.plan.solver == "steady" and res.converged
    plan = json.loads((tmp_path / "summary.json").read_text())["plan"]
    assert plan["solver"] == "steady" and plan["solver_reason"].startswith("auto: the march")
    for change in ({"boundary": "morris"}, {"run": {"extrapolate": True}}):
        sim = pph.Simulation.from_config({**_cylinders(40), **change}, dry_run=True)
        assert sim.estimate.solver == "march", change


def test_a_diverging_steady_solve_stops_with_a_diagnosis(monkeypatch):
    """A preconditioner that is not a fixed linear map (here one that grows tenfold at every
    call) breaks GMRES down: the true residual at the restart grows past 10x the right-hand
    side's, and the run stops naming the boundary and what to use instead, not after its
    iteration cap with a meaningless k."""
    import porosph as pph
    from porosph.solvers.steady import SteadySolver
    fixed = SteadySolver._preconditioner

    def growing(self, rep):
        precond, stored = fixed(self, rep)
        calls = [0]

        def broken(y):
            calls[0] += 1
            return precond(y) * 10.0 ** calls[0]
        return broken, stored
    monkeypatch.setattr(SteadySolver, "_preconditioner", growing)
    with pytest.raises(pph.SimulationUnstable, match="diverged.*boundary mirror"):
        _run(_cylinders(16, solver="steady", steady_restart=10))


@pytest.mark.slow
def test_walls_other_than_mirror_reach_the_marched_k():
    """Morris walls on cylinders 24 across (solid fraction 0.2): the steady solver reaches the
    march's k; with the per-component pressure levels and a scale-free difference step, the
    solve no longer breaks down on them."""
    steady = _run(dict(_cylinders(24, solver="steady", tolerance=1e-8), boundary="morris"))
    march = _run(dict(_cylinders(24, solver="march", tolerance=1e-8, max_steps=400_000),
                      boundary="morris"))
    assert steady.converged and march.converged
    assert steady.permeability == pytest.approx(march.permeability, rel=1e-4)


def test_iterations_grow_little_with_the_lattice():
    """Cylinders at 16 and 64 across (16x the particles): with the lattice Schur complement
    and AMG the iteration count to the default tolerance grows less than the lattice's edge
    (measured 110 and 320; a method without a multilevel preconditioner grows at least as
    fast as the edge)."""
    its = {}
    for n in (16, 64):
        r = _run(_cylinders(n, solver="steady", tolerance=1e-5))
        assert r.converged
        its[n] = r.steady["iterations"]
    assert its[64] < 4 * its[16], its


def test_lattice_schur_symbol_limits():
    """The pore-scale Schur symbol tends to Cahouet & Chabard's nu / c^2 at long waves, is
    zero for the pressure level (k = 0) and bounded at the Brillouin-zone corners."""
    import numpy as np

    import porosph as pph
    from porosph.solvers.steady import lattice_schur_symbol
    sim = pph.Simulation.from_config(_cylinders(64, solver="steady"))
    eng = sim.prepare()
    sym, n = lattice_schur_symbol(eng)
    nu, c = sim.fluid.nu, sim.plan.sound_speed
    assert sym[0, 0] == 0.0
    assert sym[1, 0] == pytest.approx(nu / c**2, rel=0.02)
    assert sym[0, 1] == pytest.approx(nu / c**2, rel=0.02)
    assert np.all(np.isfinite(sym)) and sym.max() < 1e4 * nu / c**2
    corner = sym[n[0] // 2, n[1] // 2]
    assert corner == pytest.approx(sym.max())        # the near-null corner is the largest


def test_separate_channels_each_keep_their_pressure_level(tmp_path):
    """Two square ducts along x that do not touch: each has its own constant-pressure null
    vector. The steady solver finds two components and reaches the marched k (the Darcy part
    of its preconditioner once amplified those levels by the inverse of its shift, and the
    solve diverged on FiberForm at two voxels per particle)."""
    import numpy as np
    img = np.full((12, 12, 10), 200, np.uint8)          # (z, y, x): solid
    img[2:6, 2:6, :] = 10                                # duct 1, 4 x 4 voxels
    img[8:11, 7:10, :] = 10                              # duct 2, 3 x 3 voxels
    np.save(tmp_path / "ducts.npy", img)

    def case(**run):
        return {"dimension": 3, "geometry": {"type": "ct", "path": str(tmp_path / "ducts.npy"),
                                             "voxel_size": 1e-5, "threshold": 100},
                "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}, "run": run}
    march = _run(case(solver="march", tolerance=1e-9, max_steps=200_000))
    steady = _run(case(solver="steady", tolerance=1e-9))
    assert march.converged and steady.converged
    assert steady.steady["fluid_components"] == 2
    # auto takes the steady solver for an image, however small (its a-priori k does not
    # bound the march's steps)
    import porosph as pph
    wide = np.full((12, 12, 10), 200, np.uint8)
    wide[1:11, 1:11, :] = 10                             # one wide duct: a short march
    np.save(tmp_path / "ducts.npy", wide)
    sim = pph.Simulation.from_config(case())
    sim.prepare()
    assert sim.plan.solver == "steady" and "an image" in sim.plan.solver_reason
    assert steady.permeability == pytest.approx(march.permeability, rel=1e-4)


def test_eulerian_newton_equals_marched():
    """The eulerian mode at Re = 10 (square cylinders, solid fraction 0.2, 24 across): the
    steady solver's Newton iteration reaches the marched steady k within 1e-4, and its first
    step, the Stokes solution, is not the answer (inertia lowers k by about 6%)."""
    def case(**run):
        return {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                             "cell_size": 1e-3},
                "resolution": 24, "fluid": {"body_force": [1.0, 0.0], "reynolds": 10.0},
                "run": {"mode": "eulerian", **run}}
    steady = _run(case(solver="steady", tolerance=1e-7))
    march = _run(case(solver="march", tolerance=1e-7, max_steps=400_000))
    assert steady.converged and march.converged
    assert steady.steady["newton_steps"] >= 3
    assert steady.permeability == pytest.approx(march.permeability, rel=1e-4)
    assert steady.history[-1]["U"] < 0.97 * steady.history[0]["U"]     # step 1: Stokes


def test_advection_operator_is_the_linearised_advection_term():
    """advection_operator (the Oseen preconditioner's velocity block) is the eulerian pass's
    own linearised advection: about a uniform flow V (where the Newton part (dv . grad) v
    vanishes) the Jacobian product of the rate pass minus the one about rest is C dv at
    every particle whose neighbours are all fluid, to the difference's truncation (1e-6);
    with the opposite sign it would be off by 2."""
    import math

    import numpy as np

    import porosph as pph
    from porosph.plan import scale_permeability
    from porosph.solvers.steady import SteadySolver, advection_operator
    cfg = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                        "cell_size": 1e-3},
           "resolution": 24, "fluid": {"body_force": [1.0, 0.0], "reynolds": 10.0},
           "run": {"mode": "eulerian", "solver": "steady"}}
    sim = pph.Simulation.from_config(cfg)
    eng = sim.prepare()
    eng.module.build_cells(eng.S, eng.P)
    s = SteadySolver(eng, sim.plan, sim.fluid, sim.scene.geometry,
                     scale_permeability(sim.scene.geometry))
    s._scales()
    nf, D = eng.n_fluid, eng.dim
    rho = np.full(nf, sim.fluid.density)
    x = eng.S.x[:nf, :D]
    V = np.tile([0.7 * s.Vs, -0.3 * s.Vs], (nf, 1))
    dv = np.stack([np.sin(2 * math.pi * x[:, 1] / 1e-3), np.cos(2 * math.pi * x[:, 0] / 1e-3)],
                  axis=1)
    z = np.concatenate([dv.ravel(), np.zeros(nf)])
    eps = 1e-3 * math.sqrt(nf * (D + 1))

    def product(v):
        a, d = s._rates(v, rho)
        R = s._pack(a, d).copy()
        return s._jacobian(v.copy(), rho.copy(), R, eps)(z)[:nf * D].reshape(nf, D) * s.Fs
    diff = product(V) - product(np.zeros((nf, D)))
    rows, _, _ = eng.fluid_pairs(eng.ST.off)
    inner = np.bincount(rows, minlength=nf) == eng.ST.off.shape[0]
    assert inner.sum() > nf // 3
    C = advection_operator(eng, V)
    mine = C @ (dv * s.Vs)
    err = np.linalg.norm((diff - mine)[inner]) / np.linalg.norm(diff[inner])
    assert err < 1e-6, err


def test_stop_estimate_reads_a_geometric_tail_and_a_zigzag_envelope():
    """The remaining change of k (solvers.steady._tail_estimate): for changes decaying
    geometrically both readings give the exact tail c q / (1 - q); for a zigzag decay (each
    pair of changes half the pair before, as GMRES's k iterates do) the one-by-one ratio
    exceeds 1 and is capped at 0.95, and the estimate is the envelope's."""
    from porosph.solvers.steady import _tail_estimate
    for q in (0.3, 0.5, 0.8):
        c = [1e-3 * q**i for i in range(9)]
        assert _tail_estimate(c) == pytest.approx(c[-1] * q / (1 - q), rel=1e-12)
    zig = [1e-5 * v for v in (8, 4, 6, 2, 3, 1, 1.5, 0.5, 0.75)]
    one_by_one = zig[-1] * 0.95 / 0.05
    qe = (max(zig[-3:]) / max(zig[-6:-3])) ** (1 / 3)
    envelope = max(zig[-3:]) * qe / (1 - qe)
    est = _tail_estimate(zig)
    assert est == pytest.approx(envelope, rel=1e-12) and est < 0.5 * one_by_one
    assert _tail_estimate(zig[:2]) is None and _tail_estimate([1e-3, 1e-4, 0.0]) == 0.0


class _BlasThreads:
    """A run-time plugin that records the BLAS thread counts when the run starts."""

    seen = None

    from porosph.hookspec import hookimpl

    @hookimpl
    def porosph_run_start(self, simulation):
        from threadpoolctl import threadpool_info
        self.seen = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_a_run_holds_blas_to_one_thread_and_restores_it():
    """numpy's BLAS threads spin beside numba's after each call (docs/benchmarks/
    blas_threads.md): a run holds BLAS to one thread while it lasts, and gives back the
    caller's setting."""
    import numpy as np
    import porosph as pph
    from threadpoolctl import threadpool_info, threadpool_limits
    np.ones((4, 4)) @ np.ones((4, 4))                  # numpy's BLAS loaded
    if not [p for p in threadpool_info() if p["user_api"] == "blas"]:
        pytest.skip("numpy has no BLAS library that threadpoolctl controls")
    probe = _BlasThreads()
    pm = pph.get_manager()
    pm.register(probe, name="blas_threads")
    try:
        with threadpool_limits(limits=2, user_api="blas"):
            _run(_plates(solver="steady"))
            after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    finally:
        pm.pm.unregister(probe)
    assert probe.seen and set(probe.seen) == {1}
    assert set(after) == {2}


def test_the_estimate_counts_the_oseen_block_of_the_engine_stencil():
    """The resource estimate of an eulerian steady run includes the Oseen velocity block's
    incomplete LU (resources.oseen_bytes), with one row entry per offset of the engine's own
    stencil; a creeping steady run does not hold it."""
    import porosph as pph
    from porosph import resources
    from porosph.solvers.steady import ILU_FILL_FACTOR
    cfg = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                        "cell_size": 1e-3},
           "resolution": 24, "fluid": {"body_force": [1.0, 0.0], "reynolds": 10.0},
           "run": {"mode": "eulerian", "solver": "steady"}}
    sim = pph.Simulation.from_config(cfg)
    eng = sim.prepare()
    cells = sim.layout.support / sim.scene.dx
    per = resources.oseen_bytes(2, cells)
    assert resources.OSEEN_FILL_FACTOR == ILU_FILL_FACTOR
    assert per == (ILU_FILL_FACTOR + 1) * (eng.ST.off.shape[0] + 1) * 12.0
    sizes = dict(sites=1000, n_fluid=800, basis_vectors=101, support_cells=cells)
    extra = resources.memory_bytes(2, "eulerian", "steady", **sizes) \
        - resources.memory_bytes(2, "creeping", "steady", **sizes)
    assert extra == pytest.approx(per * 800)
