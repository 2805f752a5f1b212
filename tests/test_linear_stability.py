"""Linear stability of the squeal loop about steady rolling (kernels.linear_stability, kernels/stability/)."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from kernels import FrictionCurve, default_case, friction_curve_for, linear_stability, simulate
from kernels.contact import spoint as sp
from kernels.dynamics.case import Dynamics, case_dynamics
from kernels.squeal.steppers import SpointStepper
from kernels.stability.loop import StepJacobian, loop_jacobian, multipliers, realise
from kernels.stability.steps import fir_jacobian, spoint_jacobian

from conftest import one_mode_dynamics

#: the 3 x 3 grid of the README (mu, gy)
GRID = [(mu, gy) for mu in (0.3, 0.4, 0.6) for gy in (-0.005, -0.01, -0.03)]


def envelope_growth(F2, dt, window=0.012, t_start=0.02, below_db=20.0):
    r"""Growth rate (1/s) and frequency (Hz) of the exponential phase of a time history of F2.

    The estimator: windows of 12 ms; the exponential phase is the windows from ``t_start`` until the
    window rms of F2 first comes within ``below_db`` of the final (limit-cycle) level, the median of the
    last five windows (nearer to it the contact's nonlinearity already bends the growth); its frequency
    ``f0`` is the peak of the Hann-windowed spectrum of F2 over that phase; per window the amplitude of F2
    at ``f0`` (a Hann-windowed single-bin DFT, main lobe +-167 Hz: a second, slower growing root at another
    mode (the (3, 0) mode at 1.2 kHz) does not bias it, as it biases a broadband rms by 2-4 %); growth
    rate = least-squares slope of its logarithm against time.
    """
    n = int(round(window / dt))
    m = len(F2) // n
    x = (F2 - F2[0])[: m * n].reshape(m, n)
    t = (np.arange(m) + 0.5) * n * dt
    level = 20 * np.log10(x.std(axis=1))
    phase = (t >= t_start) & (np.cumsum(level >= np.median(level[-5:]) - below_db) == 0)
    assert phase.sum() >= 3, f"exponential phase of {phase.sum()} windows: run longer"
    seg = (F2 - F2[0])[int(t_start / dt): int(t[phase][-1] / dt)]
    spec = np.abs(np.fft.rfft((seg - seg.mean()) * np.hanning(len(seg))))
    f0 = np.fft.rfftfreq(len(seg), dt)[np.argmax(spec)]
    e = np.hanning(n) * np.exp(-2j * np.pi * f0 * np.arange(n) * dt)
    amp = np.abs((x - x.mean(axis=1, keepdims=True)) @ e)
    return float(np.polyfit(t[phase], np.log(amp[phase]), 1)[0]), float(f0), len(seg) * dt


def decay_rate(F2, dt, t_from):
    """Least-squares slope (1/s) of the log window rms (12 ms windows) of F2 after ``t_from``."""
    n = int(round(0.012 / dt))
    m = len(F2) // n
    rms = (F2 - F2[0])[: m * n].reshape(m, n).std(axis=1)
    t = (np.arange(m) + 0.5) * n * dt
    sel = t >= t_from
    return float(np.polyfit(t[sel], np.log(rms[sel]), 1)[0])


def _match(a, b):
    """Largest distance between two multisets of complex numbers under their best pairing."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


# -- exact and closed-form checks ----------------------------------------------------------------------


def test_uncoupled_loop_has_exactly_the_green_poles():
    """A contact that does not answer: the roots are the Green's functions' own poles z and conj(z), once
    per direction a residue reaches (rank), on the default waveguide rail and wheel. Wheel modes are rank 1,
    the rail's shared-pole terms rank 2, and the wheel's (0, 0) circumferential mode (640 Hz, components
    ~1e-16 at the contact point) is not seen at all."""
    case = default_case()
    dyn = case_dynamics(case)
    green, nw = dyn.total, dyn.wheel.n_terms
    real = realise(green)
    lam = multipliers(loop_jacobian(real, StepJacobian.uncoupled()))
    rank = np.bincount(real.term, minlength=green.n_terms) // 2
    expect = np.concatenate([np.repeat(green.z, rank), np.repeat(green.z.conj(), rank)])
    assert len(lam) == len(expect)
    assert _match(lam, expect) < 1e-13
    assert np.all(rank[nw:] == 2)
    unseen = np.flatnonzero(rank[:nw] == 0)
    assert np.all(rank[:nw][rank[:nw] > 0] == 1) and dyn.wheel.mode[unseen].tolist() == [1]


def test_longitudinal_root_is_the_closed_form_lag():
    r"""With gx = 0 the creep force F1 only answers its own slip, s1 = (K/dt)(F1 - F1'), so its root is
    :math:`\lambda = \kappa/(1+\kappa)`, :math:`\kappa = N_0\,\mu(s_0)/s_0\cdot K/\Delta t` exactly."""
    case = default_case()
    r = linear_stability(case)
    c = SpointStepper(case, case_dynamics(case), friction_curve_for(case)).c
    s0 = abs(case.gy) * case.speed
    kappa = case.preload * friction_curve_for(case).value(s0) / s0 * c.K / case.dt
    expect = np.log(kappa / (1 + kappa)) / case.dt
    assert np.min(np.abs(r.roots - expect)) < 1e-7 * abs(expect)


def continuous_roots(case, phi2=0.15, phi3=-0.03, f_wheel=2000.0, zeta=1e-3):
    r"""Roots of the continuous one-mode wheel on one-mode rail (conftest.one_mode_dynamics) with constant
    (saturated) friction, closed form: :math:`\delta F_2 = \mu\,\delta F_3` (gy < 0), :math:`\delta F_3 =
    -k_3 (\phi_3\eta + \psi\rho)`, so with :math:`c = \phi_2\mu + \phi_3`

    .. math::
        \ddot\eta + 2\zeta\omega\dot\eta + \omega^2\eta = -c\,k_3(\phi_3\eta + \psi\rho), \qquad
        \ddot\rho + 2\zeta_r\omega_r\dot\rho + \omega_r^2\rho = -\psi\,k_3(\phi_3\eta + \psi\rho),

    the classic mode-coupling (flutter) pair: non-symmetric stiffness for :math:`\phi_2\phi_3 \ne 0`.
    The quartic's roots as the companion matrix's eigenvalues."""
    k3, mu = case.hertz.k3, case.mu
    w, wr, psi = 2 * np.pi * f_wheel, 2 * np.pi * 1856.0, 1 / np.sqrt(50.0)
    c = phi2 * mu + phi3
    K = np.array([[w ** 2 + c * k3 * phi3, c * k3 * psi], [psi * k3 * phi3, wr ** 2 + psi ** 2 * k3]])
    C = np.diag([2 * zeta * w, 2 * 0.02 * wr])
    s = np.linalg.eigvals(np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]]))
    return s[np.argsort(-s.real)]


