"""The rail as a line source (kernels.sound.rail): its velocity at the contact from the window's forces
through the rail's discrete Green's function (transfer function against the sampled sequence, periodic
window against the exact recursive convolution and against the time loop's own rail displacement), the
decay rates of both rail models (beam against the Euler-beam-on-damped-foundation closed form, waveguide
against its equivalent beam, interpolation against direct solves), and the rail sound metrics."""

import numpy as np
import pytest

from kernels.dynamics.greens import ExponentialGreen
from kernels.dynamics.rail_beam import BeamRail, propagating_decay_rate
from kernels.dynamics.rail_wfe import WFERail
from kernels.sound.power import a_weighting
from kernels.sound.radiation import C_AIR, RHO_AIR
from kernels.sound.rail import (RAIL_SOUND_METRICS, decay_rates, effective_decay_rate, rail_decay_rates,
                                rail_perimeter, rail_sound)
from kernels.sound.rail_velocity import rail_velocity_ms, rail_velocity_spectrum, transfer_function

DT = 3.6e-5  # s, the default case's step


def _green(dt=DT, zeta=(0.05, 0.2, 0.6), f=(450.0, 1300.0, 90.0)):
    """A synthetic rail-like Green's function: three damped modes with full 2 x 2 residues."""
    lam = -np.array(zeta) * 2 * np.pi * np.array(f) + 2j * np.pi * np.array(f) * np.sqrt(1 - np.array(zeta) ** 2)
    z = np.exp(lam * dt)
    rng = np.random.default_rng(3)
    R = (rng.normal(size=(3, 2, 2)) + 1j * rng.normal(size=(3, 2, 2))) * 1e-10
    R = R + R.transpose(0, 2, 1)  # reciprocal
    return ExponentialGreen(z, R, np.array([[2e-11, 1e-12], [1e-12, 3e-11]]), dt)


def _multisine(t, freqs, amps, phases):
    return np.stack([sum(a * np.cos(2 * np.pi * f * t + p) for f, a, p in zip(freqs, amps[d], phases[d]))
                     for d in range(2)], axis=-1)


def _exact_ms(green, F, n):
    """Mean-square backward-difference velocity over the last n samples of the exact convolution."""
    chi = green.convolve(F)
    v = np.diff(chi[-n - 1:], axis=0) / green.dt
    return np.mean(v ** 2, axis=0)


# ---------------------------------------------------------------- transfer function and velocity
def test_transfer_function_equals_transform_of_sampled_sequence():
    """H at the rFFT bins against sum_m g[m] e^{-i w m dt} of the sampled g (truncated where
    |z|^m < 1e-16 of its start: the series' tail is below rounding)."""
    g = _green()
    n = 200
    f, H = transfer_function(g, n)
    m_max = int(np.ceil(np.log(1e-16) / np.log(np.abs(g.z).max())))
    gs = g.sample(m_max)
    ref = np.einsum("wm,mij->wij", np.exp(-2j * np.pi * np.outer(f, np.arange(m_max)) * DT), gs)
    assert np.allclose(f, np.fft.rfftfreq(n, DT))
    assert np.max(np.abs(H - ref)) < 1e-9 * np.max(np.abs(ref))


def test_velocity_exact_for_periodic_force_on_bins():
    """A multi-sine on the window's bins, after its start-up transient has decayed (|z|^m < 1e-13),
    is periodic in the window: the circular result is then exact (to rounding)."""
    g = _green()
    n = 400
    df = 1 / (n * DT)
    freqs = df * np.array([3, 12, 36, 90, 150])
    t = np.arange(60 * n) * DT
    F = _multisine(t, freqs, [[500, 300, 200, 100, 50], [800, 100, 300, 50, 30]],
                   [[0, 1, 2, 3, 4], [0.5, 1.5, 2.5, 3.5, 4.5]]) + np.array([-3000.0, 50000.0])
    exact = _exact_ms(g, F, n)
    assert np.abs(np.abs(g.z).max() ** (59 * n)) < 1e-13
    got = rail_velocity_ms(g, F[-n:], DT)
    assert np.allclose(got, exact, rtol=1e-9, atol=0)


