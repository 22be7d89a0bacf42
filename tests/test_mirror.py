"""The mirror-ghost wall model (boundary ``mirror``, porosph.boundaries.mirror): its ghost
operator continues wall profiles through the wall, it refuses moving particles, and it beats
Morris' walls on plane Poiseuille flow (docs/choices.md, "Wall model")."""
import numpy as np
import pytest

import porosph as pph
from porosph.analysis.fem import fem_reference
from porosph.boundaries.mirror import ghost_matrix
from porosph.config import ConfigError
from porosph.analysis.poiseuille import series_velocity

GAP, NU, F = 1e-3, 1e-6, 2e-4
UMAX = F * GAP**2 / (8 * NU)


def plates(res, boundary="mirror", **run):
    return {"dimension": 2, "geometry": {"type": "plates", "gap": GAP}, "resolution": res,
            "fluid": {"density": 1000.0, "dynamic_viscosity": 1e-3, "body_force": [F, 0.0]},
            "kernel": "wendland_c2", "boundary": boundary,
            "run": {"stop": "steady", "tolerance": 1e-7, "mode": "creeping", **run}}


def cylinders(res, c=0.3):
    return {"dimension": 2, "geometry": {"type": "cylinders", "arrangement": "square",
                                         "solid_fraction": c, "cell_size": 0.1},
            "resolution": res, "boundary": "mirror", "kernel": "wendland_c2",
            "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}}


@pytest.mark.parametrize("alpha,beta", [(1.0, 0.0), (0.3, -2.0e3), (-2.0, 5.0e2)])
def test_ghosts_continue_wall_profiles_exactly_on_plates(alpha, beta):
    """On a flat wall the ghosts are the polynomial v = alpha s + beta s^2 (s the distance to
    the wall, v = 0 on it) continued to the solid particle's depth, exactly: the quadratic MLS
    reproduces the samples and the continuation is exact for quadratics."""
    sim = pph.Simulation.from_config(plates(20))
    G, xs, xf = ghost_matrix(sim)
    g = sim.scene.geometry
    sf, ss = g.signed_distance(xf), g.signed_distance(xs)
    assert (ss < 0).all() and G.shape == (xs.shape[0], xf.shape[0])
    ghost = G @ (alpha * sf + beta * sf**2)
    exact = alpha * ss + beta * ss**2
    scale = abs(alpha) * sim.layout.dx + abs(beta) * sim.layout.dx**2
    assert np.abs(ghost - exact).max() <= 1e-8 * scale


def test_ghost_error_on_curved_walls_falls_with_resolution():
    """Cylinders: the ghost of the signed distance s (radially linear near the wall, curved
    along it) is -d up to the interpolation error of a curved field."""
    rms = []
    for n in (50, 100):
        sim = pph.Simulation.from_config(cylinders(n))
        G, xs, xf = ghost_matrix(sim)
        g = sim.scene.geometry
        e = G @ g.signed_distance(xf) - g.signed_distance(xs)
        rms.append(float(np.sqrt(np.mean(e**2))) / sim.layout.dx)
    assert rms[0] < 0.003           # measured 0.0015 dx at 50 across
    assert rms[1] < 0.5 * rms[0]    # measured 0.00044 dx at 100 across


def test_mirror_needs_fixed_particles():
    cfg = plates(20)
    cfg["run"]["mode"] = "dynamic"
    with pytest.raises(ConfigError, match=r"mirror.*run\.mode: creeping or eulerian.*dynamic"):
        pph.Simulation.from_config(cfg)


def test_mirror_beats_morris_on_poiseuille():
    """Steady plane Poiseuille at 20 across (measured: mirror k -0.16%, max error 0.25% of
    u_max; Morris k +1.29%, 0.82%)."""
    errs = {}
    for b in ("mirror", "morris"):
        r = pph.Simulation.from_config(plates(20, boundary=b)).run(quiet=True)
        assert r.converged
        prof = np.max(np.abs(r.v_fluid[:, 0] - series_velocity(r.x_fluid[:, 1], np.inf, GAP,
                                                                NU, F))) / UMAX
        errs[b] = (abs(r.permeability / (GAP**2 / 12) - 1), prof)
    assert errs["mirror"][0] < 0.004 and errs["mirror"][1] < 0.004
    assert errs["mirror"][0] < 0.5 * errs["morris"][0]
    assert errs["mirror"][1] < 0.5 * errs["morris"][1]


def test_chunks_keep_two_samples_per_steady_window():
    """A dilute lattice at a coarse resolution has a steady-state window of under 20 steps
    with mirror walls (no damping bound); the chunk must still leave two samples in it, or
    the steady test never passes (it ran to max_steps before this was fixed)."""
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": "fcc", "porosity": 0.95,
                                        "cell_size": 1e-3},
           "resolution": 24, "kernel": "wendland_c2", "boundary": "mirror",
           "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}}
    sim = pph.Simulation.from_config(cfg)
    sim.prepare()
    plan = sim.plan
    assert plan.window / plan.dt < 20
    assert plan.chunk_steps * plan.dt <= 0.5 * plan.window


