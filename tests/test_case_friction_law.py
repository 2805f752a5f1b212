"""Falling friction in the Case and in SPOINT's global curve (issue 28, step 4)."""

import numpy as np
import pytest

from kernels import default_case, simulate, simulate_batch
from kernels.contact import global_friction
from kernels.contact.friction import FrictionCurve
from kernels.contact.global_friction import check_friction, friction_curve_for
from kernels.squeal.metrics import lateral_force_level

LAW = dict(friction_law="exponential", mu_kinetic=0.3, friction_velocity=1.0)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CURVE_SQUEAL_CACHE", str(tmp_path))
    global_friction._cached.cache_clear()
    global_friction._cached_law.cache_clear()
    yield tmp_path
    global_friction._cached.cache_clear()
    global_friction._cached_law.cache_clear()


def test_case_fields_and_keys():
    c = default_case()
    assert (c.friction_law, c.mu_kinetic, c.friction_velocity, c.friction_memory) == ("coulomb", 0.4, 1.0, 0.0)
    assert len(c.friction_key) == 8  # the Coulomb key of before (caches, SPOINT-T calibrations)
    # Coulomb has no kinetic level or velocity: one identity for every Coulomb case
    assert default_case(mu=0.3, mu_kinetic=0.2, friction_velocity=3.0) == default_case(mu=0.3)
    assert c.replace(mu=0.5).mu_kinetic == 0.5
    f = default_case(**LAW)
    assert f.local_friction.mu(0.0) == 0.4 and f.local_friction.mu(1.0) == pytest.approx(0.35)
    assert f.friction_key[:8] == c.friction_key and f.friction_key[8] == ("exponential", 0.4, 0.3, 1.0, 0.0)
    assert default_case(**dict(LAW, friction_law="rational")).friction_key != f.friction_key
    # a falling kind at mu_kinetic = mu is Coulomb, with Coulomb's key
    assert default_case(friction_law="linear").friction_key == c.friction_key


