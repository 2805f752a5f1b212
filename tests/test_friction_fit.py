"""The inverse of the global friction curve (issue 28): a traction curve back to CONTACT's local law.

Grid: the default contact (780 mm wheel, 0.3 m crown, 50 kN, steel, 50 km/h) on CONTACT elements of
2 mm (6 x 5 over the Hertz ellipse) so that a fit (4-16 global curves of 10 points) takes about a second;
the forward curve and the fit use the same grid, so the inverse is exact up to the solver tolerance.
"""

import numpy as np
import pytest

from kernels import default_case
from kernels.contact.friction_fit import (Contact, TractionCurve, fit_friction_law, global_traction,
                                          read_traction_curve)
from kernels.contact.friction_law import FrictionLaw
from kernels.contact.global_friction import friction_curve_from_contact

A, B, N, G, NU = 1 / (2 * 0.39), 1 / (2 * 0.30), 50e3, 207e9 / 2.6, 0.3
V = 50 / 3.6
C = Contact(A, B, N, G, NU, V, dx=2e-3)
S = np.concatenate([np.geomspace(0.01, 0.5, 6), [1.0, 2.0, 4.0, 8.0]])  # m/s: creep, peak, the fall

LAWS = [FrictionLaw("exponential", 0.4, 0.3, 1.0), FrictionLaw("rational", 0.35, 0.25, 0.5),
        FrictionLaw("linear", 0.4, 0.3, 1.0), FrictionLaw("exponential", 0.3, 0.5, 0.2)]  # the last rising


def test_global_traction_is_the_derivation_of_spoint():
    """The fit's forward model is SPOINT's global curve (kernels.contact.global_friction) at its nodes."""
    law = LAWS[0]
    curve = friction_curve_from_contact(0.4, A, B, N, G, NU, V, dx=2e-3, n_points=6, friction=law)
    np.testing.assert_allclose(global_traction(law, curve.s, C), curve.mu, rtol=0, atol=1e-9)


@pytest.mark.parametrize("law", LAWS, ids=lambda l: f"{l.kind}-{l.mu_static}-{l.mu_kinetic}")
def test_inverse_recovers_the_law(law):
    t = global_traction(law, S, C)
    fit = fit_friction_law((S, t), law.kind, C)
    assert fit.law.kind == law.kind
    for got, want in ((fit.law.mu_static, law.mu_static), (fit.law.mu_kinetic, law.mu_kinetic),
                      (fit.law.velocity, law.velocity)):
        assert got == pytest.approx(want, rel=1e-6)
    assert fit.max_error < 1e-8 and fit.rms <= fit.max_error
    np.testing.assert_allclose(fit.model, t, atol=1e-8)
    np.testing.assert_allclose(fit.residuals, fit.model - t, atol=1e-15)


@pytest.mark.parametrize("law", LAWS[:2], ids=lambda l: l.kind)
def test_noisy_curve_fits_to_the_noise_level(law):
    sigma = 0.005
    t = global_traction(law, S, C)
    noise = np.random.default_rng(28).normal(0.0, sigma, S.size)
    fit = fit_friction_law((S, t + noise), law.kind, C)
    # the true law is feasible with rms(noise): the optimum is no worse; 3 parameters take at most
    # their share (n - p)/n of the noise power away, in expectation
    rms_noise = float(np.sqrt(np.mean(noise ** 2)))
    assert fit.rms <= rms_noise * (1 + 1e-9)
    assert fit.rms >= 0.5 * rms_noise * np.sqrt((S.size - 3) / S.size)
    # and the fitted curve stays within the noise of the true (noiseless) curve
    assert np.max(np.abs(fit.model - t)) < 2 * sigma
    assert fit.law.mu_static == pytest.approx(law.mu_static, abs=3 * sigma)
    assert fit.law.mu_kinetic == pytest.approx(law.mu_kinetic, abs=3 * sigma)


