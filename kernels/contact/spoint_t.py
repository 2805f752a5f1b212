r"""SPOINT-T: single-point contact whose tangential dynamics are calibrated from transient CONTACT.

SPOINT (:mod:`kernels.contact.spoint`, paper §3.3) lets the creep force lag the slip through one constant
tangential compliance, the seed's :math:`K = K_3/1.2`. Measured against CONTACT alone
(:mod:`kernels.contact.response`, ``docs/contact_response.csv``), that compliance is too small and does not
depend on the slip state, while CONTACT's is larger (1.26 K at zero creepage) and grows as the stick
zone shrinks (6.1 K at a utilisation of 0.996); and a normal-load change reaches the lateral force partly at
once in CONTACT (through the slip zone, whose traction is :math:`\mu p`), only through the lag in SPOINT.
SPOINT-T keeps SPOINT's unknowns and equations (Newton on :math:`F_1, F_2, F_3`, instantaneous Green's
function term included, contact may open) and changes the elastic slip term:

.. math::
    F_t + \mu(s)\,F_3\,\frac{s_t}{s} = 0, \qquad
    s_t = V\gamma_t + \dot x_t + \frac{K(\xi')}{\Delta t}\Big[F_t - F_t' - \beta(\xi')\,f_t'\,(F_3 - F_3')\Big],
    \qquad f_t' = \frac{F_t'}{F_3'}, \quad \xi' = \frac{|f'|}{\mu_{max}},

(:math:`\dot x_1 = 0`; primes: previous step), so linearised about steady rolling at slip speed :math:`s_0`
the creep force is a first-order lag of time constant :math:`\tau = K N \mu'(s_0)` and the lateral answer
to the normal load :math:`\Delta F_2 = f_0\,\Delta F_3\,(1 + i\omega\tau\beta)/(1 + i\omega\tau)`: a fraction
:math:`\beta` at once, the rest lagged. The compliance :math:`K(\xi)` and the instantaneous fraction
:math:`\beta(\xi)` are tables over the traction utilisation :math:`\xi`, taken from the previous step (so
the step stays SPOINT's, with per-step constants; a batch kernel needs only the two table look-ups).

Calibration (:func:`calibrate`), per (mu, contact, speed, dx) as the friction curve: at creepages
:math:`\gamma_j` below saturation, CONTACT's small-signal step responses to a creepage step and to an
approach step (:func:`kernels.contact.response.step_response`), turned into frequency responses, and
:math:`K_j`, then :math:`\beta_j`, fitted by least squares to the discrete first-order model over
50 Hz - 5 kHz (errors weighted 1.5 dB ~ 15 deg). Cached on disk (:func:`kernels.cache.npz_cached`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import _validate as v
from ..errors import ContactSolveError
from .friction import hermite_eval
from .spoint import LINE_SEARCH_HALVINGS, NEWTON_MAX_ITER, NEWTON_RTOL, S_EPS, steady_creep_force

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


@dataclass(frozen=True, eq=False)
class SpointTCalibration:
    r"""Tables of SPOINT-T's tangential dynamics against the traction utilisation :math:`\xi = |F_t|/(\mu_{max}F_3)`.

    Linear interpolation in :math:`\xi` between the nodes, constant beyond them.

    Parameters
    ----------
    xi : (n,) array
        Utilisation nodes, strictly increasing in [0, 1), -.
    K : (n,) array
        Tangential compliance at the nodes, m/N, > 0.
    beta : (n,) array
        Instantaneous fraction of the lateral answer to a normal-load change, in [0, 1].
    key : tuple
        (mu, A, B, preload, G, nu, speed, dx) the tables were derived for (:attr:`Case.friction_key`).
    fit_error_db, fit_error_deg : (n,) array
        Largest error of the first-order fit against CONTACT's creepage answer in the fit band, dB, deg.
    """

    xi: np.ndarray
    K: np.ndarray
    beta: np.ndarray
    key: tuple
    fit_error_db: np.ndarray
    fit_error_deg: np.ndarray

    def __post_init__(self):
        xi = v.array("SpointTCalibration.xi", self.xi, shape=(None,), lo=0.0, hi=1.0)
        n = len(xi)
        if n < 1 or np.any(np.diff(xi) <= 0) or xi[-1] >= 1.0:
            raise ValueError(f"SpointTCalibration.xi = {xi.tolist()} is not allowed: must be non-empty, strictly "
                             "increasing, in [0, 1)")
        K = v.array("SpointTCalibration.K", self.K, shape=(n,), lo=0.0)
        if np.any(K <= 0):
            raise ValueError(f"SpointTCalibration.K = {K.tolist()} is not allowed: must be > 0")
        beta = v.array("SpointTCalibration.beta", self.beta, shape=(n,), lo=0.0, hi=1.0)
        eb = v.array("SpointTCalibration.fit_error_db", self.fit_error_db, shape=(n,))
        ed = v.array("SpointTCalibration.fit_error_deg", self.fit_error_deg, shape=(n,))
        key = tuple(float(x) for x in self.key)
        if len(key) != 8:
            raise ValueError(f"SpointTCalibration.key = {self.key!r} is not allowed: must be the 8 numbers of "
                             "Case.friction_key")
        for name, arr in (("xi", xi), ("K", K), ("beta", beta), ("fit_error_db", eb), ("fit_error_deg", ed)):
            arr = np.array(arr, float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "key", key)

    def tables(self, xi: float) -> tuple[float, float]:
        """(K in m/N, beta) at utilisation ``xi``: linear between nodes, constant beyond."""
        return float(np.interp(xi, self.xi, self.K)), float(np.interp(xi, self.xi, self.beta))

    def to_dict(self) -> dict:
        """Plain-Python form (lists, floats) for storing with results."""
        return {"xi": self.xi.tolist(), "K": self.K.tolist(), "beta": self.beta.tolist(), "key": list(self.key),
                "fit_error_db": self.fit_error_db.tolist(), "fit_error_deg": self.fit_error_deg.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "SpointTCalibration":
        """Inverse of :meth:`to_dict` (validated again)."""
        for k in ("xi", "K", "beta", "key", "fit_error_db", "fit_error_deg"):
            if k not in d:
                raise ValueError(f"SpointTCalibration.{k} is missing from the dictionary")
        return cls(np.asarray(d["xi"], float), np.asarray(d["K"], float), np.asarray(d["beta"], float),
                   tuple(d["key"]), np.asarray(d["fit_error_db"], float), np.asarray(d["fit_error_deg"], float))

    def __eq__(self, other):
        if not isinstance(other, SpointTCalibration):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k))
                   for k in ("xi", "K", "beta", "fit_error_db", "fit_error_deg")) and self.key == other.key

    __hash__ = None


# -- calibration from CONTACT --------------------------------------------------------------------------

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


def check_calibration(case, calibration: SpointTCalibration):
    """Refuse a calibration derived for another contact, friction, speed or dx than the case's."""
    if not np.allclose(calibration.key, case.friction_key, rtol=1e-9, atol=0.0):
        raise ValueError(f"SpointTCalibration.key = {calibration.key} does not match the case's friction_key "
                         f"{case.friction_key}: calibrate for the case (calibration_for(case))")


