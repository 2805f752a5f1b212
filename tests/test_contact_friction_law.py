"""CONTACT (steady and transient TANG) with a local falling friction law (issue 28, step 2).

Default contact on a small 12 x 12 grid (fast); the slip velocity of an element is V |S| / dx.
"""

import numpy as np
import pytest

from kernels import default_case
from kernels.contact.contact import TransientContact, contact_rolling, contact_shift, hertz_window
from kernels.contact.friction_law import FrictionLaw

_c = default_case()
A, B, N, G, NU, V = _c.geometry.A, _c.geometry.B, _c.preload, _c.material.G, _c.material.nu, _c.speed
MU = 0.4
GRID = dict(nx=12, ny=12)


def _run(gy, law=None, **kw):
    return contact_rolling(A, B, N, G, NU, MU, gy=gy, friction=law, speed=V, **GRID, **kw)


def _slip_velocity(r):
    return np.hypot(r.sx, r.sy) * V / (r.x[1] - r.x[0])


@pytest.mark.parametrize("kind", ["linear", "rational", "exponential"])
@pytest.mark.parametrize("steady", [True, False])
def test_constant_falling_law_is_coulomb_bitwise(kind, steady):
    kw = {} if steady else dict(steady=False, n_steps=6)
    ref = _run(-0.004, None, **kw)
    r = _run(-0.004, FrictionLaw(kind, MU, MU, velocity=0.3), **kw)
    for name in ("px", "py", "sx", "sy", "stick"):
        assert np.array_equal(getattr(r, name), getattr(ref, name)), name
    assert (r.F1, r.F2, r.F3) == (ref.F1, ref.F2, ref.F3)


def test_full_slip_at_the_kinetic_floor():
    """Linear law, rigid slip 4.2 m/s far past its floor 2v = 0.2 m/s: |F| = mu_k F3 in full slip."""
    gy = -0.3
    law = FrictionLaw("linear", MU, 0.25, velocity=0.1)
    r, ref = _run(gy, law), _run(gy, None)
    # the leading-edge elements carry almost no traction in stick: Coulomb's own |F|/(mu F3) is 1 - 3e-7
    assert np.hypot(ref.F1, ref.F2) / ref.F3 == pytest.approx(MU, rel=2e-6)
    assert np.hypot(r.F1, r.F2) / r.F3 == pytest.approx(0.25, rel=2e-6)


@pytest.mark.parametrize("kind", ["rational", "exponential", "linear"])
def test_full_slip_force_is_mu_of_the_rigid_slip(kind):
    """|F|/F3 -> mu(|gy| V) in full slip: the element slips differ from the rigid slip s_r only by the
    elastic term (5 % of s_r at gy = -0.1, 1.5 % at -0.3), so by the mean-value theorem
    ||F|/F3 - mu(s_r)| <= max|mu'| max|s_i - s_r| (+ 1e-6 for the near-stick leading-edge elements)."""
    law = FrictionLaw(kind, MU, 0.25, velocity=2.0 if kind != "linear" else 5.0)
    for gy in (-0.1, -0.3):
        r = _run(gy, law)
        sr = abs(gy) * V
        s = _slip_velocity(r)[r.contact]
        assert np.all(r.slip[r.contact].mean() > 0.95)
        ds = np.max(np.abs(s - sr))
        assert ds < 0.06 * sr
        grid = np.linspace(s.min(), s.max(), 201)
        slope = np.max(np.abs(law.dmu_ds(grid)))
        err = abs(np.hypot(r.F1, r.F2) / r.F3 - law.mu(sr))
        assert err <= slope * ds + 1e-6 * MU
        assert err < 2e-3 * law.mu(sr)
        # and it is not the Coulomb result
        assert abs(np.hypot(r.F1, r.F2) / r.F3 - MU) > 0.015


@pytest.mark.parametrize("steady", [True, False])
def test_traction_bound_per_element(steady):
    law = FrictionLaw("exponential", MU, 0.25, velocity=1.0)
    kw = {} if steady else dict(steady=False, n_steps=10)
    r = _run(-0.003, law, **kw)  # partial slip
    assert r.stick.any() and r.slip.any()
    s = _slip_velocity(r)
    bound = law.mu(s) * r.p
    mag = np.hypot(r.px, r.py)
    tol = 1e-9 * bound.max()
    assert np.all(mag[r.contact] <= bound[r.contact] + tol)
    assert np.allclose(mag[r.slip], bound[r.slip], rtol=0, atol=tol)  # slip: on the bound
    assert np.all(s[r.stick] == 0.0)  # stick: no slip, so mu_s
    assert np.all(mag[r.stick] <= MU * r.p[r.stick] + tol)
    # in slip the traction opposes the slip (friction dissipates)
    assert np.all((r.px * r.sx + r.py * r.sy)[r.slip] < 0)


def test_falling_law_lowers_the_saturated_force():
    gys = [-0.01, -0.02, -0.05, -0.1]
    falling = FrictionLaw("rational", MU, 0.25, velocity=0.5)
    rising = FrictionLaw("rational", MU, 0.5, velocity=0.5)
    f = [abs(_run(gy, falling).F2) / N for gy in gys]
    c = [abs(_run(gy, None).F2) / N for gy in gys]
    r = [abs(_run(gy, rising).F2) / N for gy in gys]
    assert np.all(np.diff(f) < 0)  # the friction curve falls past saturation
    assert np.all(np.diff(c) >= -1e-9)  # Coulomb's saturates
    assert np.all(np.diff(r) > 0)  # a rising law keeps rising
    assert np.all(np.array(f) < np.array(c)) and np.all(np.array(r) > np.array(c))


