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

Krylov method: flexible GMRES without restart (Saad 2003, Iterative Methods for Sparse Linear
Systems, 2nd ed., Algorithm 9.6), right-preconditioned, so that the residual it minimises is
the true one. Preconditioner: block diagonal (Murphy, Golub & Wathen 2000, SIAM J. Sci.
Comput. 21, 1969),

    M = diag( A_h^-1 , S_h^-1 ),

with A_h^-1 one V-cycle of smoothed-aggregation algebraic multigrid (pyamg; Vanek, Mandel &
Brezina 1996) on the assembled fluid-fluid viscous operator plus the walls' exact viscous
diagonal (each velocity component), and S_h the Schur complement -C A^-1 G approximated at
both ends of its spectrum (Cahouet & Chabard 1988, Int. J. Numer. Meth. Fluids 8, 869, in
the form for a drag term): at the pore scale A ~ nu Laplacian gives S ~ -c^2 / nu; at scales
above the pores A ~ -nu / k gives S ~ -(c^2 k / nu) (-Laplacian), so

    S_h^-1 r = -(nu / c^2) ( r + (dx^2 / k_est) L_7^-1 r ),

L_7 the 7-point (5-point in 2D) graph Laplacian of the fluid sites, Neumann at the walls,
inverted by one AMG V-cycle, k_est the geometry's a-priori permeability.

Null spaces: the constant density is an exact null vector (the pressure level, fixed in the
march by the conserved total mass; the solver starts from rho0 and the right-hand side has
no component along it). The collocated lattice's high-wavenumber pressure modes, which the
SPH gradient hardly sees, are near-null: on the SC cell at 12^3, 537 of the 1,368 density
modes have singular values below 1e-5 of the largest, and together they carry 5.0e-4 of the
superficial velocity (benchmarks/steady_modes.py). Both the march and this solver resolve
them slowly (the march at tolerance 1e-5 stops 5e-4 below the steady state); the solver
checks k every few iterations and estimates the remaining change from the decay of its
changes (docs/steady_solver.md).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from porosph.schema import ConfigError


# --------------------------------------------------------------------------------------------
# Assembled parts of the preconditioner
# --------------------------------------------------------------------------------------------

@njit(cache=True)
def _stencil_pairs(site, n, fsite, off, per, rows, cols, kks):
    """Every (fluid i, fluid j, offset index) pair of the lattice stencil."""
    nf = fsite.shape[0]
    k = 0
    for i in range(nf):
        for kk in range(off.shape[0]):
            s0 = fsite[i, 0] + off[kk, 0]
            s1 = fsite[i, 1] + off[kk, 1]
            s2 = fsite[i, 2] + off[kk, 2]
            if s0 < 0 or s0 >= n[0]:
                if per[0] == 0:
                    continue
                s0 %= n[0]
            if s1 < 0 or s1 >= n[1]:
                if per[1] == 0:
                    continue
                s1 %= n[1]
            if s2 < 0 or s2 >= n[2]:
                if per[2] == 0:
                    continue
                s2 %= n[2]
            code = site[s0 + n[0] * (s1 + n[1] * s2)]
            if code < 0:
                continue
            rows[k] = i
            cols[k] = code
            kks[k] = kk
            k += 1
    return k


def _pairs(eng, off):
    nf = eng.n_fluid
    size = nf * off.shape[0]
    rows = np.zeros(size, np.int64)
    cols = np.zeros(size, np.int64)
    kks = np.zeros(size, np.int64)
    k = _stencil_pairs(eng.ST.site, eng.ST.n.astype(np.int64), eng.ST.fsite.astype(np.int64),
                       off.astype(np.int64), eng.P.per, rows, cols, kks)
    return rows[:k], cols[:k], kks[:k]


def viscous_operator(eng):
    """-A at rest as a sparse matrix (positive semi-definite): the fluid-fluid pairs of the
    viscous term, Morris et al. (1997) eq. (8), m 2 mu / rho0^2 r^2 F / (r^2 + eta^2), and on
    the diagonal the engine's viscous damping rate lambda_i, walls included (the boundary
    model's share of it, ``viscous_diagonal``); the walls' off-diagonal couplings (ghost
    velocities) are left to the Krylov method."""
    import scipy.sparse as sp
    ST, P = eng.ST, eng.P
    rows, cols, kks = _pairs(eng, ST.off)
    coef = P.m * 2.0 * P.mu / P.rho0 ** 2
    vals = coef * ST.rr2[kks] * ST.F[kks] / (ST.rr2[kks] + P.eta2)     # F < 0: off-diagonal
    lam = np.zeros(eng.n_fluid)
    eng.module.viscous_diagonal(eng.S, P, lam)
    nf = eng.n_fluid
    return (sp.csr_matrix((vals, (rows, cols)), shape=(nf, nf)) + sp.diags(lam)).tocsr()


