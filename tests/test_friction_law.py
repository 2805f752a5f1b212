"""Local friction laws (kernels.contact.friction_law, issue 28): values, derivatives, validation."""

import numpy as np
import pytest

from kernels.contact.friction_law import FrictionLaw, as_law

FALLING = ("linear", "rational", "exponential")


@pytest.mark.parametrize("kind", FALLING)
def test_static_kinetic_and_halving(kind):
    law = FrictionLaw(kind, 0.5, 0.3, velocity=0.7)
    assert law.mu(0.0) == 0.5
    # the falling part is halved at s = v for every kind (CONTACT's sabsh)
    assert law.mu(0.7) == pytest.approx(0.3 + 0.5 * 0.2, rel=1e-14)
    assert law.mu(1e6) == pytest.approx(0.3, abs=1e-6 if kind == "rational" else 1e-15)


def test_shapes_against_their_formulas():
    s = np.linspace(0.0, 5.0, 11)
    lin = FrictionLaw("linear", 0.6, 0.2, velocity=1.0).mu(s)
    np.testing.assert_allclose(lin, 0.2 + 0.4 * np.clip(1 - s / 2, 0, None), rtol=1e-15)
    rat = FrictionLaw("rational", 0.6, 0.2, velocity=2.0).mu(s)
    np.testing.assert_allclose(rat, 0.2 + 0.4 / (1 + s / 2), rtol=1e-15)
    ex = FrictionLaw("exponential", 0.6, 0.2, velocity=0.5).mu(s)
    np.testing.assert_allclose(ex, 0.2 + 0.4 * 0.5 ** (s / 0.5), rtol=1e-14)


@pytest.mark.parametrize("kind", FALLING + ("coulomb",))
def test_derivative_matches_central_difference(kind):
    law = FrictionLaw(kind, 0.5, 0.3 if kind != "coulomb" else None, velocity=0.4)
    s = np.array([0.05, 0.3, 0.55, 1.1, 3.0])  # away from the linear kink at 0.8
    h = 1e-6
    fd = (law.mu(s + h) - law.mu(s - h)) / (2 * h)
    np.testing.assert_allclose(law.dmu_ds(s), fd, rtol=1e-7, atol=1e-10)


def test_rising_law_and_constant_detection():
    rising = FrictionLaw("rational", 0.3, 0.5, velocity=1.0)
    assert np.all(np.diff(rising.mu(np.linspace(0, 10, 50))) > 0)
    assert FrictionLaw("exponential", 0.4, 0.4).is_constant
    assert FrictionLaw("exponential", 0.4, 0.4).key == FrictionLaw.coulomb(0.4).key
    assert FrictionLaw("linear", 0.4, 0.3).key != FrictionLaw("rational", 0.4, 0.3).key
    assert as_law(FrictionLaw("linear", 0.4, 0.4), 0.4) is None
    assert as_law(None, 0.4) is None


@pytest.mark.parametrize("kwargs, field", [
    (dict(kind="sticky"), "FrictionLaw.kind"),
    (dict(kind="linear", mu_static=-0.1), "FrictionLaw.mu_static"),
    (dict(kind="linear", mu_kinetic=0.0), "FrictionLaw.mu_kinetic"),
    (dict(kind="linear", mu_kinetic=0.2, velocity=0.0), "FrictionLaw.velocity"),
    (dict(kind="coulomb", mu_kinetic=0.2), "FrictionLaw.mu_kinetic"),
    (dict(kind="linear", mu_kinetic=0.2, memory_distance=-1e-3), "FrictionLaw.memory_distance"),
    (dict(kind="linear", mu_kinetic=0.2, memory_distance=float("inf")), "FrictionLaw.memory_distance"),
    (dict(kind="linear", mu_kinetic=0.2, memory_distance=1e-5, memory_velocity=-0.01), "FrictionLaw.memory_velocity"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        FrictionLaw(**kwargs)


def test_law_must_match_the_solvers_mu():
    with pytest.raises(ValueError, match=r"friction\.mu_static"):
        as_law(FrictionLaw("linear", 0.4, 0.3), 0.5)
    with pytest.raises(ValueError, match="friction = "):
        as_law(0.3, 0.3)


def test_memory_relaxation():
    """relax: theta = d / (d + dt max(s, s0)), mu = theta mu_v + (1 - theta) mu(s) (module docstring),
    against the numbers worked by hand; no memory gives mu(s); a constant law ignores the memory."""
    law = FrictionLaw("exponential", 0.4, 0.25, velocity=0.1, memory_distance=1e-5, memory_velocity=0.01)
    dt = 0.5e-3 / 13.9
    # s = 0.139 m/s: dt s = 5e-6 m, theta = 1e-5 / 1.5e-5 = 2/3
    s = 0.139
    assert law.relax(0.4, s, dt) == pytest.approx(2 / 3 * 0.4 + 1 / 3 * law.mu(s), rel=1e-12)
    # below s0 the relaxation runs at s0: theta = 1e-5 / (1e-5 + dt 0.01), the same at s = 0 and s = s0 / 2
    th = 1e-5 / (1e-5 + dt * 0.01)
    for s in (0.0, 0.005):
        assert law.relax(0.3, s, dt) == pytest.approx(th * 0.3 + (1 - th) * law.mu(s), rel=1e-14)
    # vectorised, mu_v per element
    mv, sv = np.array([0.4, 0.3, 0.25]), np.array([0.0, 0.05, 1.0])
    np.testing.assert_allclose(law.relax(mv, sv, dt), [law.relax(a, b, dt) for a, b in zip(mv, sv)], rtol=1e-15)
    # memory_velocity 0: a stick element keeps its mu (theta = 1)
    assert FrictionLaw("linear", 0.4, 0.25, velocity=0.1, memory_distance=1e-5, memory_velocity=0.0).relax(0.31, 0.0, dt) == 0.31
    nomem = FrictionLaw("exponential", 0.4, 0.25, velocity=0.1)
    assert nomem.relax(0.3, 0.139, dt) == nomem.mu(0.139)
    assert not nomem.has_memory and law.has_memory
    assert not FrictionLaw("linear", 0.4, 0.4, memory_distance=1e-5).has_memory


def test_memory_in_the_key():
    """The memory enters the key (with its s0); without memory the key is the one of before memory (s0
    unused); a constant law with memory is Coulomb's."""
    base = FrictionLaw("linear", 0.4, 0.25, velocity=0.1)
    assert base.key == ("linear", 0.4, 0.25, 0.1, 0.0)
    assert FrictionLaw("linear", 0.4, 0.25, velocity=0.1, memory_velocity=0.3).key == base.key
    m1 = FrictionLaw("linear", 0.4, 0.25, velocity=0.1, memory_distance=1e-5)
    m2 = FrictionLaw("linear", 0.4, 0.25, velocity=0.1, memory_distance=1e-5, memory_velocity=0.05)
    assert m1.key == ("linear", 0.4, 0.25, 0.1, 1e-5, 0.01) and m1.key != m2.key != base.key
    assert FrictionLaw("linear", 0.4, 0.4, memory_distance=1e-5).key == FrictionLaw.coulomb(0.4).key