def test_velocity_leakage_small_for_damped_rail_off_bins():
    """The default WFE rail's Green's function with a force of off-bin frequencies (445 and 889 Hz,
    case 5's): the window is not periodic, the error is leakage (the periodic extension's jump at the
    window's edge and the missing history before it). Its fitted Green's function has a slowest term of
    61 ms, longer than the 36 ms window, but with little weight (residue-weighted mean decay time 11 ms);
    measured 0.05-0.36 % here and 0.40-0.62 % for case 5's own forces. Tolerance 2 %: a few times the
    largest measured, far below what would move a level (0.09 dB)."""
    from kernels import default_case
    from kernels.dynamics.case import case_dynamics

    case = default_case()
    g = case_dynamics(case).rail
    n = 1000
    t = np.arange(5 * n) * case.dt
    for phase in (0.0, 1.3):
        F = _multisine(t, [444.8, 889.6, 1333.0], [[150, 60, 20], [300, 90, 40]],
                       [[phase, 0.3, 2.0], [1.0 + phase, 0.1, 0.5]])
        exact = _exact_ms(g, F, n)
        got = rail_velocity_ms(g, F[-n:], case.dt)
        assert np.all(np.abs(got / exact - 1) < 0.02), (got, exact)


@pytest.mark.slow
def test_velocity_reproduces_time_loop_case5():
    """Case 5 (SPOINT, WFE rail): against the loop's own rail displacement ``chi_rail`` (backward
    difference over the metric window). Measured +0.40 % (lateral), +0.62 % (vertical); 2 % as above."""
    from kernels import default_case, simulate
    from kernels.dynamics.case import case_dynamics

    case = default_case().replace(model="spoint")
    th = simulate(case)
    n = 1000
    F = np.column_stack([th.F2, th.F3])[-n:]
    exact = np.mean((np.diff(th.chi_rail[-n - 1:], axis=0) / case.dt) ** 2, axis=0)
    got = rail_velocity_ms(case_dynamics(case).rail, F, case.dt)
    assert np.all(np.abs(got / exact - 1) < 0.02), (got, exact)


def test_velocity_vectorised_and_spectrum_sums():
    g = _green()
    rng = np.random.default_rng(0)
    F = rng.normal(size=(3, 256, 2)) * 100
    f, spec = rail_velocity_spectrum(g, F, DT)
    ms = rail_velocity_ms(g, F, DT)
    assert spec.shape == (3, 129, 2) and np.all(spec[..., 0, :] == 0)  # DC: backward difference
    assert np.allclose(ms, spec.sum(axis=-2))
    for i in range(3):
        assert np.allclose(ms[i], rail_velocity_ms(g, F[i], DT), rtol=1e-13)
    # odd window length: no Nyquist bin; still Parseval-consistent with the exact periodic response
    F5 = rng.normal(size=(255, 2))
    per = np.concatenate([F5] * 80)  # periodic force: the exact convolution becomes periodic
    assert np.allclose(rail_velocity_ms(g, F5, DT), _exact_ms(g, per, 255), rtol=1e-9)


def test_velocity_bad_input():
    g = _green()
    with pytest.raises(ValueError, match="F_window"):
        rail_velocity_ms(g, np.zeros((100, 3)), DT)
    with pytest.raises(ValueError, match="dt"):
        rail_velocity_ms(g, np.zeros((100, 2)), 2 * DT)
    with pytest.raises(ValueError, match="F_window"):
        rail_velocity_ms(g, np.full((100, 2), np.nan), DT)
    with pytest.raises(ValueError, match="rail_green"):
        rail_velocity_ms("rail", np.zeros((100, 2)), DT)


