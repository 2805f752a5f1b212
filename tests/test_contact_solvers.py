"""The fast CONTACT solvers against the previous ones (issue 16): same forces, same stick areas.

NORM ``method="pcg"`` (affine solution per contact set, PCG) against ``"direct"`` (dense Cholesky every
solve); TANG ``solver="krylov"`` (matrix-free Newton-CG) against ``"newton"`` (dense float32 Newton,
kept as the fallback), both solving the same discrete equations to the same residual tolerance, so they
agree to that tolerance's effect (measured 1e-11 to 5e-11 of mu N). The squeal loop is checked against
forces stored from the solver before this change.
"""

from pathlib import Path

import numpy as np
import pytest

from kernels.contact.contact import TransientContact
from kernels.contact.halfspace import HalfSpace
from kernels.contact.hertz import hertz
from kernels.contact.norm import Grid, NormalSolver

A, B, N, G, NU, MU = 1 / 0.78, 1 / 0.6, 40e3, 207e9 / 2.6, 0.3, 0.4
WINDOW = (-6e-3, 6e-3, -5.5e-3, 5.5e-3)
H = hertz(A, B, N, G, NU)
#: agreement of two converged solvers, of mu N (forces) and of mu N x 6 mm (spin moment)
SOLVER_TOL = 1e-8


@pytest.mark.parametrize("refine", [1, 2])
def test_norm_pcg_matches_direct_along_a_changing_approach(refine):
    """Load, then an approach that varies by 3 %: equal contact sets, pressures to 1e-9 p0."""
    g = Grid.from_window(WINDOW, 0.5e-3 / refine, 0.5e-3 / refine)
    hs = HalfSpace(G, NU, g.dx, g.dy, g.nx, g.ny)
    direct = NormalSolver(hs, g.hertz_gap(A, B), method="direct")
    pcg = NormalSolver(hs, g.hertz_gap(A, B))
    a, b = direct.solve(load=N), pcg.solve(load=N)
    for k in range(12):
        assert np.array_equal(a.contact, b.contact)
        assert np.abs(a.p - b.p).max() <= 1e-9 * H.p0
        assert b.approach == pytest.approx(a.approach, rel=1e-12) and b.load == pytest.approx(a.load, rel=1e-9)
        d = H.delta * (1 + 0.03 * np.sin(0.9 * k))
        a, b = direct.solve(approach=d, p_start=a.p), pcg.solve(approach=d, p_start=b.p)


def test_norm_pcg_complementarity_and_affine_reuse():
    """p >= 0, gap >= 0, p gap = 0 on 60 x 55; a second approach on the same set reuses the set's solution
    (no new entry) and is exactly affine in the approach."""
    g = Grid.from_window(WINDOW, 12e-3 / 60, 11e-3 / 55)
    hs = HalfSpace(G, NU, g.dx, g.dy, g.nx, g.ny)
    ns = NormalSolver(hs, g.hertz_gap(A, B))
    s1 = ns.solve(approach=H.delta)
    gap = ns.h - s1.approach + ns.displacement(s1.p.ravel())
    assert s1.p.min() >= 0.0 and gap.min() >= -1e-9 * H.delta
    assert np.abs(gap[s1.contact.ravel()]).max() <= 1e-9 * H.delta
    kept = len(ns._sets)
    s2 = ns.solve(approach=H.delta * (1 + 1e-7), p_start=s1.p)
    assert np.array_equal(s1.contact, s2.contact) and len(ns._sets) == kept
    u, w, _, _ = ns._sets[np.flatnonzero(s1.contact.ravel()).tobytes()]
    np.testing.assert_allclose(s2.p.ravel()[s1.contact.ravel()] - s1.p.ravel()[s1.contact.ravel()],
                               H.delta * 1e-7 * u, rtol=1e-5)


def _pair(**kw):
    return [TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW, solver=s, **kw) for s in ("krylov", "newton")]


