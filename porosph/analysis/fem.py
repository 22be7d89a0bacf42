"""Independent reference: Stokes flow through a 2D periodic cell of cylinders by finite
elements (Taylor-Hood P2-P1, scikit-fem), meshed with gmsh with periodic node matching.

Solves  -mu lap(u) + grad(p) = rho f,  div(u) = 0  in the pore space of the periodic cell,
u = 0 on the cylinder surfaces, u and p periodic on the cell faces. The permeability is
k = mu U / (rho |f|) with U the superficial velocity (Darcy's law for force-driven flow).

Optional dependencies: ``pip install 'porosph[fem]'`` (scikit-fem, gmsh).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FEMSolution:
    permeability: float
    superficial_velocity: float
    n_unknowns: int
    mesh_size: float
    basis: object
    u: np.ndarray
    cell: tuple
    method: str = "stokes"             # stokes, picard or newton (continued in the force)

    def velocity_at(self, points):
        """FEM velocity at points (n, 2); NaN where a point is outside the meshed pore space
        (between a cylinder and its polygonal mesh boundary)."""
        pts = np.asarray(points, dtype=float)
        out = np.full((pts.shape[0], 2), np.nan)
        finder = self.basis.mesh.element_finder()
        ok = np.zeros(pts.shape[0], bool)
        for chunk in np.array_split(np.arange(pts.shape[0]), max(1, pts.shape[0] // 2000)):
            try:
                finder(pts[chunk, 0], pts[chunk, 1])
                ok[chunk] = True
            except ValueError:       # some point outside: find which, one by one
                for i in chunk:
                    try:
                        finder(pts[i:i + 1, 0], pts[i:i + 1, 1])
                        ok[i] = True
                    except ValueError:
                        pass
        if ok.any():
            vals = self.basis.probes(pts[ok].T) @ self.u    # component-major: x then y
            n = int(ok.sum())
            out[ok, 0] = vals[:n]
            out[ok, 1] = vals[n:]
        return out


def _mesh(Lx, Ly, centres, a, hmax, hmin):
    import gmsh
    gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("cell")
        occ = gmsh.model.occ
        rect = occ.addRectangle(0, 0, 0, Lx, Ly)
        disks = []
        for cx, cy in centres:
            for sx in (-Lx, 0, Lx):
                for sy in (-Ly, 0, Ly):
                    x, y = cx + sx, cy + sy
                    if -a < x < Lx + a and -a < y < Ly + a:
                        disks.append((2, occ.addDisk(x, y, 0, a, a)))
        occ.cut([(2, rect)], disks)
        occ.synchronize()
        eps = 1e-7 * max(Lx, Ly)

        def curves_on(axis, value):
            lo = [-eps, -eps, -eps]
            hi = [Lx + eps, Ly + eps, eps]
            lo[axis] = value - eps
            hi[axis] = value + eps
            return [t for d, t in gmsh.model.getEntitiesInBoundingBox(*lo, *hi, dim=1)]

        for axis, L in ((0, Lx), (1, Ly)):
            src, dst = curves_on(axis, 0.0), curves_on(axis, L)
            shift = [0.0, 0.0, 0.0]
            shift[axis] = L
            pairs = []
            for t in dst:
                bb = np.array(gmsh.model.getBoundingBox(1, t))
                for s in src:
                    bs = np.array(gmsh.model.getBoundingBox(1, s))
                    if np.allclose(bs[:3] + shift, bb[:3], atol=10 * eps) and \
                            np.allclose(bs[3:] + shift, bb[3:], atol=10 * eps):
                        pairs.append((t, s))
            if len(pairs) != len(dst) or len(dst) != len(src):
                raise RuntimeError("could not match periodic faces of the FEM cell")
            T = [1, 0, 0, shift[0], 0, 1, 0, shift[1], 0, 0, 1, 0, 0, 0, 0, 1]
            gmsh.model.mesh.setPeriodic(1, [p[0] for p in pairs], [p[1] for p in pairs], T)
        # Mesh size: hmin on the cylinders, growing to hmax away from them.
        walls = [t for d, t in gmsh.model.getEntities(1)
                 if t not in curves_on(0, 0) + curves_on(0, Lx) + curves_on(1, 0)
                 + curves_on(1, Ly)]
        f = gmsh.model.mesh.field
        dist = f.add("Distance")
        f.setNumbers(dist, "CurvesList", walls)
        f.setNumber(dist, "Sampling", 400)
        th = f.add("Threshold")
        f.setNumber(th, "InField", dist)
        f.setNumber(th, "SizeMin", hmin)
        f.setNumber(th, "SizeMax", hmax)
        f.setNumber(th, "DistMin", 0.0)
        f.setNumber(th, "DistMax", 0.25 * min(Lx, Ly))
        f.setAsBackgroundMesh(th)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        etypes, etags, enodes = gmsh.model.mesh.getElements(2)
        tri = np.asarray(enodes[list(etypes).index(2)], dtype=np.int64).reshape(-1, 3)
    finally:
        gmsh.finalize()
    index = {int(t): i for i, t in enumerate(tags)}
    p = coords.reshape(-1, 3)[:, :2].T.copy()
    t = np.vectorize(index.get)(tri).T
    used = np.unique(t)
    remap = -np.ones(p.shape[1], np.int64)
    remap[used] = np.arange(used.size)
    return p[:, used], remap[t]


def _periodic_map(locs, Lx, Ly, tol, match_tol=None):
    """Index map sending every DOF on x = Lx or y = Ly to its image on x = 0 / y = 0
    (nearest-neighbour matching, so round-off in the node coordinates cannot split a pair)."""
    from scipy.spatial import cKDTree
    x, y = locs
    tree = cKDTree(locs.T)
    target = np.arange(locs.shape[1])
    move = (np.abs(x - Lx) < tol) | (np.abs(y - Ly) < tol)
    img = locs[:, move].copy()
    img[0, np.abs(img[0] - Lx) < tol] = 0.0
    img[1, np.abs(img[1] - Ly) < tol] = 0.0
    d, j = tree.query(img.T)
    if np.any(d > (match_tol or tol)):
        raise RuntimeError("periodic DOF without a partner: the mesh is not periodic "
                           f"(largest mismatch {d.max():.3g} m)")
    target[move] = j
    return target


def _condensation(m, bu, bp, Lx, Ly, hmax):
    """The map T from the free DOFs to all DOFs: no slip on every boundary facet that is not
    on the cell faces, periodic condensation of the velocity (per component) and pressure
    DOFs, the pressure gauge p = 0 at one node. Returns (T, number of free DOFs)."""
    import scipy.sparse as sp
    gtol = 1e-8 * max(Lx, Ly)
    mid = m.p[:, m.facets].mean(axis=1)
    on_cell = ((np.abs(mid[0]) < gtol) | (np.abs(mid[0] - Lx) < gtol)
               | (np.abs(mid[1]) < gtol) | (np.abs(mid[1] - Ly) < gtol))
    wall_facets = np.intersect1d(m.boundary_facets(), np.flatnonzero(~on_cell))
    fixed = bu.get_dofs(wall_facets).all()
    tu = np.empty(bu.N, np.int64)
    for comp in bu.split_indices():
        loc = bu.doflocs[:, comp]
        tu[comp] = comp[_periodic_map(loc, Lx, Ly, 1e-7 * max(Lx, Ly), 1e-3 * hmax)]
    tp = _periodic_map(bp.doflocs, Lx, Ly, 1e-7 * max(Lx, Ly), 1e-3 * hmax)
    target = np.concatenate([tu, bu.N + tp])
    keep = np.setdiff1d(np.unique(target), fixed)
    keep = keep[keep != bu.N + tp[0]]            # pressure gauge: p = 0 at one node
    col = -np.ones(bu.N + bp.N, np.int64)
    col[keep] = np.arange(keep.size)
    rows = np.arange(bu.N + bp.N)
    sel = col[target] >= 0
    T = sp.csr_matrix((np.ones(sel.sum()), (rows[sel], col[target][sel])),
                      shape=(bu.N + bp.N, keep.size))
    return T, keep.size


class PeriodicCell:
    """The Taylor-Hood (P2-P1) discretisation of the periodic cell [0, Lx] x [0, Ly] with
    cylinders of the given radius at ``centres`` (their periodic images included): no slip on
    the cylinders, u and p periodic on the cell faces, the pressure gauge at one node. Unknowns
    are the condensed (free) DOFs x = [u; p]; the steady equations are

        R(x) = K x + N(x) - b = 0,   K = [[A, -B^T], [-B, 0]],   N(x) = [C(u) u; 0],

    A the viscous form mu grad u : grad v, B the divergence form, C(w) u the convection form
    rho ((w . grad) u) . v, b the load rho f . v; the time-dependent ones M dx/dt = -R(x) with
    M = [[rho u . v, 0], [0, 0]] (the pressure a Lagrange multiplier)."""

    def __init__(self, Lx, Ly, centres, radius, mu=1e-3, rho=1000.0, mesh_size=None):
        import scipy.sparse as sp
        from skfem import (Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector,
                           MeshTri, asm, bmat)
        from skfem.helpers import ddot, div, dot, grad
        self.Lx, self.Ly, self.mu, self.rho = float(Lx), float(Ly), float(mu), float(rho)
        self.hmax = mesh_size or min(Lx, Ly) / 30
        p, t = _mesh(Lx, Ly, centres, radius, self.hmax, self.hmax / 3)
        m = MeshTri(np.ascontiguousarray(p), np.ascontiguousarray(t))
        self.bu = Basis(m, ElementVector(ElementTriP2()), intorder=4)
        self.bp = Basis(m, ElementTriP1(), intorder=4)
        nu_, np_ = self.bu.N, self.bp.N

        @BilinearForm
        def visc(u, v, w):
            return mu * ddot(grad(u), grad(v))

        @BilinearForm
        def divf(u, q, w):
            return div(u) * q

        @BilinearForm
        def mass(u, v, w):
            return rho * dot(u, v)

        B = asm(divf, self.bu, self.bp)
        K = bmat([[asm(visc, self.bu), -B.T], [-B, None]], "csr")
        self.T, self.n_dofs = _condensation(m, self.bu, self.bp, Lx, Ly, self.hmax)
        self.Kr = (self.T.T @ K @ self.T).tocsc()
        M = bmat([[asm(mass, self.bu), None], [None, sp.csr_matrix((np_, np_))]], "csr")
        self.Mr = (self.T.T @ M @ self.T).tocsc()
        self._zero_p = sp.csr_matrix((np_, np_))

        @BilinearForm
        def convection(u, v, w):
            # rho ((w . grad) u) . v: the advecting field w given
            gu = grad(u)
            c0 = gu[0, 0] * w["w"][0] + gu[0, 1] * w["w"][1]
            c1 = gu[1, 0] * w["w"][0] + gu[1, 1] * w["w"][1]
            return rho * (c0 * v[0] + c1 * v[1])

        @BilinearForm
        def reaction(u, v, w):
            # rho ((u . grad) w) . v: the advected field w given (Newton's second term)
            g = grad(w["w"])
            return rho * ((g[0, 0] * u[0] + g[0, 1] * u[1]) * v[0]
                          + (g[1, 0] * u[0] + g[1, 1] * u[1]) * v[1])

        self._convection, self._reaction = convection, reaction
        self.nu_full = nu_

    def _reduced(self, form, x):
        """T^T [[form(u(x)), 0], [0, 0]] T for a convection-type form."""
        from skfem import asm, bmat
        u = (self.T @ x)[:self.nu_full]
        C = asm(form, self.bu, w=self.bu.interpolate(u))
        return self.T.T @ bmat([[C, None], [None, self._zero_p]], "csr") @ self.T

    def load(self, force):
        """b: the load of the body force (m/s^2) on the free DOFs."""
        from skfem import LinearForm, asm
        f = np.asarray(force, float)
        rho = self.rho

        @LinearForm
        def load(v, w):
            return rho * (f[0] * v[0] + f[1] * v[1])

        return self.T.T @ np.concatenate([asm(load, self.bu), np.zeros(self.bp.N)])

    def stokes(self, force):
        from scipy.sparse.linalg import spsolve
        return spsolve(self.Kr, self.load(force))

    def residual(self, x, b):
        return self.Kr @ x + self._reduced(self._convection, x) @ x - b

    def jacobian(self, x):
        """dR/dx at x: K + C(u) + the reaction term rho ((. . grad) u)."""
        return (self.Kr + self._reduced(self._convection, x)
                + self._reduced(self._reaction, x)).tocsc()

    def picard(self, force, x=None, tol=1e-10, max_iter=50):
        """Steady Navier-Stokes by Picard iteration on rho (w . grad) u, w the previous
        iterate; RuntimeError where it does not converge."""
        from scipy.sparse.linalg import spsolve
        b = self.load(force)
        x = self.stokes(force) if x is None else x
        for _ in range(max_iter):
            xn = spsolve((self.Kr + self._reduced(self._convection, x)).tocsc(), b)
            change = _velocity_change(self, xn, x)
            x = xn
            if change < tol:
                return x
        raise RuntimeError(f"Navier-Stokes Picard iteration did not converge "
                           f"(change {change:.2e} after {max_iter} iterations)")

    def newton(self, force, x=None, tol=1e-10, max_iter=30):
        """Steady Navier-Stokes by Newton's method from x (Stokes flow if None): quadratic
        convergence near the solution, so a continuation in the force (each solve from the
        last one's state) follows the steady branch past where Picard's iteration stops
        converging, stable or not. Returns (x, iterations); RuntimeError where the update
        does not fall below ``tol`` (relative, velocity) in ``max_iter`` iterations."""
        from scipy.sparse.linalg import spsolve
        b = self.load(force)
        x = self.stokes(force) if x is None else np.array(x, float)
        for it in range(1, max_iter + 1):
            dx = spsolve(self.jacobian(x), -self.residual(x, b))
            x = x + dx
            if _velocity_change(self, x, x - dx) < tol:
                return x, it
        raise RuntimeError(f"Navier-Stokes Newton iteration did not converge in {max_iter} "
                           f"iterations (force {np.linalg.norm(force):.3g} m/s^2)")

    def continued(self, force, x=None, tol=1e-10, depth=6):
        """Newton's steady state at ``force`` (from x, or the Stokes flow), reached by
        continuation where a direct Newton solve does not converge: the state at half the
        force (itself by continuation, at most ``depth`` halvings) is the start. Returns
        (x, Newton iterations in all); RuntimeError where even the smallest step fails."""
        try:
            return self.newton(force, x, tol=tol)
        except RuntimeError:
            if depth == 0:
                raise
        half = tuple(0.5 * np.asarray(force, float))
        xh, n1 = self.continued(half, x, tol=tol, depth=depth - 1)
        xf, n2 = self.newton(force, xh, tol=tol)
        return xf, n1 + n2

    def superficial_velocity(self, x, direction):
        """U = (1 / |cell|) int u . e over the pore space, e the unit ``direction``."""
        from skfem import Functional
        e = np.asarray(direction, float) / np.linalg.norm(direction)

        @Functional
        def along(w):
            return w["u"][0] * e[0] + w["u"][1] * e[1]

        u = (self.T @ x)[:self.nu_full]
        return float(along.assemble(self.bu, u=self.bu.interpolate(u))) / (self.Lx * self.Ly)

    def eigenvalues(self, x, shifts, k=6, tol=1e-7, maxiter=100):
        """The eigenvalues lambda of the steady state x's linearisation, M dx'/dt = -J x'
        (a perturbation grows as exp(lambda t): unstable where Re lambda > 0), the k nearest
        each shift s (1/s; complex for oscillatory modes), by shift-and-invert Arnoldi
        (scipy's ARPACK) on (-J - s M)^-1 M, whose eigenvalues are 1 / (lambda - s): the
        pressure's infinite eigenvalues map to 0 and are not found (Cliffe, Spence & Tavener
        2000, Acta Numerica 9, 39, sec. 4.3). Returns one array, largest real part first,
        duplicates (within 1e-6 relative) merged; a shift whose Arnoldi iteration does
        not converge in ``maxiter`` restarts adds the eigenvalues that did."""
        from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs, splu
        A = -self.jacobian(x)
        found = []
        for s in shifts:
            dtype = float if np.imag(s) == 0 else complex
            s = s.real if dtype is float else s
            M = self.Mr.astype(dtype)
            lu = splu((A.astype(dtype) - s * M).tocsc(), permc_spec="COLAMD")
            op = LinearOperator(A.shape, matvec=lambda v, lu=lu, M=M: lu.solve(M @ v),
                                dtype=dtype)
            try:
                mu_ = eigs(op, k=k, which="LM", return_eigenvectors=False, tol=tol,
                           maxiter=maxiter, ncv=max(4 * k, 20))
            except ArpackNoConvergence as e:      # those that converged
                mu_ = np.asarray(e.eigenvalues)
            found.extend(s + 1.0 / mu_[np.abs(mu_) > 0])
        lam = np.array(found, complex)
        lam = lam[np.argsort(-lam.real)]
        keep = []
        for z in lam:
            if all(abs(z - w) > 1e-6 * max(abs(z), 1e-30) for w in keep):
                keep.append(z)
        return np.array(keep)


def _velocity_change(cell, x_new, x_old):
    du = (cell.T @ (x_new - x_old))[:cell.nu_full]
    u = (cell.T @ x_new)[:cell.nu_full]
    return float(np.linalg.norm(du) / np.linalg.norm(u))


def solve_cell(Lx, Ly, centres, radius, mu=1e-3, rho=1000.0, force=(1e-4, 0.0),
               mesh_size=None, inertia: bool = False, tol: float = 1e-10,
               max_iter: int = 50, picard: bool = True) -> FEMSolution:
    """Stokes flow through the periodic cell [0, Lx] x [0, Ly] with cylinders of the given
    radius at ``centres`` (their periodic images included). ``inertia=True`` solves the
    steady Navier-Stokes equations instead, for cases outside the creeping regime: Picard
    iteration on rho (w . grad) u (w the previous iterate), and where that does not converge
    Newton's method continued in the force (:meth:`PeriodicCell.continued`), which follows
    the steady branch up to and past the onset of unsteady flow (directly with
    ``picard=False``, which saves Picard's iterations where they are known not to converge);
    ``method`` says which."""
    cell = PeriodicCell(Lx, Ly, centres, radius, mu, rho, mesh_size)
    method = "stokes"
    x = None if inertia else cell.stokes(force)
    if inertia and picard:
        try:
            x, method = cell.picard(force, tol=tol, max_iter=max_iter), "picard"
        except RuntimeError:               # no convergence: Newton's method below
            pass
    if x is None:
        x, _ = cell.continued(force, tol=tol)
        method = "newton (continued in the force)"
    f = np.asarray(force, float)
    U = cell.superficial_velocity(x, f)
    k = mu * U / (rho * np.linalg.norm(f))
    return FEMSolution(k, U, cell.n_dofs, cell.hmax, cell.bu, (cell.T @ x)[:cell.nu_full],
                       (Lx, Ly), method)


def fem_reference(geometry, mu, rho, force, mesh_size=None, inertia=False, picard=True):
    """The FEM solution of a cylinder-array geometry's cell (porosph.geometry.cylinders):
    :func:`solve_cell` on its cell, centres and radius."""
    return solve_cell(geometry.L, geometry.Ly, [tuple(c) for c in geometry.centres], geometry.a,
                      mu, rho, force, mesh_size, inertia=inertia, picard=picard)