# -- the step -----------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SpointTConstants:
    """Per-case constants of the SPOINT-T step (SPOINT's, plus the tables and the friction Hermite table).

    Parameters
    ----------
    V, dt : float
        Speed (m/s), time step (s).
    gamma : (2,) array
        Creepages (gx, gy), -.
    N0, delta0, C_H : float
        Preload (N), static approach (m), Hertz constant (N/m^1.5).
    F_static : (3,) array
        Steady forces at the rigid slip and the preload, N.
    g0 : (2, 2) array
        Instantaneous term of wheel + rail Green's functions, directions (2, 3), m/N.
    xi, K, beta : arrays
        The calibration tables (:class:`SpointTCalibration`).
    s_nodes, mu_nodes, d_nodes : arrays
        The friction curve's PCHIP Hermite table (:meth:`FrictionCurve.pchip_table`).
    """

    V: float
    dt: float
    gamma: np.ndarray
    N0: float
    delta0: float
    C_H: float
    F_static: np.ndarray
    g0: np.ndarray
    xi: np.ndarray
    K: np.ndarray
    beta: np.ndarray
    s_nodes: np.ndarray
    mu_nodes: np.ndarray
    d_nodes: np.ndarray

    @property
    def mu_max(self) -> float:
        return float(self.mu_nodes[-1])


