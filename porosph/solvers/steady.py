"""The steady solver: the fixed-particle creeping equations solved as a linear system.

The creeping mode marches the weakly compressible equations (Morris, Fox & Zhu 1997) to
their steady state. Linearised about rest (v = 0, rho = rho0) they are a saddle-point system
in the velocities and densities,

    [ A  G ] [v  ]   [-f]        A: the viscous term with the walls (boundary model included)
    [ C  0 ] [rho'] = [ 0]        G: the pressure term through the equation of state
                                  C: the continuity equation (its adjoint solid pressure too)

whose velocity does not depend on the sound speed (substitute p' = c^2 rho'): the
incompressible SPH Stokes problem on the same particles. The solver never writes the
operator down. Each product J z is the engine's own rate evaluation (``interact_fixed``, the
pass every time step runs) at rest plus eps z, minus the one at rest, divided by eps: the
velocity part is exactly linear, the density part's truncation error is eps z / rho0
relative (about 1e-7). The same kernels, smoothing length, viscous term, boundary model,
solid pressure (and its adjoint) and periodic images as the march, by construction.

Krylov method: GMRES(m), restarted, right preconditioned (Saad 2003, Iterative Methods for
Sparse Linear Systems, 2nd ed., Alg. 6.9 and sec. 9.3.2), so that the residual it minimises is
the true one and its memory is bounded by the restart length. Preconditioner: block diagonal
(Murphy, Golub & Wathen 2000, SIAM J. Sci. Comput. 21, 1969),

    M = diag( A_h^-1 , S_h^-1 ),

with A_h^-1 one V-cycle of smoothed-aggregation algebraic multigrid (hierarchy from pyamg;
Vanek, Mandel & Brezina 1996) on the assembled fluid-fluid viscous operator plus the walls'
exact viscous diagonal, for the d velocity components at once, with Chebyshev smoothing
(porosph.solvers.multigrid), and S_h^-1 the sum of two parts, one for each end of the
Schur complement's spectrum (after Cahouet & Chabard 1988, Int. J. Numer. Meth. Fluids 8,
869, in the form for a drag term):

    S_h^-1 r = -( F^-1 [ sigma(k) F[r] ] + (nu / c^2) (dx^2 / k_est) L_7^-1 r ).

The pore-scale part is the exact inverse Schur complement of the unobstructed periodic
lattice, sigma(k) = A(k) / (m^2 g' |Gamma(k)|^2), applied by FFT over the whole site lattice
(:func:`lattice_schur_symbol`). It holds the Cahouet-Chabard value nu / c^2 at small k and the
large values the near-null pressure modes need near the Brillouin-zone corners. The Darcy
part acts above the pore scale, where A ~ -nu / k: L_7 is the 7-point (5-point in 2D) graph
Laplacian of the fluid sites, Neumann at the walls, inverted by one V-cycle of the same kind,
and k_est is the geometry's a-priori permeability.

Null spaces: the constant density is an exact null vector (the pressure level, fixed in the
march by the conserved total mass; the solver starts from rho0, the right-hand side has no
component along it, and sigma(0) = 0), and so is the level of each connected component of the
pore space, which the Darcy part keeps out (:class:`ComponentLevels`). The collocated
lattice's high-wavenumber pressure modes, which the SPH gradient hardly sees, are near-null:
on the SC cell at 12^3, 537 of the 1,368 density modes have singular values below 1e-5 of
the largest, and together they carry 5.0e-4 of the superficial velocity (benchmarks/steady_modes.py). They are the modes whose
wavenumbers lie near the zone corners, where Gamma vanishes: the lattice symbol resolves them
away from walls, and the Krylov method does the rest. The solver checks k every few
iterations and estimates the remaining change from the decay of its changes
(docs/steady_solver.md).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from porosph.schema import ConfigError
from porosph.solvers.callbacks import SimulationUnstable
from porosph.solvers.lattice_operator import LatticeOperator
from porosph.solvers.multigrid import VCycle, basis_combine, basis_dots, norm2

# The bound on the lattice Schur symbol at the Brillouin-zone corners: the fraction of the
# long-wave Schur value added to the Schur symbol (lattice_schur_symbol). At run.tolerance
# 1e-5, restart 100, one check below tolerance to stop: 1e-2 took 120 iterations on SC at
# 12^3 and 110 at 24^3, 1e-3 150 and 170, 1e-4 190 and 170.
SCHUR_REGULARISATION = 1e-2
# A restart cycle whose true starting residual exceeds this multiple of the right-hand side's
# norm has broken down: the solve stops as diverged.
DIVERGED = 10.0
# GMRES restart length (run.steady_restart): the basis holds this many + 1 vectors.
DEFAULT_RESTART = 100
# Newton (eulerian mode): each linear step solved to this relative residual; at most this
# many steps, each halved at most NEWTON_BACKTRACK times where it raises the residual.
NEWTON_FORCING = 1e-2
NEWTON_MAX_STEPS = 30
NEWTON_BACKTRACK = 6
NEWTON_ACCEPT = 2.0
# A Newton step whose linear solve ends above this relative residual (a Krylov space that did
# not act on the residual) tells nothing about k's error: the solve does not stop on it.
NEWTON_TRUST = 0.5
# The Oseen velocity block (advection_operator) is factorised by incomplete LU with these
# SuperLU settings (scipy.sparse.linalg.spilu): at Re 114 on the square array at 150 across
# (run.tolerance 1e-6) GMRES reached 1e-2 in 164 iterations against 158 with the exact LU.
ILU_DROP_TOL = 1e-4
ILU_FILL_FACTOR = 10.0
# ... or, checked every run.steady_check_every iterations, until the step's change of k is
# known to this share of run.tolerance
NEWTON_K_SHARE = 0.1
# The stop criterion's envelope: the largest of this many consecutive changes of k against
# the largest of the as many before (_tail_estimate).
ENVELOPE_WINDOW = 3


# --------------------------------------------------------------------------------------------
# Assembled parts of the preconditioner
# --------------------------------------------------------------------------------------------

def viscous_stencil(eng):
    """-A at rest as a lattice stencil (offsets, one coefficient per offset, the diagonal):
    the fluid-fluid pairs of the viscous term, Morris et al. (1997) eq. (8),
    m 2 mu / rho0^2 r^2 F / (r^2 + eta^2) at each offset of the engine's stencil, and on the
    diagonal the engine's viscous damping rate lambda_i, walls included (the boundary model's
    share of it, ``viscous_diagonal``); the walls' off-diagonal couplings (ghost velocities)
    are left to the Krylov method."""
    ST, P = eng.ST, eng.P
    coef = P.m * 2.0 * P.mu / P.rho0 ** 2
    c = coef * ST.rr2 * ST.F / (ST.rr2 + P.eta2)        # F < 0: off-diagonal
    lam = eng.rest_viscous_diagonal
    if lam is None:
        lam = np.zeros(eng.n_fluid)
        eng.module.viscous_diagonal(eng.S, P, lam)
    return ST.off, c, lam


def viscous_operator(eng):
    """-A at rest (viscous_stencil) as a sparse matrix (positive semi-definite)."""
    import scipy.sparse as sp
    off, c, lam = viscous_stencil(eng)
    rows, cols, kks = eng.fluid_pairs(off)
    nf = eng.n_fluid
    return (sp.csr_matrix((c[kks], (rows, cols)), shape=(nf, nf)) + sp.diags(lam)).tocsr()


def advection_operator(eng, v):
    """The Picard part of the linearised advection about the velocities v, as a sparse scalar
    operator on the fluid particles: (C q)_i = sum_j w_ij (q_i - q_j) with
    w_ij = (m / rho0) (v_i . r_ij) F_ij, the fluid-fluid pairs of the eulerian advection
    term (Lind & Stansby 2016, eq. 3, in the difference form of Monaghan 2005, eq. 2.13) with
    rho_j = rho0, so that -(v . grad) q = C q for each velocity component q. Left to the
    Krylov method: the walls' share (the boundary model's ghost velocity) and the Newton part
    (dv . grad) v."""
    import scipy.sparse as sp
    ST, P, D = eng.ST, eng.P, eng.dim
    rows, cols, kks = eng.fluid_pairs(ST.off)
    w = P.m / P.rho0 * np.einsum("nd,nd->n", v[rows], ST.r[kks][:, :D]) * ST.F[kks]
    nf = eng.n_fluid
    W = sp.csr_matrix((w, (rows, cols)), shape=(nf, nf))
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def site_stencil(eng):
    """The graph Laplacian of the fluid sites over the 2d unit offsets (Neumann at the walls)
    as a lattice stencil: -1 at each offset, on the diagonal the number of fluid neighbours
    shifted by 1e-8 of itself (and 1e-12), so that the constant is not an exact null
    vector."""
    dim = eng.dim
    off = np.zeros((2 * dim, 3), np.int64)
    for d in range(dim):
        off[2 * d, d] = 1
        off[2 * d + 1, d] = -1
    rows, _, _ = eng.fluid_pairs(off)
    deg = np.bincount(rows, minlength=eng.n_fluid).astype(float)
    return off, -np.ones(2 * dim), deg * (1.0 + 1e-8) + 1e-12


def site_laplacian(eng):
    """The site Laplacian (site_stencil) as a sparse matrix."""
    import scipy.sparse as sp
    off, _, diag = site_stencil(eng)
    rows, cols, _ = eng.fluid_pairs(off)
    nf = eng.n_fluid
    adj = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(nf, nf))
    return (sp.diags(diag) - adj).tocsr()


def lattice_schur_symbol(eng, regularisation=SCHUR_REGULARISATION):
    """The Fourier symbol of the exact inverse Schur complement of the unobstructed periodic
    lattice, -S^-1(k) = A(k) / (m^2 g' |Gamma(k)|^2), on the rfftn grid of the particle
    lattice (ST.n sites per axis).

    On a lattice with no solid, the linearised fixed-particle equations are convolutions:
    the viscous term (Morris et al. 1997, eq. 8) has the symbol A(k) = sum_o c_o (1 - cos k.o),
    c_o = -m 2 mu / rho0^2 r_o^2 F_o / (r_o^2 + eta^2), and the pressure term and the
    continuity equation (eq. 4) share the vector Gamma(k) = sum_o r_o F_o sin(k.o), with the
    coefficients m g' (g' = d(p/rho^2)/drho at rho0, from the engine's own equation of state)
    and m. Their Schur complement -C A^-1 G is then the scalar m^2 g' |Gamma|^2 / A. At
    small k it tends to the Cahouet-Chabard pore-scale value c^2 / nu; at the corners of the
    Brillouin zone, where every component of k is 0 or pi, Gamma vanishes (the SPH gradient
    does not see a pressure that alternates between neighbouring sites): those modes are the
    near-null ones, and the inverse is bounded there by adding ``regularisation`` times the
    long-wave Schur value to the Schur symbol. The k = 0 entry (the pressure level, an exact
    null vector) is 0."""
    ST, P, D = eng.ST, eng.P, eng.dim
    n = [int(v) for v in ST.n[:D]]
    ks = [2.0 * np.pi * np.fft.fftfreq(v) for v in n[:-1]] + [2.0 * np.pi * np.fft.rfftfreq(n[-1])]
    grids = np.meshgrid(*ks, indexing="ij", sparse=True)
    shape = tuple(g.shape[d] for d, g in enumerate(grids))
    A = np.zeros(shape)
    G = np.zeros((D,) + shape)
    cv = -P.m * 2.0 * P.mu / P.rho0 ** 2 * ST.rr2 * ST.F / (ST.rr2 + P.eta2)     # > 0
    for o in range(ST.off.shape[0]):
        ph = sum(grids[d] * float(ST.off[o, d]) for d in range(D))
        A += cv[o] * (1.0 - np.cos(ph))
        s = np.sin(ph)
        for d in range(D):
            G[d] += (ST.r[o, d] * ST.F[o]) * s
    g2 = np.einsum("d...,d...->...", G, G)
    del G
    rho0, eps = P.rho0, 1e-6 * P.rho0
    f = lambda r: eng.module.eos_pressure(r, P.eos) / (r * r)
    gprime = (f(rho0 + eps) - f(rho0 - eps)) / (2.0 * eps)
    if not gprime > 0:
        raise ConfigError("run.solver: steady needs an equation of state whose p/rho^2 grows "
                          f"with rho at rho0 (d(p/rho^2)/drho = {gprime:.3g}); use eos: linear "
                          "or tait")
    # the long-wave limit of the Schur symbol from the second moments of the weights
    # (A ~ alpha k^2, Gamma ~ gamma k): c^2 / nu for consistent SPH sums
    alpha = float(np.sum(cv * ST.off[:, 0].astype(float) ** 2)) / 2.0
    gamma = float(np.sum(ST.r[:, 0] * ST.F * ST.off[:, 0]))
    s_long = P.m ** 2 * gprime * gamma ** 2 / alpha
    with np.errstate(divide="ignore", invalid="ignore"):
        schur = np.where(A > 0, P.m ** 2 * gprime * g2 / A, s_long)
    sym = 1.0 / (schur + regularisation * s_long)
    sym.flat[0] = 0.0
    return sym, n


class ComponentLevels:
    """The pressure levels of the fluid's connected components (over the site Laplacian's
    unit offsets): each component's constant density is a null vector of the Laplacian and
    (near-)null for the SPH pressure term, one per closed pocket or separate channel, not
    only the global one. ``remove`` takes each component's mean out of a vector, so that the
    Darcy part of the preconditioner never amplifies those levels by the inverse of its
    regularising shift."""

    def __init__(self, laplacian):
        from scipy.sparse.csgraph import connected_components
        self.count, labels = connected_components(laplacian, directed=False)
        self.labels = labels.astype(np.int64)
        self.size = np.bincount(self.labels, minlength=self.count).astype(float)

    def remove(self, r):
        if self.count == 1:
            return r - r.mean()
        mean = np.bincount(self.labels, weights=r, minlength=self.count) / self.size
        return r - mean[self.labels]


class LatticeSchur:
    """r -> the pore-scale part of -S^-1 r: the fluid residual placed on the full site lattice
    (zero at solid sites), multiplied by :func:`lattice_schur_symbol` in Fourier space and
    read back at the fluid sites. Exact far from walls; near them an approximation that the
    Krylov method corrects."""

    def __init__(self, eng, threads, regularisation=SCHUR_REGULARISATION):
        self.sym, self.n = lattice_schur_symbol(eng, regularisation)
        fs = eng.ST.fsite
        self.idx = tuple(np.ascontiguousarray(fs[:, d]) for d in range(eng.dim))
        self.box = np.zeros(self.n)
        self.workers = threads
        self.nbytes = self.sym.nbytes + self.box.nbytes + 2 * self.sym.nbytes

    def __call__(self, r):
        import scipy.fft
        self.box[...] = 0.0
        self.box[self.idx] = r
        axes = tuple(range(len(self.n)))
        spec = scipy.fft.rfftn(self.box, axes=axes, workers=self.workers)
        spec *= self.sym
        return scipy.fft.irfftn(spec, s=self.n, axes=axes, workers=self.workers)[self.idx]


# --------------------------------------------------------------------------------------------
# Restarted GMRES
# --------------------------------------------------------------------------------------------

class _GMRES:
    """GMRES(m) for J x = b, right preconditioned with a fixed linear M (Saad 2003, Iterative
    Methods for Sparse Linear Systems, 2nd ed., Alg. 6.9 and sec. 9.3.2): the residual it
    minimises is the true one, and only the Arnoldi basis V (m + 1 vectors) is stored, so the
    memory is bounded by the restart length. Classical Gram-Schmidt applied twice (CGS2,
    Giraud et al. 2005, Numer. Math. 101, 87), its products compiled with a fixed summation
    order (porosph.solvers.multigrid), so that BLAS threads never compete with the engine's.
    ``solution()`` forms the current iterate at any step (for the physical stop criterion)."""

    def __init__(self, matvec, precond, b, restart, functional=None):
        self.matvec, self.precond, self.b = matvec, precond, b
        # a linear functional of the iterate (k), kept for the basis so that its value at
        # any step costs no preconditioner application (``functional_value``)
        self.functional = functional
        self.fz = np.zeros(int(restart))
        self.fx = 0.0
        self.m = int(restart)
        # every row is written before it is read; np.empty, not np.zeros: calloc's pages
        # are not advised for huge pages and fault 4 kB at a time when first written (50 times
        # slower than writing a touched row, measured on a 2-core VM, 26 MB rows)
        self.V = np.empty((self.m + 1, b.size))
        self.H = np.zeros((self.m + 1, self.m))
        self.cs = np.zeros(self.m)
        self.sn = np.zeros(self.m)
        self.g = np.zeros(self.m + 1)
        self.x = np.zeros(b.size)
        self.bnorm = float(norm2(b))
        self.start_residual = 1.0
        self.j = 0              # Arnoldi steps in this cycle
        self.total = 0          # Arnoldi steps in all
        self.res = 1.0
        self._start(b)

    def _start(self, r):
        self.H[:] = 0.0
        self.g[:] = 0.0
        beta = float(norm2(r))
        # the true residual where a cycle starts (the recurrence's own estimate, self.res,
        # never grows; this one shows a breakdown)
        self.start_residual = beta / self.bnorm if self.bnorm > 0 else 0.0
        self.g[0] = beta
        self.V[0] = r / beta if beta > 0 else r
        self.j = 0
        if self.functional is not None:
            self.fx = float(self.functional(self.x))

    def step(self) -> float:
        """One Arnoldi step; returns the relative residual norm ||b - J x|| / ||b||."""
        if self.j == self.m:                      # restart from the current iterate
            self.x = self.solution()
            self._start(self.b - self.matvec(self.x))
        j, H, V = self.j, self.H, self.V
        z = self.precond(V[j])
        if self.functional is not None:
            self.fz[j] = float(self.functional(z))
        w = self.matvec(z)
        h = np.empty(j + 1)
        for _ in range(2):
            basis_dots(V, j + 1, w, h)
            basis_combine(V, j + 1, h, w, -1.0)
            H[:j + 1, j] += h
        H[j + 1, j] = float(norm2(w))
        if H[j + 1, j] > 0:
            np.divide(w, H[j + 1, j], out=V[j + 1])
        else:
            V[j + 1] = w
        for i in range(j):
            t = self.cs[i] * H[i, j] + self.sn[i] * H[i + 1, j]
            H[i + 1, j] = -self.sn[i] * H[i, j] + self.cs[i] * H[i + 1, j]
            H[i, j] = t
        den = math.hypot(H[j, j], H[j + 1, j])
        self.cs[j], self.sn[j] = (H[j, j] / den, H[j + 1, j] / den) if den > 0 else (1.0, 0.0)
        H[j, j], H[j + 1, j] = den, 0.0
        self.g[j + 1] = -self.sn[j] * self.g[j]
        self.g[j] = self.cs[j] * self.g[j]
        self.j += 1
        self.total += 1
        self.res = abs(self.g[j + 1]) / self.bnorm if self.bnorm > 0 else 0.0
        return self.res

    def solution(self) -> np.ndarray:
        k = self.j
        if k == 0:
            return self.x.copy()
        from scipy.linalg import solve_triangular
        y = solve_triangular(self.H[:k, :k], self.g[:k])
        z = np.zeros(self.x.size)
        basis_combine(self.V, k, y, z, 1.0)
        return self.x + self.precond(z)

    def functional_value(self) -> float:
        """The functional of the current iterate, x + M V y: f(x) + sum_j y_j f(M v_j)."""
        k = self.j
        if k == 0:
            return self.fx
        from scipy.linalg import solve_triangular
        y = solve_triangular(self.H[:k, :k], self.g[:k])
        return self.fx + float(np.dot(y, self.fz[:k]))

    @property
    def nbytes(self) -> int:
        return self.V.nbytes + self.H.nbytes + self.x.nbytes + self.b.nbytes


# --------------------------------------------------------------------------------------------
# The solver
# --------------------------------------------------------------------------------------------

@dataclass
class SteadyReport:
    """What the solve did: iterations (Krylov steps, each one rate evaluation), the history
    of the check points (iteration, relative residual, momentum residual, k estimate, its
    change), whether the stop criterion was met, the timings."""
    iterations: int = 0
    converged: bool = False
    error_estimate: float | None = None
    residual: float | None = None
    momentum_residual: float | None = None
    continuity_residual: float | None = None
    history: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    stored_bytes_per_particle: float = 0.0
    levels: dict = field(default_factory=dict)
    fluid_components: int = 1
    newton_steps: int | None = None

    def describe(self) -> dict:
        return {"method": "linearised about rest; restarted GMRES, right preconditioned by "
                          "AMG on the viscous block and the lattice Schur complement with a "
                          "Darcy term (porosph.solvers.steady)",
                "iterations": self.iterations, "converged": self.converged,
                "error_estimate": self.error_estimate,
                "error_estimate_definition": "remaining relative change of k extrapolated "
                                             "from the decay of its changes between checks",
                "relative_residual": self.residual,
                "momentum_residual": self.momentum_residual,
                "momentum_residual_definition": "rms over fluid particles of |dv/dt| / |f|",
                "continuity_residual": self.continuity_residual,
                "continuity_residual_definition": "rms of (drho/dt) dx / (rho0 U_scale)",
                "stored_bytes_per_particle": self.stored_bytes_per_particle,
                "multigrid_levels": self.levels,
                "fluid_components": self.fluid_components,
                "newton_steps": self.newton_steps,
                "timings": self.timings}


class SteadySolver:
    """Solve the steady creeping flow of a prepared engine (fixed particles, no advection).

    ``solve()`` leaves the steady velocity and density in ``eng.S`` (the state the march would
    end in, to its stop criterion) and returns a :class:`SteadyReport`."""

    def __init__(self, eng, plan, fluid, geometry, k_estimate, tolerance=1e-5,
                 max_iterations=2000, check_every=10, restart=DEFAULT_RESTART, log=None):
        if not eng.fixed:
            raise ConfigError("run.solver: steady needs fixed particles (creeping or eulerian "
                              "mode) "
                              f"(this case runs mode {plan.mode!r}); use run.solver: march")
        if plan.mode not in ("creeping", "eulerian"):
            raise ConfigError(f"run.solver: steady solves the creeping and eulerian modes; "
                              f"mode {plan.mode!r} runs with run.solver: march")
        if eng.S.v.dtype != np.float64:
            raise ConfigError("run.solver: steady needs run.precision: float64 (the Krylov "
                              "products are differences of rate evaluations)")
        self.eng, self.plan, self.fluid, self.geometry = eng, plan, fluid, geometry
        self.tol, self.maxit, self.check = float(tolerance), int(max_iterations), int(check_every)
        self.restart = int(restart)
        self.log = log or (lambda msg: None)
        self.k_est = float(k_estimate)       # the a-priori k (porosph.plan.scale_permeability)
        self.boundary_name = getattr(getattr(eng, "boundary", None), "name", "?")

    # --- scaled unknowns: x = (v / V_s, (rho - rho0) / R_s), residual (a / F_s, drho / C_s)
    def _scales(self):
        eng, plan, fl = self.eng, self.plan, self.fluid
        c = plan.sound_speed
        fmag = float(np.linalg.norm(eng.P.body))
        self.Vs = max(float(plan.velocity_scale), 1e-300)
        self.Rs = fl.density * fmag * float(np.max(eng.L)) / c**2
        self.Fs = fmag
        self.Cs = fl.density * self.Vs / eng.dx

    def _rates(self, v, rho):
        S = self.eng.S
        S.v[:] = v
        S.rho[:] = rho
        self.eng.module.interact_fixed(S, self.eng.P, self.eng.ST, True)
        return S.a, S.drho

    def _pack(self, a, drho):
        return np.concatenate([a.ravel() / self.Fs, drho / self.Cs])

    def _unpack(self, x):
        nf, D = self.eng.n_fluid, self.eng.dim
        return x[:nf * D].reshape(nf, D) * self.Vs, x[nf * D:] * self.Rs

    def _permeability(self, v):
        """k = mu U / (rho0 |f|) of the velocities v (left in the engine's state)."""
        self.eng.S.v[:] = v
        fl = self.fluid
        return fl.dynamic_viscosity / (fl.density * fl.force_magnitude) \
            * self.eng.superficial_velocity()

    def _k_functional(self):
        """z -> the k of the packed unknowns z about rest, mu U / (rho0 |f|) with the particle
        volumes at rest (m / rho0): linear in z (the run's k uses each particle's own
        density; they differ by O(rho' / rho0), about 1e-9)."""
        eng, fl = self.eng, self.fluid
        nf, D = eng.n_fluid, eng.dim
        c = fl.dynamic_viscosity / (fl.density * fl.force_magnitude) \
            * eng.mass / fl.density / eng.cell_volume * self.Vs
        fdir = np.asarray(eng.force_direction, float)[:D]

        def k(z):
            return c * float(np.sum(z[:nf * D].reshape(nf, D) @ fdir))
        return k

    def _jacobian(self, v0, r0, R0, eps):
        """z -> J z about the state (v0, r0), whose packed rates are R0: the rate pass at the
        state plus h z, minus R0, over h. The step is h = eps / |z|, so that the perturbation
        is eps / sqrt(unknowns) in rms whatever z's size (the density part is linear only to
        O(perturbation))."""
        S, eng = self.eng.S, self.eng

        def matvec(z):
            zn = float(norm2(z))
            if zn == 0.0:
                return np.zeros(z.size)
            h = eps / zn
            _perturb(v0, r0, z, h, self.Vs, self.Rs, S.v, S.rho)
            eng.module.interact_fixed(S, eng.P, eng.ST, True)
            out = np.empty(R0.size)
            _difference(S.a, S.drho, R0, self.Fs, self.Cs, h, out)
            return out
        return matvec

    def _preconditioner(self, rep, advection=None):
        """M = diag(A_h^-1, S_h^-1) in the scaled unknowns, and the bytes it stores.

        With ``advection`` (the Picard operator C about the Newton iterate,
        :func:`advection_operator`) M takes the Oseen form for finite Reynolds numbers, after
        the pressure convection-diffusion preconditioner (Kay, Loghin & Wathen 2002, SIAM J.
        Sci. Comput. 24, 237; Elman, Silvester & Wathen 2014, Finite Elements and Fast
        Iterative Solvers, 2nd ed., sec. 9.2): the velocity block is -(A + C), factorised by
        incomplete LU, and the Schur part gains the convection term. From
        S = c^2 Delta_p F_p^-1 with F_p = -nu Delta_p + v . grad_p (the commutator
        approximation), S^-1 = -(nu / c^2) + (1 / c^2) (v . grad_p) Delta_p^-1, and with
        Delta_p = -L_7 / dx^2 and v . grad = -C the added term is +(dx^2 / c^2) C L_7^-1 r.
        Without it, at Re 114 on the square array at 150 across, GMRES(100) did not lower
        the Newton residual in 2,000 iterations; with the Oseen velocity block alone it
        took 1,031 iterations to 1e-2, with both 164."""
        import numba
        import scipy.sparse.linalg as spla
        eng, D, nf = self.eng, self.eng.dim, self.eng.n_fluid
        nu, c = self.fluid.nu, self.plan.sound_speed
        t0 = time.perf_counter()
        # built once per set of static data: the directions of a tensor share it
        # (porosph.engine.prepare.redirect)
        key = ("steady_preconditioner", c, nu, eng.dx, SCHUR_REGULARISATION)
        if key not in eng.shared:
            # the finest levels' products on the lattice (porosph.solvers.lattice_operator)
            Mv = VCycle(viscous_operator(eng), D,
                        finest=LatticeOperator(eng.ST, *viscous_stencil(eng)))
            L7 = site_laplacian(eng)
            Mp = VCycle(L7, 1, finest=LatticeOperator(eng.ST, *site_stencil(eng)))
            level = ComponentLevels(L7)
            pore = LatticeSchur(eng, numba.get_num_threads(), SCHUR_REGULARISATION)
            eng.shared.clear()            # one preconditioner held at a time
            eng.shared[key] = (Mv, Mp, level, pore)
        Mv, Mp, level, pore = eng.shared[key]
        velocity = None
        if advection is not None:
            K = (viscous_operator(eng) - advection).tocsc()
            velocity = spla.spilu(K, drop_tol=ILU_DROP_TOL, fill_factor=ILU_FILL_FACTOR)
            del K
        rep.timings["setup_s"] = rep.timings.get("setup_s", 0.0) + time.perf_counter() - t0
        rep.levels = {"velocity": Mv.sizes, "darcy": Mp.sizes}
        rep.fluid_components = level.count
        stored = pore.nbytes + Mv.nbytes + Mp.nbytes
        if velocity is not None:
            # the factors (values and row indices) and the convection operator
            stored += 12 * (velocity.L.nnz + velocity.U.nnz) \
                + advection.data.nbytes + advection.indices.nbytes + advection.indptr.nbytes
        darcy = (nu / c**2) * eng.dx**2 / self.k_est
        convection = eng.dx**2 / c**2
        Vs, Rs, Fs, Cs = self.Vs, self.Rs, self.Fs, self.Cs

        def precond(y):
            ra = y[:nf * D].reshape(nf, D) * Fs
            rd = y[nf * D:] * Cs
            out = np.empty(y.size)
            if velocity is None:
                out[:nf * D] = (Mv(ra) * (-1.0 / Vs)).ravel()          # A^-1 = -(-A)^-1
            else:
                out[:nf * D] = (velocity.solve(ra) * (-1.0 / Vs)).ravel()
            far = level.remove(Mp(level.remove(rd).reshape(nf, 1)).ravel())
            schur = pore(rd) + darcy * far
            if advection is not None:
                schur -= convection * (advection @ far)
            out[nf * D:] = -schur / Rs
            return out
        return precond, stored

    def solve(self) -> SteadyReport:
        if self.plan.mode == "eulerian":
            return self._solve_newton()
        return self._solve_linear()

    # --- finite Reynolds numbers: Newton-Krylov around the linear solve ----------------
    def _solve_newton(self) -> SteadyReport:
        """The eulerian mode's steady state, R(x) = 0 with the advection terms: inexact Newton
        (Dembo, Eisenstat & Steihaug 1982, SIAM J. Numer. Anal. 19, 400), each step
        J(x_k) dx = -R(x_k) solved by preconditioned GMRES, its products the engine's rate
        pass differenced about x_k (Knoll & Keyes 2004, J. Comput. Phys. 193, 357:
        Jacobian-free Newton-Krylov), to the relative residual NEWTON_FORCING or until the
        step's change of k is known to NEWTON_K_SHARE of run.tolerance (its tail estimate,
        as in the creeping solve). The first step, from rest, is the Stokes solution (the
        advection terms are quadratic: their Jacobian at rest vanishes), with the Stokes
        preconditioner; every later step takes the Oseen one about its iterate
        (_preconditioner with advection_operator). A step that raises the residual more
        than NEWTON_ACCEPT-fold is halved (backtracking, up to NEWTON_BACKTRACK times). The
        solve stops when a step changes k by less than run.tolerance and either its linear
        solve got below NEWTON_TRUST of its starting residual or the residual acceleration
        is below run.tolerance of the force; or as not converged at NEWTON_MAX_STEPS or at
        run.steady_max_iterations Krylov iterations in all."""
        eng = self.eng
        nf, D = eng.n_fluid, eng.dim
        rho0 = self.fluid.density
        self._scales()
        rep = SteadyReport()
        precond, stored = self._preconditioner(rep)
        v = np.zeros((nf, D))
        rho = np.full(nf, rho0)
        eps = 1e-3 * math.sqrt(nf * (D + 1))
        kfun = self._k_functional()

        def residual(v, rho):
            a, d = self._rates(v, rho)
            return self._pack(a, d).copy()

        R = residual(v, rho)
        r_rest = float(norm2(R))
        ts = time.perf_counter()
        total, k_last, nbytes = 0, None, 0
        for step in range(NEWTON_MAX_STEPS):
            v_base, rho_base, R_base = v.copy(), rho.copy(), R
            if step > 0:
                # the Oseen preconditioner about this iterate (from rest: the Stokes one)
                precond = None               # the last iterate's factors go first
                precond, held = self._preconditioner(rep, advection_operator(eng, v_base))
                stored = max(stored, held)

            matvec = self._jacobian(v_base, rho_base, R_base, eps)
            gm = _GMRES(matvec, precond, -R_base,
                        min(self.restart, self.maxit, nf * (D + 1)), functional=kfun)
            nbytes = max(nbytes, gm.nbytes)
            k_base = 0.0 if k_last is None else k_last       # the k of v_base
            res, last_dk, changes = 1.0, None, []
            while res > NEWTON_FORCING and total + gm.total < self.maxit:
                res = gm.step()
                if not (math.isfinite(res) and gm.start_residual < DIVERGED):
                    raise SimulationUnstable(
                        f"the steady solver's Newton step {step + 1} diverged: relative "
                        f"residual {max(res, gm.start_residual):.3g} at its iteration "
                        f"{gm.total} (boundary {self.boundary_name}); use run.solver: march")
                if gm.total % self.check:
                    continue
                # the step's change of k, linear in the iterate: once it is known to a
                # tenth of run.tolerance (the same tail estimate as the creeping solve),
                # more Krylov iterations only resolve the slow pressure modes, which leave
                # k alone
                dk = gm.functional_value()
                scale = abs(k_base + dk)
                if last_dk is not None and scale > 0:
                    changes.append(abs(dk - last_dk) / scale)
                    est = _tail_estimate(changes)
                    if est is not None and est < NEWTON_K_SHARE * self.tol:
                        break
                last_dk = dk
            total += gm.total
            dv, dr = self._unpack(gm.solution())
            r_old, lam = float(norm2(R_base)), 1.0
            for _ in range(NEWTON_BACKTRACK + 1):
                v, rho = v_base + lam * dv, rho_base + lam * dr
                R = residual(v, rho)
                if float(norm2(R)) < NEWTON_ACCEPT * r_old:
                    break
                lam *= 0.5
            else:
                raise SimulationUnstable(
                    f"the steady solver's Newton iteration stalled at step {step + 1}: every "
                    f"step along its direction at least doubles the residual "
                    f"({r_old / r_rest:.3g} of the force's); the flow may have no steady "
                    "state at this Reynolds number; use run.solver: march")
            k = self._permeability(v)
            change = abs(k - k_last) / abs(k) if k_last is not None and k != 0 else None
            now = time.perf_counter()
            momentum = float(np.sqrt(np.mean(R[:nf * D]**2) * D))    # rms |dv/dt| / |f|
            # k's error: the step's change where its linear solve acted on the residual,
            # else no less than the residual acceleration's bound (below)
            error = change if change is None or res <= NEWTON_TRUST else max(change, momentum)
            rep.history.append({"iteration": total, "newton_step": step + 1,
                                "relative_residual": float(norm2(R)) / r_rest, "k": k,
                                "momentum_residual": momentum,
                                "relative_change": change, "step_length": lam,
                                "linear_residual": res,
                                "error_estimate": error, "seconds": now - ts})
            self.log(f"porosph: steady Newton step {step + 1}: {gm.total} Krylov iterations "
                     f"(linear residual {res:.1e}), residual {float(norm2(R)) / r_rest:.2e} "
                     f"of the force's, k {k:.6g} m^2"
                     + ("" if change is None else f", change {change:.1e}")
                     + ("" if lam == 1.0 else f", step length {lam:g}"))
            k_last = k
            # a step whose Krylov space did not act on the residual (the weakly damped modes
            # of a wake near the onset of unsteady flow) says nothing of k's error; then the
            # residual acceleration bounds it: a uniform residual a changes U by k a / nu,
            # k by |a| / |f| of itself, and a non-uniform one by less
            if error is not None and error < self.tol:
                rep.converged = True
                break
            if total >= self.maxit:
                break
        rep.timings["solve_s"] = time.perf_counter() - ts
        rep.iterations = total
        rep.newton_steps = len(rep.history)
        rep.residual = float(norm2(R)) / r_rest
        rep.error_estimate = rep.history[-1]["error_estimate"] if rep.history else None
        rep.stored_bytes_per_particle = (stored + nbytes) / nf
        # the nonlinear residuals the state leaves, in the creeping solve's units
        rep.momentum_residual = float(np.sqrt(np.mean(R[:nf * D]**2) * D))
        rep.continuity_residual = float(np.sqrt(np.mean(R[nf * D:]**2)))
        self._rates(v, rho)
        return rep

    def _solve_linear(self) -> SteadyReport:
        eng = self.eng
        nf, D = eng.n_fluid, eng.dim
        rho0 = self.fluid.density
        self._scales()
        rep = SteadyReport()
        precond, stored = self._preconditioner(rep)
        v0 = np.zeros((nf, D))
        r0 = np.full(nf, rho0)
        a, d = self._rates(v0, r0)
        R0 = self._pack(a, d).copy()
        eps = 1e-3 * math.sqrt(R0.size)        # |eps z| = 1e-3 in rms (|z| = 1)

        matvec = self._jacobian(v0, r0, R0, eps)

        maxit = self.maxit
        gm = _GMRES(matvec, precond, -R0, min(self.restart, maxit, nf * (D + 1)),
                    functional=self._k_functional())
        ts = time.perf_counter()
        last_k, changes, est, below = None, [], None, 0
        t_last_log = ts
        res = 1.0
        while gm.total < maxit:
            res = gm.step()
            if not (math.isfinite(res) and gm.start_residual < DIVERGED):
                raise SimulationUnstable(
                    f"the steady solver diverged: relative residual "
                    f"{max(res, gm.start_residual):.3g} at iteration {gm.total} (boundary "
                    f"{self.boundary_name}); its preconditioner is validated with mirror walls "
                    "(docs/steady_solver.md); use boundary: mirror or run.solver: march")
            if gm.total % self.check and res > 1e-13 and gm.total < maxit:
                continue
            k = gm.functional_value()
            change = abs(k - last_k) / abs(k) if last_k is not None and k != 0 else None
            if change is not None:
                changes.append(change)
            est = _tail_estimate(changes)
            now = time.perf_counter()
            rep.history.append({"iteration": gm.total, "relative_residual": res, "k": k,
                                "relative_change": change, "error_estimate": est,
                                "seconds": now - ts})
            last_k = k
            if now - t_last_log > 5.0:
                t_last_log = now
                self.log(_progress(rep.history, self.tol, maxit))
            below = below + 1 if est is not None and est < self.tol else 0
            if below >= 2 or res < 1e-13:           # two checks in a row, or exact
                rep.converged = True
                break
        rep.timings["solve_s"] = time.perf_counter() - ts
        rep.iterations = gm.total
        rep.residual = float(res)
        rep.error_estimate = est
        # what it held: the preconditioner (AMG hierarchies, the Fourier symbol and its box)
        # and the Krylov basis (restart + 1 vectors of (d + 1) values per particle)
        rep.stored_bytes_per_particle = (stored + gm.nbytes) / nf
        # the state left in the engine: the solution, and the residuals of the linearised
        # momentum and continuity equations it leaves (J x + R0, one more evaluation)
        x = gm.solution()
        lin = matvec(x) + R0
        rep.momentum_residual = float(np.sqrt(np.mean(lin[:nf * D]**2) * D))
        rep.continuity_residual = float(np.sqrt(np.mean(lin[nf * D:]**2)))
        dv, dr = self._unpack(x)
        v, rho = dv.copy(), r0 + dr
        self._rates(v, rho)          # leaves v, rho and their rates in the engine's state
        return rep


@njit(cache=True, parallel=True)
def _perturb(v0, r0, z, h, vs, rs, v, rho):
    """The state about which a Jacobian product differences: v = v0 + (h z_v) V_s,
    rho = r0 + (h z_rho) R_s, written into the engine's arrays in one pass."""
    nf, D = v0.shape[0], v0.shape[1]
    for i in prange(nf):
        for d in range(D):
            v[i, d] = v0[i, d] + (h * z[i * D + d]) * vs
        rho[i] = r0[i] + (h * z[nf * D + i]) * rs


@njit(cache=True, parallel=True)
def _difference(a, drho, R0, fs, cs, h, out):
    """out = (packed rates - R0) / h: the accelerations over F_s, the density rates over
    C_s (the scaled residual of _pack), in one pass."""
    nf, D = a.shape[0], a.shape[1]
    for i in prange(nf):
        for d in range(D):
            k = i * D + d
            out[k] = (a[i, d] / fs - R0[k]) / h
        k = nf * D + i
        out[k] = (drho[i] / cs - R0[k]) / h


def _progress(history, tol, maxit) -> str:
    """One progress line: iteration, residual, k, error estimate and, once the estimate
    decays, the time left at its current rate."""
    h = history[-1]
    est = h["error_estimate"]
    line = (f"porosph: steady iteration {h['iteration']} residual {h['relative_residual']:.2e} "
            f"k {h['k']:.6g} m^2 error estimate {'-' if est is None else f'{est:.1e}'}")
    back = [e for e in history[:-1] if e["error_estimate"]]
    if est and back and back[0]["error_estimate"] > est and est > tol:
        b = back[0]
        rate = math.log(b["error_estimate"] / est) / (h["iteration"] - b["iteration"])
        left = min(math.log(est / tol) / rate, maxit - h["iteration"])
        per_it = h["seconds"] / max(h["iteration"], 1)
        line += f", about {left * per_it:.0f} s left"
    return line


def _tail_estimate(changes, window=ENVELOPE_WINDOW):
    """The remaining relative change of k, from its changes between checks; None until
    there are three.

    For a geometric tail with ratio q the rest is change q / (1 - q). Two readings of q,
    and the estimate is the smaller rest:
    - one by one: q the largest ratio of consecutive changes among the last three;
    - the envelope (from 2 w changes, w = ``window``): q = (max of the last w / max of the w
      before)^(1/w), and the rest max(last w) q / (1 - q).
    GMRES's iterates minimise the residual, not k's error, and each restart (every
    run.steady_restart iterations) begins a new Krylov space, so k's changes decay along an
    envelope with jumps: a jump makes the one-by-one ratio exceed 1 while the envelope
    decays, and a plateau of equal changes makes the envelope's ratio 1 while the changes
    after it fall one by one. q is capped at 0.95. On the FiberForm scan at one voxel per
    particle (832,494 particles, run.tolerance 1e-5) the one-by-one reading alone stopped k_xx
    at 380 iterations, this one at 210, 2.5e-6 from the k at 380; k_yy at 150 both."""
    if len(changes) < 3:
        return None

    def rest(last, q):
        q = min(q, 0.95)
        return last * q / (1.0 - q)
    c = changes[-3:]
    if c[-1] == 0.0:
        return 0.0
    ratios = [c[i + 1] / c[i] for i in range(2) if c[i] > 0]
    est = rest(c[-1], max(ratios) if ratios else 0.95)
    if len(changes) >= 2 * window:
        last, before = max(changes[-window:]), max(changes[-2 * window:-window])
        est = min(est, rest(last, (last / before) ** (1.0 / window) if before > 0 else 0.95))
    return est
