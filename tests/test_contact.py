"""CONTACT (NORM + TANG on the half-space) against Hertz, Cattaneo-Mindlin, Carter, Kalker, invariants."""

import numpy as np
import pytest

from kernels.contact.contact import TransientContact, contact_rolling, contact_shift, hertz_window
from kernels.contact.norm import Grid, NormalSolver
from kernels.contact.halfspace import HalfSpace
from kernels.contact.hertz import hertz
from kernels.contact.kalker import kalker_coefficients

# default contact of the squeal model (DESIGN.md): 780 mm wheel, 0.3 m crown, 50 kN, steel
A, B, N, G, NU = 1 / (2 * 0.39), 1 / (2 * 0.30), 50e3, 207e9 / 2.6, 0.3
V = 50 / 3.6
H = hertz(A, B, N, G, NU)


def _norm(n, margin=1.1):
    g = Grid.from_window((-margin * H.a, margin * H.a, -margin * H.b, margin * H.b),
                         2 * margin * H.a / n, 2 * margin * H.b / n)
    return g, NormalSolver(HalfSpace(G, NU, g.dx, g.dy, g.nx, g.ny), g.hertz_gap(A, B))


# -- NORM -------------------------------------------------------------------------------------------

def test_norm_against_hertz_40x40():
    g, ns = _norm(40)
    sol = ns.solve(load=N)
    assert sol.load == pytest.approx(N, rel=1e-10)
    assert sol.approach == pytest.approx(H.delta, rel=5e-3)
    assert sol.p.max() == pytest.approx(H.p0, rel=0.02)
    # semi-axes to a grid cell: extent of the contact elements
    ix, iy = np.nonzero(sol.contact)
    ax = 0.5 * (g.x[ix].max() - g.x[ix].min() + g.dx)
    by = 0.5 * (g.y[iy].max() - g.y[iy].min() + g.dy)
    assert abs(ax - H.a) <= g.dx and abs(by - H.b) <= g.dy
    # prescribed approach gives the Hertz load back
    sol2 = ns.solve(approach=H.delta)
    assert sol2.load == pytest.approx(N, rel=0.01)


def test_norm_complementarity():
    g, ns = _norm(30)
    sol = ns.solve(approach=H.delta)
    gap = ns.h - sol.approach + ns.displacement(sol.p.ravel())
    scale = H.delta
    assert sol.p.min() >= 0.0
    assert gap.min() >= -1e-9 * scale
    # in contact the gap closes; outside it stays open
    assert np.abs(gap[sol.contact.ravel()]).max() <= 1e-9 * scale
    assert np.abs(sol.p.ravel() * gap).max() <= 1e-9 * scale * H.p0


def test_norm_error_falls_with_refinement():
    errs = []
    for n in (10, 20, 40):
        sol = _norm(n)[1].solve(load=N)
        errs.append(abs(sol.p.max() / H.p0 - 1) + abs(sol.approach / H.delta - 1))
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[2] > 4  # better than first order


def test_norm_fft_cg_matches_dense():
    g, ns = _norm(24)
    dense = ns.solve(load=N)
    fft = NormalSolver(ns.hs, ns.h.reshape(g.nx, g.ny), dense=False).solve(load=N)
    np.testing.assert_array_equal(dense.contact, fft.contact)
    np.testing.assert_allclose(fft.p, dense.p, rtol=0, atol=1e-6 * H.p0)


# -- Cattaneo-Mindlin -------------------------------------------------------------------------------