def test_coulomb_curve_gives_equal_static_and_kinetic():
    t = global_traction(FrictionLaw.coulomb(0.4), S, C)
    fit = fit_friction_law((S, t), "exponential", C)
    assert fit.law.mu_static == pytest.approx(0.4, abs=1e-6)
    assert fit.law.mu_kinetic == pytest.approx(fit.law.mu_static, abs=1e-6)
    assert fit.max_error < 1e-8
    coulomb = fit_friction_law((S, t), "coulomb", C)
    assert coulomb.law.kind == "coulomb" and coulomb.law.mu_static == pytest.approx(0.4, rel=1e-9)


def test_creepage_csv_round_trip_and_case_contact(tmp_path):
    """A creepage curve read from CSV is the same fit as the slip-velocity curve, at the case's contact."""
    case = default_case()
    c = Contact.of_case(case)
    assert (c.A, c.B, c.N, c.V) == pytest.approx((A, B, N, V)) and c.dx == case.dx
    law = LAWS[0]
    t = global_traction(law, S, C)
    p = tmp_path / "curve.csv"
    p.write_text("# twin disc, made by CONTACT\ncreepage,traction\n"
                 + "".join(f"{float(g)!r},{float(m)!r}\n" for g, m in zip(S / V, t)))
    curve = read_traction_curve(p)
    assert curve.quantity == "creepage"
    np.testing.assert_allclose(curve.slip_velocity(V), S, rtol=1e-15)
    fit = fit_friction_law(curve, "exponential", C)
    assert fit.law.mu_kinetic == pytest.approx(0.3, rel=1e-6) and fit.max_error < 1e-8


@pytest.mark.parametrize("text, words", [
    ("speed,traction\n0.1,0.2\n", ["header", "'speed,traction'", "slip_velocity,traction"]),
    ("slip_velocity,mu\n0.1,0.2\n", ["header", "slip_velocity,mu"]),
    ("slip_velocity,traction\n0.1,0.2\n0.2,abc\n0.3,0.3\n", ["traction = 'abc'", "line 3", "number"]),
    ("slip_velocity,traction\n0.1,0.2\n0.05,0.3\n0.3,0.3\n", ["slip_velocity = 0.05", "line 3", "increasing"]),
    ("slip_velocity,traction\n-0.1,0.2\n0.2,0.3\n0.3,0.3\n", ["slip_velocity = -0.1", "line 2", ">= 0"]),
    ("creepage,traction\n0.1,0.2\n0.2,0.3\n1.5,0.3\n", ["creepage = 1.5", "line 4", "<= 1"]),
    ("slip_velocity,traction\n0.1,0.2\n0.2,2.5\n0.3,0.3\n", ["traction = 2.5", "line 3", "[0, 2)"]),
    ("slip_velocity,traction\n0.1,0.2\n0.2,0.3,7\n", ["line 3", "3 columns"]),
    ("slip_velocity,traction\n0.1,0.2\n0.2,0.3\n", ["2 points", "at least 3"]),
    ("# only a comment\n", ["empty"]),
])
def test_bad_traction_files_refused(tmp_path, text, words):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        read_traction_curve(p)
    for w in words:
        assert w in str(e.value)
    assert str(p) in str(e.value)


@pytest.mark.parametrize("args, word", [
    (((S, S[:-1]), "exponential", C), "must match"),
    (((S, np.full(S.size, 0.3)), "stribeck", C), "kind = 'stribeck'"),
    (((S, np.full(S.size, 0.3)), "linear", (A, B)), "contact = "),
    (((S[::-1], np.full(S.size, 0.3)), "linear", C), "increasing"),
])
def test_bad_fit_input_refused(args, word):
    with pytest.raises(ValueError, match=None) as e:
        fit_friction_law(*args)
    assert word in str(e.value)


def test_contact_fields_checked():
    with pytest.raises(ValueError, match="Contact.dx"):
        Contact(A, B, N, G, NU, V, dx=0.0)
    assert isinstance(TractionCurve(S, S).slip_velocity(V), np.ndarray)
