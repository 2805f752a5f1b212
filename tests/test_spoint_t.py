"""SPOINT-T (kernels.contact.spoint_t): its step against SPOINT's, its linearisation against its calibration
model, its transfer function against CONTACT's (references/contact_response.csv), dissipation in the squeal loop."""

import math

import numpy as np
import pytest

from kernels.squeal.simulate import simulate

from kernels import default_case, hertz
from kernels.contact import spoint as sp
from kernels.contact import spoint_t as spt
from kernels.contact import spoint_t_calibration as stc
from kernels.contact.response import contact_response
from kernels.dynamics.case import Dynamics
from kernels.contact.spoint import spoint_constants
from kernels.contact.global_friction import friction_curve_for
from references.contact_references import reference_case
from references.plot_contact_response import read_csv
from references.squeal_point_models import run_one

CASE = default_case()
HZ = hertz(CASE.geometry.A, CASE.geometry.B, CASE.preload, CASE.material.G, CASE.material.nu)
K_SEED = 1 / (HZ.k3 * CASE.tangential_stiffness_factor)
BAND = (50.0, 5000.0)


def _db_deg(H, ref):
    e = np.log(np.asarray(H) / np.asarray(ref))
    return 20 / math.log(10) * e.real, np.degrees(e.imag)


@pytest.fixture(scope="module")
def cal():
    return stc.calibration_for(CASE)


@pytest.fixture(scope="module")
def stored():
    return read_csv()


def _seed_calibration(case=CASE):
    return spt.SpointTCalibration(np.array([0.0]), np.array([K_SEED]), np.array([0.0]), case.friction_key,
                                  np.zeros(1), np.zeros(1))


# -- the calibration -------------------------------------------------------------------------------------

def test_calibration_is_physical(cal):
    """Compliance above the seed's and growing with the utilisation; partly instantaneous load coupling;
    the first-order fit within the band's tolerance below saturation (its errors are stored)."""
    assert np.all(np.diff(cal.xi) > 0) and cal.xi[0] == 0.0 and cal.xi[-1] > 0.99
    assert np.all(np.diff(cal.K) > 0)
    assert cal.K[0] / K_SEED == pytest.approx(1.26, abs=0.03)    # measured 1.260: CONTACT is softer
    assert np.all((cal.beta > 0.2) & (cal.beta < 0.9))
    assert np.all(cal.fit_error_db[:-1] < 1.5) and np.all(cal.fit_error_deg < 15.0)


def test_calibration_round_trip_and_validation(cal):
    back = spt.SpointTCalibration.from_dict(cal.to_dict())
    assert back == cal and back.tables(0.5) == cal.tables(0.5)
    d = cal.to_dict()
    with pytest.raises(ValueError, match="K"):
        spt.SpointTCalibration.from_dict({**d, "K": [-1.0] * len(d["K"])})
    with pytest.raises(ValueError, match="xi"):
        spt.SpointTCalibration.from_dict({**d, "xi": d["xi"][::-1]})
    with pytest.raises(ValueError, match="beta"):
        spt.SpointTCalibration.from_dict({**d, "beta": [2.0] * len(d["beta"])})
    with pytest.raises(ValueError, match="missing"):
        spt.SpointTCalibration.from_dict({k: x for k, x in d.items() if k != "key"})
    with pytest.raises(ValueError, match="friction_key"):
        spt.constants(CASE.replace(mu=0.3), cal, np.zeros((2, 2)), friction=friction_curve_for(CASE.replace(mu=0.3)))


# -- the step ---------------------------------------------------------------------------------------------

def test_step_with_the_seed_table_is_spoints_step():
    """K = K3/1.2 everywhere and beta = 0: SPOINT-T is SPOINT (independent implementation), step by step on
    the waveguide rail's instantaneous term, through stick and slip."""
    friction = friction_curve_for(CASE)
    g0 = np.array([[2e-10, 3e-11], [3e-11, 1e-10]])
    dyn_c = spoint_constants(CASE, g0, friction)
    c = spt.constants(CASE, _seed_calibration(), g0, friction)
    rng = np.random.default_rng(1)
    F_a = F_b = c.F_static.copy()
    x_a = x_b = np.zeros(2)
    h = np.zeros(2)
    for k in range(300):
        h = h + rng.normal(0, [4e-6, 2e-7])   # lateral jumps of several dx*gamma: stick and reversal
        Fa, xa, sa, _ = sp.spoint_step(dyn_c, friction, F_a, x_a, h)
        Fb, xb, sb, _ = spt.step(c, F_b, x_b, h)
        np.testing.assert_allclose(Fb, Fa, rtol=0, atol=1e-8 * CASE.preload)
        np.testing.assert_allclose(sb, sa, rtol=0, atol=1e-9 * CASE.speed)
        F_a, x_a, F_b, x_b = Fa, xa, Fb, xb


