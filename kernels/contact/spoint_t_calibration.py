r"""SPOINT-T's calibration from transient CONTACT (the tables of :class:`kernels.contact.spoint_t.SpointTCalibration`).

Per (mu, contact, speed, dx), as the friction curve: at creepages :math:`\gamma_j` below saturation,
CONTACT's small-signal step responses to a creepage step and to an approach step
(:func:`kernels.contact.response.step_response`), turned into frequency responses, and the compliance
:math:`K_j`, then the instantaneous load fraction :math:`\beta_j`, fitted by least squares to SPOINT-T's
discrete first-order model (:func:`first_order_response`) over 50 Hz - 5 kHz (errors weighted 1.5 dB ~
15 deg). Cached in memory and on disk (:func:`kernels.cache.npz_cached`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .. import _validate as v
from .spoint_t import SpointTCalibration

#: calibration creepages, fractions of the creepage at which the friction curve saturates
NODE_FRACTIONS = (0.0, 0.1, 0.25, 0.4, 0.55, 0.7, 0.8, 0.9)
#: fit band, Hz, and number of log-spaced frequencies in it
FIT_BAND = (50.0, 5000.0)
FIT_POINTS = 25
#: small-signal steps: creepage (-) and approach (fraction of the static approach)
STEP_GAMMA = 1e-4
STEP_DELTA = 3e-3
#: step-response length, contact lengths 2a
STEP_LENGTHS = 8
#: saturation: mu(s) within this fraction of the plateau
SATURATION = 1e-3


# --------------------------------------------------------------------------

def first_order_response(a, z, beta=None):
    r"""Discrete first-order lag of SPOINT-T linearised (backward difference, :math:`z = e^{i\omega\Delta t}`).

    Creepage channel :math:`1/(1 + a(1 - z^{-1}))`, :math:`a = \tau/\Delta t`; with ``beta`` the normal
    channel :math:`(1 + a\beta(1 - z^{-1}))/(1 + a(1 - z^{-1}))`. Both normalised to 1 at zero frequency.
    """
    d = 1.0 - 1.0 / np.asarray(z)
    num = 1.0 if beta is None else 1.0 + a * beta * d
    return num / (1.0 + a * d)


def _weighted_log_error(model, target):
    e = np.log(model / target)
    return np.concatenate([e.real * (20.0 / math.log(10.0)) / 1.5, np.degrees(e.imag) / 15.0])


def _calibration_points(mu, A, B, N, G, nu, V, dx):
    """CONTACT step responses at the calibration creepages and the fitted (xi, K, beta, errors)."""
    from scipy.optimize import least_squares

    from ..params import Case, ContactGeometry, Material
    from .global_friction import friction_curve_from_contact
    from .response import frequency_response_from_step, make_stepper

    E = 2.0 * G * (1.0 + nu)
    case = Case(speed=V, dx=dx, preload=N, mu=mu, gy=0.0, duration=1.0, material=Material(E=E, nu=nu),
                geometry=ContactGeometry(wheel_radius=0.5 / A, rail_crown_radius=0.5 / B))
    curve = friction_curve_from_contact(mu, A, B, N, G, nu, V, dx=dx)
    s_sat = saturation_slip(curve)
    dt = dx / V
    f = np.geomspace(*FIT_BAND, FIT_POINTS)
    z = np.exp(2j * np.pi * f * dt)
    from .hertz import hertz
    hz = hertz(A, B, N, G, nu)
    n_steps = STEP_LENGTHS * int(math.ceil(2.0 * hz.a / dx))
    out = {k: [] for k in ("xi", "K", "beta", "fit_error_db", "fit_error_deg")}
    for frac in NODE_FRACTIONS:
        gamma0 = -frac * s_sat / V
        s0 = frac * s_sat
        slope = N * float(curve.derivative(s0))  # N per m/s
        # creepage step: F2 answer; approach step: F2 and F3 answers
        S22 = _central_step(case, gamma0, n_steps, creep=STEP_GAMMA)
        H22 = frequency_response_from_step(S22, f, dt)
        gain = slope * V
        fit = least_squares(lambda p: _weighted_log_error(-gain * first_order_response(p[0], z), H22),
                            [10.0], bounds=(0.0, np.inf))
        a = float(fit.x[0])
        err = fit.fun
        beta = np.nan
        if gamma0 != 0.0:  # at zero creepage a load change moves no lateral force: beta is undefined
            st = make_stepper(case, "contact", gamma0)
            dd = STEP_DELTA * st.delta0
            S23, S33 = _central_step(case, gamma0, n_steps, approach=dd)
            R = frequency_response_from_step(S23, f, dt) / frequency_response_from_step(S33, f, dt)
            R = R / (S23[-1] / S33[-1])  # normalised by the settled (static) ratio
            beta = float(least_squares(lambda p: _weighted_log_error(first_order_response(a, z, p[0]), R), [0.5],
                                       bounds=(0.0, 1.0)).x[0])
        out["xi"].append(float(curve.value(s0)) / curve.mu_max)
        out["K"].append(a * dt / slope)
        out["beta"].append(beta)
        out["fit_error_db"].append(float(np.max(np.abs(err[:FIT_POINTS])) * 1.5))
        out["fit_error_deg"].append(float(np.max(np.abs(err[FIT_POINTS:])) * 15.0))
    beta = np.array(out["beta"])
    beta[np.isnan(beta)] = beta[~np.isnan(beta)][0]  # the node at zero creepage takes its neighbour's
    out["beta"] = beta
    return {k: np.array(x) for k, x in out.items()}


def _central_step(case, gamma0, n_steps, creep=0.0, approach=0.0):
    """CONTACT's central-difference step answers: creepage step -> S22 (N); approach step -> (S23, S33) (N/m)."""
    from .response import make_stepper

    res = []
    for sign in (1.0, -1.0):
        st = make_stepper(case, "contact", gamma0)
        F = np.array([st.step(sign * creep, st.delta0 + sign * approach)[0] for _ in range(n_steps)])
        res.append(F)
    d = (res[0] - res[1]) / 2.0
    if creep:
        return d[:, 1] / creep
    return d[:, 1] / approach, d[:, 2] / approach