@pytest.mark.parametrize("kw, field", [
    (dict(friction_law="stribeck"), "Case.friction_law"),
    (dict(LAW, mu_kinetic=0.0), "Case.mu_kinetic"),
    (dict(LAW, friction_velocity=-1.0), "Case.friction_velocity"),
    (dict(LAW, friction_memory=1e-3, model="fastsim"), "Case.friction_memory"),
    (dict(LAW, model="fastsim"), "Case.friction_law"),
    (dict(LAW, model="spoint-t"), "Case.friction_law"),
])
def test_bad_case_fields(kw, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        default_case(**kw)


def test_global_curve_from_contact_with_the_law(cache):
    case = default_case(**LAW)
    law = case.local_friction
    curve = friction_curve_for(case)
    assert curve.source == "contact-law" and curve.law == law.key and curve.coulomb_mu == 0.4
    coulomb = friction_curve_for(default_case())
    k = int(np.argmax(curve.mu))
    # rises like Coulomb's (a stick area, s ~ 0 there, has mu_s), peaks below mu_s, then falls
    assert 0.37 < curve.mu[k] < 0.4
    assert np.all(np.diff(curve.mu[k:]) < 0)
    assert np.all(curve.mu[1:] <= coulomb.value(curve.s[1:]) + 1e-9)
    # in full slip the curve is the local law at the rigid slip (up to the elastic slip, as CONTACT's test)
    tail = curve.s >= 1.0
    assert np.allclose(curve.mu[tail], law.mu(curve.s[tail]), rtol=2e-3, atol=0)
    assert curve.s[-1] >= 10 * law.velocity
    # curves of other laws are refused
    check_friction(case, curve)
    with pytest.raises(ValueError, match="local law"):
        check_friction(case, coulomb)
    with pytest.raises(ValueError, match="local law"):
        check_friction(default_case(), curve)
    assert FrictionCurve.from_dict(curve.to_dict()) == curve


def test_spoint_batch_equals_numpy_with_a_falling_law():
    case = default_case(duration=0.1, run_until="duration", **LAW)
    h = simulate(case)
    b = simulate_batch([case])
    assert b["L_F2"][0] == pytest.approx(lateral_force_level(h.F2), abs=1e-6)
    # the falling curve feeds energy in: the level is above Coulomb's at the same time
    c0 = simulate(case.replace(friction_law="coulomb"))
    assert lateral_force_level(h.F2) > lateral_force_level(c0.F2)


def test_sweep_axes_and_record_round_trip():
    from kernels.params import case_from_record, case_key, case_record
    from sweeps import parse_spec

    spec = parse_spec("""
[sweep]
name = "falling"

[axes]
friction_law = ["coulomb", "exponential"]
mu_kinetic = [0.3, 0.35]

[fixed]
friction_velocity = 0.5

[run]
duration = 0.1
""")
    cases = spec.cases()
    # the two Coulomb cases are one case (no kinetic level): a sweep may cross the axes
    assert len({case_key(c) for c in cases}) == 3
    falling = [c for c in cases if c.friction_law == "exponential"]
    assert sorted(c.mu_kinetic for c in falling) == [0.3, 0.35]
    assert all(c.friction_velocity == 0.5 for c in falling)
    for c in cases:
        assert case_from_record(case_record(c)) == c


@pytest.mark.parametrize("model", ["contact", "contact-implicit"])
def test_contact_time_loop_takes_the_law(model):
    """The CONTACT steppers carry the case's law: a constant one is Coulomb bitwise, a falling one lowers
    the full-slip creep force at the static start to about mu(s0) F3 (s0 = |gy| V = 0.139 m/s)."""
    case = default_case(model=model, duration=40 * default_case().dt, run_until="duration")
    ref = simulate(case)
    same = simulate(case.replace(friction_law="linear"))  # mu_kinetic = mu: constant
    assert np.array_equal(same.F2, ref.F2) and np.array_equal(same.F3, ref.F3)
    falling = case.replace(**LAW)
    h = simulate(falling)
    mu_s0 = falling.local_friction.mu(abs(case.gy) * case.speed)
    assert h.F2[0] / h.F3[0] == pytest.approx(mu_s0, rel=0.02)
    assert h.F2[0] < 0.99 * ref.F2[0]  # mu(s0) = 0.391 against Coulomb's 0.3999


# -- a second term (CONTACT's two-term laws) ----------------------------------------------------------------

TWO = dict(LAW, mu_kinetic=0.25, friction_velocity=0.5, friction_amplitude2=0.05, friction_velocity2=0.05)


def test_second_term_fields_and_keys():
    """friction_amplitude2, friction_velocity2 make the two-term law with a_1 = mu - mu_k - a_2 (mu stays
    mu(0)); unused (a_2 = 0) they stay out of the case key, so every one-term and Coulomb case keeps its key,
    and the default case its 2e2746441a280e2f; a Coulomb case has no second term."""
    from kernels.contact.friction_law import FrictionLaw
    from kernels.params import case_from_record, case_key, case_record

    c = default_case(**TWO)
    law = c.local_friction
    assert law == FrictionLaw("exponential", mu_kinetic=0.25, terms=((0.4 - 0.25 - 0.05, 0.5), (0.05, 0.05)))
    assert law.mu_static == 0.4 and law.mu(0.0) == pytest.approx(0.4, rel=1e-15)
    assert law.mu(0.05) == pytest.approx(0.25 + 0.1 * 0.5 ** 0.1 + 0.05 * 0.5, rel=1e-14)
    assert c.friction_key[8] == law.key and "terms" in law.key
    one = default_case(**dict(TWO, friction_amplitude2=0.0))
    assert one.local_friction == FrictionLaw("exponential", 0.4, 0.25, 0.5) and one.local_friction.terms == ()
    assert case_key(one) == case_key(one.replace(friction_velocity2=3.0))
    assert case_key(one) != case_key(c) != case_key(c.replace(friction_velocity2=0.06))
    assert case_key(default_case()) == "2e2746441a280e2f"
    assert case_key(default_case(friction_velocity2=0.3)) == "2e2746441a280e2f"
    assert default_case(friction_amplitude2=0.05) == default_case()  # Coulomb: no second term
    assert case_from_record(case_record(c)) == c
    # a record written before the fields existed reads as the one-term law
    rec = case_record(one)
    del rec["friction_amplitude2"], rec["friction_velocity2"]
    assert case_from_record(rec) == one


@pytest.mark.parametrize("kw, field", [
    (dict(TWO, friction_amplitude2=2.5), "Case.friction_amplitude2"),
    (dict(TWO, friction_amplitude2=float("nan")), "Case.friction_amplitude2"),
    (dict(TWO, friction_velocity2=0.0), "Case.friction_velocity2"),
    (dict(TWO, friction_velocity2=-1.0), "Case.friction_velocity2"),
    # a_1 = 0.45 falling, a_2 = -0.3 rising: mu(s) would reach 0.25 - 0.3 < 0
    (dict(TWO, friction_amplitude2=-0.3), "Case.friction_amplitude2"),
    (dict(TWO, model="fastsim"), "Case.friction_law"),
    (dict(TWO, mu_kinetic=0.4, model="fastsim"), "Case.friction_law"),  # mu_k = mu, still not constant
])
def test_bad_second_term_fields(kw, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        default_case(**kw)


def test_global_curve_with_two_terms(cache):
    """SPOINT's curve from CONTACT with a two-term law: in full slip it is the two-term law at the rigid
    slip (as the one-term curve above), its tail reaches 10 times the larger velocity, and check_friction
    tells it from the one-term law's curve."""
    case = default_case(**dict(TWO, friction_velocity=1.0, friction_amplitude2=0.1, friction_velocity2=0.1))
    law = case.local_friction
    curve = friction_curve_for(case)
    assert curve.source == "contact-law" and curve.law == law.key
    tail = curve.s >= 1.0
    assert np.allclose(curve.mu[tail], law.mu(curve.s[tail]), rtol=2e-3, atol=0)
    assert curve.s[-1] >= 10 * 1.0
    check_friction(case, curve)
    with pytest.raises(ValueError, match="local law"):
        check_friction(case.replace(friction_amplitude2=0.0), curve)
    assert FrictionCurve.from_dict(curve.to_dict()) == curve


def test_report_names_the_second_term():
    """The report's law names (services.friction_laws.law_name): a one-term law as before, a two-term law
    with its second term."""
    from services.friction_laws import law_name

    assert law_name(default_case(**LAW).local_friction) == "exponential 0.4->0.3 v=1"
    assert law_name(default_case(**TWO).local_friction) == "exponential 0.4->0.25 v=0.5 + 0.05 at v=0.05"