def test_transient_converges_to_steady_with_a_mild_law():
    """|d mu/ds| small enough for a unique solution: the transient from rest reaches the steady state."""
    law = FrictionLaw("exponential", MU, 0.25, velocity=1.0)
    st = _run(-0.01, law)
    tr = _run(-0.01, law, steady=False, n_steps=48)
    assert tr.F2 == pytest.approx(st.F2, rel=1e-8)
    assert tr.F2 / tr.F3 < 0.395  # below Coulomb's 0.3999


def test_bad_input():
    law = FrictionLaw("linear", MU, 0.3)
    win = hertz_window(A, B, N, G, NU)
    with pytest.raises(ValueError, match="speed = None"):
        TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, win, friction=law)
    with pytest.raises(ValueError, match=r"friction\.mu_static"):
        TransientContact(A, B, G, NU, 0.5, 0.5e-3, 0.5e-3, win, friction=law, speed=V)
    with pytest.raises(ValueError, match="speed"):
        TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, win, friction=law, speed=-1.0)
    s = TransientContact(A, B, G, NU, MU, 0.5e-3, 0.5e-3, win, friction=law, speed=V)
    with pytest.raises(ValueError, match="rolling = False"):
        s.step(load=N, shift2=1e-6, rolling=False)
    # Coulomb shift is untouched by a constant law
    r0 = contact_shift(A, B, N, G, NU, MU, shift2=1e-6, **GRID)
    assert r0.F2 < 0


@pytest.mark.parametrize("gy", [-0.003, -0.01])
def test_steady_with_memory_is_the_transients_limit(gy):
    """Friction memory: steady rolling integrates the memory along x in one solution (upstream element's
    mu), the transient carries it from step to step; two code paths, one limit. A mild law (unique
    solution), 20 um memory at s0 = 10 mm/s, 96 steps from rest (8 window lengths) against steady:
    forces to 1e-8 (measured 1.5e-10 and 7e-13 relative; after 48 steps partial slip is still 5.6e-7
    off, as without memory) and the mu fields to 1e-8. The memory raises the partial- and full-slip force above
    the memoryless law's (mu lags behind its fall), below Coulomb's."""
    law = FrictionLaw("exponential", MU, 0.25, velocity=1.0, memory_distance=2e-5, memory_velocity=0.01)
    win = hertz_window(A, B, N, G, NU)
    dx = (win[1] - win[0]) / GRID["nx"]
    st_s = TransientContact(A, B, G, NU, MU, dx, (win[3] - win[2]) / GRID["ny"], win, friction=law, speed=V)
    st = st_s.steady(load=N, gy=gy)
    tr_s = TransientContact(A, B, G, NU, MU, dx, (win[3] - win[2]) / GRID["ny"], win, friction=law, speed=V)
    for _ in range(96):
        tr = tr_s.step(load=N, gy=gy)
    assert tr.F2 == pytest.approx(st.F2, rel=1e-8)
    np.testing.assert_allclose(tr_s.mu_field, st_s.mu_field, rtol=0, atol=1e-8)
    plain = _run(gy, FrictionLaw("exponential", MU, 0.25, velocity=1.0))
    coulomb = _run(gy)
    assert abs(plain.F2) < abs(st.F2) < abs(coulomb.F2)


def test_memory_is_part_of_the_state():
    """A step repeated from a snapshot (the implicit coupling's trials) gives the same forces and mu
    field; reset forgets the memory; a copy carries it."""
    law = FrictionLaw("linear", MU, 0.25, velocity=0.1, memory_distance=1e-5)
    win = hertz_window(A, B, N, G, NU)
    s = TransientContact(A, B, G, NU, MU, (win[1] - win[0]) / 12, (win[3] - win[2]) / 12, win, friction=law, speed=V)
    assert s.mu_field is None
    for _ in range(5):
        s.step(load=N, gy=-0.01)
    snap, other = s.snapshot(), s.copy()
    a = s.step(load=N, gy=-0.008)
    mu_a = s.mu_field
    s.restore(snap)
    s.step(load=N, gy=-0.012)  # a different trial in between
    s.restore(snap)
    b = s.step(load=N, gy=-0.008)
    c = other.step(load=N, gy=-0.008)
    for r in (b, c):
        assert r.F2 == pytest.approx(a.F2, rel=1e-9, abs=1e-9 * N)
    np.testing.assert_allclose(s.mu_field, mu_a, rtol=0, atol=1e-9)
    # the memory holds mu above the law's value at the element's own slip velocity somewhere in slip
    slip_v = _slip_velocity(b)
    assert np.any(s.mu_field[b.slip] > law.mu(slip_v[b.slip]) + 1e-3)
    s.reset()
    assert s.mu_field is None


def test_fastsim_refuses_memory():
    from kernels.contact.fastsim import fastsim
    h = __import__("kernels.contact.hertz", fromlist=["hertz"]).hertz(A, B, N, G, NU)
    law = FrictionLaw("linear", MU, 0.25, velocity=0.1, memory_distance=1e-5)
    with pytest.raises(ValueError, match=r"friction\.memory_distance"):
        fastsim(h.a, h.b, N, G, NU, MU, gy=-0.01, friction=law, speed=V)
