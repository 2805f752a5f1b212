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


# -- two terms (CONTACT's second term) ---------------------------------------------------------------------

@pytest.mark.parametrize("kind", FALLING)
def test_two_terms_against_their_formulas(kind):
    """mu(s) = mu_k + a1 f(s/v1) + a2 f2(s/v2) with CONTACT's shapes (the rational's second 1/(1 + r^2)),
    written out by hand; mu_static = mu_k + a1 + a2 = mu(0); both terms halve at their velocity."""
    law = FrictionLaw(kind, mu_kinetic=0.2, terms=((0.15, 0.8), (0.1, 0.05)))
    s = np.linspace(0.0, 4.0, 41)
    f = {"linear": (lambda r: np.clip(1 - r / 2, 0, None),) * 2,
         "rational": (lambda r: 1 / (1 + r), lambda r: 1 / (1 + r * r)),
         "exponential": (lambda r: 0.5 ** r,) * 2}[kind]
    np.testing.assert_allclose(law.mu(s), 0.2 + 0.15 * f[0](s / 0.8) + 0.1 * f[1](s / 0.05), rtol=2e-15)
    assert law.mu_static == 0.2 + 0.15 + 0.1 == law.mu(0.0)
    assert law.velocity == 0.8 and law.velocities == (0.8, 0.05)
    assert not law.is_constant and law.all_terms == ((0.15, 0.8), (0.1, 0.05))
    # each term's shape is halved at its own velocity
    assert f[1](1.0) == 0.5 and f[0](1.0) == 0.5


@pytest.mark.parametrize("kind", FALLING)
def test_two_term_derivative_matches_central_difference(kind):
    law = FrictionLaw(kind, mu_kinetic=0.25, terms=((0.1, 0.5), (0.08, 0.07)))
    s = np.array([0.01, 0.04, 0.2, 0.6, 0.9, 3.0])  # away from the linear kinks at 0.14 and 1.0
    h = 1e-7
    fd = (law.mu(s + h) - law.mu(s - h)) / (2 * h)
    np.testing.assert_allclose(law.dmu_ds(s), fd, rtol=1e-6, atol=1e-9)


def test_one_term_forms_are_one_law_with_the_old_key():
    """A one-term law given as terms, or a two-term law with a zero term, is the one-term law: the same
    fields, the same key as before terms existed (caches and stores keep theirs), the same mu(s)."""
    old = FrictionLaw("exponential", 0.4, 0.25, velocity=0.5)
    assert old.terms == () and old.key == ("exponential", 0.4, 0.25, 0.5, 0.0)
    assert old.all_terms == ((0.4 - 0.25, 0.5),)
    for law in (FrictionLaw("exponential", mu_kinetic=0.25, terms=((0.4 - 0.25, 0.5),)),
                FrictionLaw("exponential", mu_kinetic=0.25, terms=((0.4 - 0.25, 0.5), (0.0, 0.01))),
                FrictionLaw("exponential", mu_kinetic=0.25, terms=((0.0, 3.0), (0.4 - 0.25, 0.5))),
                FrictionLaw("exponential", 0.4, 0.25, 0.5, terms=[[0.4 - 0.25, 0.5]])):
        assert law == old and law.key == old.key
    s = np.linspace(0, 3, 31)
    assert np.array_equal(FrictionLaw("exponential", mu_kinetic=0.25, terms=((0.15, 0.5),)).mu(s), old.mu(s))
    # all amplitudes zero: the constant law, Coulomb's key
    assert FrictionLaw("linear", mu_kinetic=0.3, terms=((0.0, 1.0), (0.0, 2.0))).key == FrictionLaw.coulomb(0.3).key