# ---------------------------------------------------------------- decay rates
def _eb_closed_form(rail, f, d):
    """First-order closed form beta = eta s k0 / (4 (m w^2 - s)) (rail_beam.propagating_decay_rate),
    its small parameter eps = eta s / (m w^2 - s) and the Timoshenko parameter k0^2 (EI/kGA + I/A)."""
    EI, kGA, rhoA, rhoI = rail._section(d)
    w = 2 * np.pi * f
    sc = rail.pad.complex_stiffness(w, d, rhoA)
    q = rhoA * w ** 2 - sc.real
    k0 = (q / EI) ** 0.25
    eps = sc.imag / q
    return eps / 4 * k0, eps, k0 ** 2 * (EI / kGA + rhoI / rhoA)


@pytest.mark.parametrize("direction", [2, 3])
def test_beam_decay_against_euler_closed_form(direction):
    """Euler-Bernoulli beam: the closed form is first order in eps, so |beta/closed - 1| <= eps^2, from
    1.5 times the pad resonance (lateral 109 Hz, vertical 207 Hz) to 2 kHz. Timoshenko beam where its
    corrections are still first order (c = k0^2 (EI/kGA + I/A) < 0.25): the same closed form within
    eps^2 + c (measured about 0.6 c). Vertically there is no band with both eps and c small with this pad
    (c = 0.11 already at 300 Hz, where eps^2 = 0.11): the beam is Timoshenko there on purpose."""
    f = np.geomspace(310.0 if direction == 3 else 165.0, 2000.0, 12)
    for theory in ("euler-bernoulli", "timoshenko"):
        rail = BeamRail(theory=theory)
        ref, eps, c = _eb_closed_form(rail, f, direction)
        beta = propagating_decay_rate(rail, f)[:, direction - 2]
        err = np.abs(beta / ref - 1)
        if theory == "euler-bernoulli":
            assert np.all(err <= eps ** 2), (err, eps ** 2)
        else:
            low = c < 0.25
            assert low.sum() >= 2 and np.all(err[low] <= eps[low] ** 2 + c[low]), (err, c)


def test_beam_effective_decay_rate_closed_form():
    """Euler-Bernoulli beam: its two decaying roots are k_p = kappa - i beta and k_n = -i k_p (roots of
    k^4 = const), and A_n = -i A_p exactly, so |Y(0)|^2 = 2|A_p|^2 and
    int_0^inf |Y|^2 dx = |A_p|^2 [1/(2 beta) + 1/(2 kappa) + 1/(kappa + beta)], i.e. the effective rate
    beta_eff = 1 / (1/(2 beta) + 1/(2 kappa) + 1/(kappa + beta)) (-> 2 beta far above the pad resonance:
    the near field carries half of |Y(0)|^2). To rounding, 50 Hz - 3 kHz, both directions."""
    rail = BeamRail(theory="euler-bernoulli")
    f = np.geomspace(50.0, 3000.0, 25)
    k, _ = rail._wave_arrays(2 * np.pi * f)
    eff = decay_rates(rail, f)
    for d in range(2):
        kd = k[:, 2 * d:2 * d + 2]
        kp = kd[np.arange(len(f)), np.argmin(np.abs(kd.imag), axis=1)]
        kappa, beta = kp.real, -kp.imag
        ref = 1 / (1 / (2 * beta) + 1 / (2 * kappa) + 1 / (kappa + beta))
        assert np.allclose(eff[:, d], ref, rtol=1e-10, atol=0)
        assert np.allclose(propagating_decay_rate(rail, f)[:, d], beta, rtol=1e-14)


