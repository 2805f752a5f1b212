"""FASTSIM and CONTACT inside the squeal model (kernels.squeal.steppers)."""

import numpy as np
import pytest

from kernels import default_case
from kernels.contact.contact import TransientContact, hertz_window
from kernels.dynamics.case import Dynamics
from kernels.contact.fastsim import fastsim
from kernels.squeal.simulate import simulate
from kernels.squeal.steppers import CONTACT_DY_FACTOR, FASTSIM_NY, fastsim_grid

from conftest import one_mode_dynamics


@pytest.mark.parametrize("model", ["fastsim", "fastsim-steady"])
@pytest.mark.parametrize("gy", [-0.002, -0.01])
def test_rigid_fastsim_reproduces_its_steady_creep_force(model, gy):
    case = default_case(gy=gy, duration=0.005)
    hz, coeffs, *_ = fastsim_grid(case)
    m = case.material
    steady = fastsim(hz.a, hz.b, case.preload, m.G, m.nu, case.mu, 0.0, gy, 0.0, ny=FASTSIM_NY, dx=case.dx,
                     coeffs=coeffs)
    th = simulate(case, model, dynamics=Dynamics.rigid(case.dt))
    np.testing.assert_allclose(th.F2, th.F2[0], rtol=1e-12)  # stays in its steady state
    # the loop's grid extends 20 % beyond the ellipse (room for load changes), so its elements sit
    # elsewhere than those of fastsim(dx=...): same theory, a different discretisation
    np.testing.assert_allclose(th.F2, steady.F2, rtol=1e-4)
    np.testing.assert_allclose(th.F3, case.preload, rtol=1e-12)
    assert abs(th.F2[-1]) <= case.mu * case.preload * (1 + 1e-12)


@pytest.mark.parametrize("gy", [-0.002, -0.01])
def test_rigid_contact_reproduces_its_steady_creep_force(gy):
    case = default_case(gy=gy, duration=0.003)
    g, m = case.geometry, case.material
    solver = TransientContact(g.A, g.B, m.G, m.nu, case.mu, case.dx, CONTACT_DY_FACTOR * case.dx,
                              hertz_window(g.A, g.B, case.preload, m.G, m.nu))
    steady = solver.steady(load=case.preload, gy=gy)
    th = simulate(case, "contact", dynamics=Dynamics.rigid(case.dt))
    np.testing.assert_allclose(th.F2, steady.F2, rtol=1e-6)
    np.testing.assert_allclose(th.F3, steady.F3, rtol=1e-9)


@pytest.mark.parametrize("model", ["fastsim", "fastsim-steady"])
def test_fastsim_mode_coupling_and_element_dissipation(model):
    case = default_case(gy=-0.01, duration=0.15)
    quiet = simulate(case, model, dynamics=one_mode_dynamics(case, 0.0))
    loud = simulate(case, model, dynamics=one_mode_dynamics(case, -0.03))
    assert not quiet.metrics()["squeal"]
    assert loud.metrics()["squeal"]
    # friction dissipates in every element at every step (traction . local slip <= 0)
    for th in (quiet, loud):
        assert np.all(th.extra["element_power_max"] <= 1e-9 * case.preload * case.speed)


@pytest.mark.slow
def test_contact_element_dissipation_while_oscillating():
    case = default_case(gy=-0.01, duration=0.04)
    th = simulate(case, "contact", dynamics=one_mode_dynamics(case, -0.03))
    assert np.std(th.F2) > 0  # the dynamics really act on the contact
    assert np.all(th.extra["element_power_max"] <= 1e-9 * case.preload * case.speed)


@pytest.mark.slow
@pytest.mark.parametrize("rail", ["wfe", "beam"])
def test_steady_fastsim_is_non_physical_in_strong_stick_slip(rail):
    """The paper's finding (§4.1): steady FASTSIM with the dynamics in its rigid slip is not physical.

    Measured at mu = 0.6, gy = -0.03 (strong stick-slip), last 2000 samples of 0.3 s: without the
    contact's memory the creep force follows the instantaneous slip, collapses in every stick phase and
    chatters up to the Nyquist frequency. Share of the F2 power above 5 kHz / smallest F2:
    beam: steady 0.53 / 7.7 kN, transient 4.5e-5 / 23.6 kN, SPOINT 2.3e-4;
    waveguide: steady 0.65 / 3.3 kN, transient 0.17 / 23.2 kN, SPOINT 3.5e-4. On the waveguide rail
    transient FASTSIM oscillates at 4.32 kHz, the harmonic of the 2.16 kHz wheel mode (as CONTACT does),
    so its own harmonics lie above 5 kHz.
    """
    from scipy import signal

    case = default_case(mu=0.6, gy=-0.03, duration=0.3, rail_model=rail)
    hf, low = {}, {}
    for model in ("fastsim-steady", "fastsim"):
        F2 = simulate(case, model).F2[-2000:]
        f, P = signal.periodogram(F2, fs=1 / case.dt, window="hann", detrend="constant")
        hf[model], low[model] = P[f > 5000].sum() / P.sum(), F2.min()
    assert hf["fastsim-steady"] > 0.1 and hf["fastsim-steady"] > 3 * hf["fastsim"], hf
    assert low["fastsim-steady"] < 0.5 * low["fastsim"], low
    if rail == "beam":
        assert hf["fastsim"] < 1e-3, hf  # a smooth stick-slip cycle at 889 Hz
