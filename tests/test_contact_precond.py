"""TANG's restricted products and FFT preconditioner (issue 26, ``kernels/contact/restricted.py``) and the
tolerance policy of ``TransientContact(tang_tol=...)``.

The products are checked against the dense influence matrix built element by element
(``HalfSpace.dense_tangential``); the preconditioner against the full-grid Strang inverse and by what it
is for (it must shrink the spread of the spectrum); the fast float32 paths must give the same forces as
the float64 ones to the solver's tolerance; the tolerance policy must hold the force error it states.
"""

import numpy as np
import pytest

import kernels.contact.restricted as restricted
from kernels.contact.contact import TransientContact
from kernels.contact.halfspace import HalfSpace
from kernels.contact.hertz import hertz
from kernels.contact.restricted import RestrictedTangential

A, B, N, G, NU, MU = 1 / 0.78, 1 / 0.6, 40e3, 207e9 / 2.6, 0.3, 0.4
WINDOW = (-6e-3, 6e-3, -5.5e-3, 5.5e-3)
H = hertz(A, B, N, G, NU)


def _set(nx, ny, r2=0.8):
    """A half-space on an nx x ny grid and an elliptic set of its elements."""
    hs = HalfSpace(G, NU, 12e-3 / nx, 11e-3 / ny, nx, ny)
    X, Y = np.meshgrid(np.linspace(-1, 1, nx), np.linspace(-1, 1, ny), indexing="ij")
    return hs, np.flatnonzero((X ** 2 + Y ** 2 < r2).ravel())


@pytest.mark.parametrize("nx, ny", [(24, 22), (17, 9), (1, 6)])
@pytest.mark.parametrize("dense", [True, False])
def test_restricted_products_equal_the_dense_matrix(nx, ny, dense):
    """C t to 1e-13 (float64), to 1e-6 (float32), and P^-1 r as the full-grid Strang inverse, dense or FFT."""
    hs, idx = _set(nx, ny, 0.8 if nx > 1 else 2.0)
    op = RestrictedTangential(hs, idx, dense=dense)
    assert op.dense is dense
    sel = np.concatenate([idx, nx * ny + idx])
    C = hs.dense_tangential()[np.ix_(sel, sel)]
    t = np.random.default_rng(1).normal(size=(2, idx.size)) * 1e8
    ref = (C @ t.ravel()).reshape(2, -1)
    scale = np.abs(ref).max()
    assert np.abs(op.apply(t) - ref).max() <= 1e-13 * scale
    assert np.abs(op.apply_fast(t) - ref).max() <= 1e-6 * scale
    grid = np.zeros((2, nx * ny))
    grid[:, idx] = t
    pref = hs.precondition_tangential(grid.reshape(2, nx, ny)).reshape(2, -1)[:, idx]
    assert np.abs(op.precondition(t) - pref).max() <= 2e-6 * np.abs(pref).max()
    assert op.diag == (hs.xx.K[nx - 1, ny - 1], hs.yy.K[nx - 1, ny - 1])


def test_column_and_ahead_products_equal_the_dense_matrix():
    """A dense set's products from a few columns (after a set update) and at the positions ahead of the
    grown set (the next rolling step's memory) against the element-by-element influence matrix, to 1e-13."""
    nx, ny = 24, 22
    hs, idx = _set(nx, ny)
    op = RestrictedTangential(hs, idx, dense=True)
    D = hs.dense_tangential()
    sel = np.concatenate([idx, nx * ny + idx])
    rng = np.random.default_rng(3)
    elems = np.array([0, 7, idx.size - 1])
    d = np.zeros((2, idx.size))
    d[:, elems] = rng.normal(size=(2, 3)) * 1e8
    ref = (D[np.ix_(sel, sel)] @ d.ravel()).reshape(2, -1)
    assert np.abs(op.apply_columns(d, elems) - ref).max() <= 1e-13 * np.abs(ref).max()
    # ahead: outside the set, one row towards +x of the set grown by one element
    mask = np.zeros((nx, ny), bool)
    mask.flat[idx] = True
    ahead = np.zeros((nx, ny), bool)
    ahead.flat[op.ahead] = True
    assert not (ahead & mask).any() and ahead[0].sum() == 0
    for i in np.flatnonzero(mask):
        ix, iy = divmod(i, ny)
        for jy in range(max(iy - 1, 0), min(iy + 2, ny)):
            for jx in range(max(ix - 1, 0), min(ix + 1, nx - 2) + 1):
                assert mask[jx + 1, jy] or ahead[jx + 1, jy]
    t = rng.normal(size=(2, idx.size)) * 1e8
    rows = np.concatenate([op.ahead, nx * ny + op.ahead])
    ref = (D[np.ix_(rows, sel)] @ t.ravel()).reshape(2, -1)
    assert np.abs(op.displacement_ahead(t) - ref).max() <= 1e-13 * np.abs(ref).max()