def test_rational_keeps_a_lone_second_term():
    """The rational kind's second term has its own shape (1/(1 + r^2)): with a zero first term it stays the
    second term (not the one-term law 1/(1 + r)); the linear and exponential kinds' become the one-term law."""
    rat = FrictionLaw("rational", mu_kinetic=0.3, terms=((0.0, 1.0), (0.1, 0.2)))
    assert rat.terms == ((0.0, 1.0), (0.1, 0.2)) and rat.mu(0.2) == pytest.approx(0.35, rel=1e-15)
    assert rat.dmu_ds(0.0) == 0.0  # flat at zero slip
    one = FrictionLaw("rational", 0.4, 0.3, velocity=0.2)
    assert rat.key != one.key and rat.mu(0.1) != pytest.approx(one.mu(0.1), rel=1e-3)
    lin = FrictionLaw("linear", mu_kinetic=0.3, terms=((0.0, 1.0), (0.1, 0.2)))
    assert lin.terms == () and lin == FrictionLaw("linear", 0.4, 0.3, velocity=0.2)


def test_two_term_key():
    """A two-term law's key: the one-term key of its mu_s, mu_k, v_1, memory, then "terms" and the four
    numbers (flat: it survives a JSON round trip); the memory velocity enters with a memory."""
    law = FrictionLaw("linear", mu_kinetic=0.25, terms=((0.1, 0.5), (0.05, 0.2)))
    assert law.key == ("linear", 0.25 + 0.1 + 0.05, 0.25, 0.5, 0.0, "terms", 0.1, 0.5, 0.05, 0.2)
    import json
    assert tuple(json.loads(json.dumps(law.key))) == law.key
    mem = FrictionLaw("linear", mu_kinetic=0.25, terms=((0.1, 0.5), (0.05, 0.2)), memory_distance=1e-5)
    assert mem.key == law.key[:4] + (1e-5, 0.01, "terms", 0.1, 0.5, 0.05, 0.2)
    assert FrictionLaw("linear", mu_kinetic=0.25, terms=((0.1, 0.5), (0.05, 0.3))).key != law.key
    # a given mu_static equal to mu_k + the amplitudes to round-off is kept (a Case's mu), velocity too
    given = FrictionLaw("linear", 0.4, 0.25, 0.5, terms=((0.4 - 0.25 - 0.05, 0.5), (0.05, 0.2)))
    assert given.mu_static == 0.4 and given.mu(0.0) == pytest.approx(0.4, rel=1e-15)
    # a rising second term on a falling first, allowed while mu(s) > 0
    mixed = FrictionLaw("exponential", mu_kinetic=0.3, terms=((0.2, 0.1), (-0.1, 2.0)))
    assert mixed.mu(0.0) == pytest.approx(0.4) and mixed.mu(50.0) == pytest.approx(0.3, abs=1e-6)
    assert mixed.mu(0.5) < mixed.mu(50.0)  # fallen below mu_k on the way, then risen back


@pytest.mark.parametrize("kwargs, field", [
    (dict(kind="coulomb", terms=((0.1, 1.0),)), "FrictionLaw.terms"),
    (dict(kind="linear", terms=((0.1, 1.0), (0.1, 0.5))), "FrictionLaw.mu_kinetic"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((0.1, 1.0), (0.1, 0.5), (0.1, 0.1))), "FrictionLaw.terms"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((0.1, 1.0, 3.0),)), "FrictionLaw.terms"),
    (dict(kind="linear", mu_kinetic=0.2, terms=(0.1, 1.0)), "FrictionLaw.terms"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((0.1, 0.0), (0.1, 0.5))), r"FrictionLaw.terms[0] velocity"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((0.1, 1.0), (0.1, -0.5))), r"FrictionLaw.terms[1] velocity"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((float("nan"), 1.0), (0.1, 0.5))), r"FrictionLaw.terms[0] amplitude"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((0.3, 1.0), (-0.25, 0.5))), "FrictionLaw.terms"),
    (dict(kind="linear", mu_static=0.5, mu_kinetic=0.2, terms=((0.1, 1.0), (0.1, 0.5))), "FrictionLaw.mu_static"),
    (dict(kind="linear", mu_kinetic=0.2, velocity=0.5, terms=((0.1, 1.0), (0.1, 0.5))), "FrictionLaw.velocity"),
    (dict(kind="linear", mu_kinetic=0.2, terms=((1.9, 1.0), (0.1, 0.5))), "FrictionLaw.mu_static"),
])
def test_bad_terms_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.").replace("[", r"\[").replace("]", r"\]")):
        FrictionLaw(**kwargs)