def constants(case, calibration: SpointTCalibration, g0, friction=None) -> SpointTConstants:
    """SPOINT-T's constants for ``case`` with instantaneous Green's function term ``g0`` (2, 2) m/N."""
    from .global_friction import check_friction, friction_curve_for
    from .hertz import hertz

    friction = friction_curve_for(case) if friction is None else friction
    check_friction(case, friction)
    check_calibration(case, calibration)
    g, m = case.geometry, case.material
    hz = hertz(g.A, g.B, case.preload, m.G, m.nu)
    gamma = np.array([case.gx, case.gy])
    Ft = steady_creep_force(friction, case.speed, gamma, case.preload)
    s_n, mu_n, d_n = friction.pchip_table()
    return SpointTConstants(V=case.speed, dt=case.dt, gamma=gamma, N0=case.preload, delta0=hz.delta, C_H=hz.C_H,
                            F_static=np.array([Ft[0], Ft[1], case.preload]),
                            g0=v.array("g0", g0, shape=(2, 2)), xi=calibration.xi, K=calibration.K,
                            beta=calibration.beta, s_nodes=s_n, mu_nodes=mu_n, d_nodes=d_n)


def step_coefficients(c: SpointTConstants, F_prev) -> tuple[float, float, float, float]:
    r"""(K/dt in m/(N s), beta, f1', f2') of this step, from the previous forces ``F_prev``."""
    F3 = F_prev[2]
    if F3 > 0.0:
        f1, f2 = F_prev[0] / F3, F_prev[1] / F3
    else:  # an open contact has released its tractions
        f1 = f2 = 0.0
    xi = min(math.hypot(f1, f2) / c.mu_max, 1.0)
    return float(np.interp(xi, c.xi, c.K)) / c.dt, float(np.interp(xi, c.xi, c.beta)), f1, f2


def _residual(c: SpointTConstants, F, F_prev, x_prev, h, coef):
    """Residual (N), Jacobian, x (m) and s (m/s) of the SPOINT-T equations at F."""
    a, beta, f1, f2 = coef
    g0 = c.g0
    dF = F[1:] - c.F_static[1:]
    x = h + g0 @ dF
    delta = c.delta0 - x[1]
    d3 = F[2] - F_prev[2]
    s_vec = np.array([c.V * c.gamma[0] + a * (F[0] - F_prev[0] - beta * f1 * d3),
                      c.V * c.gamma[1] + (x[0] - x_prev[0]) / c.dt + a * (F[1] - F_prev[1] - beta * f2 * d3)])
    s = math.hypot(s_vec[0], s_vec[1])
    mu, dmu = hermite_eval(c.s_nodes, c.mu_nodes, c.d_nodes, s)
    mu, dmu = float(mu), float(dmu)
    if s < S_EPS:
        q, dq = float(hermite_eval(c.s_nodes, c.mu_nodes, c.d_nodes, 0.0)[1]), 0.0
    else:
        q, dq = mu / s, dmu - mu / s
    f = q * s_vec
    dp = max(delta, 0.0)
    r = np.array([F[0] + F[2] * f[0], F[1] + F[2] * f[1], F[2] - c.C_H * dp * math.sqrt(dp)])
    # ds/dF is constant within a step
    S = np.array([[a, 0.0, -a * beta * f1],
                  [0.0, g0[0, 0] / c.dt + a, g0[0, 1] / c.dt - a * beta * f2]])
    dfds = q * np.eye(2)
    if s >= S_EPS:
        e = s_vec / s
        dfds = dfds + dq * np.outer(e, e)
    J = np.zeros((3, 3))
    J[:2] = F[2] * (dfds @ S)
    J[0, 0] += 1.0
    J[1, 1] += 1.0
    J[:2, 2] += f
    sq = 1.5 * c.C_H * math.sqrt(dp)
    J[2, 1] = sq * g0[1, 0]
    J[2, 2] = 1.0 + sq * g0[1, 1]
    return r, J, x, s_vec


