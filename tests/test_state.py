"""Run to the decided state (issue 25): the envelope, the decision, the growth rate and the converged verdicts.

The decision rules (:mod:`kernels.squeal.state`) are checked on signals whose answer is known in closed form
(a damped or growing sinusoid, a logistic saturation, a rough plateau); the squeal model's decided metrics are
checked for what makes them a verdict: the same at half the step, a later window and a smaller seed.
"""

import functools
import math

import numpy as np
import pytest

from kernels import default_case, simulate_batch
from kernels.squeal import state as st

DT = 0.5e-3 / (50 / 3.6)


def _monitor(x, n_window=1000, decide=True):
    m = st.StateMonitor(DT, len(x), n_window, decide)
    for k, v in enumerate(x):
        if k == m.stop:
            break
        m.step(k, v)
    return m


def _growth(m):
    n_dec = (m.k_decided + 1) // m.M if m.k_decided >= 0 else len(m.a)
    return st.growth(m.a, m.w, m.state, n_dec, m.M, DT)


def test_window_frequency_is_exact_for_a_growing_sinusoid():
    """The zero-crossing estimate of a window's frequency: exact for A e^{sigma t} cos(omega t) up to the
    linear interpolation of each crossing (measured 1e-6 at 444 Hz, 2.3e-5 at 2.2 kHz)."""
    t = np.arange(40000) * DT
    for f, sigma in ((444.4, 15.0), (889.0, -8.0), (2162.0, 0.0)):
        m = _monitor(np.exp(sigma * t) * np.cos(2 * np.pi * f * t + 0.3), decide=False)
        np.testing.assert_allclose(np.array(m.w[2:20]) / (2 * np.pi), f, rtol=5e-5)


def test_window_frequency_is_the_dominant_component_not_a_power_mean():
    """The 445 Hz mode with fainter ringing modes at 1.2 and 3.7 kHz (slopes A w summing to less than its
    own): every window reads 445 Hz within 1.5 % (the beat moves the crossings), their median within 0.3 %;
    the power-weighted lag-one estimate that the envelope used before reads 506 Hz on the same signal
    (issue 25: 469-533 Hz for the 445 Hz mode on the 3 x 3 grid)."""
    t = np.arange(40000) * DT
    x = np.cos(2 * np.pi * 445 * t) + 0.05 * np.cos(2 * np.pi * 3702 * t + 1) + 0.15 * np.cos(2 * np.pi * 1207 * t + 2)
    w = np.array(_monitor(x, decide=False).w[2:40]) / (2 * np.pi)
    np.testing.assert_allclose(w, 445.0, rtol=0.015)
    assert np.median(w) == pytest.approx(445.0, rel=3e-3)
    lag_one = np.arccos(np.sum(x[1:-1] * (x[2:] + x[:-2])) / (2 * np.sum(x[1:-1] ** 2))) / DT / (2 * np.pi)
    assert lag_one > 500.0


def test_decaying_sinusoid():
    """A damped oscillation decays: state decaying, rate sigma (within 0.5 %: a window's rms of a decaying
    sinusoid wobbles with its partial period, measured 0.4 %), frequency f (1e-3), decided once it has fallen
    DECAY_DROP_DB and no earlier than 2 STATE_WINDOWS windows."""
    t = np.arange(int(3.0 / DT)) * DT
    m = _monitor(100.0 * np.exp(-20.0 * t) * np.cos(2 * np.pi * 444.4 * t))
    g = _growth(m)
    assert m.state == st.DECAYING
    assert g.rate == pytest.approx(-20.0, rel=5e-3) and g.frequency == pytest.approx(444.4, rel=1e-3)
    windows = (m.k_decided + 1) // m.M
    assert windows == 2 * st.STATE_WINDOWS  # 20 1/s: 40 dB after 0.23 s, flat line of residual 0
    assert m.stop == m.k_decided + 1 + 1000


def saturating(t, sigma, A0, As, p=4):
    r"""A generalised logistic amplitude, :math:`A = (A_0^{-p} e^{-p\sigma t} + A_s^{-p})^{-1/p}`: exponential
    growth at sigma that saturates at :math:`A_s` with a knee of sharpness ``p``, its log-slope slowed by
    :math:`(A/A_s)^p` (the squeal model's envelope saturates as sharply: case 5 on the beam rail grows by 3.2,
    2.9, 2.4 dB per window in its last three before the limit cycle)."""
    return (A0 ** -p * np.exp(-p * sigma * t) + As ** -p) ** (-1.0 / p)


