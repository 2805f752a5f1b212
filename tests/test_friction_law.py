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
    (dict(kind="linear", mu_kinetic=0.2, memory_distance=1e-3), "FrictionLaw.memory_distance"),
])
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        FrictionLaw(**kwargs)


def test_law_must_match_the_solvers_mu():
    with pytest.raises(ValueError, match=r"friction\.mu_static"):
        as_law(FrictionLaw("linear", 0.4, 0.3), 0.5)
    with pytest.raises(ValueError, match="friction = "):
        as_law(0.3, 0.3)
