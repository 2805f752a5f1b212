r"""The contact steps of the squeal loop linearised about their static (steady rolling) state.

Each function returns a :class:`~kernels.stability.loop.StepJacobian`: the derivatives of the step's forces
:math:`F` and its new memory :math:`m'` with respect to its memory :math:`m` and the history :math:`h` of the
relative displacement (directions 2, 3), at :math:`m = m^s`, :math:`h = 0` (where the time loop starts).

* **Implicit point models** (SPOINT, SPOINT-T; :mod:`kernels.contact.spoint`, :mod:`kernels.contact.spoint_t`):
  memory :math:`m = (F', x')`; the step solves :math:`r(F; p) = 0`, :math:`p = (F', x', h)`. By the implicit
  function theorem

  .. math::
      \frac{\partial F}{\partial p} = -\Big(\frac{\partial r}{\partial F}\Big)^{-1}\frac{\partial r}{\partial p},
      \qquad x = h + g_0\,(F_{2,3} - F^s_{2,3}),

  with the model's own analytic :math:`\partial r/\partial F` (its Newton Jacobian) and
  :math:`\partial r/\partial p` by central differences of the (explicit, smooth) residual, steps
  :data:`STEP_REL` :math:`N_0` in force and :data:`STEP_REL` :math:`N_0/k_3` in displacement: truncation
  :math:`O(\epsilon^2)`, below 1e-9 relative for these steps (round-off ~1e-10). No Newton tolerance enters.
  Note that the steady state of the regularised friction curve is smooth, so the linearisation is the
  one the time loop sees for small amplitudes; SPOINT-T's tables :math:`K(\xi'), \beta(\xi')` multiply
  :math:`F - F'` and :math:`F_3 - F_3'`, zero at steady state, so their kinks do not enter.
* **FASTSIM** (transient, ``"fastsim"``; steady, ``"fastsim-steady"``; :mod:`kernels.squeal.steppers`): the
  contact step is explicit in the displacement it is given, :math:`F = f(u', \delta_0 - x_3,
  \gamma_2 + (x_2 - x_2')/\Delta x)`, with memory the displacement field :math:`u'` of the elements inside
  the contact (outside it is zero in every step: its traction bound is zero) and :math:`x'`. Its
  derivatives by central differences, steps :data:`STEP_REL` times the field's largest entry and
  :data:`STEP_REL` :math:`N_0/k_3`. Lagged coupling (the paper's): :math:`x = h`. Implicit coupling
  (``"fastsim-implicit"``, :mod:`kernels.squeal.implicit`): :math:`x = h + g_0(F_{2,3} - F^s_{2,3})`, so

  .. math::
      \delta F = \big(I - f_x\,g_0 E\big)^{-1}\big(f_m\,\delta m + f_x\,\delta h\big),

  :math:`E` picking :math:`F_2, F_3` (the Newton solve converged, its tolerance does not enter).
"""

from __future__ import annotations

import numpy as np

from .loop import StepJacobian

#: central-difference step relative to the preload (forces) or the preload's contact deflection N0 / k3
STEP_REL = 1e-6
#: largest residual of the point step at the static state, relative to N0, accepted as steady
STEADY_RTOL = 1e-9