@pytest.mark.parametrize("lattice,porosity", [("sc", 0.55), ("fcc", 0.875)])
def test_mirror_lattice_at_16_cubed(lattice, porosity):
    """Sphere lattices at 16^3 against the Stokes reference (Zick & Homsy for SC, the
    periodic-Stokeslet solution for FCC). Measured: SC 0.55 +0.58%, FCC 0.875 +0.06%, where
    Morris walls give +9.4% and +8.8%."""
    from porosph.analysis.references import reference_permeability
    cfg = {"dimension": 3, "geometry": {"type": "lattice", "lattice": lattice,
                                        "porosity": porosity, "cell_size": 1e-3},
           "resolution": 16, "kernel": "wendland_c2", "boundary": "mirror",
           "fluid": {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01},
           "run": {"tolerance": 1e-5}}
    r = pph.Simulation.from_config(cfg).run(quiet=True)
    k_ref = reference_permeability(cfg)[0]
    assert r.converged
    assert r.permeability == pytest.approx(k_ref, rel=0.015)


@pytest.mark.slow
def test_mirror_in_eulerian_mode_matches_navier_stokes_fem():
    """Morris (1997) cylinder lattice at Re ~ 12, 40 across, eulerian mode with mirror walls
    against the steady Navier-Stokes FEM of the same cell (measured +0.35%; Morris walls
    +0.3%, tests/test_eulerian.py)."""
    from test_eulerian import _case
    cfg = _case(40, 1e-6, mode="eulerian")
    cfg["boundary"] = "mirror"
    sim = pph.Simulation.from_config(cfg)
    fem = fem_reference(sim.scene.geometry, 1e-3, 1000.0, (1e-6, 0.0), mesh_size=0.1 / 20,
                                           inertia=True)
    res = sim.run(quiet=True)
    assert res.converged and res.mode == "eulerian"
    assert abs(res.permeability / fem.permeability - 1) < 0.015


@pytest.mark.slow
def test_oblique_lines_cut_the_wall_force_error_at_touching_fcc():
    """Against the continuation of the Stokes solution into the grains
    (porosph.analysis.ghost_error): at FCC touching on 16^3 most solid particles near the
    contact wedges have no room for the samples along their normal; without the oblique lines
    their odd images and zero ghosts leave the wall force 25% short, with them 2.6%."""
    from porosph.analysis.ghost_error import wall_force_error
    from porosph.analysis.lattices import lattice_case as case
    from porosph.geometry.lattice import TOUCHING, porosity_of
    from porosph.reference.periodic_stokes import LatticeFlow
    phi = porosity_of("fcc", TOUCHING["fcc"])
    flow = LatticeFlow("fcc", 1 - phi, n_sources=300)
    cfg = case("fcc", phi, 16, boundary="mirror")
    eps_normal, _, counts_normal, _ = wall_force_error(pph.Simulation.from_config(cfg), flow,
                                                       oblique=False)
    eps, by_kind, counts, _ = wall_force_error(pph.Simulation.from_config(cfg), flow)
    assert eps_normal < -0.15 and counts_normal["oblique"] == 0
    assert abs(eps) < 0.05 and counts["oblique"] > 0.2 * sum(counts.values())