def test_jacobian_matches_finite_differences(cal):
    c = spt.constants(CASE, cal, np.array([[2e-10, 3e-11], [3e-11, 1e-10]]))
    F_prev = c.F_static * np.array([1.0, 0.8, 1.01])
    coef = spt.step_coefficients(c, F_prev)
    F = F_prev + np.array([30.0, -200.0, 150.0])
    x_prev, h = np.array([1e-7, 2e-8]), np.array([3e-7, -1e-7])
    r, J, _, _ = spt._residual(c, F, F_prev, x_prev, h, coef)
    Jn = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-3
        Jn[:, j] = (spt._residual(c, F + e, F_prev, x_prev, h, coef)[0]
                    - spt._residual(c, F - e, F_prev, x_prev, h, coef)[0]) / 2e-3
    np.testing.assert_allclose(J, Jn, rtol=1e-6, atol=1e-9)


def test_small_signal_is_the_calibrated_first_order_lag(cal):
    """Linearised, SPOINT-T is -N mu'(s0) V / (1 + a(1 - 1/z)) with a = K(xi0) N mu'(s0) / dt (analytic)."""
    curve = friction_curve_for(CASE)
    for g0 in (-0.001, -0.004):
        s0 = abs(g0) * CASE.speed
        k = CASE.preload * curve.derivative(s0)
        K, _ = cal.tables(curve.value(s0) / curve.mu_max)
        for f in (300.0, 2167.0):
            r = contact_response(CASE, "spoint-t", f, 1e-8, gamma0=g0, calibration=cal)
            z = np.exp(2j * np.pi * r.frequency * CASE.dt)
            db, deg = _db_deg(r.H22, -k * CASE.speed * stc.first_order_response(K * k / CASE.dt, z))
            assert abs(db) < 1e-3 and abs(deg) < 0.01


def test_normal_channel_has_the_calibrated_instantaneous_fraction(cal):
    """An approach drive: F2,1 / (f0 F3,1) = (1 + a beta (1 - 1/z)) / (1 + a (1 - 1/z)) (linearised)."""
    curve = friction_curve_for(CASE)
    g0 = -0.003
    s0 = abs(g0) * CASE.speed
    k = CASE.preload * curve.derivative(s0)
    K, beta = cal.tables(curve.value(s0) / curve.mu_max)
    r = contact_response(CASE, "spoint-t", 3000.0, 0.0, gamma0=g0, ddelta=1e-11, calibration=cal)
    z = np.exp(2j * np.pi * r.frequency * CASE.dt)
    ratio = r.F2_1 / (curve.value(s0) * r.F3_1)
    db, deg = _db_deg(ratio, stc.first_order_response(K * k / CASE.dt, z, beta))
    assert abs(db) < 1e-3 and abs(deg) < 0.05


# -- against CONTACT (issue 15's must-show) -----------------------------------------------------------------

def _errors(stored, drive, model, cal):
    rs = sorted((r for r in stored if r["drive"] == drive and r["model"] == "contact"
                 and BAND[0] * 0.99 <= r["frequency"] <= BAND[1] * 1.01), key=lambda r: r["frequency"])
    out = []
    for r in rs:
        q = contact_response(CASE, model, r["frequency"], r["dgamma"], gamma0=r["gamma0"], ddelta=r["ddelta"],
                             phase=r["phase"], calibration=cal)
        out.append(_db_deg(q.F2_1, complex(r["F2_1_re"], r["F2_1_im"])))
    return np.array(out)


@pytest.mark.parametrize("drive", ["small-0.0005", "small-0.002", "small-0.004", "case5-0.005"])
def test_transfer_function_within_1_5_db_and_15_deg_of_contact(stored, cal, drive):
    """50 Hz - 5 kHz at the default contact: small signal in partial slip (measured worst 1.34 dB / 11 deg;
    SPOINT 6.5 dB / 25 deg), and at SPOINT's case 5 stick-slip amplitude, dgamma = 0.0052 ~ 0.005 about
    gamma0 = -0.01 (worst 1.04 dB / 4.3 deg; SPOINT 7.5 dB / 12 deg)."""
    e = _errors(stored, drive, "spoint-t", cal)
    assert np.all(np.abs(e[:, 0]) <= 1.5) and np.all(np.abs(e[:, 1]) <= 15.0), e.round(2)


@pytest.mark.xfail(strict=True, reason="measured: at CONTACT's own case 5 amplitude (dgamma = 0.0060 at 2.17 kHz "
                   "in its 0.5 s history) SPOINT-T is 1.84 dB weak at 2.0-2.8 kHz (1.43 at 1 kHz, 1.29 at 5 kHz), "
                   "phase within 3.7 deg (SPOINT 7.6 dB strong at 5 kHz): the compliance table, taken from "
                   "small-signal steady states, is too soft for the deeper excursions into partial slip; the error "
                   "grows with the amplitude (+0.8 dB at 0.005, -4.2 dB at 0.01)")