def test_cattaneo_mindlin_shift_circle():
    """Circle, nu = 0 (then Mindlin's solution is exact): stick radius, shift-force law, tractions."""
    R, mu, nu = 0.5, 0.3, 0.0
    Ac = 1 / (2 * R)
    hz = hertz(Ac, Ac, N, G, nu)
    a = hz.a
    n = 40
    shift = 0.4 * 3 * mu * N * (2 - nu) / (8 * G * a)  # 40 % of the shift to full slip
    r = contact_shift(Ac, Ac, N, G, nu, mu, shift1=shift, nx=n, ny=n)
    ratio = -r.F1 / (mu * r.F3)
    assert r.F1 < 0 and 0.2 < ratio < 0.9  # friction opposes the shift of the wheel
    # Johnson (7.42): delta = 3 mu N (2 - nu) / (8 G a) [1 - (1 - F/(mu N))^(2/3)]
    delta = 3 * mu * N * (2 - nu) / (8 * G * a) * (1 - (1 - ratio) ** (2 / 3))
    assert shift == pytest.approx(delta, rel=0.02)
    # stick radius c/a = (1 - F/(mu N))^(1/3), to a grid cell
    c = a * (1 - ratio) ** (1 / 3)
    dx = r.x[1] - r.x[0]
    X, Y = np.meshgrid(r.x, r.y, indexing="ij")
    rad = np.hypot(X, Y)
    assert rad[r.stick].max() <= c + dx
    assert np.all(r.stick[(rad < c - dx) & r.contact])
    # traction along the whole area against q = mu p0 [sqrt(1 - r^2/a^2) - (c/a) sqrt(1 - r^2/c^2)]
    q = mu * hz.p0 * (np.sqrt(np.clip(1 - (rad / a) ** 2, 0, None))
                      - (c / a) * np.sqrt(np.clip(1 - (rad / c) ** 2, 0, None)))
    err = np.sqrt(np.mean((-r.px - q)[r.contact] ** 2)) / (mu * hz.p0)
    assert err < 0.03
    assert np.abs(r.py).max() < 1e-6 * mu * hz.p0  # nu = 0: no lateral traction


# -- Carter (2D rolling) ----------------------------------------------------------------------------

def _carter_solver(mu):
    """Long strip: one row of elements 500 contact widths long, 2D Hertz gap h = A x^2."""
    R2 = 0.4
    A2 = 1 / (2 * R2)
    P = 1e6  # N per m
    Estar = G / (1 - NU)
    a = np.sqrt(4 * P * R2 / (np.pi * Estar))
    L = 1000 * a
    win = (-1.1 * a, 1.1 * a, -L / 2, L / 2)
    grid = Grid.from_window(win, 2.2 * a / 120, L)
    X, _ = grid.XY
    s = TransientContact(A2, 1.0, G, NU, mu, grid.dx, grid.dy, win, gap=A2 * X * X)
    return s, P * L, a, R2


@pytest.mark.parametrize("frac", [0.2, 0.5, 0.8])
def test_carter_2d_creep_force(frac):
    mu = 0.3
    s, Nl, a, R2 = _carter_solver(mu)
    gsat = mu * a / R2
    r = s.steady(load=Nl, gx=-frac * gsat)
    # Carter (1926): F/(mu N) = 1 - (1 - |gamma| R / (mu a))^2, opposite to the creepage
    ref = 1 - (1 - frac) ** 2
    assert r.F1 / (mu * r.F3) == pytest.approx(ref, rel=0.02)
    # stick zone at the leading edge (largest x), of length 2 a' = 2 a (1 - frac)
    xs = r.x[r.stick[:, 0]]
    assert xs.max() > 0.9 * a and xs.min() > -a


# -- steady rolling: Kalker's linear theory, saturation ---------------------------------------------

def test_kalker_linear_coefficients_40x40():
    C11, C22, _, _ = kalker_coefficients(H.a / H.b, NU)
    gam, mu = 1e-7, 0.3  # slip area negligible: linear theory
    r1 = contact_rolling(A, B, N, G, NU, mu, gx=gam, nx=40, ny=40)
    r2 = contact_rolling(A, B, N, G, NU, mu, gy=gam, nx=40, ny=40)
    c2 = H.c ** 2
    assert -r1.F1 / (G * c2 * gam) == pytest.approx(C11, rel=0.03)
    assert -r2.F2 / (G * c2 * gam) == pytest.approx(C22, rel=0.03)


