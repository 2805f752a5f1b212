"""Contact transfer functions (kernels.contact.response): limits, CONTACT against its own step responses and
Vollebregt's CONTACT, dissipation, and the stored reference (references/contact_response.csv)."""

import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from kernels import default_case, friction_curve_for, hertz, linear_creep_forces
from kernels.contact.contact import TransientContact
from kernels.contact.spoint_t_calibration import calibration_for
from kernels.contact.response import (analysis_grid, contact_response, frequency_response_from_step,
                                      step_response)
from references.plot_contact_response import read_csv

CASE = default_case()
G, NU = CASE.material.G, CASE.material.nu
HZ = hertz(CASE.geometry.A, CASE.geometry.B, CASE.preload, G, NU)


def _db_deg(H, ref):
    e = np.log(np.asarray(H) / np.asarray(ref))
    return 20 / math.log(10) * e.real, np.degrees(e.imag)


@pytest.fixture(scope="module")
def stored():
    return read_csv()


# -- the analysis window ---------------------------------------------------------------------------------

@pytest.mark.parametrize("f", [50.0, 444.0, 2167.0, 4333.0, 6000.0])
def test_analysis_window_holds_whole_periods(f):
    m, n, fa = analysis_grid(f, CASE.dt)
    assert m == max(1, round(f * 64 * CASE.dt)) and n == round(m / (f * CASE.dt))
    assert fa * n * CASE.dt == pytest.approx(m, rel=1e-12)       # no leakage
    assert abs(fa / f - 1) <= 0.5 / n * (1 + 1e-9)


def test_first_harmonic_and_energy_of_a_linear_model_are_exact():
    """SPOINT, linearised in partial slip, is the discrete first-order lag -kV/(1 + a(1 - 1/z)): its
    harmonic answer (projection over whole periods) and W = T V dgamma^2 Re(H)/2 follow exactly."""
    curve = friction_curve_for(CASE)
    g0 = -0.002
    r = contact_response(CASE, "spoint", 1000.0, 1e-7, gamma0=g0)
    kV = CASE.preload * curve.derivative(abs(g0) * CASE.speed) * CASE.speed
    a = (1 / (HZ.k3 * CASE.tangential_stiffness_factor)) * kV / CASE.speed / CASE.dt
    z = np.exp(2j * np.pi * r.frequency * CASE.dt)
    H = -kV / (1 + a * (1 - 1 / z))
    db, deg = _db_deg(r.H22, H)
    assert abs(db) < 1e-3 and abs(deg) < 0.01
    T = 1 / r.frequency
    assert r.energy == pytest.approx(0.5 * T * CASE.speed * r.dgamma ** 2 * r.H22.real, rel=1e-9)
    assert r.thd < 1e-3 and r.periodicity < 1e-4


# -- low-frequency, small-signal limits -------------------------------------------------------------------

@pytest.fixture(scope="module")
def contact_steps():
    with threadpool_limits(1):
        return {g0: step_response(CASE, "contact", 1e-4, gamma0=g0) for g0 in (0.0, -0.002)}


def test_contact_static_limit_is_the_creep_curve_slope(contact_steps):
    """S(inf) = dF2/dgamma2: Kalker's linear theory at zero creepage (CONTACT's C22 is 2.2 % off Kalker's at
    this grid, README), the CONTACT-derived friction curve's slope in partial slip (PCHIP between nodes)."""
    lin = linear_creep_forces(HZ.a, HZ.b, G, NU, 0.0, 1.0, 0.0)[1]
    S0 = contact_steps[0.0]
    assert S0[-1] == pytest.approx(lin, rel=0.03)          # measured -7.590e6 against -7.43e6
    assert abs(S0[-1] - S0[-40]) < 1e-3 * abs(S0[-1])        # settled
    curve = friction_curve_for(CASE)
    for g0, S in contact_steps.items():
        slope = -CASE.preload * curve.derivative(abs(g0) * CASE.speed) * CASE.speed
        assert S[-1] == pytest.approx(slope, rel=0.015)      # measured 1.2 % (g0 = 0) and 1.1 %


@pytest.mark.parametrize("model", ["spoint", "spoint-t", "fastsim"])
def test_point_models_static_limit(model):
    curve = friction_curve_for(CASE)
    cal = calibration_for(CASE) if model == "spoint-t" else None
    for g0 in (0.0, -0.002):
        S = step_response(CASE, model, 1e-6, gamma0=g0, calibration=cal)
        if model == "fastsim":  # its own creep curve: linear theory at zero creepage (FASTSIM, 0.04 %)
            if g0 == 0.0:
                lin = linear_creep_forces(HZ.a, HZ.b, G, NU, 0.0, 1.0, 0.0)[1]
                assert S[-1] == pytest.approx(lin, rel=0.01)
            continue
        slope = -CASE.preload * curve.derivative(abs(g0) * CASE.speed) * CASE.speed
        assert S[-1] == pytest.approx(slope, rel=1e-4)


@pytest.mark.slow
def test_contact_small_signal_equals_its_step_response(contact_steps):
    """Harmonic small-signal answer of CONTACT = DTFT of its small-signal step response (measured within
    0.15 dB and 1 deg from 50 Hz to 6 kHz, g0 = -0.002): CONTACT is linear in the small signal, and the
    projection over whole periods is right."""
    S = contact_steps[-0.002]
    with threadpool_limits(1):
        rs = [contact_response(CASE, "contact", f, 1e-4, gamma0=-0.002) for f in (200.0, 1000.0, 4000.0)]
    H = frequency_response_from_step(S, [r.frequency for r in rs], CASE.dt)
    db, deg = _db_deg([r.H22 for r in rs], H)
    assert np.all(np.abs(db) < 0.2) and np.all(np.abs(deg) < 1.5)