def test_unstable_run_names_under_resolved_pores():
    """The diagnosis of an unstable mirror run says how under-resolved the pores are (BCC
    porosity 0.05 at 12^3: the fluid's mean wall distance under half a spacing)."""
    from porosph.analysis.lattices import lattice_case as case
    sim = pph.Simulation.from_config(case("bcc", 0.05, 12, boundary="mirror"))
    hint = sim.boundary.instability_hint(sim.prepare(), sim.particles)
    mean_d = float(hint.split("mean wall distance is ")[1].split(" dx")[0])
    assert 0.0 < mean_d < 0.5 and "boundary: morris" in hint
    # plates: every ghost has its quadratic continuation, the hint has nothing to add
    sim = pph.Simulation.from_config(plates(10))
    assert sim.boundary.instability_hint(sim.prepare(), sim.particles) == ""


def _acoustic_jacobian(boundary):
    """The linearised semi-discrete system of the fluid velocities and densities (fixed
    particles, BCC porosity 0.05 at 16^3: throats about a particle spacing wide), by finite
    differences of the engine's pass, in the energy norm |v|^2 + (c / rho0)^2 |drho|^2."""
    from porosph.analysis.lattices import lattice_case as case
    sim = pph.Simulation.from_config(case("bcc", 0.05, 16, boundary=boundary))
    eng = sim.prepare()
    S = eng.S
    nf, rho0, c = eng.n_fluid, sim.fluid.density, sim.plan.sound_speed

    def rate(v, r):
        S.v[:] = v
        S.rho[:] = r
        eng.module.interact(S, eng.P)
        return np.concatenate([S.a.ravel(), S.drho])
    v0, r0 = S.v.copy(), S.rho.copy()
    base = rate(v0, r0)
    ev, er = 1e-5, 1e-3 * rho0 * 1e-3
    J = np.zeros((4 * nf, 4 * nf))
    for k in range(4 * nf):
        v, r = v0.copy(), r0.copy()
        if k < 3 * nf:
            v.reshape(-1)[k] += ev
        else:
            r[k - 3 * nf] += er
        J[:, k] = (rate(v, r) - base) / (ev if k < 3 * nf else er)
    T = np.concatenate([np.ones(3 * nf), np.full(nf, c / rho0)])
    return T[:, None] * J / T[None, :], nf


@pytest.mark.slow
def test_adjoint_solid_pressure_keeps_the_acoustics_energy_stable():
    """With the solid pressure extrapolated from the fluid (Adami et al. 2012) the pressure
    force and the continuity equation are not adjoint: p_s passes pressure from one fluid
    particle to another through the wall with no matching mass flux, and near pore closure
    acoustic modes grow (measured at 24^3: +694 1/s, the runs blew up at any CFL). With
    ``pressure: adjoint`` (the mirror default) the coupling is skew in the energy norm and no
    mode grows. Measured here: asymmetry 0.77 extrapolated, under 1e-5 adjoint."""
    def asym(Je, nf):
        A_vr, A_rv = Je[:3 * nf, 3 * nf:], Je[3 * nf:, :3 * nf]
        return np.linalg.norm(A_vr + A_rv.T) / np.linalg.norm(A_vr)
    Je, nf = _acoustic_jacobian("mirror")
    assert asym(Je, nf) < 1e-4
    lam = np.linalg.eigvals(Je)
    assert lam.real.max() <= 1e-6 * abs(lam.real.min())
    # the symmetric part (the energy rate) is the viscous one: dissipative
    assert np.linalg.eigvalsh(0.5 * (Je + Je.T)).max() <= 1e-6 * abs(lam.real.min())
    Je, nf = _acoustic_jacobian("morris")          # extrapolated solid pressure
    assert asym(Je, nf) > 0.1