@pytest.mark.parametrize("gy, gw", [(-0.002, 0.0), (-0.002, 0.5), (-0.01, 0.0), (-0.0005, -1.0)])
def test_krylov_tang_matches_newton_in_the_squeal_loop_condition(gy, gw):
    """60 steps from rest with the approach varying every step (1 %) and a random lateral shift, partial
    and full slip, with and without spin: forces, moment, stick mask and tractions as the dense Newton."""
    new, old = _pair()
    rng = np.random.default_rng(5)
    for k in range(60):
        kw = dict(approach=H.delta * (1 + 0.01 * np.sin(0.3 * k)), gy=gy, gw=gw, shift2=rng.normal(0, 1e-7))
        a, b = new.step(**kw), old.step(**kw)
        scale = MU * b.F3
        assert a.F3 == pytest.approx(b.F3, rel=1e-10)
        assert abs(a.F1 - b.F1) <= SOLVER_TOL * scale and abs(a.F2 - b.F2) <= SOLVER_TOL * scale
        assert abs(a.Mz - b.Mz) <= SOLVER_TOL * scale * 6e-3
        assert np.array_equal(a.stick, b.stick)
        assert np.abs(a.py - b.py).max() <= 1e-7 * MU * H.p0


@pytest.mark.slow
def test_krylov_tang_on_100x100_matches_gmres_newton():
    """The FFT path of both solvers on a large grid (GMRES Newton there): a few transient steps."""
    win = (-1.15 * H.a, 1.15 * H.a, -1.15 * H.b, 1.15 * H.b)
    dx, dy = 2 * 1.15 * H.a / 100, 2 * 1.15 * H.b / 100
    new, old = (TransientContact(A, B, G, NU, MU, dx, dy, win, solver=s) for s in ("krylov", "newton"))
    for k in range(3):
        a, b = new.step(load=N, gy=-0.002), old.step(load=N, gy=-0.002)
        assert abs(a.F2 - b.F2) <= 1e-6 * MU * N  # GMRES Newton: inner rtol 1e-7
        assert abs(int(a.stick.sum()) - int(b.stick.sum())) <= 2


def test_squeal_loop_forces_unchanged_over_the_first_50_ms_of_case_5():
    """``simulate(default_case(duration=0.05), model="contact")`` against the forces stored from the solver
    before issue 16 (commit 815abe4, ``tests/data/contact_case5_50ms.npz``): F2, F3 within 1e-8 of their
    largest value at every step (measured 1.3e-12, 1.6e-13); F1 is zero by symmetry, its round-off within
    1e-8 mu N (measured 2.7e-11 mu N)."""
    from kernels import default_case, simulate

    ref = np.load(Path(__file__).parent / "data" / "contact_case5_50ms.npz")
    case = default_case(duration=0.05)
    th = simulate(case, model="contact")
    for k in ("F2", "F3"):
        assert np.abs(getattr(th, k) - ref[k]).max() <= 1e-8 * np.abs(ref[k]).max()
    assert np.abs(th.F1 - ref["F1"]).max() <= 1e-8 * case.mu * case.preload


def test_krylov_tang_matches_newton_in_case_5_stick_slip():
    """Case 5's stick-slip limit cycle (from a state recorded before step 9000 of the 0.5 s run, then the
    recorded approach and lateral shift of 200 steps, 1/3 of them with stick): both solvers from the
    same state give the same forces (1e-8 mu N) and the same stick areas at every step."""
    from kernels import default_case
    from kernels.contact.contact import hertz_window

    rec = np.load(Path(__file__).parent / "data" / "contact_case5_stickslip.npz")
    c = default_case()
    g, m = c.geometry, c.material
    state = {"p": rec["p"], "tau": rec["tau"], "stick": rec["stick"], "approach": float(rec["state_approach"]),
             "normal_key": (float(rec["state_approach"]), None)}
    pair = []
    for solver in ("krylov", "newton"):
        s = TransientContact(g.A, g.B, m.G, m.nu, c.mu, c.dx, c.dx, hertz_window(g.A, g.B, c.preload, m.G, m.nu),
                             solver=solver)
        s.restore(state)
        pair.append(s)
    sticky = 0
    for d, x2 in zip(rec["approach"], rec["shift2"]):
        a, b = (s.step(approach=float(d), gx=c.gx, gy=c.gy, gw=c.gw, shift2=float(x2)) for s in pair)
        assert abs(a.F2 - b.F2) <= SOLVER_TOL * c.mu * b.F3 and a.F3 == pytest.approx(b.F3, rel=1e-10)
        assert np.array_equal(a.stick, b.stick)
        sticky += bool(b.stick.any())
    assert sticky >= 50  # the stretch is stick-slip, not full slip