def test_growth_to_a_limit_cycle():
    """Growth to saturation (:func:`saturating`): a limit cycle at A_s, decided within 0.4 s of saturating,
    the growth rate of its exponential phase within 1 % of sigma."""
    t = np.arange(int(3.0 / DT)) * DT
    sigma, A0, As = 15.0, 1.0, 1000.0
    A = saturating(t, sigma, A0, As)
    m = _monitor(A * np.cos(2 * np.pi * 444.4 * t))
    g = _growth(m)
    assert m.state == st.LIMIT_CYCLE
    assert g.rate == pytest.approx(sigma, rel=0.01)
    assert g.frequency == pytest.approx(444.4, rel=1e-3)
    t_sat = math.log(As / A0) / sigma  # 0.46 s
    assert t_sat < m.k_decided * DT < t_sat + 0.4


def test_growth_to_a_limit_cycle_below_the_seed_level():
    """A seed transient 10 dB above a low limit cycle, decaying at 300 1/s, over a mode growing at 10 1/s
    from 36 dB below it to saturation (the envelope of mu = 0.4, gy = -0.007: seed window 14.8 dB, trough
    -11.7 dB, limit cycle 25 dB): the exponential phase is the one after the trough, not the seed's window
    (which lies within EXP_END_DB of the limit cycle; before the fix the rate came out 0.95 1/s)."""
    t = np.arange(int(3.0 / DT)) * DT
    sigma, As = 10.0, 10.0
    A = saturating(t, sigma, As * 10 ** (-36 / 20), As) + 3.0 * As * np.exp(-300.0 * t)
    m = _monitor(A * np.cos(2 * np.pi * 444.4 * t))
    g = _growth(m)
    assert m.state == st.LIMIT_CYCLE
    assert m.a[0] * st.DB > st.DB * np.log(As) - st.EXP_END_DB  # the seed window is near the plateau
    assert g.rate == pytest.approx(sigma, rel=0.02)


def test_growth_hidden_under_a_decaying_transient_is_not_called_decaying():
    """The seed's fast transient (here 60 dB above a mode growing at 12 1/s, decaying at 300 1/s) falls
    more than DECAY_DROP_DB in the first windows: the case must not be called decaying before its growth
    shows (measured on the squeal model at mu = 0.3, gy = -0.01 before the rule waited 2 STATE_WINDOWS)."""
    t = np.arange(int(3.0 / DT)) * DT
    x = saturating(t, 12.0, 1e-3, 50.0) * np.cos(2 * np.pi * 444.4 * t) \
        + 1.0 * np.exp(-300.0 * t) * np.cos(2 * np.pi * 2162 * t)
    m = _monitor(x)
    assert m.state == st.LIMIT_CYCLE
    assert _growth(m).rate == pytest.approx(12.0, rel=0.01)


def test_still_growing_at_the_cap_is_growing():
    """A growth that has not saturated by the cap is 'growing' (never quiet), its rate that of the line."""
    t = np.arange(int(0.5 / DT)) * DT
    m = _monitor(1e-3 * np.exp(10.0 * t) * np.cos(2 * np.pi * 444.4 * t))
    assert m.state == st.GROWING
    assert m.k_decided == m.n_steps - 1000 - 1 and m.stop == m.n_steps
    assert _growth(m).rate == pytest.approx(10.0, rel=1e-3)


