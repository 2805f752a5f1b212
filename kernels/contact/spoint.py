r"""SPOINT: single-point wheel/rail contact, normal and tangential solved together (paper §3.3).

Per time step the unknowns are the contact forces on the wheel :math:`F = (F_1, F_2, F_3)`. With the
relative dynamic displacement :math:`x = x^W - x^R` of wheel and rail at the contact (directions 2, 3;
``x = g_0\,\Delta F + h`` with the instantaneous term :math:`g_0` of wheel + rail, the history :math:`h`,
and :math:`\Delta F` the force change from the static state), the equations are

.. math::
    F_t + \mu(s)\,F_3\,\frac{s_t}{s} = 0 \quad (t = 1, 2), \qquad
    F_3 - C_H \langle \delta_0 - x_3 \rangle^{3/2} = 0,

.. math::
    s_1 = V\gamma_1 + K\,\frac{F_1 - F_1'}{\Delta t}, \qquad
    s_2 = V\gamma_2 + \frac{x_2 - x_2'}{\Delta t} + K\,\frac{F_2 - F_2'}{\Delta t},

(paper eqs. 3.3-3.4; primes: previous step), where :math:`s` is the slip velocity of the wheel relative
to the rail, :math:`K = K_3/1.2` the tangential contact compliance from the normal stiffness
:math:`k_3 = 1/K_3` at the preload, :math:`\mu(s)` the global friction curve. The system is solved by
Newton-Raphson with the analytic Jacobian; the contact may open (:math:`\delta \le 0 \Rightarrow F = 0`).

Friction memory (``Case.friction_memory`` :math:`d_c > 0`, :class:`MemoryCurve`): the global curve
:math:`\mu_g(s)`, derived from CONTACT with the local law :math:`\mu_L(s)` without memory, is split into
its level :math:`\mu_L(s)` and its creep shape :math:`c(s) = \mu_g(s)/\mu_L(s)` (0 at zero slip, 1 in
full slip); the level relaxes as the law's memory does (:meth:`kernels.contact.friction_law.FrictionLaw.relax`),
the shape stays instantaneous:

.. math::
    \mu(s) = c(s)\, m, \qquad m = \theta\, m' + (1 - \theta)\, \mu_L(s), \qquad
    \theta = \frac{d_c}{d_c + \Delta t\, \max(s, s_0)},

with :math:`m'` the previous step's level (the steady :math:`\mu_L` at the rigid slip at the start) and
:math:`s` this step's slip speed (implicit, inside the Newton iteration). In full slip (:math:`c = 1`) this
is CONTACT's memory of every element slipping at :math:`s`; relaxing :math:`\mu_g` itself instead would
give :math:`\mu(0) = \theta m' > 0`, a Coulomb jump at zero slip where the step's equations have no root
once the contact sticks. The memory is applied once: the curve itself is derived without it
(:attr:`kernels.params.Case.curve_friction`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ContactSolveError

#: Newton tolerance on the force correction, relative to the preload
NEWTON_RTOL = 1e-12
NEWTON_MAX_ITER = 60
#: halvings of the Newton step in the backtracking line search
LINE_SEARCH_HALVINGS = 30
#: below this slip speed (m/s) mu(s)/s is replaced by its limit mu'(0)
S_EPS = 1e-14
#: line search: sufficient decrease of |r| per unit step length (Armijo)
SUFFICIENT_DECREASE = 1e-4
#: SPOINT full slip: mu(s) within this fraction of the friction curve's plateau
FULL_SLIP_FRACTION = 1.0 - 1e-3


@dataclass(frozen=True)
class SpointConstants:
    """Per-case constants of the SPOINT step.

    Parameters
    ----------
    V : float
        Rolling speed, m/s.
    dt : float
        Time step, s.
    gamma : (2,) array
        Creepages (gx, gy), -.
    K : float
        Tangential contact compliance, m/N.
    N0, delta0, C_H : float
        Preload (N), static approach (m), Hertz constant (N/m^1.5).
    F_static : (3,) array
        Static state: steady creep forces at the rigid slip and F3 = N0, N.
    g0 : (2, 2) array
        Instantaneous term of wheel + rail Green's functions, directions (2, 3), m/N.
    """

    V: float
    dt: float
    gamma: np.ndarray
    K: float
    N0: float
    delta0: float
    C_H: float
    F_static: np.ndarray
    g0: np.ndarray


@dataclass(frozen=True)
class MemoryCurve:
    r"""The global curve of one SPOINT step with friction memory (module docstring):
    :math:`\mu(s) = \mu_g(s)\,R(s)`, :math:`R = \theta m'/\mu_L(s) + 1 - \theta`, with the value and
    derivative a :class:`~kernels.contact.friction.FrictionCurve` has, so that :func:`spoint_step` takes it.

    Parameters
    ----------
    curve : FrictionCurve
        Global curve :math:`\mu_g(s)` derived without memory.
    law : FrictionLaw
        The local law :math:`\mu_L(s)` with its ``memory_distance`` :math:`d_c` (m) > 0 and
        ``memory_velocity`` :math:`s_0` (m/s).
    level : float
        The previous step's level :math:`m'`, -.
    dt : float
        Time step, s.
    """

    curve: object
    law: object
    level: float
    dt: float

    def _theta(self, s):
        d, s0 = self.law.memory_distance, self.law.memory_velocity
        se = np.maximum(s, s0)
        theta = d / (d + self.dt * se)
        # d theta / ds: 0 below s0, where the relaxation runs at its background rate
        dtheta = np.where(s > s0, -d * self.dt / (d + self.dt * se) ** 2, 0.0)
        return theta, dtheta

    def relaxed(self, s):
        """The level :math:`m` after the step at slip speed ``s`` (m/s): the next step's :math:`m'`."""
        return float(self.law.relax(self.level, s, self.dt))

    def value(self, s):
        s = np.asarray(s, float)
        theta, _ = self._theta(s)
        return self.curve.value(s) * (theta * self.level / self.law.mu(s) + 1.0 - theta)

    def derivative(self, s):
        r""":math:`\mu_g' R + \mu_g R'`, :math:`R' = \theta'(m'/\mu_L - 1) - \theta m' \mu_L'/\mu_L^2`."""
        s = np.asarray(s, float)
        theta, dtheta = self._theta(s)
        L, dL = self.law.mu(s), self.law.dmu_ds(s)
        R = theta * self.level / L + 1.0 - theta
        dR = dtheta * (self.level / L - 1.0) - theta * self.level * dL / L ** 2
        return self.curve.derivative(s) * R + self.curve.value(s) * dR