def test_kalker_coefficients_converge():
    """The discrete creep coefficient approaches Kalker's value as the grid is refined."""
    C22 = kalker_coefficients(H.a / H.b, NU)[1]
    errs = [abs(-contact_rolling(A, B, N, G, NU, 0.3, gy=1e-7, nx=n, ny=n).F2 / (G * H.c ** 2 * 1e-7) / C22 - 1)
            for n in (15, 30)]
    assert errs[1] < 0.6 * errs[0]


@pytest.mark.parametrize("gx, gy", [(0.05, 0.0), (-0.05, 0.0), (0.0, 0.05), (0.0, -0.05)])
def test_large_creepage_full_slip(gx, gy):
    mu = 0.4
    r = contact_rolling(A, B, N, G, NU, mu, gx=gx, gy=gy, nx=24, ny=24)
    assert r.F3 == pytest.approx(N, rel=1e-9)
    assert -r.F1 == pytest.approx(mu * N * np.sign(gx), abs=2e-3 * mu * N)
    assert -r.F2 == pytest.approx(mu * N * np.sign(gy), abs=2e-3 * mu * N)
    assert not r.stick.any()


def test_coulomb_law_and_dissipation_per_element():
    """Stick: zero slip, |tau| <= mu p; slip: |tau| = mu p opposite to the slip; tau . S <= 0 everywhere."""
    mu = 0.4
    s = TransientContact(A, B, G, NU, mu, 0.5e-3, 0.5e-3, hertz_window(A, B, N, G, NU))
    rng = np.random.default_rng(3)
    results = [s.steady(load=N, gx=1e-3, gy=-2e-3, gw=0.3)]
    for _ in range(15):
        results.append(s.step(load=N, gx=1e-3, gy=-2e-3, gw=0.3, shift2=rng.normal(0, 2e-7)))
    for r in results:
        bound = mu * r.p
        t = np.hypot(r.px, r.py)
        sl = np.hypot(r.sx, r.sy)
        assert np.all(t[r.stick] <= bound[r.stick] * (1 + 1e-9))
        assert np.all(sl[r.stick] == 0)
        slip = r.slip
        assert slip.any() and r.stick.any()
        np.testing.assert_allclose(t[slip], bound[slip], rtol=1e-9)
        cosang = (r.px * r.sx + r.py * r.sy)[slip] / (t[slip] * sl[slip])
        assert cosang.max() < -1 + 1e-6  # opposite
        assert (r.px * r.sx + r.py * r.sy).max() <= 0.0
        assert r.dissipation.sum() < 0


# -- transient ---------------------------------------------------------------------------------------

def _transient_from_rest(gy, mu=0.4, lengths=3):
    win = hertz_window(A, B, N, G, NU)
    ref = TransientContact(A, B, G, NU, mu, 0.5e-3, 0.5e-3, win).steady(load=N, gy=gy)
    s = TransientContact(A, B, G, NU, mu, 0.5e-3, 0.5e-3, win)
    n_len = int(np.ceil(2 * H.a / 0.5e-3))  # steps per contact length 2a
    F = np.array([s.step(load=N, gy=gy).F2 for _ in range(lengths * n_len)])
    return F / ref.F2, n_len, s, ref


