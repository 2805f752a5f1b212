"""SPOINT's global friction curve derived from CONTACT (paper §3.3.1): shape, Kalker's slope, Coulomb
scaling, the slow ramp's steady limit, the cache."""

import numpy as np
import pytest

from kernels.contact import global_friction
from kernels.contact.contact import TransientContact, hertz_window
from kernels.contact.global_friction import friction_curve_from_contact
from kernels.contact.hertz import hertz
from kernels.contact.kalker import kalker_coefficients

# default contact of the squeal model (DESIGN.md): 780 mm wheel, 0.3 m crown, 50 kN, steel
A, B, N, G, NU = 1 / (2 * 0.39), 1 / (2 * 0.30), 50e3, 207e9 / 2.6, 0.3
V = 50 / 3.6
H = hertz(A, B, N, G, NU)


# -- the curve ----------------------------------------------------------------------------------

@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CURVE_SQUEAL_CACHE", str(tmp_path))
    global_friction._cached.cache_clear()
    yield tmp_path
    global_friction._cached.cache_clear()


def test_friction_curve_shape_and_trend(cache):
    c3 = friction_curve_from_contact(0.3, A, B, N, G, NU, V)
    c5 = friction_curve_from_contact(0.5, A, B, N, G, NU, V)
    for c, mu in ((c3, 0.3), (c5, 0.5)):
        assert c.mu[0] == 0.0 and c.s[0] == 0.0
        assert np.all(np.diff(c.mu) >= 0)
        assert c.mu[-1] == pytest.approx(mu, rel=2e-3)
        assert c.s[-1] == pytest.approx(0.05 * V)
        # initial slope from Kalker's linear theory: mu'(0) = G c^2 C22 / (N V)
        C22 = kalker_coefficients(H.a / H.b, NU)[1]
        assert c.mu[1] / c.s[1] == pytest.approx(G * H.c ** 2 * C22 / (N * V), rel=0.06)

    def s95(c, mu):
        ss = np.linspace(0, c.s[-1], 20001)
        return ss[np.argmax(c.value(ss) >= 0.95 * mu)]

    # the higher mu, the longer the transition; Coulomb scaling (tau/mu solves gamma/mu) gives 5/3
    assert s95(c5, 0.5) / s95(c3, 0.3) == pytest.approx(5 / 3, rel=0.03)


def test_friction_curve_cache(cache):
    c1 = friction_curve_from_contact(0.3, A, B, N, G, NU, V, dx=1e-3, n_points=12)
    assert friction_curve_from_contact(0.3, A, B, N, G, NU, V, dx=1e-3, n_points=12) is c1  # lru
    files = list(cache.glob("friction_curve_*.npz"))
    assert len(files) == 1
    global_friction._cached.cache_clear()
    c2 = friction_curve_from_contact(0.3, A, B, N, G, NU, V, dx=1e-3, n_points=12)  # from disk
    np.testing.assert_array_equal(c1.mu, c2.mu)
    c3 = friction_curve_from_contact(0.31, A, B, N, G, NU, V, dx=1e-3, n_points=12)
    assert len(list(cache.glob("friction_curve_*.npz"))) == 2 and c3.mu[-1] > c1.mu[-1]


@pytest.mark.slow
def test_slow_ramp_is_steady_state(cache):
    """The paper's ramp (gy_lim = -0.05 over 2 s at V) stepped transiently equals the steady curve."""
    mu, dx = 0.3, 1e-3
    curve = friction_curve_from_contact(mu, A, B, N, G, NU, V, dx=dx)
    s = TransientContact(A, B, G, NU, mu, dx, dx, hertz_window(A, B, N, G, NU))
    rate = -0.05 * dx / (V * 2.0)  # creepage change per step
    n = int(round(0.006 / abs(rate)))
    errs = []
    for k in range(1, n + 1):
        gy = rate * k
        r = s.step(load=N, gy=gy)
        if k % (n // 8) == 0:
            errs.append(abs(abs(r.F2) / r.F3 - curve.value(abs(gy) * V)))
    assert max(errs) < 0.01 * mu


@pytest.mark.parametrize("field, kwargs", [
    ("gy_lim", dict(gy_lim=0.0)), ("V", dict(V=0.0)), ("n_points", dict(n_points=2)), ("dx", dict(dx=-1e-3)),
    ("mu", dict(mu=0.0)), ("t_end", dict(t_end=np.nan)),
])
def test_friction_curve_bad_input(field, kwargs):
    args = dict(mu=0.3, A=A, B=B, N=N, G=G, nu=NU, V=V)
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        friction_curve_from_contact(**args)