def saturation_slip(curve) -> float:
    """Smallest slip speed (m/s) at which the friction curve is within ``SATURATION`` of its plateau."""
    s = np.linspace(0.0, float(curve.s[-1]), 20001)
    return float(s[np.argmax(np.asarray(curve.value(s)) >= (1.0 - SATURATION) * curve.mu_max)])


def calibrate(mu, A, B, N, G, nu, V, dx) -> SpointTCalibration:
    """SPOINT-T's tables for one (mu, contact, speed, dx), from CONTACT (module docstring); cached."""
    args = (v.positive("mu", mu), v.positive("A", A), v.positive("B", B), v.positive("N", N),
            v.positive("G", G), v.real("nu", nu, lo=0.0, hi=0.5, hi_open=True), v.positive("V", V),
            v.positive("dx", dx))
    return _cached(*args)


@lru_cache(maxsize=64)
def _cached(*key):
    from ..cache import npz_cached

    settings = (NODE_FRACTIONS, FIT_BAND, FIT_POINTS, STEP_GAMMA, STEP_DELTA, STEP_LENGTHS, SATURATION)
    d = npz_cached("spoint_t_calibration", (key, settings), lambda: _calibration_points(*key), _calibration_points)
    return SpointTCalibration(d["xi"], d["K"], d["beta"], key, d["fit_error_db"], d["fit_error_deg"])


def calibration_for(case) -> SpointTCalibration:
    """The calibration of ``case``'s contact (:attr:`kernels.params.Case.friction_key`), cached."""
    return calibrate(*case.friction_key)


__all__ = ["calibrate", "calibration_for", "first_order_response", "saturation_slip"]