def test_wfe_decay_against_equivalent_beam_vertical():
    """Vertical effective decay rate of the waveguide rail and its equivalent Timoshenko beam (same
    section, same vertical pad stiffness) below 500 Hz within 4 % (README: the receptances agree there
    within 4 %); measured 0.8-3.3 %."""
    wfe = WFERail()
    f = np.array([250.0, 350.0, 450.0])
    ratio = rail_decay_rates(wfe, f)[:, 1] / decay_rates(wfe.equivalent_beam(), f)[:, 1]
    assert np.all(np.abs(ratio - 1) < 0.04), ratio


@pytest.mark.xfail(strict=True, reason="measured: the lateral WFE effective decay rate is 0.51-0.69 of the "
                   "equivalent beam's at 300-500 Hz, because equivalent_beam matches only the vertical pad "
                   "stiffness (lateral 60.9 MN/m^2 against the bonded pad's 21.9); with the lateral pad "
                   "stiffness matched too, 0.98/1.09/1.19 at 300/400/500 Hz (0.25-0.33 at 150-200 Hz): "
                   "the beam has no lateral-torsion coupling of the head contact")
def test_wfe_decay_against_equivalent_beam_lateral():
    wfe = WFERail()
    f = np.array([300.0, 400.0, 500.0])
    ratio = rail_decay_rates(wfe, f)[:, 0] / decay_rates(wfe.equivalent_beam(), f)[:, 0]
    assert np.all(np.abs(ratio - 1) < 0.04), ratio


@pytest.mark.slow
def test_wfe_decay_interpolation_against_direct():
    """Interpolated on the wave-solution grid against direct eigen-solves at frequencies between
    nodes, 333 Hz - 4.3 kHz (the squeal band): within 1 % (measured <= 3.5e-5 to 2.2 kHz, 6e-4 at 4.3 kHz)."""
    wfe = WFERail()
    f = np.array([333.3, 444.4, 888.9, 1777.7, 2166.7, 4333.3])
    ratio = decay_rates(wfe, f) / rail_decay_rates(wfe, f)
    assert np.all(np.abs(ratio - 1) < 0.01), ratio


def test_decay_rates_bad_input():
    with pytest.raises(ValueError, match="rail"):
        decay_rates("beam", [100.0])
    with pytest.raises(ValueError, match="f"):
        decay_rates(BeamRail(), [-1.0])


# ---------------------------------------------------------------- rail sound
def _beam_green(rail, dt=DT):
    return rail.moving_exponential(50 / 3.6, dt)


def test_rail_sound_single_sine_by_hand():
    """One on-bin sine per direction at 450 Hz (periodic, transient decayed): W = rho0 c0 P sum_d ms_d /
    beta_d(f0) with ms from the exact convolution, and L_WA - L_W = A(f0)."""
    rail = BeamRail()
    g = _beam_green(rail)
    n = 1000
    f0 = 1 / (n * DT) * round(450 * n * DT)
    t = np.arange(40 * n) * DT
    F = np.stack([200 * np.cos(2 * np.pi * f0 * t), 400 * np.sin(2 * np.pi * f0 * t + 0.3)], axis=-1)
    ms = _exact_ms(g, F, n)
    out = rail_sound(rail, g, F[-n:], DT)
    W = RHO_AIR * C_AIR * rail_perimeter(rail) * np.sum(ms / decay_rates(rail, [f0])[0])
    assert out["W_rail_max"] == pytest.approx(W, rel=1e-6)
    assert out["L_WA_rail_max"] - out["L_W_rail_max"] == pytest.approx(float(a_weighting(f0)), abs=1e-6)
    assert out["rail_sound_frequency"] == pytest.approx(f0)
    assert [out["rail_v2_lateral"], out["rail_v2_vertical"]] == pytest.approx(ms, rel=1e-6)
    assert set(out) == set(RAIL_SOUND_METRICS)


