"""Falling friction squeals once its negative slope outweighs the mode's damping (issue 28, physics check).

One wheel mode (2 kHz, zeta = 1e-3, lateral phi2 = 0.15 kg^-1/2, no vertical component: phi3 = 0) on the
one-mode vertical rail of conftest.one_mode_dynamics, so the vertical and lateral dynamics do not couple
and the mode-coupling (flutter) mechanism is absent. SPOINT in full slip, gy = -0.01: the creep force is
F2 = mu(|s2|) F3 with s2 = V gy + phi2 eta' (+ the contact compliance, negligible here), so linearised

.. math::
    \\ddot\\eta + (2\\zeta\\omega + \\mu'(s_0) F_3 \\phi_2^2)\\,\\dot\\eta + \\omega^2\\eta = 0, \\qquad
    \\sigma = -\\zeta\\omega - \\mu'(s_0) F_3\\phi_2^2/2,

with mu' the slope of SPOINT's global curve (derived from CONTACT with the local law) at
s0 = |gy| V: the threshold is mu'(s0) = -2 zeta omega/(F3 phi2^2) = -0.0223 s/m. Measured (0.3 s, dx = 0.5 mm),
closed form / linear analysis / time loop, 1/s: Coulomb -13.68 / -13.66 / -13.67; exponential law
0.4 -> 0.365 (v = 1 m/s) -1.25 / -1.42 / -1.43; 0.4 -> 0.355 +2.31 / +2.09 / +2.09;
0.4 -> 0.3 +21.88 / +21.50 / +21.48.
"""

import numpy as np
import pytest

from kernels import default_case, friction_curve_for, linear_stability, simulate

from conftest import one_mode_dynamics
from test_linear_stability import decay_rate

ZETA, OMEGA, PHI2 = 1e-3, 2 * np.pi * 2000.0, 0.15
BASE = default_case(duration=0.3, run_until="duration")
S0 = abs(BASE.gy) * BASE.speed


def _case(mu_kinetic):
    if mu_kinetic is None:
        return BASE
    return BASE.replace(friction_law="exponential", mu_kinetic=mu_kinetic, friction_velocity=1.0)


def _closed_form(case):
    slope = friction_curve_for(case).derivative(S0)
    return -ZETA * OMEGA - slope * case.preload * PHI2 ** 2 / 2, slope


@pytest.mark.parametrize("mu_kinetic", [None, 0.365, 0.355, 0.3, 0.45])
def test_linear_growth_rate_is_the_negative_damping_closed_form(mu_kinetic):
    """The linear analysis of the discrete loop against the continuous closed form (first-order in dt)."""
    case = _case(mu_kinetic)
    closed, _ = _closed_form(case)
    lin = linear_stability(case, dynamics=one_mode_dynamics(case, 0.0, phi2=PHI2, zeta=ZETA))
    assert lin.growth_rate == pytest.approx(closed, rel=0.02, abs=0.25)
    assert lin.frequency == pytest.approx(2000.0, rel=1e-3)


def test_threshold_between_the_two_laws():
    """The closed-form threshold slope lies between the last stable and the first unstable law; Coulomb is
    stable (its global curve still rises slightly at s0), a rising law more so."""
    threshold = -2 * ZETA * OMEGA / (BASE.preload * PHI2 ** 2)
    slopes = {m: _closed_form(_case(m))[1] for m in (None, 0.365, 0.355, 0.45)}
    assert slopes[0.355] < threshold < slopes[0.365] < slopes[None] < slopes[0.45]


@pytest.mark.slow
@pytest.mark.parametrize("mu_kinetic", [None, 0.365, 0.355, 0.3])
def test_time_loop_grows_at_the_linear_rate(mu_kinetic):
    """The time loop's F2 rms grows (or decays) at the linear growth rate: stable with constant friction
    and just below the threshold, squealing just above it."""
    case = _case(mu_kinetic)
    dyn = one_mode_dynamics(case, 0.0, phi2=PHI2, zeta=ZETA)
    lin = linear_stability(case, dynamics=dyn)
    th = simulate(case, "spoint", dynamics=dyn)
    rate = decay_rate(th.F2, case.dt, 0.05)
    assert rate == pytest.approx(lin.growth_rate, rel=0.02, abs=0.05)
    assert (rate > 0) == (mu_kinetic is not None and mu_kinetic <= 0.355)