def test_transient_from_rest_converges_to_steady():
    """From rest the creep force builds up monotonically: most of it within one contact length, steady
    within 1 % after two; after three the transient tractions are the steady ones."""
    f, n_len, s, ref = _transient_from_rest(-2e-3)
    assert np.all(np.diff(f) > 0)
    assert f[n_len // 2 - 1] < 0.75                 # half a contact length: still building up
    assert abs(f[n_len - 1] - 1) < 0.10             # one contact length (measured 8.4 % short)
    assert abs(f[2 * n_len - 1] - 1) < 0.01         # two contact lengths (measured 0.7 %)
    np.testing.assert_allclose(s.step(load=N, gy=-2e-3).py, ref.py, atol=0.01 * 0.4 * H.p0)


@pytest.mark.xfail(reason="measured 8.4 % below steady after one contact length (0.7 % after two): the "
                          "half-space is nonlocal, material entering the contact carries the far-field "
                          "displacement of the still-growing tractions, so the approach is asymptotic")
def test_transient_steady_within_2_percent_after_one_contact_length():
    f, n_len, _, _ = _transient_from_rest(-2e-3, lengths=1)
    assert abs(f[-1] - 1) < 0.02


def test_snapshot_restore_and_copy_reproduce_steps():
    s = TransientContact(A, B, G, NU, 0.4, 0.5e-3, 0.5e-3, hertz_window(A, B, N, G, NU))
    for k in range(5):
        s.step(load=N, gy=-0.01, shift2=1e-7 * k)
    snap = s.snapshot()
    twin = s.copy()
    a = s.step(load=N, gy=-0.01, shift2=-3e-7)
    b = twin.step(load=N, gy=-0.01, shift2=-3e-7)
    s.restore(snap)
    c = s.step(load=N, gy=-0.01, shift2=-3e-7)
    assert a.F2 == b.F2 == c.F2 and a.F1 == c.F1


def test_prescribed_approach_step_matches_load_step():
    s = TransientContact(A, B, G, NU, 0.4, 0.5e-3, 0.5e-3, hertz_window(A, B, N, G, NU))
    r_load = s.steady(load=N, gy=-0.003)
    s2 = TransientContact(A, B, G, NU, 0.4, 0.5e-3, 0.5e-3, hertz_window(A, B, N, G, NU))
    r_app = s2.steady(approach=r_load.approach, gy=-0.003)
    assert r_app.F3 == pytest.approx(N, rel=1e-8)
    assert r_app.F2 == pytest.approx(r_load.F2, rel=1e-8)


def test_fft_gmres_tang_matches_dense():
    kw = dict(A=A, B=B, N=N, G=G, nu=NU, mu=0.3, gx=-5e-4, gy=1e-3, gw=0.5, nx=16, ny=14)
    d = contact_rolling(**kw, dense=True)
    f = contact_rolling(**kw, dense=False)
    np.testing.assert_array_equal(d.stick, f.stick)
    for k in ("F1", "F2", "Mz"):
        assert getattr(f, k) == pytest.approx(getattr(d, k), rel=1e-6)


def test_shift2_is_lateral_rigid_slip():
    """A uniform extra shift per step acts like lateral creepage shift2/dx (paper eq. 3.1)."""
    dx = 0.5e-3
    s1 = TransientContact(A, B, G, NU, 0.4, dx, dx, hertz_window(A, B, N, G, NU))
    s2 = TransientContact(A, B, G, NU, 0.4, dx, dx, hertz_window(A, B, N, G, NU))
    for _ in range(30):
        r1 = s1.step(load=N, gy=-2e-3)
        r2 = s2.step(load=N, gy=-1e-3, shift2=-1e-3 * dx)
    assert r2.F2 == pytest.approx(r1.F2, rel=1e-9)


# -- bad input ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, kwargs", [
    ("N", dict(N=-1.0)), ("mu", dict(mu=-0.1)), ("nx", dict(nx=0)), ("ny", dict(ny=1.5)),
    ("G", dict(G=0.0)), ("nu", dict(nu=0.5)), ("A", dict(A=-1.0)), ("gy", dict(gy=np.inf)),
])
def test_contact_rolling_bad_input(field, kwargs):
    args = dict(A=A, B=B, N=N, G=G, nu=NU, mu=0.3, nx=8, ny=8)
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        contact_rolling(**args)


@pytest.mark.parametrize("field, window", [("window", (0.0, 1.0)), ("window", (1e-3, -1e-3, -1e-3, 1e-3)),
                                           ("window\\[2\\]", (-1e-3, 1e-3, np.nan, 1e-3))])
def test_transient_bad_window(field, window):
    with pytest.raises(ValueError, match=rf"^{field}"):
        TransientContact(A, B, G, NU, 0.3, 0.5e-3, 0.5e-3, window)
