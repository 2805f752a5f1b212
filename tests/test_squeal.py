"""Time-domain squeal model, SPOINT reference path (kernels.squeal.simulate)."""

import numpy as np
import pytest

from kernels import default_case
from kernels.dynamics.case import Dynamics
from kernels.squeal.metrics import lateral_force_level, spectrum_peak
from kernels.squeal.simulate import simulate

from conftest import kalker_curve, one_mode_dynamics


@pytest.mark.parametrize("gy", [-0.001, -0.004, -0.02, 0.003])
def test_rigid_spoint_reproduces_its_friction_curve(gy):
    case = default_case(gy=gy, duration=0.01)
    fr = kalker_curve(case)
    th = simulate(case, "spoint", dynamics=Dynamics.rigid(case.dt), friction=fr)
    expect = -np.sign(gy) * fr.value(abs(gy) * case.speed) * case.preload
    np.testing.assert_allclose(th.F2, expect, rtol=1e-12)
    np.testing.assert_allclose(th.F3, case.preload, rtol=1e-12)
    np.testing.assert_allclose(th.s2, gy * case.speed, rtol=1e-9)


@pytest.mark.parametrize("phi3, squeals", [(0.0, False), (-0.03, True), (0.04, False)])
def test_single_mode_coupling_instability(phi3, squeals):
    """Constant (saturated) friction: a wheel mode squeals only with vertical/lateral coupling of the
    sign that makes the friction-coupled stiffness non-symmetric the unstable way."""
    case = default_case(gy=-0.01, duration=0.3)
    th = simulate(case, dynamics=one_mode_dynamics(case, phi3), friction=kalker_curve(case))
    m = th.metrics()
    early = np.std(th.F2[100:1100])
    late = np.std(th.F2[-1000:])
    assert m["squeal"] is squeals
    if squeals:
        assert late > 100 * early  # grew from the seed to a limit cycle
        assert abs(m["dominant_frequency"] - 2000.0) < 2 / (1000 * case.dt)
        assert 0.0 < m["stick_fraction"] < 1.0  # stick-slip
    else:
        assert late <= max(early, 1e-6)  # seed decays (or never grew)


def test_friction_dissipates_every_step_while_squealing():
    case = default_case(gy=-0.01, duration=0.3)
    th = simulate(case, dynamics=one_mode_dynamics(case, -0.03), friction=kalker_curve(case))
    assert th.metrics()["squeal"]
    assert np.all(th.power <= 1e-9 * case.preload * case.speed)


def test_rising_curve_damps_partial_slip():
    """Unsaturated rising friction curve (partial slip): the seed decays for any coupling."""
    case = default_case(gy=-0.002, duration=0.2)
    th = simulate(case, dynamics=one_mode_dynamics(case, -0.03), friction=kalker_curve(case))
    assert np.std(th.F2[-1000:]) < np.std(th.F2[:1000])
    assert not th.metrics()["squeal"]


def test_metrics_of_a_pure_tone():
    dt = 3.6e-5
    k = 40
    f = k / (1000 * dt)
    t = np.arange(5000) * dt
    F2 = 2e4 + 300.0 * np.sin(2 * np.pi * f * t)
    assert lateral_force_level(F2) == pytest.approx(20 * np.log10(300 / np.sqrt(2)), abs=1e-9)
    fdom, ton = spectrum_peak(F2, dt)
    assert fdom == pytest.approx(f, rel=1e-12)
    assert ton > 60


def test_dynamics_for_another_time_step_is_refused():
    case = default_case(duration=0.01)
    with pytest.raises(ValueError, match="dt"):
        simulate(case, dynamics=Dynamics.rigid(2 * case.dt), friction=kalker_curve(case))


def test_friction_curve_for_another_mu_is_refused():
    case = default_case(duration=0.01)
    wrong = kalker_curve(case.replace(mu=0.3))
    with pytest.raises(ValueError, match="mu"):
        simulate(case, dynamics=Dynamics.rigid(case.dt), friction=wrong)


def test_unknown_model_is_refused():
    with pytest.raises(ValueError, match="Case.model"):
        simulate(default_case(duration=0.01), "fastsim-unknown")