@pytest.mark.parametrize("phi3", [-0.03, 0.04])
def test_one_mode_roots_converge_to_the_closed_form_at_first_order(phi3):
    """The discrete loop's least stable root tends to the continuous characteristic equation's as dt -> 0,
    at first order (the force held over a step is the one at its end); Richardson-extrapolated within
    0.5 % in growth rate (measured 0.1 %) and 1e-4 in frequency. phi3 = -0.03 flutters, +0.04 does not."""
    s_ref = continuous_roots(default_case(), phi3=phi3)[0]
    rates, freqs = [], []
    for dx in (0.125e-3, 0.0625e-3, 0.03125e-3):
        case = default_case(dx=dx, duration=0.01, run_until="duration")
        r = linear_stability(case, dynamics=one_mode_dynamics(case, phi3), friction=FrictionCurve.coulomb(case.mu))
        rates.append(r.growth_rate)
        freqs.append(r.frequency)
    err = np.abs(np.array(rates) - s_ref.real)
    assert 1.8 < err[0] / err[1] < 2.2 and 1.8 < err[1] / err[2] < 2.2  # first order
    assert 2 * rates[2] - rates[1] == pytest.approx(s_ref.real, rel=5e-3, abs=0.5)
    assert 2 * freqs[2] - freqs[1] == pytest.approx(abs(s_ref.imag) / (2 * np.pi), rel=1e-4)
    assert bool(rates[-1] > 0) == bool(s_ref.real > 0) == (phi3 < 0)


def test_point_step_jacobian_equals_differences_of_the_newton_step():
    """The implicit-function-theorem Jacobian of SPOINT's step against central differences of the solved
    step itself (Newton to 1e-12 N0; steps 1e-4 N0 and 1e-4 N0 / k3)."""
    case = default_case()
    dyn = case_dynamics(case)
    st = SpointStepper(case, dyn, friction_curve_for(case))
    jac = spoint_jacobian(st, case)
    c, Fs = st.c, st.c.F_static
    eF, ex = 1e-4 * case.preload, 1e-4 * case.preload / case.hertz.k3

    def F_of(p):
        return sp.spoint_step(c, st.friction, p[:3], p[3:5], p[5:7])[0]

    p0 = np.concatenate([Fs, np.zeros(4)])
    steps = np.array([eF] * 3 + [ex] * 4)
    cols = []
    for i, e in enumerate(steps):
        d = np.zeros(7)
        d[i] = e
        cols.append((F_of(p0 + d) - F_of(p0 - d)) / (2 * e))
    # compared as force changes per step (N): columns of F', x', h on one scale
    fd = np.column_stack(cols) * steps
    ours = np.hstack([jac.F_m, jac.F_h]) * steps
    assert np.max(np.abs(fd - ours)) < 1e-6 * np.max(np.abs(ours))
    assert np.all(ours[:, 4] == 0.0)  # x3' enters nothing: only the lateral displacement's change is a slip


