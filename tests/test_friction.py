"""Friction curves: oddness, monotonicity, PCHIP derivative, Hermite table, storage, Kalker's cubic."""

import json
import math

import numpy as np
import pytest

from kernels.contact.friction import FrictionCurve, hermite_eval, simplified_theory_ratio
from kernels.contact.hertz import hertz
from kernels.contact.kalker import kalker_coefficient

V = 50 / 3.6


@pytest.fixture(scope="module")
def contact():
    return hertz(1 / 0.78, 1 / 0.6, 50e3, 80e9, 0.3)


def _curves(contact):
    return [
        FrictionCurve.coulomb(0.4, s_reg=2e-3),
        FrictionCurve.kalker_simplified(contact, V, 0.4),
        FrictionCurve.from_table([0, 0.01, 0.03, 0.1, 0.5], [0, 0.2, 0.3, 0.31, 0.35], coulomb_mu=0.35),
    ]


@pytest.fixture(scope="module", params=range(3), ids=["coulomb", "kalker", "table"])
def curve(request, contact):
    return _curves(contact)[request.param]


def test_odd(curve):
    s = np.linspace(-2 * curve.s[-1], 2 * curve.s[-1], 1001)
    assert np.array_equal(curve(-s), -curve(s))
    assert curve(0.0) == 0.0


def test_monotone_and_constant_beyond(curve):
    s = np.linspace(0, 3 * curve.s[-1], 20001)
    m = curve.value(s)
    assert np.all(np.diff(m) >= -1e-15)
    assert np.all(curve.derivative(s) >= 0)
    assert curve.value(5 * curve.s[-1]) == curve.mu_max == curve.mu[-1]
    assert curve.derivative(5 * curve.s[-1]) == 0.0


def test_derivative_against_finite_differences(curve):
    # interior points away from nodes (PCHIP is C1; FD of a cubic piece converges as h^2)
    s = 0.5 * (curve.s[:-1] + curve.s[1:]) + 0.1 * np.diff(curve.s)
    h = 1e-6 * np.min(np.diff(curve.s))
    fd = (curve.value(s + h) - curve.value(s - h)) / (2 * h)
    scale = curve.mu_max / curve.s[-1]
    assert np.max(np.abs(fd - curve.derivative(s))) <= 1e-6 * scale * len(curve.s)


@pytest.mark.parametrize("which", [0, 1], ids=["coulomb", "kalker"])
def test_derivative_continuous_at_last_node(which, contact):
    curve = _curves(contact)[which]  # both end on a plateau node, so PCHIP's slope is 0 at saturation
    s_sat = curve.s[-2]
    assert curve.derivative(s_sat * (1 - 1e-9)) == pytest.approx(0.0, abs=1e-6 * curve.mu_max / s_sat)
    assert curve.derivative(s_sat * (1 + 1e-9)) == pytest.approx(0.0, abs=1e-6 * curve.mu_max / s_sat)


def test_pchip_table_hermite_equals_value(curve):
    s_n, mu_n, d_n = curve.pchip_table()
    s = np.concatenate([np.linspace(0, 1.5 * curve.s[-1], 7777), curve.s])
    val, der = hermite_eval(s_n, mu_n, d_n, s)
    assert np.max(np.abs(val - curve.value(s))) <= 1e-12 * curve.mu_max
    assert np.max(np.abs(der - curve.derivative(s))) <= 1e-12 * np.max(np.abs(d_n))


def test_round_trip(curve):
    d = json.loads(json.dumps(curve.to_dict()))
    back = FrictionCurve.from_dict(d)
    assert back == curve
    s = np.linspace(0, 2 * curve.s[-1], 101)
    assert np.array_equal(back(s), curve(s))


def test_table_passes_through_nodes():
    s, mu = [0, 0.01, 0.03, 0.1], [0, 0.2, 0.3, 0.31]
    c = FrictionCurve.from_table(s, mu, coulomb_mu=0.31, source="contact")
    assert np.array_equal(c.value(np.array(s)), np.array(mu))
    assert c.source == "contact" and c.coulomb_mu == 0.31