def test_cattaneo_mindlin_shift_same_with_both_solvers():
    """The shift problem of tests/test_contact.py (one transient step without rolling) and the transient
    build-up from rest: forces within 1e-8 mu N, equal stick areas."""
    from kernels.contact.contact import contact_shift

    Ac = 1.0
    kw = dict(A=Ac, B=Ac, N=50e3, G=G, nu=0.0, mu=0.3, shift1=2e-6, nx=40, ny=40)
    a, b = contact_shift(**kw, solver="krylov"), contact_shift(**kw, solver="newton")
    assert abs(a.F1 - b.F1) <= SOLVER_TOL * 0.3 * b.F3 and np.array_equal(a.stick, b.stick)
    new, old = _pair()
    for _ in range(40):
        a, b = new.step(load=N, gy=-2e-3), old.step(load=N, gy=-2e-3)
        assert abs(a.F2 - b.F2) <= SOLVER_TOL * MU * N and np.array_equal(a.stick, b.stick)


def test_lean_cg_is_scipys_cg():
    """TANG's own PCG loop (full traction space, projector per element) against ``scipy.sparse.linalg.cg``
    on the reduced Newton matrix K = Q^T C Q + diag(0, DL) built densely, with and without the Strang
    preconditioner: with float64 products the same solution to 1e-10 (the two orders of summation), and
    with the solver's float32 products a residual of the float64 K below the requested eta plus 1e-6."""
    import scipy.sparse.linalg as spla

    from kernels.contact.restricted import RestrictedTangential
    from kernels.contact.tang_krylov import _NewtonSystem, _Work

    nx, ny = 24, 22
    hs = HalfSpace(G, NU, 12e-3 / nx, 11e-3 / ny, nx, ny)
    X, Y = np.meshgrid(np.linspace(-1, 1, nx), np.linspace(-1, 1, ny), indexing="ij")
    idx = np.flatnonzero((X ** 2 + Y ** 2 < 0.8).ravel())
    op = RestrictedTangential(hs, idx, dense=True)
    m = idx.size
    rng = np.random.default_rng(7)
    stick = X.ravel()[idx] < 0.2  # stick at the leading side, slip behind
    theta = rng.uniform(-np.pi, np.pi, m)
    c, s = np.cos(theta), np.sin(theta)
    cxx, cyy = op.diag
    DL = rng.uniform(0.05, 0.5, m) * cxx
    H, L = np.flatnonzero(stick), np.flatnonzero(~stick)
    Q = np.zeros((2 * m, 2 * H.size + L.size))
    Q[H, np.arange(H.size)] = Q[m + H, H.size + np.arange(H.size)] = 1.0
    Q[L, 2 * H.size + np.arange(L.size)] = -s[L]
    Q[m + L, 2 * H.size + np.arange(L.size)] = c[L]
    F = rng.normal(size=Q.shape[1]) * 1e-7
    rhs_full = (Q @ (-F / cxx)).reshape(2, m)
    P64 = op._P32.astype(float)
    K = (Q.T @ op._C @ Q + np.diag(np.r_[np.zeros(2 * H.size), DL[L]])) / cxx
    t0 = s[L] ** 2 * cxx + c[L] ** 2 * cyy
    # the diagonally preconditioned CG takes 23 iterations to 1e-6 here, where round-off alone (scipy on K
    # against scipy on K^T, equal to 3e-16) moves the solution by 5e-8: compared at 1e-3
    for strang, eta in ((True, 1e-6), (False, 1e-3)):
        if strang:
            Dh = np.diag(np.r_[np.ones(2 * H.size), np.sqrt(t0 / (t0 + DL[L]))])
            Pm = cxx * Dh @ Q.T @ P64 @ Q @ Dh
        else:
            Pm = np.diag(cxx / np.r_[np.full(H.size, cxx), np.full(H.size, cyy), t0 + DL[L]])
        z_ref, info = spla.cg(K, -F / cxx, rtol=eta, atol=0.0, maxiter=10000, M=Pm)
        assert info == 0
        exact = _NewtonSystem(lambda t, out: op.apply(t), (lambda r, out: (P64 @ r.ravel()).reshape(2, m))
                              if strang else None, stick, c, s, DL, cxx, cyy, _Work(m, np.float64))
        z = Q.T @ exact.cg(rhs_full, eta, 10000).ravel()
        assert np.abs(z - z_ref).max() <= 1e-10 * np.abs(z_ref).max()
        fast = _NewtonSystem(op.apply_fast, op.precondition if strang else None, stick, c, s, DL, cxx, cyy, _Work(m))
        z = Q.T @ fast.cg(rhs_full, eta, 10000).ravel()
        assert np.linalg.norm(K @ z + F / cxx) <= (eta + 1e-6) * np.linalg.norm(F / cxx)