def test_fir_identification_reproduces_the_exact_linearisation():
    """The impulse-response identification that linearises CONTACT (steps.fir_jacobian), applied to SPOINT
    alone (its step with g(0) = 0, the contact given the displacement), closed implicitly or lagged: the
    roots of the exact SPOINT linearisation (implicit, and lag_dynamics) to 1e-6."""
    case = default_case()
    dyn = case_dynamics(case)
    fr = friction_curve_for(case)
    real = realise(dyn.total)
    for g0, lag in ((dyn.total.g0, False), (None, True)):
        step = fir_jacobian(lambda: SpointStepper(case, dyn, fr, lag=True), case, g0)
        lam = multipliers(loop_jacobian(real, step))
        exact = linear_stability(case, lag_dynamics=lag)
        assert np.log(np.abs(lam)).max() / case.dt == pytest.approx(exact.growth_rate, rel=1e-6)


def test_unknown_models_and_bad_dynamics_are_refused():
    case = default_case()
    with pytest.raises(ValueError, match="model = 'hertz' is not allowed"):
        linear_stability(case, "hertz")
    with pytest.raises(ValueError, match="dt"):
        linear_stability(case, dynamics=Dynamics.rigid(2 * case.dt))


# -- against the time loop ------------------------------------------------------------------------------


def test_case5_growth_rate_and_mode_equal_the_time_loop():
    """Case 5 on the waveguide rail (SPOINT, numpy reference, 0.45 s): the F2 envelope grows at the linear
    growth rate (measured 19.23 against 19.22 1/s) at its frequency, the (2, 0) axial wheel mode."""
    case = default_case(duration=0.45, run_until="duration")
    lin = linear_stability(case)
    assert lin.wheel_mode.n == 2 and lin.wheel_mode.circles == 0 and lin.wheel_mode.kind == "axial"
    assert lin.wheel_mode.share > 0.9 and not lin.stable
    th = simulate(case, "spoint")
    rate, f0, T = envelope_growth(th.F2, case.dt)
    assert rate == pytest.approx(lin.growth_rate, rel=0.05)
    assert abs(f0 - lin.frequency) <= 2 / T  # two bins of the phase's spectrum


def test_decaying_case_decays_in_both():
    """(0.45, -0.007), beam rail: every root decays, and so does the time loop's F2, no slower than the least
    stable root allows (measured on the waveguide rail: decays, linear -5.5 1/s)."""
    case = default_case(mu=0.45, gy=-0.007, rail_model="beam", duration=0.4, run_until="duration")
    lin = linear_stability(case)
    assert lin.stable
    th = simulate(case, "spoint")
    rate = decay_rate(th.F2, case.dt, 0.2)
    assert rate < 0.95 * lin.growth_rate < 0


@pytest.mark.slow
@pytest.mark.parametrize("rail", ["wfe", "beam"])
def test_grid_growth_rates_equal_the_time_loop(rail):
    """The README's 3 x 3 grid (batch kernel, histories equal to the numpy loop to 1e-9, 0.8 s): wherever
    the loop grows, its growth rate within 5 % of the linear one and at its frequency (the (2, 0) mode);
    decaying cases negative in both. Measured: within 0.1 % where the exponential phase is long, 1.7 % / 3.2 %
    (waveguide / beam) at (0.6, -0.01), which saturates 25 dB above the seed."""
    from kernels import simulate_batch

    cases = [default_case(mu=mu, gy=gy, rail_model=rail, duration=0.8, run_until="duration") for mu, gy in GRID]
    out = simulate_batch(cases, "spoint", histories=range(len(cases)))
    for k, case in enumerate(cases):
        lin = linear_stability(case)
        F2 = out["histories"][k][:, 1]
        if lin.stable:
            assert decay_rate(F2, case.dt, 0.4) < 0, (case.mu, case.gy)
            continue
        rate, f0, T = envelope_growth(F2, case.dt)
        assert rate == pytest.approx(lin.growth_rate, rel=0.05), (case.mu, case.gy)
        assert abs(f0 - lin.frequency) <= 2 / T, (case.mu, case.gy)
        assert (lin.wheel_mode.n, lin.wheel_mode.circles) == (2, 0)