def test_rough_plateau_is_irregular():
    """Saturated after growth, but its window levels jump by several dB at random: irregular, after
    IRREGULAR_WINDOWS rough decision windows."""
    rng = np.random.default_rng(1)
    t = np.arange(int(3.0 / DT)) * DT
    A = saturating(t, 20.0, 1.0, 1000.0)
    M = st.envelope_steps(DT)
    jump = np.repeat(10 ** rng.uniform(-0.15, 0.15, len(t) // M + 1), M)[:len(t)]  # +-3 dB per window
    m = _monitor(A * jump * np.cos(2 * np.pi * 444.4 * t))
    assert m.state == st.IRREGULAR
    assert (m.k_decided + 1) // M >= st.IRREGULAR_WINDOWS


@pytest.mark.parametrize("sigma", [0.0, -0.5])
def test_steady_ringing_is_stationary(sigma):
    """An oscillation at a constant level, or one decaying slower than FLAT_RATE (a lightly damped mode), that
    never grew: stationary once STATIONARY_WINDOWS decision windows in a row were flat and smooth, counted from
    window 2 STATE_WINDOWS on; its rate that of the line (sigma within a tenth of FLAT_RATE: a window's rms
    of a sinusoid wobbles with its partial period, measured -0.055 1/s for sigma = 0). Run to the cap instead
    (the paper's fixed-time protocol) it is classified there from one line: undecided, as before."""
    t = np.arange(int(3.0 / DT)) * DT
    x = 3.0 * np.exp(sigma * t) * np.cos(2 * np.pi * 444.4 * t)
    m = _monitor(x)
    assert m.state == st.STATIONARY
    assert (m.k_decided + 1) // m.M == 2 * st.STATE_WINDOWS + st.STATIONARY_WINDOWS - 1
    assert _growth(m).rate == pytest.approx(sigma, abs=0.1 * st.FLAT_RATE)
    fixed = _monitor(x[:int(1.0 / DT)], decide=False)
    assert fixed.state == st.UNDECIDED


def test_a_flat_stretch_before_growth_is_not_stationary():
    """A steady ring that a growing mode outgrows before STATIONARY_WINDOWS flat windows have passed: the line
    tilts, the count restarts and the case reaches its limit cycle."""
    t = np.arange(int(3.0 / DT)) * DT
    x = 1.0 * np.cos(2 * np.pi * 2162.0 * t) + saturating(t, 20.0, 1e-3, 100.0) * np.cos(2 * np.pi * 444.4 * t)
    m = _monitor(x)
    assert m.state == st.LIMIT_CYCLE
    assert _growth(m).rate == pytest.approx(20.0, rel=0.02)


def test_a_neutral_case_is_stationary_in_the_loop_and_the_batch():
    """Case 5 with a wheel damper tuned to leave the (2, 0) mode at the edge of stability (zeta 0.00676: linear
    growth +0.30 1/s): after the seed's other modes have decayed it rings at a constant -14.5 dB, neither
    growing nor decaying. Both the numpy loop and the batch kernel call it stationary at the same step, with
    the linear rate within 0.05 1/s (measured 0.287 against 0.299), and not squealing."""
    from kernels import linear_stability, simulate

    case = default_case(duration=1.5, wheel_damper_zeta=0.00676)
    lin = linear_stability(case, "spoint")
    assert 0.0 < lin.growth_rate < 0.5 and lin.wheel_mode.n == 2
    m = simulate(case, "spoint").metrics()
    b = simulate_batch([case], "spoint")
    assert m["state"] == st.STATIONARY and b["state"][0] == st.STATIONARY
    assert b["window_start"][0] == m["window_start"] and m["simulated_time"] < 1.0
    assert m["growth_rate"] == pytest.approx(lin.growth_rate, abs=0.05)
    assert b["growth_rate"][0] == pytest.approx(m["growth_rate"], rel=1e-9)
    assert not m["squeal"] and not b["squeal"][0] and m["L_F2"] < 0


def test_fit_line_closed_form():
    a = 0.3 * np.arange(8) + 2.0
    b, r = st.fit_line(a)
    assert b == pytest.approx(0.3, rel=1e-14) and r == pytest.approx(0.0, abs=1e-14)


# -- the squeal model, run to its state (SPOINT on the default waveguide rail, batch kernel) ---------------

#: the issue's measurements (SPOINT, waveguide rail, 12 ms envelope windows, an independent estimator):
#: (mu, gy) -> (growth rate 1/s, limit-cycle L_F2 dB); (0.45, -0.007) decays
MEASURED = {(0.4, -0.01): (18.7, 43.1), (0.3, -0.01): (11.7, 43.4), (0.35, -0.015): (15.7, 50.2),
            (0.5, -0.02): (27.2, 55.8)}


@pytest.fixture(scope="module")
def decided():
    """The four growing cases and a decaying one at dx 0.5 and 0.25 mm, with a tenth of the seed, and the
    same cases run for a fixed 1.5 s (a later window of the same limit cycle)."""
    grid = list(MEASURED) + [(0.45, -0.007)]
    base = [default_case(mu=mu, gy=gy) for mu, gy in grid]
    runs = {
        "base": base,
        "fine": [c.replace(dx=0.25e-3) for c in base],
        "seed": [c.replace(seed_impulse=c.seed_impulse / 10) for c in base],
        "later": [c.replace(duration=1.5, run_until="duration") for c in base],
    }
    out = {}
    for name, cases in runs.items():
        n_window = 2000 if name == "fine" else 1000  # the same 36 ms
        out[name] = simulate_batch(cases, "spoint", n_window=n_window)
    return grid, out


@pytest.mark.slow
def test_decided_states_and_growth_match_the_measured(decided):
    """Every growing case reaches a limit cycle, its growth rate within 3 % and its level within 0.3 dB of the
    issue's independent measurement; (0.3, -0.01), quiet at 0.5 s (31.9 dB), squeals; (0.45, -0.007) decays."""
    grid, out = decided
    r = out["base"]
    for i, key in enumerate(grid):
        assert r["status"][i] == 1, r["reason"][i]
        if key in MEASURED:
            rate, level = MEASURED[key]
            assert r["state"][i] == st.LIMIT_CYCLE, key
            assert r["growth_rate"][i] == pytest.approx(rate, rel=0.03), key
            assert abs(r["L_F2"][i] - level) <= 0.3, (key, r["L_F2"][i])
            assert r["squeal"][i], key
        else:
            assert r["state"][i] == st.DECAYING and r["growth_rate"][i] < 0 and not r["squeal"][i]
    assert r["simulated_time"][grid.index((0.3, -0.01))] > 0.6


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["fine", "seed", "later"])
def test_limit_cycle_level_is_converged(decided, variant):
    """The squeal metric is converged: the decided limit-cycle level within 0.5 dB at half the step, a
    tenth of the seed and in the last window of a fixed 1.5 s run; the growth rate within 3 % at half the step
    and the smaller seed (the seed moves the start of the growth, not its rate)."""
    grid, out = decided
    a, b = out["base"], out[variant]
    for i, key in enumerate(grid):
        if key not in MEASURED:
            continue
        assert abs(a["L_F2"][i] - b["L_F2"][i]) <= 0.5, (variant, key, a["L_F2"][i], b["L_F2"][i])
        assert b["state"][i] == st.LIMIT_CYCLE, (variant, key)
        if variant != "later":
            assert b["growth_rate"][i] == pytest.approx(a["growth_rate"][i], rel=0.03), (variant, key)


_GRID = [(mu, gy) for mu in (0.3, 0.4, 0.6) for gy in (-0.005, -0.01, -0.03)]
#: (rail, mu, gy) -> why the 5 % target is not met, measured
_GROWTH_NOT_MET = {
    ("wfe", 0.6, -0.01): "envelope rate 20.0 1/s against the linear 26.6: it saturates at 27 dB, 25-40 dB above "
                         "the seed, so the broadband rms over [trough + 10 dB, saturation - 10 dB] still holds "
                         "the decaying (2, 1)/(3, 0) components and the onset of stick-slip (a band-limited "
                         "estimator at the dominant frequency gets 26.1, tests/test_linear_stability.py)",
    ("beam", 0.6, -0.01): "envelope rate 36.2 1/s against the linear 45.0 (saturates at 37 dB; the band-limited "
                          "estimator gets 43.5), as on the waveguide rail",
}


@functools.cache
def _grid_run(rail):
    return simulate_batch([default_case(mu=mu, gy=gy, rail_model=rail) for mu, gy in _GRID], "spoint")


def _growth_params():
    out = []
    for rail in ("wfe", "beam"):
        for mu, gy in _GRID:
            why = _GROWTH_NOT_MET.get((rail, mu, gy))
            out.append(pytest.param(rail, mu, gy, id=f"{rail}-mu{mu}-gy{gy}",
                                    marks=[pytest.mark.xfail(strict=True, reason=why)] if why else []))
    return out


@pytest.mark.parametrize("rail, mu, gy", _growth_params())
def test_time_loop_growth_rate_equals_the_linear_analysis(rail, mu, gy):
    """Issue 25's target: wherever a case grows on the 3 x 3 grid, the growth rate the batch kernel reads
    from its envelope (:func:`kernels.squeal.state.growth`, broadband window rms) is within 5 % of
    :func:`kernels.linear_stability`'s least stable root and at its frequency within 1 % (the envelope's
    zero-crossing frequency, measured 444.0-445.1 Hz for the 445 Hz root); where the loop decays, so does the linear
    root. Measured: within 1.8-3.2 % where the envelope grows 40 dB or more before it saturates (the rms is
    biased low by the slower second unstable root, the (3, 0) mode at 1.2 kHz)."""
    from kernels import linear_stability

    out = _grid_run(rail)
    i = _GRID.index((mu, gy))
    lin = linear_stability(default_case(mu=mu, gy=gy, rail_model=rail), "spoint")
    state, rate = int(out["state"][i]), float(out["growth_rate"][i])
    if state == st.DECAYING:
        assert lin.growth_rate < 0 and rate < 0, (rate, lin.growth_rate)
        return
    assert lin.growth_rate > 0, (state, lin.growth_rate)
    assert rate == pytest.approx(lin.growth_rate, rel=0.05), (rate, lin.growth_rate)
    f = float(out["growth_frequency"][i])
    assert f == pytest.approx(lin.frequency, rel=0.01), (f, lin.frequency)