@pytest.mark.parametrize("signs", ["random", "alternating", "uniform"])
def test_float32_product_within_its_certified_bound(signs):
    """The float32 product that updates TANG's residual after a small change stays inside the bound the
    solver counts, (2m + 3) u32 / (1 - 2m u32) max_i sum_j |C_ij| max|d| (Higham, with the rounding of C
    and d), for random, sign-alternating and uniform tractions; and that bound is not vacuous (below 1e-4
    of max_i sum_j |C_ij| max|d| on 296 elements)."""
    from kernels.contact.tang_krylov import U32

    hs, idx = _set(24, 22)
    op = RestrictedTangential(hs, idx, dense=True)
    m = idx.size
    rng = np.random.default_rng(5)
    t = {"random": rng.normal(size=(2, m)), "alternating": np.where(np.arange(2 * m) % 2, 1.0, -1.0).reshape(2, m),
         "uniform": np.ones((2, m))}[signs] * 3.3e7
    bound = (2 * m + 3) * U32 / (1 - 2 * m * U32) * op.row_abs * np.abs(t).max()
    err = np.abs(op.apply_fast(t, np.empty(2 * m, np.float32)) - op.apply(t)).max()
    assert err <= bound
    assert bound <= 1e-4 * op.row_abs * np.abs(t).max()
    assert op.row_abs == pytest.approx(np.abs(op._C).sum(axis=1).max(), rel=1e-15)


def test_fft_preconditioner_clusters_the_spectrum():
    """On the contact set of 24 x 22 the restricted Strang inverse P^-1 is symmetric positive definite and
    makes the spectrum of P^-1 C at least 5 times narrower than that of the diagonally scaled C (measured:
    condition number 28.9 -> 2.7 on 296 elements)."""
    hs, idx = _set(24, 22)
    op = RestrictedTangential(hs, idx, dense=True)
    C = op._C
    P = op._P32.astype(float)
    assert np.allclose(P, P.T, rtol=0, atol=1e-6 * np.abs(P).max())
    assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0.0
    d = 1.0 / np.sqrt(np.diag(C))
    ev_diag = np.linalg.eigvalsh(d[:, None] * C * d[None, :])
    Lp = np.linalg.cholesky(0.5 * (P + P.T))
    ev_fft = np.linalg.eigvalsh(Lp.T @ C @ Lp)
    assert ev_diag.max() / ev_diag.min() >= 5 * ev_fft.max() / ev_fft.min()


@pytest.mark.parametrize("nx, ny", [(24, 22), (7, 13)])
def test_pruned_halfspace_products_equal_the_dense_matrices(nx, ny):
    """Kernel.apply and apply_tangential (pruned FFTs) against the dense matrices, to 1e-13."""
    hs = HalfSpace(G, NU, 0.5e-3, 0.4e-3, nx, ny)
    rng = np.random.default_rng(2)
    p = rng.normal(size=(nx, ny))
    ref = (hs.normal.dense() @ p.ravel()).reshape(nx, ny)
    assert np.abs(hs.normal.apply(p) - ref).max() <= 1e-13 * np.abs(ref).max()
    q = rng.normal(size=(2, nx, ny))
    ref = (hs.dense_tangential() @ q.ravel()).reshape(2, nx, ny)
    assert np.abs(hs.apply_tangential(q) - ref).max() <= 1e-13 * np.abs(ref).max()


def _run(n, gy, **kw):
    s = TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW, **kw)
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        r = s.step(approach=H.delta * (1 + 0.01 * np.sin(0.3 * k)), gy=gy, shift2=rng.normal(0, 1e-7))
        out.append((r.F1, r.F2, r.F3, int(r.stick.sum())))
    return np.array(out)


@pytest.mark.parametrize("gy", [-0.01, -0.002])
def test_fft_path_gives_the_dense_path_forces(monkeypatch, gy):
    """The same 30 steps with the FFT products (float32 pruned FFTs) instead of the dense matrices:
    forces within 1e-9 mu F3, equal stick counts."""
    dense = _run(30, gy)
    monkeypatch.setattr(restricted, "DENSE_MAX", 0)
    fft = _run(30, gy)
    assert np.abs(fft[:, :2] - dense[:, :2]).max() <= 1e-9 * MU * dense[:, 2].min()
    assert np.array_equal(fft[:, 3], dense[:, 3])


@pytest.mark.parametrize("gy", [-0.01, -0.002])
def test_tolerance_policy_holds_the_force_error_it_states(gy):
    """tang_tol = 1e-6 and the default 1e-10 against 1e-13, 40 steps with the approach changing: the
    tangential forces within half the tolerance of mu F3 (kernels.contact.contact's tolerance policy)."""
    ref = _run(40, gy, tang_tol=1e-13)
    for tol in (1e-6, 1e-10):
        got = _run(40, gy, tang_tol=tol)
        assert np.abs(got[:, :2] - ref[:, :2]).max() <= 0.5 * tol * MU * ref[:, 2].min()


@pytest.mark.parametrize("bad", [0.0, -1e-8, 1e-2, float("nan"), "1e-8"])
def test_tang_tol_refused(bad):
    with pytest.raises(ValueError, match="tang_tol"):
        TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW, tang_tol=bad)
