"""The stored F2 envelope (issue 25, item 7): the state monitor's level per window over the whole run, the same in
the numpy loop and every batch kernel, in the store with its units, and in the time-history figure with the
decided window and the growth-rate fit."""

import math

import numpy as np
import pytest

from kernels import default_case, simulate, simulate_batch
from kernels.squeal import state as st
from test_state import DT, _monitor  # the state tests' time step and monitor run


def test_envelope_of_a_growing_sinusoid_rises_20_log10_e_times_its_rate():
    r"""A e^{sigma t} cos(omega t + phi) with five whole periods per window: every window holds the same phases,
    so its rms about its mean is window 0's times e^{sigma j T} exactly, and the level rises
    :math:`20 \log_{10}(e)\,\sigma` dB per s (to round-off). Each window's level is also 20 log10 of numpy's
    population standard deviation of its samples (an independent implementation of the rms about the mean)."""
    M = st.envelope_steps(DT)
    T = M * DT
    sigma = 15.0
    t = np.arange(60 * M) * DT
    x = 0.2 * np.exp(sigma * t) * np.cos(2 * np.pi * (5 / T) * t + 0.3)
    m = _monitor(x, decide=False)
    level = st.envelope_level_db(m.a)
    assert len(level) == st.envelope_windows(len(x), DT) == 60
    slope = np.diff(level) / T  # dB per s
    np.testing.assert_allclose(slope, 20 * math.log10(math.e) * sigma, rtol=1e-9)
    np.testing.assert_allclose(level, 20 * np.log10(x.reshape(60, M).std(axis=1)), rtol=0, atol=1e-9)


def test_envelope_level_db_of_ln_rms():
    """ln(rms) -> 20 log10(rms), dB re 1 N; NaN stays NaN."""
    np.testing.assert_allclose(st.envelope_level_db([0.0, math.log(10.0), math.log(1e-5)]), [0.0, 20.0, -100.0],
                               atol=1e-12)
    assert np.isnan(st.envelope_level_db([np.nan])).all()


#: a case that decays (stops early, at 0.23 s of a 0.6 s cap: NaN after) and case 5 (grows: runs to the cap)
def _cases(model):
    return [default_case(mu=0.45, gy=-0.007, duration=0.6, model=model), default_case(duration=0.3, model=model)]


@pytest.mark.parametrize("model", ["spoint", "spoint-t", pytest.param("fastsim", marks=pytest.mark.slow)])
def test_batch_envelope_equals_the_numpy_loop(model):
    """Every batch kernel stores the numpy loop's envelope: the same windows to 1e-6 dB (measured 8e-10 dB for
    SPOINT), NaN after the case stopped, as wide as the longest cap holds."""
    cases = _cases(model)
    out = simulate_batch(cases, model)
    assert np.all(out["status"] == 1)
    env = out["F2_envelope"]
    assert env.shape == (2, max(st.envelope_windows(c.n_steps, c.dt) for c in cases)) == (2, 50)
    for i, c in enumerate(cases):
        th = simulate(c, model)
        ref = st.envelope_level_db(th.envelope)
        assert len(ref) == len(th.t) // st.envelope_steps(c.dt) >= 2 * st.STATE_WINDOWS
        np.testing.assert_allclose(env[i, :len(ref)], ref, rtol=0, atol=1e-6)
        assert np.isnan(env[i, len(ref):]).all()
    assert out["state"][0] == st.DECAYING and np.isnan(env[0, -20:]).all()  # stopped at 0.23 s of 0.6
    assert np.isfinite(env[1, :st.envelope_windows(cases[1].n_steps, cases[1].dt)]).all()


def test_contact_loop_stores_its_envelope():
    """CONTACT (case by case through the numpy loop) returns its run's envelope the same way."""
    c = default_case(duration=0.03, model="contact")
    out = simulate_batch([c], "contact", n_window=200)
    th = simulate(c, "contact", n_window=200)
    assert out["F2_envelope"].shape == (1, 2)
    np.testing.assert_array_equal(out["F2_envelope"][0], st.envelope_level_db(th.envelope))