@pytest.mark.slow
@pytest.mark.parametrize("model, rail, duration, mode", [("spoint-t", "wfe", 0.45, (2, 0)),
                                                         ("fastsim", "wfe", 0.45, (4, 0)),
                                                         ("fastsim-implicit", "beam", 0.35, (2, 0))])
def test_case5_other_models_equal_the_time_loop(model, rail, duration, mode):
    """SPOINT-T, transient FASTSIM (dynamics one step late, as in the time loop) and implicitly coupled
    FASTSIM on case 5, numpy loop. Measured: SPOINT-T 19.23 against 19.22 1/s at 445 Hz ((2, 0));
    FASTSIM, in full slip at its steady state, 23.89 against 23.91 1/s at 2160 Hz, the (4, 0) axial mode
    (the lagged coupling's mode, as lagged CONTACT's 2167 Hz in the README); implicit FASTSIM on the beam
    rail 30.16 against 30.14 1/s at 445 Hz."""
    case = default_case(duration=duration, rail_model=rail, run_until="duration")
    lin = linear_stability(case, model)
    assert (lin.wheel_mode.n, lin.wheel_mode.circles) == mode
    th = simulate(case, model)
    got, f0, T = envelope_growth(th.F2, case.dt)
    assert got == pytest.approx(lin.growth_rate, rel=0.05)
    assert abs(f0 - lin.frequency) <= 2 / T


@pytest.mark.slow
def test_lagged_coupling_moves_the_instability_to_the_4_0_mode():
    """Case 5 on the waveguide rail with the dynamics one step late (g(0) dropped, the paper's coupling of
    CONTACT and FASTSIM): the least stable root moves from the (2, 0) mode at 445 Hz to the (4, 0) mode at
    2160 Hz, and the lagged time loop grows there at that rate (measured 23.13 against 23.15 1/s)."""
    case = default_case(duration=0.45, run_until="duration")
    implicit = linear_stability(case)
    lagged = linear_stability(case, lag_dynamics=True)
    assert (implicit.wheel_mode.n, lagged.wheel_mode.n) == (2, 4)
    th = simulate(case, "spoint", lag_dynamics=True)
    got, f0, T = envelope_growth(th.F2, case.dt)
    assert got == pytest.approx(lagged.growth_rate, rel=0.05)
    assert abs(f0 - lagged.frequency) <= 2 / T


@pytest.mark.slow
@pytest.mark.parametrize("model", ["contact-implicit", "contact"])
def test_contact_verdicts_and_modes_agree_with_the_stored_contact_runs(model):
    """CONTACT linearised through its identified impulse response, on the 3 x 3 grid (waveguide rail),
    against the stored CONTACT time-domain runs of references/contact_references.json (0.5 s): wherever the run
    squeals, the loop is unstable and the run's dominant frequency is the linear one or its second
    harmonic (within the window's resolution, 27.8 Hz per harmonic); wherever the run decayed far below
    the seed (L_F2 < -40 dB), every root decays. Implicit CONTACT squeals at the (2, 0) mode, 445 Hz
    (889 Hz harmonic), lagged CONTACT at the (4, 0) mode, 2160 Hz (2167 / 4333 Hz), as the lagged point
    model does (test above)."""
    from references import contact_references

    rows = contact_references._load()["rows"]
    for mu, gy in GRID:
        case = default_case(mu=mu, gy=gy)
        ref = rows[f"wfe/{model}/mu={mu}/gy={gy}/dx=0.0005"]
        lin = linear_stability(case, model)
        if ref["squeal"]:
            assert not lin.stable, (mu, gy)
            k = round(ref["dominant_frequency"] / lin.frequency)
            assert k in (1, 2) and abs(ref["dominant_frequency"] - k * lin.frequency) <= 27.8 * k, (mu, gy)
        elif ref["L_F2"] < -40.0:
            assert lin.stable, (mu, gy)


@pytest.mark.slow
def test_contact_implicit_growth_rate_equals_its_time_loop():
    """Implicitly coupled CONTACT, case 5 on the beam rail, numpy loop 0.22 s (about 50 s of CPU): the F2
    envelope grows at the rate of the CONTACT linearisation (measured 29.41 against 29.37 1/s; 29.39 over
    0.3 s) at its frequency, the (2, 0) mode."""
    case = default_case(rail_model="beam", duration=0.22, run_until="duration")
    lin = linear_stability(case, "contact-implicit")
    assert (lin.wheel_mode.n, lin.wheel_mode.circles) == (2, 0)
    th = simulate(case, "contact-implicit")
    got, f0, T = envelope_growth(th.F2, case.dt)
    assert got == pytest.approx(lin.growth_rate, rel=0.05)
    assert abs(f0 - lin.frequency) <= 2 / T
