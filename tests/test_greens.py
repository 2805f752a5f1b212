"""Tests of kernels/greens.py and kernels/wheel_modal.py: SDOF formulas, exact recursion, file I/O, bad input."""

import numpy as np
import pytest
from scipy.integrate import quad

from kernels.dynamics.greens import ExponentialGreen, RecursiveConvolution, direct_convolution
from kernels.params import Case, ContactGeometry, Material
from kernels.dynamics.wheel_modal import ModalWheel


def _sdof(fn=500.0, zeta=0.02, phi=0.25):
    return ModalWheel([fn], [zeta], [[0.0, phi, 0.0]])


def test_sdof_receptance_is_analytic():
    m_eff, fn, zeta = 16.0, 500.0, 0.02           # phi = 1/sqrt(m): receptance of m, k, c
    wheel = ModalWheel([fn], [zeta], [[0.0, m_eff ** -0.5, 0.0]])
    k = m_eff * (2 * np.pi * fn) ** 2
    c = 2 * zeta * np.sqrt(k * m_eff)
    f = np.array([0.0, 100.0, 500.0, 3000.0])
    w = 2 * np.pi * f
    H = 1.0 / (k - m_eff * w ** 2 + 1j * c * w)
    assert np.allclose(wheel.receptance(f)[:, 1, 1], H, rtol=1e-12, atol=0)


def test_sdof_impulse_response_and_green_are_analytic():
    fn, zeta, phi = 500.0, 0.02, 0.25
    wheel = _sdof(fn, zeta, phi)
    wn = 2 * np.pi * fn
    wd = wn * np.sqrt(1 - zeta ** 2)
    t = np.linspace(0, 0.02, 50)
    h = phi ** 2 * np.exp(-zeta * wn * t) * np.sin(wd * t) / wd
    assert np.allclose(wheel.impulse_response(t)[:, 0, 0], h, rtol=1e-12, atol=1e-20)
    dt = 3.6e-5
    g = wheel.green(dt, 40)[:, 0, 0]
    hf = lambda s: phi ** 2 * np.exp(-zeta * wn * s) * np.sin(wd * s) / wd  # noqa: E731
    ref = [quad(hf, m * dt, (m + 1) * dt, epsabs=0, epsrel=1e-13)[0] for m in range(40)]
    assert np.allclose(g, ref, rtol=1e-9, atol=0)


def test_green_sums_to_static_receptance():
    wheel = _sdof(800.0, 0.1, 0.3)
    g = wheel.green(1e-5, 200000)
    assert g[:, 0, 0].sum() == pytest.approx(wheel.receptance([0.0])[0, 1, 1].real, rel=1e-9)


def test_recursion_equals_direct_convolution():
    rng = np.random.default_rng(7)
    n_modes = 6
    wheel = ModalWheel(np.geomspace(80.0, 9000.0, n_modes), np.geomspace(1e-4, 0.2, n_modes),
                       rng.standard_normal((n_modes, 3)) * 0.2,
                       residual_flexibility=np.diag([0.0, 1e-10, 2e-10]))
    dt, n = 3.6e-5, 20000
    green = wheel.exponential(dt)
    F = rng.standard_normal((n, 2)) * 1e3
    rec = green.convolve(F)
    ref = direct_convolution(green.sample(n), F)
    assert np.abs(rec - ref).max() < 1e-10 * np.abs(ref).max()


def test_history_plus_instantaneous_is_step():
    green = _sdof().exponential(1e-4)
    conv = RecursiveConvolution(green)
    F = np.random.default_rng(2).standard_normal((50, 2))
    for f in F[:-1]:
        conv.step(f)
    hist = conv.history()
    assert np.allclose(conv.step(F[-1]), hist + green.g0 @ F[-1], rtol=1e-14, atol=0)


@pytest.mark.parametrize("suffix,attrs", [
    (".npz", {}), (".npz", {"source": "test"}), (".csv", {}), (".csv", {"source": "test"}),
])
def test_modal_file_round_trip(tmp_path, suffix, attrs):
    rng = np.random.default_rng(0)
    wheel = ModalWheel(np.array([120.0, 450.0, 1300.0]), np.array([1e-4, 0.01, 0.05]),
                       rng.standard_normal((3, 3)))
    path = tmp_path / f"modes{suffix}"
    wheel.save(path, **attrs)
    back = ModalWheel.from_file(path)
    f = np.array([0.0, 200.0, 1000.0])
    assert np.allclose(back.receptance(f), wheel.receptance(f), rtol=1e-12, atol=0)


@pytest.mark.parametrize("kw,match", [
    (dict(frequency_hz=[-1.0]), "ModalWheel.frequency_hz"),
    (dict(frequency_hz=[np.nan]), "ModalWheel.frequency_hz"),
    (dict(damping_ratio=[1.0]), "ModalWheel.damping_ratio"),
    (dict(damping_ratio=[-0.1]), "ModalWheel.damping_ratio"),
    (dict(damping_ratio=[0.1, 0.1]), "ModalWheel.damping_ratio"),
    (dict(shape=[[1.0, 2.0]]), "ModalWheel.shape"),
    (dict(residual_flexibility=np.ones((2, 2))), "ModalWheel.residual_flexibility"),
    (dict(residual_flexibility=np.triu(np.ones((3, 3)))), "ModalWheel.residual_flexibility"),
])
def test_modal_wheel_bad_input(kw, match):
    args = dict(frequency_hz=[100.0], damping_ratio=[0.01], shape=[[0.0, 1.0, 0.0]]) | kw
    with pytest.raises(ValueError, match=match):
        ModalWheel(**args)


@pytest.mark.parametrize("kw,match", [
    (dict(z=[1.0 + 0j]), "ExponentialGreen.z"), (dict(z=[1.2j]), "ExponentialGreen.z"),
    (dict(dt=0.0), "ExponentialGreen.dt"), (dict(D=np.zeros((3, 3))), "ExponentialGreen.D"),
    (dict(R=[[[np.nan, 0], [0, 0]]]), "ExponentialGreen"),
])
def test_exponential_green_bad_input(kw, match):
    args = dict(z=[0.5 + 0.1j], R=np.ones((1, 2, 2)), D=np.zeros((2, 2)), dt=1e-4) | kw
    with pytest.raises(ValueError, match=match):
        ExponentialGreen(**args)


@pytest.mark.parametrize("field,value", [
    ("speed", 0.0), ("dx", -1e-3), ("preload", np.nan), ("gy", 2.0), ("mu", -0.1), ("duration", 0.0),
    ("model", "hertz"), ("rail_model", "string"), ("contact_offset", 0.2), ("rail_contact_offset", -0.04),
    ("tangential_stiffness_factor", 0.0), ("material", 1.0), ("geometry", None),
])
def test_case_bad_input(field, value):
    with pytest.raises(ValueError, match=f"Case.{field}"):
        Case(**{field: value})


@pytest.mark.parametrize("field,value", [("E", 0.0), ("nu", 0.5), ("nu", -0.1), ("rho", np.inf)])
def test_material_bad_input(field, value):
    with pytest.raises(ValueError, match=f"Material.{field}"):
        Material(**{field: value})


@pytest.mark.parametrize("field,value", [
    ("wheel_radius", 0.0), ("rail_crown_radius", -0.3), ("wheel_profile_radius", -1.0),
])
def test_contact_geometry_bad_input(field, value):
    with pytest.raises(ValueError, match=f"ContactGeometry.{field}"):
        ContactGeometry(**{field: value})