def test_transfer_function_within_1_5_db_at_contacts_case5_amplitude(stored, cal):
    e = _errors(stored, "case5-0.006", "spoint-t", cal)
    assert np.all(np.abs(e[:, 0]) <= 1.5) and np.all(np.abs(e[:, 1]) <= 15.0)


@pytest.mark.parametrize("drive", ["normal-0.002", "normal-0.005"])
def test_normal_load_coupling_closer_to_contact_than_spoint(stored, cal, drive):
    """Approach drive in partial slip: SPOINT-T within 3.6 dB / 18 deg of CONTACT (worst: 3.5 dB at 1 kHz and
    -17.9 deg at 1.4 kHz, where CONTACT's answer dips near V/2a = 1.3 kHz; SPOINT 8.7 dB / 52 deg)."""
    e_t = _errors(stored, drive, "spoint-t", cal)
    e_s = _errors(stored, drive, "spoint", cal)
    assert np.max(np.abs(e_t[:, 0])) < 3.6 and np.max(np.abs(e_t[:, 1])) < 18.0
    assert np.max(np.abs(e_t)) < 0.5 * np.max(np.abs(e_s))


@pytest.mark.xfail(strict=True, reason="measured: at dgamma = |gamma0| = 0.01 (the creepage reverses to 0 each "
                   "cycle) SPOINT-T is 3.9 dB weak at 5 kHz (2.1 dB at 2 kHz), phase within 3.4 deg: the "
                   "compliance table, taken from small-signal steady states, is too soft for a contact rebuilding "
                   "its stick zone from zero creepage every cycle (SPOINT: 6.9 dB strong)")
def test_transfer_function_within_1_5_db_at_full_reversal(stored, cal):
    e = _errors(stored, "full-0.01", "spoint-t", cal)
    assert np.all(np.abs(e[:, 0]) <= 1.5) and np.all(np.abs(e[:, 1]) <= 15.0)


# -- in the squeal loop ----------------------------------------------------------------------------------

def test_squeal_loop_starts_in_equilibrium_and_dissipates(cal):
    """No seed force, rigid bodies: the steady state is kept exactly; with the waveguide rail and the seed,
    friction power F . s <= 0 at every step (F = -mu(s) F3 s/|s| by construction)."""
    c = CASE.replace(duration=0.01, seed_impulse=0.0)
    th = simulate(c, "spoint-t", dynamics=Dynamics.rigid(c.dt))
    st = spt.constants(c, cal, np.zeros((2, 2))).F_static
    np.testing.assert_allclose(th.F2, st[1], rtol=1e-12)
    np.testing.assert_allclose(th.F3, st[2], rtol=1e-12)
    th = simulate(CASE.replace(duration=0.05), "spoint-t")
    assert np.all(th.power <= 1e-9 * CASE.preload * CASE.speed)
    assert np.ptp(th.F2) > 1.0


# -- the time integration, not the contact, picks the 2.16 kHz mode (references/squeal_point_models.py) -------

def _squeal_run(mu, gy, dx, implicit):
    return run_one(reference_case("wfe", mu, gy, dx), "spoint", implicit)


def test_one_step_lag_makes_spoint_squeal_at_the_2_16_khz_mode():
    """mu = 0.3, gy = -0.01, waveguide rail, 0.5 s: implicit SPOINT grows slowly at 444 Hz (31.9 dB, no squeal);
    with the dynamics one step late, as the paper couples CONTACT, it squeals at 2167 Hz (45.9 dB), as
    CONTACT does (45.6 dB, 2167 Hz)."""
    imp = _squeal_run(0.3, -0.01, 0.5e-3, True)
    lag = _squeal_run(0.3, -0.01, 0.5e-3, False)
    assert not imp["squeal"] and abs(imp["dominant_frequency"] - 444.4) < 1
    assert lag["squeal"] and abs(lag["dominant_frequency"] - 2166.7) < 1
    assert lag["L_F2"] == pytest.approx(45.9, abs=0.3)


@pytest.mark.slow
def test_one_step_lag_oscillation_vanishes_at_half_the_step():
    """At dx = 0.25 mm (dt / 2) the lagged SPOINT no longer squeals at 2.16 kHz (27.9 dB at 444 Hz) and case 5
    goes back to the implicit 889 Hz limit cycle (43.0 dB; implicit 43.2 dB): a time-step artefact."""
    lag = _squeal_run(0.3, -0.01, 0.25e-3, False)
    assert not lag["squeal"] and abs(lag["dominant_frequency"] - 444.4) < 1
    c5 = _squeal_run(0.4, -0.01, 0.25e-3, False)
    assert c5["squeal"] and abs(c5["dominant_frequency"] - 888.9) < 1 and c5["L_F2"] == pytest.approx(43.0, abs=0.3)
