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
* **CONTACT** (lagged ``"contact"`` and implicit ``"contact-implicit"``): its state (the tractions and
  displacements of every element, an active set) is not smooth, so it is linearised through its answer:
  the contact alone, rolling steadily, is given a small displacement impulse in each direction
  (:func:`fir_jacobian`); the force answer is its small-signal transfer function as a finite impulse
  response (:math:`K(\lambda) = \sum_j \kappa_j\lambda^{-j}`, the time-domain form of
  :func:`kernels.contact.response.contact_response`'s transfer functions), which enters the loop as a step
  whose memory is the last displacements, closed lagged or implicitly. The same identification applied to
  SPOINT reproduces its exact linearisation (tests).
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
    g0 = getattr(stepper, "g0", None)  # the implicit coupling's instantaneous term; None: lagged
    names = tuple(f"u{d + 1}[{k}]" for d in range(2) for k in range(n_u // 2)) + ("x2'", "x3'")
    F_m, F_h, M_m, M_h = close_step(Fm, Fx, np.vstack([Um, np.zeros((2, nm))]),
                                    np.vstack([Ux, np.zeros((2, 2))]), g0, rows_x=slice(n_u, n_u + 2))
    return StepJacobian(F_m, F_h, M_m, M_h, names, STEP_REL ** 2)


def close_step(Fm, Fx, Mm, Mx, g0, rows_x):
    r"""A contact step given as derivatives with respect to its memory and the displacement :math:`x` it
    is stepped with (``Fm, Fx``: of F; ``Mm, Mx``: of the new memory, whose rows ``rows_x`` are
    :math:`x` itself and are overwritten here) closed with the coupling: lagged (``g0`` None),
    :math:`x = h`; implicit, :math:`x = h + g_0 (F_{2,3} - F^s_{2,3})`, so
    :math:`\delta F = (I - F_x g_0 E)^{-1}(F_m\,\delta m + F_x\,\delta h)`. Returns F_m, F_h, M_m, M_h."""
    g0E = np.zeros((2, 3))
    if g0 is not None:
        g0E[:, 1:] = g0
    Q = np.linalg.inv(np.eye(3) - Fx @ g0E)  # identity when lagged
    F_m, F_h = Q @ Fm, Q @ Fx
    X_m, X_h = g0E @ F_m, np.eye(2) + g0E @ F_h  # dx / dm, dx / dh
    M_m, M_h = Mm + Mx @ X_m, Mx @ X_h
    M_m[rows_x], M_h[rows_x] = X_m, X_h
    return F_m, F_h, M_m, M_h


#: FIR identification: the impulse response is recorded for this many contact lengths 2a / dx
FIR_LENGTHS = 4
#: FIR identification: impulse of the displacement relative to the preload's contact deflection N0 / k3
FIR_REL = 1e-4


def fir_jacobian(make_contact, case, g0=None, n_steps: int | None = None, eps_rel: float = FIR_REL):
    r"""A contact model identified by its impulse response, as a step with an FIR memory.

    ``make_contact()`` returns a fresh lagged stepper of the model alone (``start()``, then ``step(x)`` with
    the displacement :math:`x` of this step: :class:`kernels.squeal.steppers.ContactStepper`, or any
    point model with ``lag=True``). Driven from steady rolling by :math:`x_0 = \pm\epsilon e_j`,
    :math:`x_k = 0` after (:math:`\epsilon` = ``eps_rel`` :math:`N_0/k_3`, central difference: even orders
    cancel), the force answer gives the kernel :math:`\kappa_k = \partial F_k/\partial x_0`, so that
    about steady rolling

    .. math::
        \delta F_k = \sum_{j=0}^{n} \kappa_j\,\delta x_{k-j},

    exact for a contact whose memory has died out after ``n_steps`` steps (default :data:`FIR_LENGTHS`
    contact lengths; material leaves the contact in one, CONTACT's normal/tangential coupling settles to
    0.7 % in two). The memory is the last ``n_steps`` displacements; closed lagged or implicitly with
    ``g0`` (:func:`close_step`). A nonsmooth contact (CONTACT's active set) is linearised by the central
    difference: the mean of its one-sided slopes at that amplitude.
    """
    hz = case.hertz
    n = int(np.ceil(FIR_LENGTHS * 2.0 * hz.a / case.dx)) if n_steps is None else int(n_steps)
    eps = eps_rel * case.preload / hz.k3
    kappa = np.zeros((n + 1, 3, 2))
    for j in range(2):
        out = []
        for sign in (1.0, -1.0):
            st = make_contact()
            st.start()
            x = np.zeros(2)
            x[j] = sign * eps
            F = [st.step(x)[0]]
            F += [st.step(np.zeros(2))[0] for _ in range(n)]
            out.append(np.array(F))
        kappa[:, :, j] = (out[0] - out[1]) / (2.0 * eps)
    nm = 2 * n  # memory: x_{k-1}, ..., x_{k-n}
    Fm = np.hstack(list(kappa[1:]))
    shift = np.zeros((nm, nm))
    shift[2:, :-2] = np.eye(nm - 2)
    Mx = np.zeros((nm, 2))
    F_m, F_h, M_m, M_h = close_step(Fm, kappa[0], shift, Mx, g0, rows_x=slice(0, 2))
    names = tuple(f"x{d}[k-{k}]" for k in range(1, n + 1) for d in (2, 3))
    return StepJacobian(F_m, F_h, M_m, M_h, names, eps_rel ** 2)


def contact_jacobian(stepper, case) -> StepJacobian:
    """CONTACT (:class:`kernels.squeal.steppers.ContactStepper` or its implicit coupling): identified by
    :func:`fir_jacobian` from the lagged CONTACT alone, closed with the coupling of ``stepper``."""
    from ..squeal.steppers import ContactStepper

    return fir_jacobian(lambda: ContactStepper(case), case, getattr(stepper, "g0", None))


#: model -> the function linearising its stepper
STEP_JACOBIANS = {"spoint": spoint_jacobian, "spoint-t": spoint_t_jacobian, "fastsim": fastsim_jacobian,
                  "fastsim-steady": fastsim_jacobian, "fastsim-implicit": fastsim_jacobian,
                  "contact": contact_jacobian, "contact-implicit": contact_jacobian}

__all__ = ["STEP_JACOBIANS", "STEP_REL", "FIR_LENGTHS", "FIR_REL", "point_step_jacobian", "spoint_jacobian",
           "spoint_t_jacobian", "fastsim_jacobian", "close_step", "fir_jacobian", "contact_jacobian"]
