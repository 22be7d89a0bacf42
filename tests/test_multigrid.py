"""The steady solver's compiled parts: the multi-vector V-cycle is a good preconditioner of
the viscous operator, acts on each vector as on that vector alone, and the Krylov products do
not depend on the thread count."""
from __future__ import annotations

import numpy as np
import pytest


def _viscous_operator():
    import porosph as pph
    from porosph.solvers.steady import viscous_operator
    cfg = {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                        "cell_size": 1e-3},
           "resolution": 40, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01},
           "kernel": "wendland_c2", "boundary": "mirror"}
    sim = pph.Simulation.from_config(cfg)
    return viscous_operator(sim.prepare())


@pytest.fixture(scope="module")
def operator():
    return _viscous_operator()


def test_vcycle_preconditions_conjugate_gradients(operator):
    """CG to 1e-8 on the viscous operator of a cylinder array (40 across, about 1,250 fluid
    particles): the V-cycle cuts the iterations several fold against Jacobi."""
    import scipy.sparse.linalg as spla
    from porosph.solvers.multigrid import VCycle
    A = operator
    n = A.shape[0]
    b = np.cos(np.arange(n) * 0.37)
    V = VCycle(A, 1)
    counts = {}
    for name, M in (("vcycle", spla.LinearOperator((n, n), lambda v: V(v.reshape(n, 1)).ravel())),
                    ("jacobi", spla.LinearOperator((n, n), lambda v: v / A.diagonal()))):
        it = [0]
        x, info = spla.cg(A, b, M=M, rtol=1e-8, maxiter=2000,
                          callback=lambda xk: it.__setitem__(0, it[0] + 1))
        assert info == 0
        assert np.linalg.norm(A @ x - b) <= 1.1e-8 * np.linalg.norm(b)
        counts[name] = it[0]
    assert counts["vcycle"] * 3 <= counts["jacobi"], counts
    assert counts["vcycle"] <= 30, counts


def test_vcycle_of_a_block_is_the_cycle_of_each_column(operator):
    from porosph.solvers.multigrid import VCycle
    A = operator
    n = A.shape[0]
    V1 = VCycle(A, 1)
    # 2 and 3 components have compiled paths of their own, 4 the general one
    for k in (2, 3, 4):
        B = np.stack([np.sin(np.arange(n) * 0.1 * (c + 1)) for c in range(k)], axis=1)
        X = VCycle(A, k)(B)
        for c in range(k):
            assert np.array_equal(X[:, c], V1(B[:, c:c + 1])[:, 0]), (k, c)
    B = np.stack([np.sin(np.arange(n) * 0.1 * (c + 1)) for c in range(3)], axis=1)
    V3 = VCycle(A, 3)
    X = V3(B)
    # linear: the preconditioner GMRES needs is a fixed linear map
    Y = V3(2.0 * B + X)
    assert np.allclose(Y, 2.0 * X + V3(X), rtol=1e-12, atol=1e-12 * np.abs(Y).max())
    with pytest.raises(ValueError, match="3 vectors"):
        V3(B[:, :2])


def test_krylov_products_do_not_depend_on_the_thread_count():
    import numba
    from porosph.solvers.multigrid import basis_combine, basis_dots, norm2
    rng = np.random.default_rng(1)
    V = rng.standard_normal((7, 10_001))
    w = rng.standard_normal(10_001)
    before = numba.get_num_threads()
    got = []
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            h = np.empty(7)
            basis_dots(V, 7, w, h)
            z = w.copy()
            basis_combine(V, 7, h, z, -1.0)
            got.append((h, z, norm2(z)))
    finally:
        numba.set_num_threads(before)
    h, z, nz = got[0]
    assert np.allclose(h, V @ w, rtol=1e-12)
    assert nz == pytest.approx(np.linalg.norm(w - h @ V), rel=1e-12)
    for h2, z2, nz2 in got[1:]:
        assert np.array_equal(h, h2) and np.array_equal(z, z2) and nz == nz2


def _prepared(cfg):
    import porosph as pph
    return pph.Simulation.from_config(cfg).prepare()