def test_contact_transient_from_rest_matches_vollebregts_contact():
    """Issue 16's default contact (A = 1/0.78, B = 1/0.6 1/m, 40 kN, G = E/2.6, nu = 0.3, mu = 0.4, eta = -0.01,
    24 x 22 cells of 0.5 mm over [-6, 6] x [-5.5, 5.5] mm), rolling from rest: |F2|/(mu N) after steps 1-5
    and 20 as Vollebregt's CONTACT prints them (the issue says 'of the steady force'; the numbers are
    |F2|/(mu N): the steady force is 0.99972 mu N)."""
    s = TransientContact(1 / 0.78, 1 / 0.6, 207e9 / 2.6, 0.3, 0.4, 0.5e-3, 0.5e-3, (-6e-3, 6e-3, -5.5e-3, 5.5e-3))
    assert (s.grid.nx, s.grid.ny) == (24, 22)
    with threadpool_limits(1):
        r = [s.step(load=40e3, gy=-0.01) for _ in range(20)]
    ratio = [abs(x.F2) / (0.4 * x.F3) for x in r]
    np.testing.assert_allclose(np.round(ratio[:5], 4), [0.2530, 0.4798, 0.6779, 0.8417, 0.9603], atol=0.6e-4)
    assert round(ratio[19], 4) == pytest.approx(0.9997, abs=0.6e-4)


# -- dissipation ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["spoint", "spoint-t", "fastsim"])
@pytest.mark.parametrize("g0, dg", [(-0.002, 1e-4), (-0.01, 0.006), (-0.005, 0.01)])
def test_energy_per_cycle_is_negative_for_a_creepage_drive(model, g0, dg):
    """A pure creepage drive on a rising friction curve is damped: W <= 0 (here < 0)."""
    cal = calibration_for(CASE) if model == "spoint-t" else None
    for f in (100.0, 2167.0, 5000.0):
        assert contact_response(CASE, model, f, dg, gamma0=g0, calibration=cal).energy < 0.0


def test_stored_contact_energy_is_negative(stored):
    rows = [r for r in stored if r["dgamma"] > 0]
    assert len({r["model"] for r in rows}) == 4 and len(rows) > 200
    assert max(r["energy"] for r in rows) < 0.0


# -- SPOINT against CONTACT: where they part (the measured answer of issue 15, part 2) -----------------------

def _stored_H(stored, drive, model):
    rs = sorted((r for r in stored if r["drive"] == drive and r["model"] == model), key=lambda r: r["frequency"])
    f = np.array([r["frequency"] for r in rs])
    return f, np.array([complex(r["F2_1_re"], r["F2_1_im"]) for r in rs])


def test_spoint_leaves_contact_below_the_wavelength_of_the_contact(stored):
    """SPOINT (seed K = K3/1.2) agrees with CONTACT to 1.5 dB / 15 deg only up to ~700 Hz (small signal,
    gamma0 = -0.002) and ~350 Hz (case 5's stick-slip amplitude 0.006), wavelengths V/f of 20-40 mm, two to
    four contact lengths; at the 2.17 kHz mode (6.4 mm) it is 4.6 / 5.1 dB too strong. A calibrated point contact (SPOINT-T) follows
    CONTACT there (tests/test_spoint_t.py): the departure is SPOINT's stiff, state-independent compliance,
    not the single point."""
    for drive, f_ok, db_2k in (("small-0.002", 710.0, 4.6), ("case5-0.006", 360.0, 5.1)):
        f, Hc = _stored_H(stored, drive, "contact")
        _, Hs = _stored_H(stored, drive, "spoint")
        db, deg = _db_deg(Hs, Hc)
        ok = (np.abs(db) <= 1.5) & (np.abs(deg) <= 15.0)
        assert np.all(ok[f <= f_ok]) and not np.all(ok[f <= 1.5 * f_ok])
        assert db[np.argmin(np.abs(f - 2000.0))] == pytest.approx(db_2k, abs=0.5)


@pytest.mark.slow
def test_stored_contact_rows_are_reproduced(stored):
    """The versioned CSV is what the code computes (two CONTACT points)."""
    for drive, g0, dg, f in (("small-0.002", -0.002, 1e-4, 2000.0), ("case5-0.006", -0.01, 0.006, 4000.0)):
        row = next(r for r in stored if r["drive"] == drive and r["model"] == "contact"
                   and abs(r["frequency"] / f - 1) < 0.02)
        with threadpool_limits(1):
            r = contact_response(CASE, "contact", f, dg, gamma0=g0)
        assert r.frequency == pytest.approx(row["frequency"], rel=1e-12)
        assert r.F2_1 == pytest.approx(complex(row["F2_1_re"], row["F2_1_im"]), rel=1e-6)


# -- bad input -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, field", [
    (dict(model="kalker", frequency=100.0, dgamma=1e-4), "model"),
    (dict(model="spoint", frequency=20000.0, dgamma=1e-4), "frequency"),
    (dict(model="spoint", frequency=-5.0, dgamma=1e-4), "frequency"),
    (dict(model="spoint", frequency=100.0, dgamma=0.0), "dgamma = 0"),
    (dict(model="spoint", frequency=100.0, dgamma=-1e-3), "dgamma"),
    (dict(model="spoint", frequency=100.0, dgamma=0.0, ddelta=1e-3), "ddelta"),
])
def test_bad_input_names_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        contact_response(CASE, **kw)
