"""FASTSIM: linear theory, full slip, simplified-theory saturation, symmetry, dissipation, transient."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from kernels.contact.fastsim import fastsim, fastsim_transient, transient_grid_shape
from kernels.contact.friction import simplified_theory_ratio
from kernels.contact.hertz import hertz
from kernels.contact.kalker import kalker_coefficient, linear_creep_forces

H = hertz(1 / 0.78, 1 / 0.6, 50e3, 80e9, 0.3)  # metro wheel on a 300 mm crown: a = 5.3 mm, b = 4.4 mm
A, B, N, G, NU = H.a, H.b, H.N, H.G, H.nu
MU = 0.4
C22 = kalker_coefficient("C22", A / B, NU)


def _gy(u):
    """Lateral creepage (negative, as in the seed) for the simplified-theory parameter u."""
    return -u * MU * N / (G * A * B * C22)


# ---------------------------------------------------------------------------------- linear theory
@pytest.mark.parametrize("flexibility", ["three", "weighted"])
@pytest.mark.parametrize("creep, comp", [
    ({"gx": 1e-6}, 0), ({"gx": -1e-6}, 0), ({"gy": 1e-6}, 1), ({"gy": -1e-6}, 1), ({"gw": 1e-4}, 1),
])
def test_small_creepage_linear_theory(flexibility, creep, comp):
    r = fastsim(A, B, N, G, NU, MU, nx=40, ny=40, flexibility=flexibility, **creep)
    ref = linear_creep_forces(A, B, G, NU, creep.get("gx", 0.0), creep.get("gy", 0.0), creep.get("gw", 0.0))
    got = (r.F1, r.F2)
    assert got[comp] == pytest.approx(ref[comp], rel=0.02)
    assert abs(got[1 - comp]) <= 1e-9 * abs(ref[comp])


@pytest.mark.xfail(reason="measured Mz/Mz_linear - 1 = -0.256 (gy) and -0.156 (spin): the simplified "
                          "theory with Kalker's three flexibilities matches F1, F2 only, not the spin moment",
                   strict=True)
@pytest.mark.parametrize("creep", [{"gy": 1e-6}, {"gw": 1e-4}])
def test_small_creepage_spin_moment(creep):
    r = fastsim(A, B, N, G, NU, MU, nx=40, ny=40, **creep)
    ref = linear_creep_forces(A, B, G, NU, 0.0, creep.get("gy", 0.0), creep.get("gw", 0.0))
    assert r.Mz == pytest.approx(ref[2], rel=0.02)


# ---------------------------------------------------------------------------------- full slip
@pytest.mark.parametrize("flexibility", ["three", "weighted"])
@pytest.mark.parametrize("gx, gy", [(0.0, -0.5), (0.5, 0.0), (0.3, -0.4), (-0.2, 0.1)])
def test_large_creepage_full_slip(flexibility, gx, gy):
    r = fastsim(A, B, N, G, NU, MU, gx=gx, gy=gy, nx=20, ny=20, flexibility=flexibility)
    assert math.hypot(r.F1, r.F2) == pytest.approx(MU * N, rel=1e-12)
    assert np.all(r.slip == r.inside)
    assert r.F1 * gx <= 0 and r.F2 * gy <= 0


def _full_slip_direction_ok(flexibility, gx, gy):
    r = fastsim(A, B, N, G, NU, MU, gx=gx, gy=gy, nx=20, ny=20, flexibility=flexibility)
    g = math.hypot(gx, gy)  # Coulomb: F = -mu N gamma/|gamma|
    assert (r.F1, r.F2) == pytest.approx((-MU * N * gx / g, -MU * N * gy / g), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("gx, gy", [(0.0, -0.5), (0.3, -0.4), (-0.2, 0.1)])
def test_full_slip_direction_weighted(gx, gy):
    _full_slip_direction_ok("weighted", gx, gy)


@pytest.mark.xfail(reason="measured F = (-12887, 15295) N vs -mu N gamma/|gamma| = (-12000, 16000) N (3.2 deg "
                          "off) for gx = 0.3, gy = -0.4: with three flexibilities the trial traction points "
                          "along (gx/L1, gy/L2), not along the creepage; magnitude mu N is exact", strict=True)
def test_full_slip_direction_three_combined():
    _full_slip_direction_ok("three", 0.3, -0.4)


# ---------------------------------------------------------------------------------- saturation
def exact_simplified(u):
    r"""Independent reference: Kalker's simplified theory (one flexibility, parabolic bound) on the ellipse,
    integrated strip by strip in closed form and over y by quadrature.

    Per strip (half-length a_j, bound ~ (a_j^2 - x^2)) slip starts where a_j + x = q, giving the strip
    force ~ 2 a_j^2 q - a_j q^2 + q^3/6 for 2 a_j > q and (4/3) a_j^3 (full slip) otherwise; with a = b = 1
    and the linear slope fixed by u.
    """
    tot = quad(lambda y: 4 / 3 * (1 - y * y) ** 1.5, -1, 1)[0]
    lin = quad(lambda y: 2 * (1 - y * y), -1, 1)[0]
    q = u * tot / lin

    def strip(y):
        aj = math.sqrt(1 - y * y)
        return 4 / 3 * aj ** 3 if 2 * aj <= q else 2 * aj * aj * q - aj * q * q + q ** 3 / 6

    ys = math.sqrt(max(0.0, 1 - q * q / 4))
    return quad(strip, -1, 1, points=[-ys, ys], epsabs=1e-13, epsrel=1e-12)[0] / tot


_CUBIC_WHY = ("the cubic u - u^2/3 + u^3/27 is not the exact parabolic-bound solution on an ellipse: FASTSIM "
              "converges to the exact strip integral (test_converges_to_exact_simplified_theory), which lies "
              "up to 1.23 % below the cubic for 0.9 < u < 2.1")


@pytest.mark.parametrize("u", [
    0.1, 0.5,
    pytest.param(1.0, marks=pytest.mark.xfail(strict=True, reason="measured -1.05 % at 40 x 40: " + _CUBIC_WHY)),
    pytest.param(1.5, marks=pytest.mark.xfail(strict=True, reason="measured -1.22 % at 40 x 40: " + _CUBIC_WHY)),
    pytest.param(2.0, marks=pytest.mark.xfail(strict=True, reason="measured -1.04 % at 40 x 40: " + _CUBIC_WHY)),
    2.5, 3.5,
])
def test_pure_creepage_cubic_40x40(u):
    r = fastsim(A, B, N, G, NU, MU, gy=_gy(u), nx=40, ny=40)
    assert abs(r.F2) / (MU * N) == pytest.approx(float(simplified_theory_ratio(u)), rel=0.01)
    assert r.F2 > 0  # gy < 0: the force on the wheel opposes the creepage


def test_exact_simplified_reference_close_to_cubic():
    """The independent reference and the cubic agree to about 1 % (max 1.2 % near u = 1.7)."""
    us = np.linspace(0.05, 3.0, 60)
    dev = np.array([exact_simplified(u) / simplified_theory_ratio(u) - 1 for u in us])
    assert np.max(np.abs(dev)) == pytest.approx(0.012, abs=0.001)
    assert abs(exact_simplified(3.0) - 1.0) < 1e-3 and exact_simplified(0.01) == pytest.approx(0.01, rel=5e-3)


@pytest.mark.parametrize("u", [0.3, 1.0, 1.7, 2.5])
def test_converges_to_exact_simplified_theory(u):
    ref = exact_simplified(u)
    err = [abs(abs(fastsim(A, B, N, G, NU, MU, gy=_gy(u), nx=n, ny=n).F2) / (MU * N) / ref - 1)
           for n in (10, 20, 40, 80)]
    assert all(e2 < e1 for e1, e2 in zip(err, err[1:])), err
    assert err[2] < 2e-3 and err[3] < 3e-4
    assert err[3] < err[0] / 10  # at least first order on three doublings


# ---------------------------------------------------------------------------------- symmetry
@pytest.mark.parametrize("flexibility", ["three", "weighted"])
@pytest.mark.parametrize("gx, gy, gw", [(0.0, -0.003, 0.0), (1e-3, -2e-3, 0.5), (0.0, 0.0, 2.0)])
def test_reversal_symmetry(flexibility, gx, gy, gw):
    r1 = fastsim(A, B, N, G, NU, MU, gx, gy, gw, nx=20, ny=20, flexibility=flexibility)
    r2 = fastsim(A, B, N, G, NU, MU, -gx, -gy, -gw, nx=20, ny=20, flexibility=flexibility)
    scale = MU * N
    assert abs(r1.F1 + r2.F1) <= 1e-13 * scale and abs(r1.F2 + r2.F2) <= 1e-13 * scale
    assert abs(r1.Mz + r2.Mz) <= 1e-13 * scale * A
    assert np.array_equal(r1.slip, r2.slip)


def test_lateral_mirror_symmetry():
    """Pure lateral creepage: traction field symmetric in y, so no F1; pure gx: F2 = 0."""
    r = fastsim(A, B, N, G, NU, MU, gy=-0.004, nx=20, ny=20)
    assert np.allclose(r.py, r.py[:, ::-1], rtol=1e-13, atol=0)
    assert abs(r.F1) <= 1e-12 * abs(r.F2) and abs(r.Mz) > 0


# ---------------------------------------------------------------------------------- dissipation
@pytest.mark.parametrize("flexibility", ["three", "weighted"])
@pytest.mark.parametrize("gx, gy, gw", [(0.0, -0.003, 0.0), (1e-3, -2e-3, 3.0), (-2e-3, 0.0, -5.0)])
def test_friction_dissipates_steady(flexibility, gx, gy, gw):
    r = fastsim(A, B, N, G, NU, MU, gx, gy, gw, nx=30, ny=25, flexibility=flexibility)
    power = r.px * r.sx + r.py * r.sy  # per unit area and rolling distance
    scale = MU * r.pn.max() * max(abs(gx), abs(gy), abs(gw) * A)
    assert np.all(power <= 1e-12 * scale)
    assert np.any(power < -1e-3 * scale)  # there is slip, and it dissipates
    # adhesion: no slip; slip: traction on the bound
    assert np.all(r.sx[r.adhesion] == 0) and np.all(r.sy[r.adhesion] == 0)
    mag = np.hypot(r.px, r.py)
    assert np.allclose(mag[r.slip], MU * r.pn[r.slip], rtol=1e-12)
    assert np.all(mag <= MU * r.pn * (1 + 1e-12))


# ---------------------------------------------------------------------------------- transient
@pytest.mark.parametrize("gx, gy, gw", [(0.0, -2e-3, 0.0), (5e-4, -1e-3, 2.0)])
def test_transient_converges_to_steady_after_one_contact_length(gx, gy, gw):
    dx = 0.5e-3
    steady = fastsim(A, B, N, G, NU, MU, gx, gy, gw, ny=20, dx=dx)
    nx = steady.x.shape[0]
    assert transient_grid_shape(dx, A, 20) == (2, nx, 20)
    u, hist = None, []
    for _ in range(nx + 3):
        r = fastsim_transient(A, B, N, G, NU, MU, gx, gy, gw, dx, u, ny=20)
        u = r.u
        hist.append(r.F2)
        power = r.px * r.sx + r.py * r.sy
        assert np.all(power <= 1e-12 * MU * r.pn.max() * 1e-2)
    # exact after the contact has rolled nx elements (one contact length), constant afterwards
    assert hist[nx - 1] == pytest.approx(steady.F2, rel=1e-12)
    assert hist[-1] == pytest.approx(steady.F2, rel=1e-12)
    assert r.F1 == pytest.approx(steady.F1, rel=1e-12, abs=1e-9) and r.Mz == pytest.approx(steady.Mz, rel=1e-12)
    assert abs(hist[nx // 2] / steady.F2 - 1) > 0.02  # half way it is still building up


def test_uniform_grid_close_to_strip_grid():
    """The element-size grid of the time stepping and Kalker's strip grid solve the same problem."""
    for u in (0.3, 1.5):
        rs = fastsim(A, B, N, G, NU, MU, gy=_gy(u), nx=40, ny=40)
        ru = fastsim(A, B, N, G, NU, MU, gy=_gy(u), ny=40, dx=2 * A / 40)
        assert ru.F2 == pytest.approx(rs.F2, rel=0.01)