def spoint_constants(case, g0, friction) -> SpointConstants:
    """The per-case constants of the SPOINT step of ``case`` (a :class:`kernels.params.Case`) with the
    instantaneous term ``g0`` (2, 2) m/N of wheel + rail Green's functions and the friction curve."""
    hz = case.hertz
    gamma = np.array([case.gx, case.gy])
    Ft = steady_creep_force(friction, case.speed, gamma, case.preload)
    return SpointConstants(
        V=case.speed, dt=case.dt, gamma=gamma,
        K=1.0 / (hz.k3 * case.tangential_stiffness_factor),
        N0=case.preload, delta0=hz.delta, C_H=hz.C_H,
        F_static=np.array([Ft[0], Ft[1], case.preload]), g0=np.asarray(g0, float))


def steady_creep_force(curve, V: float, gamma, N: float) -> np.ndarray:
    """Steady tangential forces on the wheel, :math:`F_t = -\\mu(s) N s_t/s` at the rigid slip ``V gamma``."""
    s = V * np.asarray(gamma, float)
    smag = float(np.hypot(*s))
    if smag == 0.0:
        return np.zeros(2)
    return -float(curve.value(smag)) * N * s / smag


def _slip_ratio(curve, s: float) -> tuple[float, float]:
    """(mu(s)/s, d(mu(s)/s)/ds * s) with the s -> 0 limits."""
    if s < S_EPS:
        return float(curve.derivative(0.0)), 0.0
    mu = float(curve.value(s))
    dmu = float(curve.derivative(s))
    return mu / s, dmu - mu / s


def _residual(c: SpointConstants, curve, F, F_prev, x_prev, h):
    """Residual r(F) of the SPOINT equations (N), the Jacobian dr/dF, x (m) and s (m/s)."""
    a = c.K / c.dt
    g0 = c.g0
    dF = F[1:] - c.F_static[1:]
    x = h + g0 @ dF
    delta = c.delta0 - x[1]
    s_vec = np.array([c.V * c.gamma[0] + a * (F[0] - F_prev[0]),
                      c.V * c.gamma[1] + (x[0] - x_prev[0]) / c.dt + a * (F[1] - F_prev[1])])
    s = float(np.hypot(*s_vec))
    q, dq_s = _slip_ratio(curve, s)
    # ds/dF (2x3) is constant: the step is linear in F except through mu(s) and the Hertz law
    S = np.array([[a, 0.0, 0.0], [0.0, g0[0, 0] / c.dt + a, g0[0, 1] / c.dt]])
    r, J = point_residual(F, s_vec, s, q, dq_s, S, c.C_H, delta, g0)
    return r, J, x, s_vec