def site_laplacian(eng):
    """The graph Laplacian of the fluid sites over the 2d unit offsets (Neumann at the walls),
    shifted by 1e-8 of its diagonal so that the constant is not an exact null vector."""
    import scipy.sparse as sp
    dim = eng.dim
    off = np.zeros((2 * dim, 3), np.int64)
    for d in range(dim):
        off[2 * d, d] = 1
        off[2 * d + 1, d] = -1
    rows, cols, _ = _pairs(eng, off)
    nf = eng.n_fluid
    adj = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(nf, nf))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    return (sp.diags(deg * (1.0 + 1e-8) + 1e-12) - adj).tocsr()


# --------------------------------------------------------------------------------------------
# Flexible GMRES
# --------------------------------------------------------------------------------------------

class _FGMRES:
    """Flexible GMRES(m) without restart (Saad 2003, Alg. 9.6) for J y = b, right
    preconditioned; modified Gram-Schmidt with one reorthogonalisation. ``solution()`` forms
    the current iterate at any step (for the physical stop criterion)."""

    def __init__(self, matvec, precond, b, maxit):
        self.matvec, self.precond = matvec, precond
        self.maxit = maxit
        self.V, self.Z = [], []              # grown one vector per step, not allocated ahead
        self.H = np.zeros((maxit + 1, maxit))
        self.cs = np.zeros(maxit)
        self.sn = np.zeros(maxit)
        self.g = np.zeros(maxit + 1)
        self.beta = float(np.linalg.norm(b))
        self.g[0] = self.beta
        self.V.append(b / self.beta if self.beta > 0 else b.copy())
        self.j = 0

    def step(self) -> float:
        """One Arnoldi step; returns the relative residual norm ||b - J y|| / ||b||."""
        j, H, V = self.j, self.H, self.V
        self.Z.append(self.precond(V[j]))
        w = self.matvec(self.Z[j])
        for _ in range(2):
            for i in range(j + 1):
                hij = float(w @ V[i])
                H[i, j] += hij
                w -= hij * V[i]
        H[j + 1, j] = float(np.linalg.norm(w))
        V.append(w / H[j + 1, j] if H[j + 1, j] > 0 else w)
        for i in range(j):
            t = self.cs[i] * H[i, j] + self.sn[i] * H[i + 1, j]
            H[i + 1, j] = -self.sn[i] * H[i, j] + self.cs[i] * H[i + 1, j]
            H[i, j] = t
        den = math.hypot(H[j, j], H[j + 1, j])
        self.cs[j], self.sn[j] = H[j, j] / den, H[j + 1, j] / den
        H[j, j], H[j + 1, j] = den, 0.0
        self.g[j + 1] = -self.sn[j] * self.g[j]
        self.g[j] = self.cs[j] * self.g[j]
        self.j += 1
        return abs(self.g[j + 1]) / self.beta if self.beta > 0 else 0.0

    def solution(self) -> np.ndarray:
        k = self.j
        if k == 0:
            return np.zeros(self.V[0].size)
        from scipy.linalg import solve_triangular
        y = solve_triangular(self.H[:k, :k], self.g[:k])
        out = np.zeros(self.V[0].size)
        for zi, yi in zip(self.Z, y):
            out += yi * zi
        return out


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

    def describe(self) -> dict:
        return {"method": "linearised about rest; flexible GMRES, right preconditioned by "
                          "AMG on the viscous block and a Cahouet-Chabard Schur complement "
                          "(porosph.solvers.steady)",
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
                "timings": self.timings}