@pytest.mark.parametrize("gy", [-0.002, -0.01])
def test_memory_ahead_and_certified_float32_updates_keep_the_forces(monkeypatch, gy):
    """The rolling memory read from the previous solve's displacement one element ahead and the certified
    float32 residual updates against the plain path (memory by the whole-grid FFT, every residual by the
    float64 product): 80 steps with the approach changing (the contact set changes with it; the kept
    sets are dropped every 20 steps, so they are rebuilt) and a random lateral shift, forces within the
    tolerance policy's 0.5 tang_tol of mu F3 for each of the two converged solutions (1e-10 of mu F3;
    measured about 1e-12). Both shortcuts must have been taken."""
    import kernels.contact.restricted as restricted

    plain = TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW)
    fast = TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW)
    build = restricted.RestrictedTangential._build_dense

    def no_shortcuts(self):
        build(self)
        self.ahead = self.row_abs = None

    rng = np.random.default_rng(11)
    used = certified = 0
    for k in range(80):
        kw = dict(approach=H.delta * (1 + 0.01 * np.sin(0.3 * k)), gy=gy, shift2=rng.normal(0, 1e-7))
        a = fast.step(**kw)
        used += fast._state in fast._ahead
        certified += fast._ahead[fast._state][1] > 0.0  # the last residual by a certified float32 update
        with monkeypatch.context() as mp:
            mp.setattr(restricted.RestrictedTangential, "_build_dense", no_shortcuts)
            plain.tang._restricted.clear()
            b = plain.step(**kw)
            assert not plain._ahead
        if k % 20 == 19:
            fast.tang._restricted.clear()
        scale = MU * b.F3
        assert a.F3 == pytest.approx(b.F3, rel=1e-12)
        assert abs(a.F1 - b.F1) <= 1e-10 * scale and abs(a.F2 - b.F2) <= 1e-10 * scale
        assert np.array_equal(a.stick, b.stick)
    assert used == 80 and certified > 0


def test_trials_repeated_from_a_state_read_its_memory_ahead(monkeypatch):
    """The implicit coupling's trials: steps repeated from a restored state take their memory from the
    displacement ahead kept for that state (no whole-grid product), and give the forces of a fresh
    solver that takes the same step with the whole-grid product, to 1e-10 of mu F3 (tolerance policy)."""
    from kernels.contact.halfspace import HalfSpace as HS

    s = TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, WINDOW)
    for k in range(5):
        s.step(approach=H.delta * (1 + 0.01 * np.sin(0.3 * k)), gy=-0.002)
    state = s.snapshot()
    ref = s.copy()
    ref._ahead = {}  # the reference computes the memory by the whole-grid product
    b = ref.step(approach=H.delta, gy=-0.002, shift2=3e-8)
    calls = []
    full = HS.apply_tangential
    monkeypatch.setattr(HS, "apply_tangential", lambda self, q: calls.append(1) or full(self, q))
    for shift in (1e-8, 3e-8, 3e-8):
        s.restore(state)
        a = s.step(approach=H.delta, gy=-0.002, shift2=shift)
    assert not calls
    assert abs(a.F1 - b.F1) <= 1e-10 * MU * b.F3 and abs(a.F2 - b.F2) <= 1e-10 * MU * b.F3