def test_coulomb_regularisation():
    c = FrictionCurve.coulomb(0.5, s_reg=1e-3)
    assert c.value(0.5e-3) == pytest.approx(0.5 * 0.75, rel=1e-12)  # node of mu (2t - t^2)
    assert c.value(1e-3) == 0.5 and c.value(0.7) == 0.5
    assert c.derivative(0.0) == pytest.approx(2 * 0.5 / 1e-3, rel=1e-12)
    assert c.coulomb_mu == 0.5 and c.source == "coulomb"


def test_kalker_simplified_against_cubic(contact):
    mu = 0.4
    c = FrictionCurve.kalker_simplified(contact, V, mu)
    C22 = kalker_coefficient("C22", contact.a / contact.b, contact.nu)
    s = np.linspace(0, 1.5 * c.s[-1], 5001)
    u = contact.G * contact.a * contact.b * C22 * s / (V * mu * contact.N)
    ref = mu * np.where(u < 3, u - u ** 2 / 3 + u ** 3 / 27, 1.0)
    assert np.max(np.abs(c.value(s) - ref)) <= 1e-4 * mu
    # slope at the origin is the linear theory's: d(F2/F3)/ds = G c^2 C22 / (V N)
    assert c.derivative(0.0) == pytest.approx(contact.G * contact.a * contact.b * C22 / (V * contact.N), rel=1e-3)
    assert c.mu_max == mu and c.coulomb_mu == mu
    # saturation at u = 3
    assert c.s[-2] == pytest.approx(3 * mu * contact.N * V / (contact.G * contact.a * contact.b * C22), rel=1e-14)


def test_simplified_theory_ratio_limits():
    assert simplified_theory_ratio(3.0) == 1.0
    assert simplified_theory_ratio(10.0) == 1.0
    u = 1e-6
    assert simplified_theory_ratio(u) == pytest.approx(u, rel=1e-6)
    # 1 - (1 - u/3)^3 identity
    u = np.linspace(0, 3, 31)
    assert np.allclose(simplified_theory_ratio(u), 1 - (1 - u / 3) ** 3, rtol=0, atol=1e-15)


BAD = [
    ("FrictionCurve.s", dict(s=[0.1, 0.2], mu=[0, 0.1])),
    ("FrictionCurve.mu", dict(s=[0, 0.2], mu=[0.1, 0.2])),
    ("FrictionCurve.mu", dict(s=[0, 0.1, 0.2], mu=[0, 0.3, 0.2])),
    ("FrictionCurve.s", dict(s=[0, 0.2, 0.2], mu=[0, 0.1, 0.2])),
    ("FrictionCurve.s", dict(s=[0, math.nan], mu=[0, 0.1])),
    ("FrictionCurve.mu", dict(s=[0, 0.1], mu=[0, math.inf])),
    ("FrictionCurve.mu", dict(s=[0, 0.1, 0.2], mu=[0, 0.1])),
    ("FrictionCurve.s", dict(s=[0], mu=[0])),
    ("FrictionCurve.coulomb_mu", dict(s=[0, 0.1], mu=[0, 0.1], coulomb_mu=-0.1)),
    ("FrictionCurve.source", dict(s=[0, 0.1], mu=[0, 0.1], source="magic")),
]


@pytest.mark.parametrize("field, kw", BAD)
def test_bad_table(field, kw):
    kw = {"coulomb_mu": 0.3, **kw}
    with pytest.raises(ValueError, match=rf"^{field}"):
        FrictionCurve.from_table(**kw)


@pytest.mark.parametrize("field, call", [
    ("mu", lambda c: FrictionCurve.coulomb(-0.1)),
    ("s_reg", lambda c: FrictionCurve.coulomb(0.3, s_reg=0.0)),
    ("V", lambda c: FrictionCurve.kalker_simplified(c, -1.0, 0.3)),
    ("mu", lambda c: FrictionCurve.kalker_simplified(c, V, 0.0)),
    ("n", lambda c: FrictionCurve.kalker_simplified(c, V, 0.3, n=2)),
    ("FrictionCurve.source", lambda c: FrictionCurve.from_dict({"s": [0, 1], "mu": [0, 1], "coulomb_mu": 1})),
])
def test_bad_constructor_input(field, call, contact):
    with pytest.raises(ValueError, match=rf"^{field}"):
        call(contact)