def _lattice_cases(tmp_path):
    img = np.full((10, 11, 12), 200, np.uint8)           # (z, y, x): a random CT sample
    rng = np.random.default_rng(3)
    img[rng.random(img.shape) < 0.7] = 10
    np.save(tmp_path / "pores.npy", img)
    fluid3 = {"body_force": [1.0, 0.0, 0.0], "reynolds": 0.01}
    return {
        # 2D periodic array; plates: a closed axis (the walls pad with solid)
        "cylinders 2D": {"dimension": 2, "geometry": {"type": "cylinders", "solid_fraction": 0.2,
                                                      "cell_size": 1e-3},
                         "resolution": 12, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}},
        "plates 2D": {"dimension": 2, "geometry": {"type": "plates", "gap": 1e-3},
                      "resolution": 10, "fluid": {"body_force": [1.0, 0.0], "reynolds": 0.01}},
        # a small periodic cell: the stencil's reach takes images across every face
        "SC 10^3": {"dimension": 3, "geometry": {"type": "lattice", "lattice": "sc",
                                                "cell_size": 1e-3, "porosity": 0.8},
                   "resolution": 10, "fluid": fluid3},
        "CT": {"dimension": 3, "geometry": {"type": "ct", "path": str(tmp_path / "pores.npy"),
                                            "voxel_size": 1e-5, "threshold": 100},
               "fluid": fluid3},
    }


def test_lattice_operator_is_the_assembled_operator(tmp_path):
    """The matrix-free stencil products (porosph.solvers.lattice_operator) equal the sparse
    matrices they replace on the finest levels, for the viscous operator and the site
    Laplacian, on periodic and closed axes, in 2D and 3D, for 1 to 3 vectors, with and
    without the added B (also in place)."""
    from porosph.solvers.lattice_operator import LatticeOperator
    from porosph.solvers.steady import (site_laplacian, site_stencil, viscous_operator,
                                        viscous_stencil)
    rng = np.random.default_rng(0)
    for name, cfg in _lattice_cases(tmp_path).items():
        eng = _prepared(cfg)
        for assembled, stencil in ((viscous_operator, viscous_stencil),
                                   (site_laplacian, site_stencil)):
            A = assembled(eng)
            op = LatticeOperator(eng.ST, *stencil(eng))
            n = A.shape[0]
            for k in (1, 2, 3):
                X = rng.standard_normal((n, k))
                B = rng.standard_normal((n, k))
                want = A @ X
                scale = np.abs(want).max()
                Y = np.empty((n, k))
                op.product(X, Y, Y, 1.0, 0.0)
                assert np.abs(Y - want).max() <= 1e-13 * scale, (name, assembled.__name__, k)
                op.product(X, Y, B, -2.0, 0.5)
                assert np.abs(Y - (-2.0 * want + 0.5 * B)).max() <= 1e-13 * scale
                Y = B.copy()
                op.product(X, Y, Y, 1.0, 1.0)                   # in place: Y += A X
                assert np.abs(Y - (want + B)).max() <= 1e-13 * scale
            assert np.allclose(op @ X[:, 0], want[:, 0], rtol=0, atol=1e-13 * scale)


def test_lattice_operator_refuses_offsets_beyond_the_widened_map(tmp_path):
    """An offset that reaches past the site map's periodic images would read another row's
    values: it is refused when the operator is built."""
    import pytest

    from porosph.solvers.lattice_operator import LatticeOperator
    from porosph.solvers.steady import viscous_stencil
    eng = _prepared(_lattice_cases(tmp_path)["SC 10^3"])
    off, c, lam = viscous_stencil(eng)
    LatticeOperator(eng.ST, off, c, lam)
    far = np.asarray(off).copy()
    far[0, 0] = int(eng.ST.pw[0]) + 1
    with pytest.raises(ValueError, match="widened"):
        LatticeOperator(eng.ST, far, c, lam)


def test_vcycle_on_the_lattice_operator_is_the_assembled_cycle(tmp_path):
    """The V-cycle with the stencil on its finest level is the cycle of the sparse matrix to
    round-off, and stores less than that matrix."""
    from porosph.solvers.lattice_operator import LatticeOperator
    from porosph.solvers.multigrid import VCycle
    from porosph.solvers.steady import viscous_operator, viscous_stencil
    eng = _prepared(_lattice_cases(tmp_path)["SC 10^3"] | {"resolution": 16})
    A = viscous_operator(eng)
    B = np.cos(np.arange(A.shape[0] * 3) * 0.37).reshape(-1, 3)
    plain = VCycle(A, 3)
    fast = VCycle(A, 3, finest=LatticeOperator(eng.ST, *viscous_stencil(eng)))
    X, Y = plain(B), fast(B)
    assert np.abs(X - Y).max() <= 1e-12 * np.abs(X).max()
    assert fast.nbytes < plain.nbytes
