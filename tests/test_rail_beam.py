"""Beam rail: closed-form limits, Timoshenko -> Euler-Bernoulli, passivity, decaying waves, the fit."""

import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad

from kernels.dynamics.greens import direct_convolution
from kernels.dynamics.rail_beam import BeamRail, RailPad, winkler_static_receptance

V0 = 50 / 3.6
DT = 0.5e-3 / V0


@pytest.mark.parametrize("d", [2, 3])
def test_static_receptance_euler_bernoulli_closed_form(d):
    rail = BeamRail(theory="euler-bernoulli")
    Y0 = rail.receptance([0.0])[0, d - 2, d - 2]
    EI = rail.material.E * (rail.I_lateral if d == 2 else rail.I_vertical)
    s = rail.pad.stiffness(d)
    beta = (s / (4 * EI)) ** 0.25
    assert Y0.real == pytest.approx(1 / (8 * EI * beta ** 3), rel=1e-9)
    assert abs(Y0.imag) < 1e-9 * Y0.real
    assert rail.static_receptance_euler_bernoulli(d) == pytest.approx(winkler_static_receptance(EI, s), rel=1e-14)


def test_pad_stiffness_from_layer():
    pad = RailPad()
    # plane strain compression and shear of a 0.14 m x 10 mm layer of E = 4.8 MPa, nu = 0.45
    assert pad.stiffness(3) == pytest.approx(4.8e6 / (1 - 0.45 ** 2) * 14.0, rel=1e-12)
    assert pad.stiffness(2) == pytest.approx(4.8e6 / 2.9 * 14.0, rel=1e-12)


def test_slender_timoshenko_equals_euler_bernoulli():
    # I / 1e4: radius of gyration 100x smaller, shear and rotary inertia corrections ~ sqrt(I) -> 1/100
    kw = dict(I_vertical=1.94e-9, I_lateral=3.2e-10)
    f = np.linspace(0.0, 500.0, 51)
    eb = BeamRail(theory="euler-bernoulli", **kw).receptance(f)
    ti = BeamRail(**kw).receptance(f)
    full = np.abs(BeamRail().receptance([0.0])[0, 1, 1] / BeamRail(theory="euler-bernoulli").receptance([0.0])[0, 1, 1] - 1)
    for i in range(2):
        assert np.abs(ti[:, i, i] / eb[:, i, i] - 1).max() < 0.012 * full / 0.067


@pytest.mark.parametrize("d", [2, 3])
def test_timoshenko_correction_scales_with_slenderness(d):
    # static shear correction ~ EI beta^2/(kappa G A) ∝ 1/kappa and ∝ sqrt(I): first-order rates
    def diff(**kw):
        ti = BeamRail(**kw).receptance([0.0])[0, d - 2, d - 2].real
        eb = BeamRail(theory="euler-bernoulli", **kw).receptance([0.0])[0, d - 2, d - 2].real
        return ti / eb - 1

    key = "kappa_lateral" if d == 2 else "kappa_vertical"
    Ikey = "I_lateral" if d == 2 else "I_vertical"
    base = diff(**{key: 0.4})
    assert base > 0  # shear flexibility adds compliance
    assert diff(**{key: 0.8}) / base == pytest.approx(0.5, rel=0.02)
    I0 = getattr(BeamRail(), Ikey)
    assert diff(**{key: 0.4, Ikey: I0 / 100}) / base == pytest.approx(0.1, rel=0.05)


@pytest.mark.parametrize("theory", ["timoshenko", "euler-bernoulli"])
@pytest.mark.parametrize("damping", ["viscous", "hysteretic"])
def test_passive_point_receptance(theory, damping):
    rail = BeamRail(theory=theory, pad=RailPad(damping=damping))
    f = np.geomspace(0.1, 2e4, 4000)
    Y = rail.receptance(f)
    assert np.all(Y[:, 0, 0].imag < 0) and np.all(Y[:, 1, 1].imag < 0)
    assert np.all(Y[:, 0, 1] == 0) and np.all(Y[:, 1, 0] == 0)  # no lateral/vertical coupling modelled


def test_waves_decay_away_from_load():
    rail = BeamRail()
    w = 2 * np.pi * np.geomspace(1.0, 2e4, 500)
    waves = rail.waves(w)
    assert np.all(waves.k.imag < 0)
    Y0, Y5 = waves.receptance(0.0), waves.receptance(5.0)
    for i in range(2):
        assert np.all(np.abs(Y5[:, i, i]) < np.abs(Y0[:, i, i]))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("f,x", [(50.0, 0.0), (300.0, 0.7), (3000.0, 0.3)])
