"""Hertz contact: sphere limit, classical m, n table, independent Johnson form, load/approach inverse."""

import math

import numpy as np
import pytest
from scipy.special import ellipe, ellipk

from kernels.contact.hertz import axis_ratio, hertz

G, NU = 80e9, 0.3


def test_sphere_limit_exact():
    R, N = 0.1, 1e3
    h = hertz(0.5 / R, 0.5 / R, N, G, NU)
    a = (3 * N * R / (4 * h.E_star)) ** (1 / 3)
    assert h.g_ratio == 1.0
    assert h.a == pytest.approx(a, rel=1e-14) and h.b == pytest.approx(a, rel=1e-14)
    assert h.delta == pytest.approx(a * a / R, rel=1e-14)
    assert h.C_H == pytest.approx(4 / 3 * h.E_star * math.sqrt(R), rel=1e-13)
    assert h.p0 == pytest.approx(2 * a * h.E_star / (math.pi * R), rel=1e-13)
    assert h.E_star == pytest.approx(G / (1 - NU), rel=1e-15)


# Timoshenko & Goodier 1951, *Theory of Elasticity*, 2nd ed., §140 (table of m, n against theta,
# cos(theta) = |B - A|/(A + B)); a = m s, b = n s, s = [3 N / (4 E* (A + B))]^(1/3) for identical bodies.
TG_TABLE = [
    (30, 2.731, 0.493), (35, 2.397, 0.530), (40, 2.136, 0.567), (45, 1.926, 0.604), (50, 1.754, 0.641),
    (55, 1.611, 0.678), (60, 1.486, 0.717), (65, 1.378, 0.759), (70, 1.284, 0.802), (75, 1.202, 0.846),
    (80, 1.128, 0.893), (85, 1.061, 0.944), (90, 1.000, 1.000),
]


@pytest.mark.parametrize("theta, m, n", TG_TABLE)
def test_semi_axes_against_timoshenko_goodier_table(theta, m, n):
    c = math.cos(math.radians(theta))
    A, B = 1.0 - c, 1.0 + c  # B - A = cos(theta) (A + B)
    N = 1e3
    h = hertz(A, B, N, G, NU)
    s = (3 * N / (4 * h.E_star * (A + B))) ** (1 / 3)
    assert h.a / s == pytest.approx(m, rel=5e-3)
    assert h.b / s == pytest.approx(n, rel=5e-3)
    assert h.b / h.a == pytest.approx(n / m, rel=5e-3)


@pytest.mark.parametrize("A, B", [(1.28, 1.67), (1.67, 1.28), (1.0, 20.0), (3.0, 1.0)])
def test_against_johnson_pressure_form(A, B):
    """Independent form (Johnson 1985, eqs. 3.60-3.61, Legendre K, E): the solution reproduces A, B."""
    N = 5e4
    h = hertz(A, B, N, G, NU)
    big, small = max(h.a, h.b), min(h.a, h.b)
    e2 = 1 - (small / big) ** 2
    K, E = ellipk(e2), ellipe(e2)
    fac = h.p0 / h.E_star * small / (e2 * big ** 2)
    curv_big_axis = fac * (K - E)  # curvature along the larger semi-axis (the smaller one)
    curv_small_axis = fac * ((big / small) ** 2 * E - K)
    assert min(A, B) == pytest.approx(curv_big_axis, rel=1e-9)
    assert max(A, B) == pytest.approx(curv_small_axis, rel=1e-9)
    assert h.delta == pytest.approx(h.p0 * small * K / h.E_star, rel=1e-12)
    # larger semi-axis along the smaller curvature
    assert (h.a > h.b) == (A < B)


def test_swap_curvatures_swaps_axes():
    h1, h2 = hertz(1.28, 1.67, 5e4, G, NU), hertz(1.67, 1.28, 5e4, G, NU)
    assert (h1.a, h1.b) == pytest.approx((h2.b, h2.a), rel=1e-15)
    assert h1.delta == pytest.approx(h2.delta, rel=1e-15)


@pytest.mark.parametrize("N", [1e2, 5e4, 2e5])
def test_load_inverts_approach(N):
    h = hertz(1.28, 1.67, N, G, NU)
    assert h.load(h.delta) == pytest.approx(N, rel=1e-13)
    d = np.array([-1e-5, 0.0, 0.5 * h.delta, h.delta, 2 * h.delta])
    Ns = h.load(d)
    assert Ns[0] == 0.0 and Ns[1] == 0.0
    assert Ns[2] == pytest.approx(N * 0.5 ** 1.5, rel=1e-13)
    assert h.approach(Ns[2:]) == pytest.approx(d[2:], rel=1e-13)
    # C_H does not depend on the load: the shape of the ellipse does not
    assert hertz(1.28, 1.67, 3 * N, G, NU).C_H == pytest.approx(h.C_H, rel=1e-12)


def test_k3_is_derivative_of_load():
    h = hertz(1.28, 1.67, 5e4, G, NU)
    eps = 1e-6 * h.delta
    fd = (h.load(h.delta + eps) - h.load(h.delta - eps)) / (2 * eps)
    assert h.k3 == pytest.approx(fd, rel=1e-8)


def test_axis_ratio_continuous_at_circle():
    g = axis_ratio(1 - 1e-9)
    assert 0.999 < g < 1.0
    # near the circle r ~ 1 - 3 k^2 / 4 ... g^2 = 1 - k^2: first-order expansion r = 1 - (3/2)(1 - g)
    assert (1 - g) == pytest.approx(1e-9 / 1.5, rel=1e-3)


@pytest.mark.parametrize("field, args", [
    ("A", (0.0, 1.0, 1e3, G, NU)), ("B", (1.0, -1.0, 1e3, G, NU)), ("N", (1.0, 1.0, 0.0, G, NU)),
    ("G", (1.0, 1.0, 1e3, -G, NU)), ("nu", (1.0, 1.0, 1e3, G, 0.5)), ("A", (math.nan, 1.0, 1e3, G, NU)),
])
def test_bad_input(field, args):
    with pytest.raises(ValueError, match=rf"^{field} = "):
        hertz(*args)