class SteadySolver:
    """Solve the steady creeping flow of a prepared engine (fixed particles, no advection).

    ``solve()`` leaves the steady velocity and density in ``eng.S`` (the state the march would
    end in, to its stop criterion) and returns a :class:`SteadyReport`."""

    def __init__(self, eng, plan, fluid, geometry, k_estimate, tolerance=1e-5,
                 max_iterations=2000, check_every=10, log=None):
        if not eng.fixed:
            raise ConfigError("run.solver: steady needs the fixed-particle creeping mode "
                              f"(this case runs mode {plan.mode!r}); use run.solver: march")
        if plan.mode != "creeping":
            raise ConfigError(f"run.solver: steady solves the creeping mode; mode "
                              f"{plan.mode!r} runs with run.solver: march")
        if eng.S.v.dtype != np.float64:
            raise ConfigError("run.solver: steady needs run.precision: float64 (the Krylov "
                              "products are differences of rate evaluations)")
        self.eng, self.plan, self.fluid, self.geometry = eng, plan, fluid, geometry
        self.tol, self.maxit, self.check = float(tolerance), int(max_iterations), int(check_every)
        self.log = log or (lambda msg: None)
        self.k_est = float(k_estimate)       # the a-priori k (porosph.plan.scale_permeability)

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

    def solve(self) -> SteadyReport:
        import pyamg
        eng, P = self.eng, self.eng.P
        nf, D = eng.n_fluid, eng.dim
        rho0 = self.fluid.density
        nu = self.fluid.nu
        c = self.plan.sound_speed
        self._scales()
        rep = SteadyReport()
        t0 = time.perf_counter()
        Lv = viscous_operator(eng)
        Lp = site_laplacian(eng)
        mlv = pyamg.smoothed_aggregation_solver(Lv, symmetry="symmetric", max_coarse=500)
        mlp = pyamg.smoothed_aggregation_solver(Lp, symmetry="symmetric", max_coarse=500)
        Mv, Mp = mlv.aspreconditioner(cycle="V"), mlp.aspreconditioner(cycle="V")
        rep.timings["setup_s"] = time.perf_counter() - t0
        stored = sum(l.A.data.nbytes + l.A.indices.nbytes + l.A.indptr.nbytes
                     for ml in (mlv, mlp) for l in ml.levels)
        stored += sum(getattr(l, name).data.nbytes + getattr(l, name).indices.nbytes
                      for ml in (mlv, mlp) for l in ml.levels[:-1] for name in ("P", "R")
                      if hasattr(l, name))
        darcy = eng.dx**2 / self.k_est
        Vs, Rs, Fs, Cs = self.Vs, self.Rs, self.Fs, self.Cs

        def precond(y):
            ra = y[:nf * D].reshape(nf, D) * Fs
            rd = y[nf * D:] * Cs
            dv = np.empty((nf, D))
            for d in range(D):
                dv[:, d] = -(Mv @ np.ascontiguousarray(ra[:, d]))      # A^-1 = -(-A)^-1
            drho = -(nu / c**2) * (rd + darcy * (Mp @ rd))
            return np.concatenate([(dv / Vs).ravel(), drho / Rs])

        v0 = np.zeros((nf, D))
        r0 = np.full(nf, rho0)
        a, d = self._rates(v0, r0)
        R0 = self._pack(a, d).copy()
        eps = 1e-3 * math.sqrt(R0.size)        # |eps z| = 1e-3 in rms (|z| = 1)

        def matvec(z):
            dv, dr = self._unpack(eps * z)
            a, d = self._rates(v0 + dv, r0 + dr)
            return (self._pack(a, d) - R0) / eps

        maxit = min(self.maxit, nf * (D + 1))
        gm = _FGMRES(matvec, precond, -R0, maxit)
        ts = time.perf_counter()
        last_k, changes, est = None, [], None
        mu, F = self.fluid.dynamic_viscosity, self.fluid.force_magnitude
        t_last_log = ts
        while gm.j < maxit:
            res = gm.step()
            if gm.j % self.check and res > 1e-13 and gm.j < maxit:
                continue
            x = gm.solution()
            dv, dr = self._unpack(x)
            eng.S.v[:] = dv
            eng.S.rho[:] = r0 + dr
            k = mu / (rho0 * F) * eng.superficial_velocity()
            change = abs(k - last_k) / abs(k) if last_k is not None and k != 0 else None
            if change is not None:
                changes.append(change)
            est = _tail_estimate(changes)
            rec = {"iteration": gm.j, "relative_residual": res, "k": k,
                   "relative_change": change, "error_estimate": est,
                   "seconds": time.perf_counter() - ts}
            rep.history.append(rec)
            last_k = k
            now = time.perf_counter()
            if now - t_last_log > 5.0:
                t_last_log = now
                self.log(f"porosph: steady iteration {gm.j} residual {res:.2e} k {k:.6g} m^2 "
                         f"error estimate {est if est is None else f'{est:.1e}'}")
            if (est is not None and est < self.tol) or res < 1e-13:
                rep.converged = True
                break
        rep.timings["solve_s"] = time.perf_counter() - ts
        rep.iterations = gm.j
        rep.residual = float(res)
        rep.error_estimate = est
        # what the basis held: the AMG hierarchies and the two Krylov vectors per iteration
        rep.stored_bytes_per_particle = (stored + 8 * (2 * gm.j + 1) * (D + 1) * nf) / nf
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


def _tail_estimate(changes):
    """The remaining relative change of k, from its changes between checks: for a geometric
    tail with ratio q (the mean ratio of the last three changes, capped at 0.95) the rest is
    change q / (1 - q); None until there are three changes."""
    if len(changes) < 3:
        return None
    c = changes[-3:]
    if c[-1] == 0.0:
        return 0.0
    ratios = [c[i + 1] / c[i] for i in range(2) if c[i] > 0]
    q = min(max(ratios) if ratios else 0.95, 0.95)
    return c[-1] * q / (1.0 - q)