def test_transfer_receptance_against_wavenumber_integral(d, f, x):
    # independent: Y(x) = (1/pi) int_0^inf W(k) cos(k x) dk with W = -P2/det of the beam equations
    rail = BeamRail()
    EI, kGA, rhoA, rhoI = rail._section(d)
    w = 2 * np.pi * f
    s = rail.pad.complex_stiffness(w, d, rail.mass_per_length)
    q, r = rhoA * w ** 2 - s, kGA - rhoI * w ** 2

    def W(k):
        P1, P2 = -kGA * k ** 2 + q, -EI * k ** 2 - r
        return -P2 / (P1 * P2 - k ** 2 * kGA ** 2)

    # split the k axis at the (near-real) poles so that QUADPACK sees each peak
    kr = np.abs(rail.waves([w]).k[0, 2 * (d - 2):2 * (d - 2) + 2].real)
    edges = np.unique(np.concatenate([[0.0], kr * 0.9, kr, kr * 1.1, [10 * kr.max() + 10]]))
    kw = dict(limit=2000, epsabs=0, epsrel=1e-11)
    parts = (np.real, 1), (np.imag, 1j)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)
        wt = dict(weight="cos", wvar=x) if x else {}
        val = sum(c * sum(quad(lambda k, p=p: p(W(k)), a, b, **wt, **kw)[0] for a, b in zip(edges[:-1], edges[1:]))
                  for p, c in parts)
        if x:  # beyond 1e5 1/m: |W| ~ 1/(kGA k^2), the cos-tail is ~1e-19 m/N
            val += sum(c * quad(lambda k, p=p: p(W(k)), edges[-1], 1e5, weight="cos", wvar=x, **kw)[0]
                       for p, c in parts)
        else:
            val += sum(c * quad(lambda k, p=p: p(W(k)), edges[-1], np.inf, **kw)[0] for p, c in parts)
    Y = rail.receptance([f], x=x)[0, d - 2, d - 2]
    assert abs(val / np.pi - Y) < 2e-5 * abs(Y)  # quadrature-limited


def test_moving_green_tends_to_stationary():
    rail = BeamRail()
    n = 600
    g0 = rail.moving_green(0.0, DT, n)
    e = [np.abs(rail.moving_green(V, DT, n) - g0).max() for V in (1.0, 0.5, 0.25)]
    assert e[0] < 2e-3 * np.abs(g0).max()
    # the rail is symmetric, so g is even in V: the difference vanishes as V^2
    assert e[0] / e[1] == pytest.approx(4.0, rel=0.05) and e[1] / e[2] == pytest.approx(4.0, rel=0.05)


def test_stationary_green_sums_to_static_receptance():
    # causal viscous pad: sum_m g[m] = int_0^inf h dt = Y(0)
    rail = BeamRail()
    g = rail.moving_green(0.0, DT, 5000)  # lateral decay 85 1/s: e^-15 left at the end
    Y0 = rail.receptance([0.0])[0].real
    assert np.allclose(g.sum(axis=0).diagonal(), Y0.diagonal(), rtol=1e-4)


@pytest.mark.slow
def test_default_fit_reproduces_convolved_random_force():
    rail = BeamRail()
    tol = 1e-3
    green = rail.moving_exponential(V0, DT, tol=tol)
    assert green is rail.moving_exponential(V0, DT, tol=tol)  # cached
    n = 5000
    F = np.random.default_rng(1).standard_normal((n, 2)) * [1e3, 5e3]
    ref = direct_convolution(rail.moving_green(V0, DT, n), F)
    err = np.linalg.norm(green.convolve(F) - ref, axis=0) / np.linalg.norm(ref, axis=0)
    assert err.max() <= tol
    assert np.allclose(green.g0, rail.moving_green(V0, DT, 1)[0], rtol=1e-12, atol=0)


@pytest.mark.parametrize("field,value", [
    ("E", -1.0), ("nu", 0.5), ("rho", 0.0), ("width", np.nan), ("thickness", -0.01),
    ("loss_factor", -0.1), ("damping", "coulomb"), ("reference_frequency", 0.0),
])
def test_rail_pad_bad_input(field, value):
    with pytest.raises(ValueError, match=f"RailPad.{field}"):
        RailPad(**{field: value})


@pytest.mark.parametrize("field,value", [
    ("area", 0.0), ("I_vertical", -1e-5), ("I_lateral", np.inf), ("kappa_vertical", 1.5),
    ("kappa_lateral", 0.0), ("theory", "rayleigh"), ("pad", 3.0), ("material", "steel"),
])
def test_beam_rail_bad_input(field, value):
    with pytest.raises(ValueError, match=f"BeamRail.{field}"):
        BeamRail(**{field: value})


@pytest.mark.parametrize("call,match", [
    (lambda r: r.receptance([-1.0]), "f"), (lambda r: r.receptance([1.0], x=np.nan), "x"),
    (lambda r: r.waves([2.0, 1.0]), "WaveExpansion.omega"), (lambda r: r.moving_green(-1.0, DT, 3), "V"),
    (lambda r: r.pad.stiffness(1), "direction"),
])
def test_beam_rail_bad_call(call, match):
    with pytest.raises(ValueError, match=match):
        call(BeamRail())