def _central(fun, p0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` (vector -> vector) at ``p0`` with per-entry ``steps``."""
    cols = []
    for i, e in enumerate(steps):
        dp = np.zeros_like(p0)
        dp[i] = e
        cols.append((fun(p0 + dp) - fun(p0 - dp)) / (2.0 * e))
    return np.column_stack(cols)


def point_step_jacobian(residual, F_static, g0, N0: float, k3: float) -> StepJacobian:
    """Implicit point model (module docstring). ``residual(F, F_prev, x_prev, h)`` returns the model's
    (r N, dr/dF, x m, s m/s), as :func:`kernels.contact.spoint._residual`."""
    Fs = np.asarray(F_static, float)
    g0 = np.asarray(g0, float)
    p0 = np.concatenate([Fs, np.zeros(4)])  # F' (3), x' (2), h (2)
    r0, JF, _, _ = residual(Fs, Fs, np.zeros(2), np.zeros(2))
    if np.max(np.abs(r0)) > STEADY_RTOL * N0:
        raise ValueError(f"linear_stability: the static state is not a steady state of the step (residual "
                         f"{np.max(np.abs(r0)):.3g} N > {STEADY_RTOL:g} N0)")
    eF, ex = STEP_REL * N0, STEP_REL * N0 / k3
    Rp = _central(lambda p: residual(Fs, p[:3], p[3:5], p[5:7])[0], p0, np.array([eF] * 3 + [ex] * 4))
    dFdp = -np.linalg.solve(JF, Rp)  # (3, 7)
    F_m, F_h = dFdp[:, :5], dFdp[:, 5:]
    M_m = np.vstack([F_m, g0 @ F_m[1:]])
    M_h = np.vstack([F_h, np.eye(2) + g0 @ F_h[1:]])
    return StepJacobian(F_m, F_h, M_m, M_h, ("F1'", "F2'", "F3'", "x2'", "x3'"), STEP_REL ** 2)


def spoint_jacobian(stepper, case) -> StepJacobian:
    """SPOINT (:class:`kernels.squeal.steppers.SpointStepper`)."""
    from ..contact import spoint as sp

    c = stepper.c
    return point_step_jacobian(lambda F, Fp, xp, h: sp._residual(c, stepper.friction, F, Fp, xp, h),
                               c.F_static, c.g0, c.N0, case.hertz.k3)


def spoint_t_jacobian(stepper, case) -> StepJacobian:
    """SPOINT-T (:class:`kernels.squeal.steppers.SpointTStepper`): the tables taken at the previous forces."""
    spt, c = stepper.spt, stepper.c
    return point_step_jacobian(
        lambda F, Fp, xp, h: spt._residual(c, F, Fp, xp, h, spt.step_coefficients(c, Fp)),
        c.F_static, c.g0, c.N0, case.hertz.k3)


def fastsim_jacobian(stepper, case) -> StepJacobian:
    """FASTSIM (:class:`kernels.squeal.steppers.FastsimStepper`, transient or steady, dynamics one step late;
    :class:`~kernels.squeal.steppers.FastsimImplicitStepper`, with the dynamics' g(0): module docstring)."""
    stepper.start()
    u0 = None if stepper.u is None else stepper.u.copy()
    if stepper.transient:
        inside = stepper._solve(case.preload, case.gx, case.gy, case.gw).inside
        stepper.u = u0.copy()
        n_u = 2 * int(inside.sum())
    else:
        inside, n_u = None, 0

    def step(p):
        u, xp, x = p[:n_u], p[n_u:n_u + 2], p[n_u + 2:]
        if n_u:
            full = np.zeros_like(u0)
            full[:, inside] = u.reshape(2, -1)
            stepper.u = full
        F, _, _ = stepper._step(x[1], x[0] - xp[0])
        u_new = stepper.u[:, inside].ravel() if n_u else np.zeros(0)
        return np.concatenate([F, u_new])

    p0 = np.concatenate([u0[:, inside].ravel() if n_u else np.zeros(0), np.zeros(4)])
    eu = STEP_REL * max(float(np.max(np.abs(p0[:n_u]))) if n_u else 0.0, 1e-300)
    ex = STEP_REL * case.preload / case.hertz.k3
    D = _central(step, p0, np.array([eu] * n_u + [ex] * 4))  # d(F, u_new) / d(u', x', x)
    stepper.u = u0
    nm = n_u + 2
    Fm, Fx, Um, Ux = D[:3, :nm], D[:3, nm:], D[3:, :nm], D[3:, nm:]
    g0E = np.zeros((2, 3))  # x = h + g0 (F_23 - F^s_23): zero for the lagged coupling
    if getattr(stepper, "g0", None) is not None:
        g0E[:, 1:] = stepper.g0
    Q = np.linalg.inv(np.eye(3) - Fx @ g0E)  # the implicit step's closure (identity when lagged)
    F_m, F_h = Q @ Fm, Q @ Fx
    X_m, X_h = g0E @ F_m, np.eye(2) + g0E @ F_h  # dx / dm, dx / dh; x is the next step's x'
    M_m = np.vstack([Um + Ux @ X_m, X_m])
    M_h = np.vstack([Ux @ X_h, X_h])
    names = tuple(f"u{d + 1}[{k}]" for d in range(2) for k in range(n_u // 2)) + ("x2'", "x3'")
    return StepJacobian(F_m, F_h, M_m, M_h, names, STEP_REL ** 2)


#: model -> the function linearising its stepper
STEP_JACOBIANS = {"spoint": spoint_jacobian, "spoint-t": spoint_t_jacobian, "fastsim": fastsim_jacobian,
                  "fastsim-steady": fastsim_jacobian, "fastsim-implicit": fastsim_jacobian}

__all__ = ["STEP_JACOBIANS", "STEP_REL", "point_step_jacobian", "spoint_jacobian", "spoint_t_jacobian",
           "fastsim_jacobian"]