def step(c: SpointTConstants, F_prev, x_prev, h):
    """One SPOINT-T step: Newton with SPOINT's backtracking line search (:func:`kernels.contact.spoint.spoint_step`).

    Parameters
    ----------
    c : SpointTConstants
    F_prev : (3,) array
        Previous forces (the initial guess and the tables' state), N.
    x_prev : (2,) array
        Previous relative dynamic displacement, m.
    h : (2,) array
        History part of this step's relative displacement, m.

    Returns
    -------
    F (3,) N, x (2,) m, s (2,) m/s slip velocity of the wheel relative to the rail, Newton iterations.
    """
    coef = step_coefficients(c, F_prev)
    F = np.array(F_prev, dtype=float)
    scale = max(c.N0, 1.0)
    r, J, x, s_vec = _residual(c, F, F_prev, x_prev, h, coef)
    for it in range(1, NEWTON_MAX_ITER + 1):
        try:
            dF = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError as exc:
            raise ContactSolveError(f"SPOINT-T Jacobian singular: {exc}") from exc
        if np.max(np.abs(dF)) <= NEWTON_RTOL * scale:
            return F, x, s_vec, it
        norm0 = float(np.sqrt(r @ r))
        lam = 1.0
        for _ in range(LINE_SEARCH_HALVINGS + 1):
            Fn = F + lam * dF
            Fn[2] = max(Fn[2], 0.0)
            trial = _residual(c, Fn, F_prev, x_prev, h, coef)
            if float(np.sqrt(trial[0] @ trial[0])) < (1.0 - 1e-4 * lam) * norm0:
                break
            lam *= 0.5
        F = Fn
        r, J, x, s_vec = trial
    raise ContactSolveError(f"SPOINT-T Newton iteration did not converge in {NEWTON_MAX_ITER} iterations "
                            f"(last correction {np.max(np.abs(dF)):.3g} N)")


def simulate_spoint_t(case, dynamics=None, *, calibration: SpointTCalibration | None = None, friction=None,
                      implicit: bool = True):
    """SPOINT-T in the squeal loop for one case (as SPOINT's numpy reference); a ``TimeHistory``.

    ``implicit=False`` drops the instantaneous Green's function term g(0) from the step, so the dynamics
    lag one step as in the paper's coupling of CONTACT and FASTSIM (eqs. 3.1-3.2,
    :mod:`kernels.squeal.multipoint`): for comparing the two time integrations with the same contact.
    ``extra["K"]`` holds the compliance used at each step (m/N).
    """
    from ..dynamics.case import case_dynamics
    from ..dynamics.greens import RecursiveConvolution
    from ..squeal.simulate import TimeHistory
    from .global_friction import friction_curve_for

    dyn = case_dynamics(case) if dynamics is None else dynamics
    dyn.check_case(case)
    friction = friction_curve_for(case) if friction is None else friction
    calibration = calibration_for(case) if calibration is None else calibration
    c = constants(case, calibration, dyn.total.g0 if implicit else np.zeros((2, 2)), friction)
    n = case.n_steps
    conv_w, conv_r = RecursiveConvolution(dyn.wheel), RecursiveConvolution(dyn.rail)
    F = np.empty((n, 3))
    S = np.empty((n, 2))
    Ks = np.empty(n)
    chi_w = np.empty((n, 2))
    chi_r = np.empty((n, 2))
    F_prev, x_prev = c.F_static.copy(), np.zeros(2)
    for k in range(n):
        hist = conv_w.history() + conv_r.history()
        Ks[k] = step_coefficients(c, F_prev)[0] * c.dt
        try:
            Fk, xk, sk, _ = step(c, F_prev, x_prev, hist)
        except ContactSolveError as exc:
            raise ContactSolveError(f"step {k} (t = {k * case.dt:.6g} s): {exc}") from exc
        dF = Fk[1:] - c.F_static[1:]
        if k == 0:
            dF = dF + np.array([case.seed_force, 0.0])
        chi_w[k] = conv_w.step(dF)
        chi_r[k] = conv_r.step(dF)
        F[k], S[k] = Fk, sk
        F_prev, x_prev = Fk, xk
    util = np.hypot(F[:, 0], F[:, 1]) / np.maximum(F[:, 2], 1e-300)
    full_slip = (util >= (1.0 - SATURATION) * c.mu_max) & (F[:, 2] > 0.0)
    return TimeHistory(case, "spoint-t", np.arange(n) * case.dt, F[:, 0], F[:, 1], F[:, 2], S[:, 0], S[:, 1],
                       chi_w, chi_r, full_slip, F[:, 2] <= 0.0, friction, {"K": Ks})


__all__ = ["SpointTCalibration", "SpointTConstants", "calibrate", "calibration_for", "check_calibration",
           "constants", "first_order_response", "saturation_slip", "simulate_spoint_t", "step",
           "step_coefficients"]