# ---------------------------------------------------------------------------------- bad input
GOOD = dict(a=A, b=B, N=N, G=G, nu=NU, mu=MU)


@pytest.mark.parametrize("field, change", [
    ("a", {"a": 0.0}), ("a", {"a": -1e-3}), ("b", {"b": 0.0}), ("N", {"N": 0.0}), ("G", {"G": -1.0}),
    ("nu", {"nu": 0.6}), ("mu", {"mu": -0.1}), ("gy", {"gy": math.nan}), ("nx", {"nx": 1}),
    ("ny", {"ny": 1}), ("nx", {"nx": 2.5}), ("flexibility", {"flexibility": "two"}), ("dx", {"dx": 0.0}),
])
def test_bad_input_steady(field, change):
    with pytest.raises(ValueError, match=rf"^{field} "):
        fastsim(**{**GOOD, **change})


@pytest.mark.parametrize("field, change", [
    ("dx", {"dx": -1e-3}), ("mu", {"mu": -1.0}), ("ny", {"ny": 0}), ("u_prev", {"u_prev": np.zeros((2, 3, 3))}),
    ("xmax", {"xmax": 0.5 * A}), ("ymax", {"ymax": 0.5 * B}), ("a", {"a": math.inf}),
])
def test_bad_input_transient(field, change):
    kw = {**GOOD, "gx": 0.0, "gy": -1e-3, "gw": 0.0, "dx": 0.5e-3, **change}
    with pytest.raises(ValueError, match=rf"^{field} "):
        fastsim_transient(**kw)


def test_transient_with_dynamics_dissipates_and_respects_bound():
    """Creepage changing sign every few steps and a varying load inside a fixed grid (the squeal loop)."""
    dx, xmax, ymax = 0.5e-3, 1.2 * A, 1.2 * B
    u = None
    rng = np.random.default_rng(4)
    for k in range(60):
        n_k = N * (1 + 0.3 * math.sin(0.4 * k))
        h = hertz(H.A, H.B, n_k, G, NU)
        gy = -1e-3 + 3e-3 * math.sin(0.7 * k) + 1e-4 * rng.standard_normal()
        r = fastsim_transient(h.a, h.b, n_k, G, NU, MU, 0.0, gy, 0.5, dx, u, ny=16, xmax=xmax, ymax=ymax)
        u = r.u
        power = r.px * r.sx + r.py * r.sy
        assert np.all(power <= 1e-12 * MU * r.pn.max() * 1e-2)
        assert np.all(np.hypot(r.px, r.py) <= MU * r.pn * (1 + 1e-12))
        assert np.sum(r.pn) * r.dx[0] * r.dy == pytest.approx(n_k, rel=1e-12)
        assert math.hypot(r.F1, r.F2) <= MU * n_k * (1 + 1e-12)
