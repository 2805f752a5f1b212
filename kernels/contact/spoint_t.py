r"""SPOINT-T: single-point contact whose tangential dynamics are calibrated from transient CONTACT.

SPOINT (:mod:`kernels.contact.spoint`, paper §3.3) lets the creep force lag the slip through one constant
tangential compliance, the seed's :math:`K = K_3/1.2`. Measured against CONTACT alone
(:mod:`kernels.contact.response`, ``references/contact_response.csv``), that compliance is too small and does not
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

The tables are derived from CONTACT per (mu, contact, speed, dx), as the friction curve is
(:mod:`kernels.contact.spoint_t_calibration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from .friction import hermite_eval
from .spoint import S_EPS, newton, point_residual, steady_creep_force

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


def constants(case, calibration: SpointTCalibration, g0, friction=None, *, checked: bool = False) -> SpointTConstants:
    """SPOINT-T's constants for ``case`` with instantaneous Green's function term ``g0`` (2, 2) m/N.

    ``checked``: the caller has already run :func:`kernels.contact.global_friction.check_friction` and
    :func:`check_calibration` with this friction curve and calibration for a case of the same
    :attr:`kernels.params.Case.friction_key` (they are functions of it): a batch checks once per key."""
    from .global_friction import check_friction, friction_curve_for
    from .hertz import hertz

    friction = friction_curve_for(case) if friction is None else friction
    if not checked:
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
    # ds/dF is constant within a step
    S = np.array([[a, 0.0, -a * beta * f1],
                  [0.0, g0[0, 0] / c.dt + a, g0[0, 1] / c.dt - a * beta * f2]])
    r, J = point_residual(F, s_vec, s, q, dq, S, c.C_H, delta, g0)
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
    return newton(lambda F: _residual(c, F, F_prev, x_prev, h, coef), F_prev, c.N0, "SPOINT-T")


__all__ = ["SpointTCalibration", "SpointTConstants", "check_calibration", "constants", "step",
           "step_coefficients"]
