"""Exponential fit: exact recovery of a finite mode sum, response error, failure mode, bad input."""

import numpy as np
import pytest

from kernels.dynamics.expfit import fit_errors, fit_exponentials
from kernels.dynamics.greens import direct_convolution
from kernels.dynamics.wheel_modal import ModalWheel

DT = 3.6e-5


def _modes():
    return ModalWheel([250.0, 900.0, 2400.0], [0.05, 0.02, 0.1],
                      [[0.0, 0.3, 0.1], [0.0, -0.1, 0.4], [0.0, 0.2, 0.2]])


def test_recovers_exact_poles_of_a_mode_sum():
    wheel = _modes()
    exact = wheel.exponential(DT)
    g = exact.sample(1500)
    fit = fit_exponentials(g, DT, tol=1e-8, max_terms=10)
    assert fit.n_terms == 3
    assert np.allclose(np.sort_complex(fit.z), np.sort_complex(exact.z), rtol=0, atol=1e-9)
    assert fit.fit_error.max() < 1e-8
    assert np.allclose(fit.g0, g[0], rtol=1e-12, atol=0)  # g[0] kept exactly through D


def test_response_to_random_force_within_tolerance():
    # not a finite mode sum: power-law decay (like a wave's spreading) plus a slow exponential
    m = np.arange(1200)
    base = (1 + m / 20.0) ** -2.0 * np.cos(0.05 * m) + 0.3 * np.exp(-m / 120.0)  # negligible at m = n
    g = np.zeros((len(m), 2, 2))
    g[:, 0, 0], g[:, 1, 1] = base, 0.5 * base * np.exp(-m / 400.0)
    g[:, 0, 1] = g[:, 1, 0] = 0.1 * base
    tol = 1e-3
    fit = fit_exponentials(g, DT, tol=tol)
    F = np.random.default_rng(3).standard_normal((6000, 2))
    ref = direct_convolution(g, F)
    err = np.linalg.norm(fit.convolve(F) - ref, axis=0) / np.linalg.norm(ref, axis=0)
    assert err.max() <= tol      # white-noise response error ~ the stated e_i (measured 6.6e-4, 1.5e-4)
    assert np.allclose(fit_errors(g, fit), fit.fit_error, rtol=1e-6, atol=1e-12)
    assert np.all(np.abs(fit.z) < 1)


def test_unreachable_tolerance_raises():
    g = np.random.default_rng(0).standard_normal((200, 2, 2))
    with pytest.raises(ValueError, match="tol = 0.001 not reached with max_terms = 3"):
        fit_exponentials(g, DT, tol=1e-3, max_terms=3)


@pytest.mark.parametrize("kw,match", [
    (dict(tol=0.0), "tol"), (dict(tol=1.5), "tol"), (dict(dt=-1.0), "dt"), (dict(max_terms=0), "max_terms"),
    (dict(g=np.zeros((100, 3, 3))), "g has shape"), (dict(g=np.zeros((4, 2, 2))), "g has n"),
    (dict(g=np.full((50, 2, 2), np.nan)), "g contains"), (dict(iterations=0), "iterations"),
])
def test_bad_input(kw, match):
    args = dict(g=_modes().green(DT, 100), dt=DT) | kw
    with pytest.raises(ValueError, match=match):
        fit_exponentials(**args)