def point_residual(F, s_vec, s: float, q: float, dq_s: float, S, C_H: float, delta: float, g0):
    r"""Residual and Jacobian of a point contact's step equations (SPOINT, SPOINT-T), given its slip.

    .. math::
        r = \begin{pmatrix} F_1 + F_3\, q\, s_1 \\ F_2 + F_3\, q\, s_2 \\
        F_3 - C_H\, \langle\delta\rangle^{3/2} \end{pmatrix}, \qquad q = \mu(s)/s,

    (paper eqs. 3.3-3.5: the creep forces oppose the slip, Hertz normal law at the approach
    :math:`\delta = \delta_0 - x_3`), with :math:`\partial(q s_t)/\partial s_u = q\,\delta_{tu} +
    (s\mu' - \mu)/s\; s_t s_u / s^2`.

    Parameters
    ----------
    F : (3,) array
        Forces on the wheel, N.
    s_vec : (2,) array
        Slip velocity, m/s; ``s`` its magnitude.
    q, dq_s : float
        :math:`\mu(s)/s` in s/m and :math:`s\,\mathrm{d}q/\mathrm{d}s` (the s -> 0 limits below ``S_EPS``).
    S : (2, 3) array
        :math:`\partial s/\partial F` of the model's step (constant within a step), m/(N s).
    C_H : float
        Hertz constant, N/m^1.5; ``delta`` the approach, m.
    g0 : (2, 2) array
        Instantaneous term of the dynamics, directions (2, 3), m/N.

    Returns
    -------
    r : (3,) array, N
    J : (3, 3) array, dr/dF
    """
    f = q * s_vec
    dp = max(delta, 0.0)
    r = np.array([F[0] + F[2] * f[0], F[1] + F[2] * f[1], F[2] - C_H * dp * np.sqrt(dp)])
    dfds = q * np.eye(2)
    if s >= S_EPS:
        e = s_vec / s
        dfds = dfds + dq_s * np.outer(e, e)
    J = np.zeros((3, 3))
    J[:2] = F[2] * (dfds @ S)
    J[0, 0] += 1.0
    J[1, 1] += 1.0
    J[:2, 2] += f
    J[2, 1] = 1.5 * C_H * np.sqrt(dp) * g0[1, 0]
    J[2, 2] = 1.0 + 1.5 * C_H * np.sqrt(dp) * g0[1, 1]
    return r, J


def spoint_step(c: SpointConstants, curve, F_prev, x_prev, h) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Solve one SPOINT step: Newton-Raphson with a backtracking line search on |r|.

    The full Newton step is tried first; where it does not reduce the residual norm (a stick-slip
    transition, where mu(s)/s changes fast, or the contact opening) it is halved, up to
    ``LINE_SEARCH_HALVINGS`` times. Converged when the full Newton correction is below
    ``NEWTON_RTOL * N0``.

    Parameters
    ----------
    c : SpointConstants
    curve : FrictionCurve
        Global friction curve mu(s).
    F_prev : (3,) array
        Forces of the previous step (initial guess), N.
    x_prev : (2,) array
        Relative dynamic displacement of the previous step, m.
    h : (2,) array
        History part of the relative displacement at this step, m.

    Returns
    -------
    F (3,) N, x (2,) m, s (2,) m/s, Newton iterations.
    """
    return newton(lambda F: _residual(c, curve, F, F_prev, x_prev, h), F_prev, c.N0, "SPOINT")


def newton(residual, F_start, N0: float, name: str):
    """Newton-Raphson on (F1, F2, F3) with the backtracking line search of :func:`spoint_step`, for any
    point model whose ``residual(F)`` returns (r N, dr/dF, x m, s m/s): SPOINT, SPOINT-T.

    Returns F (3,) N, x (2,) m, s (2,) m/s and the Newton iterations; raises ``ContactSolveError`` (naming
    the model ``name``) on a singular Jacobian or no convergence in ``NEWTON_MAX_ITER`` iterations.
    """
    F = np.array(F_start, dtype=float)
    scale = max(N0, 1.0)
    r, J, x, s_vec = residual(F)
    for it in range(1, NEWTON_MAX_ITER + 1):
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError as exc:
            raise ContactSolveError(f"{name} Jacobian singular: {exc}") from exc
        if np.max(np.abs(step)) <= NEWTON_RTOL * scale:
            return F, x, s_vec, it
        norm0 = float(np.sqrt(r @ r))
        lam = 1.0
        for _ in range(LINE_SEARCH_HALVINGS + 1):
            Fn = F + lam * step
            Fn[2] = max(Fn[2], 0.0)  # the normal force cannot pull
            trial = residual(Fn)
            if float(np.sqrt(trial[0] @ trial[0])) < (1.0 - SUFFICIENT_DECREASE * lam) * norm0:
                break
            lam *= 0.5
        F = Fn
        r, J, x, s_vec = trial
    raise ContactSolveError(f"{name} Newton iteration did not converge in {NEWTON_MAX_ITER} iterations "
                            f"(last correction {np.max(np.abs(step)):.3g} N)")