def test_rail_sound_zero_and_vectorised():
    rail = BeamRail()
    g = _beam_green(rail)
    rng = np.random.default_rng(1)
    F = rng.normal(size=(2, 500, 2)) * 100
    F[1] = 7e4  # a constant (static) force: no velocity
    out = rail_sound(rail, g, F, DT)
    assert out["L_W_rail_max"][1] == -np.inf and out["rail_sound_frequency"][1] == 0.0
    assert not any(np.isnan(x).any() for x in out.values())
    one = rail_sound(rail, g, F[0], DT)
    for k in RAIL_SOUND_METRICS:
        assert out[k][0] == pytest.approx(one[k], rel=1e-12)
    half = rail_sound(rail, g, F[0], DT, sigma=0.5)
    assert half["L_W_rail_max"] == pytest.approx(one["L_W_rail_max"] - 10 * np.log10(2), abs=1e-9)
    with pytest.raises(ValueError, match="sigma"):
        rail_sound(rail, g, F[0], DT, sigma=1.5)


def test_effective_rate_of_beam_waves_is_line_integral():
    """The beam's effective decay rate makes rail_sound_power exact: |Y(0)|^2 / beta against the
    numerical integral of |Y(x)|^2 over both sides (trapezoid, 400 m, 2 mm)."""
    rail = BeamRail()
    f = 600.0
    x = np.linspace(0, 400, 200001)
    Y = rail.receptance(f, 0.0)
    beta = decay_rates(rail, [f])[0]
    k, A = rail._wave_arrays(np.array([2 * np.pi * f]))
    for d in range(2):
        Yx = np.exp(-1j * np.outer(x, k[0, 2 * d:2 * d + 2])) @ A[0, 2 * d:2 * d + 2, d, d]
        integral = 2 * np.trapezoid(np.abs(Yx) ** 2, x)
        assert np.abs(Y[0, d, d]) ** 2 / beta[d] == pytest.approx(integral, rel=1e-6)
        # the same through effective_decay_rate on this direction's two waves
        assert effective_decay_rate(k[:, 2 * d:2 * d + 2], A[:, 2 * d:2 * d + 2, d, d])[0] == pytest.approx(beta[d])


@pytest.mark.slow
def test_shipped_decay_table_equals_a_recomputation():
    """The default waveguide rail's shipped decay-rate table is what its wave solutions give (so a change of
    the rail or of the decay rate shows here; regenerate with kernels.sound.rail.write_default_decay_table).

    To 1e-5 in log beta (relative in beta: 4e-5 dB in the rail's sound power), not bitwise: the table's
    nodes are the same (1e-12), but a recomputation with another LAPACK build differs by up to 2.9e-7 in
    log beta (measured 2026-12-25, AMD EPYC, numpy 2.4.6 / scipy 1.17.1, against the shipped file; the
    evanescent waves' eigenvectors carry the build's rounding). A change of the rail or of the decay-rate
    formula moves it by orders of magnitude more."""
    from kernels.dynamics.rail_wfe import WFERail
    from kernels.sound.rail import _computed_decay_table, _wfe_decay_table

    f, log_beta = _wfe_decay_table(WFERail())
    f2, log_beta2 = _computed_decay_table(WFERail())
    np.testing.assert_allclose(f, f2, rtol=1e-12)
    np.testing.assert_allclose(log_beta, log_beta2, rtol=0, atol=1e-5)


@pytest.mark.parametrize("lead", [(), (3,), (2, 5)])
def test_transfer_applied_per_bin_is_the_einsum_bitwise(lead):
    """The per-bin product H F of rail_velocity_spectrum in real arithmetic (issue 32) against the einsum
    it replaced, bitwise, for no, one and two leading axes of cases."""
    from kernels.sound.rail_velocity import _apply

    rng = np.random.default_rng(7)
    H = rng.normal(size=(501, 2, 2)) + 1j * rng.normal(size=(501, 2, 2))
    F = np.fft.rfft(rng.normal(size=lead + (1000, 2)) * 1e3, axis=-2)
    np.testing.assert_array_equal(_apply(H, F), np.einsum("wij,...wj->...wi", H, F))
