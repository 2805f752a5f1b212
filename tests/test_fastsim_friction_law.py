"""FASTSIM (steady and transient) with a local falling friction law (issue 28, step 3)."""

import numpy as np
import pytest

from kernels import default_case
from kernels.contact.fastsim import fastsim, fastsim_transient
from kernels.contact.friction_law import FrictionLaw

_c = default_case()
_h = _c.hertz
a, b, N, G, NU, V = _h.a, _h.b, _c.preload, _c.material.G, _c.material.nu, _c.speed
MU = 0.4


def _run(gy, law=None, **kw):
    return fastsim(a, b, N, G, NU, MU, gy=gy, friction=law, speed=V, **kw)


@pytest.mark.parametrize("kind", ["linear", "rational", "exponential"])
def test_constant_falling_law_is_coulomb_bitwise(kind):
    law = FrictionLaw(kind, MU, MU, velocity=0.3)
    for gy in (-0.003, -0.02):
        ref, r = _run(gy), _run(gy, law)
        for name in ("px", "py", "sx", "sy", "slip"):
            assert np.array_equal(getattr(r, name), getattr(ref, name)), name
        dx = 2 * a / 20
        ref = fastsim_transient(a, b, N, G, NU, MU, 0.0, gy, 0.0, dx)
        r = fastsim_transient(a, b, N, G, NU, MU, 0.0, gy, 0.0, dx, friction=law, speed=V)
        assert np.array_equal(r.u, ref.u)


def test_full_slip_at_the_kinetic_floor():
    law = FrictionLaw("linear", MU, 0.25, velocity=0.1)  # floor from 2v = 0.2 m/s; rigid slip 4.2 m/s
    r = _run(-0.3, law)
    assert np.hypot(r.F1, r.F2) / N == pytest.approx(0.25, rel=1e-9)


@pytest.mark.parametrize("kind", ["rational", "exponential", "linear"])
def test_full_slip_force_is_mu_of_the_rigid_slip(kind):
    """As for CONTACT: ||F|/N - mu(s_r)| <= max|mu'| max|s_i - s_r| (mean-value theorem)."""
    law = FrictionLaw(kind, MU, 0.25, velocity=2.0 if kind != "linear" else 5.0)
    for gy in (-0.1, -0.3):
        r = _run(gy, law)
        sr = abs(gy) * V
        s = V * np.hypot(r.sx, r.sy)[r.inside]
        assert r.slip_fraction > 0.95
        ds = np.max(np.abs(s[s > 0] - sr))
        assert ds < 0.1 * sr  # the elastic slip: 7.6-8.5 % of the rigid slip at gy = -0.1, 2.1-2.5 % at -0.3
        slope = np.max(np.abs(law.dmu_ds(np.linspace(s[s > 0].min(), s.max(), 201))))
        err = abs(np.hypot(r.F1, r.F2) / N - law.mu(sr))
        # the stick elements at the leading edge of each strip carry at most mu_s p_n there
        assert err <= slope * ds + (1 - r.slip_fraction) * MU
        assert err < 2e-3 * law.mu(sr)
        assert abs(np.hypot(r.F1, r.F2) / N - MU) > 0.015


@pytest.mark.parametrize("steady", [True, False])
def test_traction_bound_per_element(steady):
    law = FrictionLaw("exponential", MU, 0.25, velocity=1.0)
    if steady:
        r = _run(-0.003, law)
    else:
        u = None
        for _ in range(5):
            r = fastsim_transient(a, b, N, G, NU, MU, 0.0, -0.003, 0.0, 2 * a / 20, u, friction=law, speed=V)
            u = r.u
    assert r.slip.any() and r.adhesion.any()
    s = V * np.hypot(r.sx, r.sy)
    bound = law.mu(s) * r.pn
    mag = np.hypot(r.px, r.py)
    tol = 1e-12 * bound.max()
    assert np.all(mag <= bound + tol)
    assert np.allclose(mag[r.slip], bound[r.slip], rtol=0, atol=tol)
    assert np.all(s[r.adhesion] == 0.0)
    assert np.all((r.px * r.sx + r.py * r.sy)[r.slip] < 0)


def test_falling_law_lowers_the_saturated_force():
    gys = [-0.01, -0.02, -0.05, -0.1]
    falling = FrictionLaw("rational", MU, 0.25, velocity=0.5)
    rising = FrictionLaw("rational", MU, 0.5, velocity=0.5)
    f = [abs(_run(gy, falling).F2) / N for gy in gys]
    c = [abs(_run(gy).F2) / N for gy in gys]
    r = [abs(_run(gy, rising).F2) / N for gy in gys]
    assert np.all(np.diff(f) < 0)
    assert np.all(np.diff(c) >= -1e-12)
    assert np.all(np.diff(r) > 0)


def test_transient_reaches_the_steady_uniform_grid():
    """With constant creepage the transient equals the steady march on the same grid after nx steps."""
    law = FrictionLaw("exponential", MU, 0.25, velocity=1.0)
    dx = 2 * a / 20
    st = _run(-0.005, law, dx=dx)
    u = None
    for _ in range(st.px.shape[0] + 2):
        tr = fastsim_transient(a, b, N, G, NU, MU, 0.0, -0.005, 0.0, dx, u, friction=law, speed=V)
        u = tr.u
    assert tr.F2 == pytest.approx(st.F2, rel=1e-12)


def test_bad_input():
    law = FrictionLaw("linear", MU, 0.3)
    with pytest.raises(ValueError, match="speed = None"):
        fastsim(a, b, N, G, NU, MU, gy=-0.01, friction=law)
    with pytest.raises(ValueError, match=r"friction\.mu_static"):
        fastsim(a, b, N, G, NU, 0.3, gy=-0.01, friction=law, speed=V)
    with pytest.raises(ValueError, match="speed"):
        fastsim_transient(a, b, N, G, NU, MU, 0.0, -0.01, 0.0, 1e-3, friction=law, speed=0.0)
