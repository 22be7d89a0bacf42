"""The FEM reference's steady Navier-Stokes solvers and its linear stability analysis
(porosph.analysis.fem.PeriodicCell) on a coarse periodic cell of one cylinder."""
import math

import numpy as np
import pytest

pytest.importorskip("skfem")
pytest.importorskip("gmsh")

from porosph.analysis.fem import PeriodicCell, solve_cell  # noqa: E402

L = 1e-3
A = L * math.sqrt(0.2 / math.pi)          # square array, solid fraction 0.2
NU = 1e-6


@pytest.fixture(scope="module")
def cell():
    return PeriodicCell(L, L, [(L / 2, L / 2)], A, 1e-3, 1000.0, L / 12)


def _reynolds(cell, x):
    return cell.superficial_velocity(x, (1.0, 0.0)) * 2 * A / NU


def test_newton_finds_picards_steady_state_in_few_iterations(cell):
    """At Re ~ 17 both iterations solve the same equations: the same superficial velocity
    to 1e-9, Newton in at most 6 iterations (quadratic convergence from the Stokes flow)."""
    f = (2.0, 0.0)
    xp = cell.picard(f)
    xn, its = cell.newton(f)
    assert 10 < _reynolds(cell, xn) < 30
    assert its <= 6
    Up, Un = (cell.superficial_velocity(x, f) for x in (xp, xn))
    assert abs(Un / Up - 1) < 1e-9
    # inertia lowers the flow below Stokes' at this Re (by about 10% here)
    assert Un < 0.95 * cell.superficial_velocity(cell.stokes(f), f)


def test_continuation_reaches_the_state_a_direct_newton_solve_misses(cell, monkeypatch):
    """Where Newton from the Stokes flow fails (made to fail here: any solve started from
    the Stokes flow at more than half the force), the continuation solves at half the force
    first and from there reaches the same state as a direct solve, to 1e-9."""
    f = (4.0, 0.0)
    direct, _ = cell.newton(f)
    real = PeriodicCell.newton
    starts = []

    def picky(self, force, x=None, tol=1e-10, max_iter=30):
        starts.append(float(force[0]))
        if x is None and force[0] > 1.0:
            raise RuntimeError("no convergence (made to fail)")
        return real(self, force, x, tol, max_iter)

    monkeypatch.setattr(PeriodicCell, "newton", picky)
    x, its = cell.continued(f)
    assert starts == [4.0, 2.0, 1.0, 2.0, 4.0]
    U = cell.superficial_velocity(x, (1.0, 0.0))
    assert abs(U / cell.superficial_velocity(direct, (1.0, 0.0)) - 1) < 1e-9
    assert its >= 3


def test_solve_cell_by_picard_or_newton_gives_one_permeability():
    """solve_cell's two steady Navier-Stokes paths, Picard and (picard=False) Newton's
    method, solve the same equations: the same k to 1e-9, each named in ``method``."""
    args = (L, L, [(L / 2, L / 2)], A, 1e-3, 1000.0, (2.0, 0.0), L / 12)
    p = solve_cell(*args, inertia=True)
    n = solve_cell(*args, inertia=True, picard=False)
    assert p.method == "picard" and n.method.startswith("newton")
    assert abs(n.permeability / p.permeability - 1) < 1e-9


def test_jacobian_is_the_residuals_derivative(cell):
    """J dx against the residual's central difference: the residual is quadratic in x, so
    the central difference is exact up to round-off."""
    f = (2.0, 0.0)
    b = cell.load(f)
    x, _ = cell.newton(f)
    dx = np.random.default_rng(0).standard_normal(x.size) * 1e-4 * np.abs(x).max()
    fd = (cell.residual(x + dx, b) - cell.residual(x - dx, b)) / 2
    Jdx = cell.jacobian(x) @ dx
    assert np.linalg.norm(fd - Jdx) < 1e-8 * np.linalg.norm(Jdx)


def test_stokes_spectrum_is_real_and_decaying(cell):
    """Without flow the linearisation is the Stokes operator, self-adjoint in the mass
    matrix's inner product: its eigenvalues are real and negative, at every shift."""
    x0 = np.zeros(cell.n_dofs)
    lam = cell.eigenvalues(x0, [0.0, 2j * math.pi * 100.0])
    assert lam.size >= 6
    assert np.all(lam.real < 0)
    assert np.all(np.abs(lam.imag) < 1e-6 * np.abs(lam))


def test_a_slow_steady_flow_is_stable(cell):
    """At Re ~ 17 the steady flow's leading eigenvalues, real and oscillatory, decay (the
    square array's steady flow turns unstable at Re 116 on a mesh of cell / 30,
    benchmarks/results/fem_onset.json)."""
    x, _ = cell.newton((2.0, 0.0))
    U = cell.superficial_velocity(x, (1.0, 0.0))
    lam = cell.eigenvalues(x, [0.0, 2j * math.pi * 0.6 * U / (2 * A)])
    assert lam[0].real < 0
    assert any(abs(z.imag) > 1e-3 * abs(z) for z in lam)      # oscillatory modes found
