r"""Kalker's TANG: the tangential problem with Coulomb friction on the contact elements, one step.

On the m elements in contact (pressure :math:`p_i > 0`, traction bound :math:`g_i = \mu p_i`) the slip
per step of the wheel relative to the rail is affine in the tangential tractions :math:`\tau` on the wheel,

.. math::
    S = M\tau + b,

with :math:`M = C` (the Cerruti influence matrix) for a transient step and
:math:`M = C(I - \Sigma)` for steady rolling (:math:`\Sigma` the shift of one element towards the
leading edge), :math:`b` = rigid slip minus the previous step's displacement. Coulomb's law per element
(Kalker 1990, §5.3):

.. math::
    \text{stick: } S_i = 0,\ |\tau_i| \le g_i; \qquad
    \text{slip: } \tau_i = -g_i\, S_i/|S_i|.

Solved as Kalker does: an active-set iteration over the stick set H and slip set L, and inside it
Newton-Raphson on the unknowns :math:`(\tau_H, \theta_L)`, slip tractions
:math:`\tau_i = g_i(\cos\theta_i, \sin\theta_i)`, equations :math:`S_H = 0` and
:math:`S_i \times d_i = 0` on L (slip parallel to the traction direction :math:`d_i`); after each Newton
solve, stick elements with :math:`|\tau_i| > g_i` move to L and slip elements whose slip points along
their traction (:math:`S_i \cdot d_i > 0`) move to H. Dense LU for small grids, GMRES with the
operator (FFT products) for large ones.

This dense solver does steady rolling (a non-symmetric M) and is the fallback and cross-check of the
matrix-free transient solver :func:`kernels.contact.tang_krylov.solve_tang_krylov` (issue 16).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from ..errors import TangentialSolveError


@dataclass(frozen=True)
class TangSolution:
    """Tangential solution on the contact elements (arrays over the m contact elements).

    Attributes
    ----------
    tau : ndarray (2, m)
        Tractions on the wheel, Pa.
    S : ndarray (2, m)
        Slip per step of the wheel relative to the rail, m (zero in stick).
    stick : ndarray of bool (m,)
        Stick elements.
    iterations : int
        Newton iterations used, all active-set passes together.
    u : ndarray (2, m) or None
        The displacement :math:`C\tau` of the solution's tractions on the elements, m, where the solver
        has it (the matrix-free solver: its last residual's product); else None.
    u_err : float
        A bound on the error of ``u``, m (0: exact to round-off).
    """

    tau: np.ndarray
    S: np.ndarray
    stick: np.ndarray
    iterations: int
    u: np.ndarray | None = None
    u_err: float = 0.0


def warm_start(g: np.ndarray, tau0: np.ndarray | None, stick0: np.ndarray | None):
    """Start of the active-set iteration: (tau (2, m), stick (m,), theta (m,)) from a previous step.

    Unloaded elements start in stick, those beyond the bound slip along their traction.
    """
    m = g.size
    if tau0 is None:
        tau = np.zeros((2, m))
        stick = np.ones(m, bool)
    else:
        tau = np.array(tau0, float).reshape(2, m)
        stick = np.ones(m, bool) if stick0 is None else np.array(stick0, bool)
    mag = np.hypot(*tau)
    stick = (stick | (mag == 0)) & (mag <= g)
    return tau, stick, np.arctan2(tau[1], tau[0])


def set_violations(tau, theta, S, stick, g, slip_tol, traction_margin=0.0, directions=None):
    r"""Elements in the wrong set: (over, wrong) masks.

    ``over``: stick elements whose traction exceeds the bound g (relative 1e-9, plus
    ``traction_margin``, Pa); ``wrong``: slip elements whose slip points along their traction
    direction :math:`(\cos\theta, \sin\theta)` by more than ``slip_tol`` (m); ``directions``:
    that ``(cos(theta), sin(theta))`` when the caller has it.
    """
    mag = np.hypot(tau[0], tau[1])
    over = stick & (mag > g * (1.0 + 1e-9) + traction_margin)
    c, s = (np.cos(theta), np.sin(theta)) if directions is None else directions
    Sd_all = S[0] * c + S[1] * s
    return over, (~stick) & (Sd_all > slip_tol)


def update_sets(tau, theta, stick, over, wrong):
    """Move ``over`` to slip along their traction and ``wrong`` to stick (just inside the bound), in place."""
    theta[over] = np.arctan2(tau[1, over], tau[0, over])
    stick[over] = False
    stick[wrong] = True
    tau[:, wrong] *= 1.0 - 1e-12


def _newton_step_dense(M32, H, L, g, c, s, Sd, R):
    """Newton correction of (tau_H, theta_L) from the dense Jacobian (one gather, float32 LU)."""
    m = M32.shape[0] // 2
    nh, nl = H.size, L.size
    perm = np.concatenate([H, m + H, L, m + L])
    Mp = M32.take(perm, axis=0).take(perm, axis=1)
    # unknown g*theta (Pa) instead of theta: all columns then have the scale of M
    Jt = Mp[:, 2 * nh:2 * nh + nl] * (-s).astype(np.float32) + Mp[:, 2 * nh + nl:] * c.astype(np.float32)
    sc = s.astype(np.float32)[:, None]
    cc = c.astype(np.float32)[:, None]
    J = np.empty((2 * nh + nl, 2 * nh + nl), np.float32)
    J[:2 * nh, :2 * nh] = Mp[:2 * nh, :2 * nh]
    J[:2 * nh, 2 * nh:] = Jt[:2 * nh]
    J[2 * nh:, :2 * nh] = Mp[2 * nh:2 * nh + nl, :2 * nh] * sc - Mp[2 * nh + nl:, :2 * nh] * cc
    J[2 * nh:, 2 * nh:] = Jt[2 * nh:2 * nh + nl] * sc - Jt[2 * nh + nl:] * cc
    J[2 * nh + np.arange(nl), 2 * nh + np.arange(nl)] += (Sd / g[L]).astype(np.float32)
    # scale to O(1): float32 LU needs no tiny numbers (M ~ 1e-14 m/Pa)
    f = 1.0 / np.abs(J).max()
    lu = sla.lu_factor(J * np.float32(f), check_finite=False)
    dz = sla.lu_solve(lu, (-R * f).astype(np.float32), check_finite=False).astype(float)
    dz[2 * nh:] /= g[L]
    return dz


def solve_tang(M: np.ndarray | Callable, b: np.ndarray, g: np.ndarray, *, tau0: np.ndarray | None = None,
               stick0: np.ndarray | None = None, tol: float = 1e-10, max_newton: int = 200,
               single: bool = True) -> TangSolution:
    r"""Solve :math:`S = M\tau + b` with Coulomb's law :math:`|\tau_i| \le g_i` (see module docstring).

    Parameters
    ----------
    M : ndarray (2m, 2m) or callable
        Slip per traction, m/Pa, unknowns ordered ``[tau_1 (m), tau_2 (m)]``; a callable is the
        matrix-vector product (then the Newton systems are solved with GMRES).
    b : ndarray (2, m)
        Slip at zero traction, m.
    g : ndarray (m,)
        Traction bound :math:`\mu p`, Pa (> 0).
    tau0, stick0 : ndarray, optional
        Warm start (previous step): tractions (2, m) and stick mask (m,).
    tol : float
        Convergence: residual below ``tol`` times the slip scale.
    max_newton : int
        Limit on the Newton iterations over all active-set passes.
    single : bool
        Dense Newton systems in float32 (fast; the residual stays float64). False: float64 throughout.
    """
    m = g.size
    b = np.asarray(b, float).reshape(2, m)
    dense = isinstance(M, np.ndarray)
    mv = (lambda t: M @ t) if dense else M
    # Newton systems in single precision: the residual stays double, so Newton refines the error away
    M32 = (M.astype(np.float32) if single else M) if dense else None
    if m == 0:
        return TangSolution(np.zeros((2, 0)), b.copy(), np.zeros(0, bool), 0)
    tau, stick, theta = warm_start(g, tau0, stick0)
    S = (mv(tau.ravel())).reshape(2, m) + b
    scale = max(np.abs(b).max(), np.abs(S).max(), 1e-300)
    it = 0
    while True:
        # Newton on the fixed sets
        while True:
            H = np.flatnonzero(stick)
            L = np.flatnonzero(~stick)
            c, s = np.cos(theta[L]), np.sin(theta[L])
            tau[0, L] = g[L] * c
            tau[1, L] = g[L] * s
            S = mv(tau.ravel()).reshape(2, m) + b
            R = np.concatenate([S[0, H], S[1, H], S[0, L] * s - S[1, L] * c])
            if np.abs(R).max() <= tol * scale or it >= max_newton:
                break
            it += 1
            Sd = S[0, L] * c + S[1, L] * s
            if dense:
                dz = _newton_step_dense(M32, H, L, g, c, s, Sd, R)
            else:
                nh = H.size

                # unknowns g*theta (Pa), as in the dense path, so the columns share one scale
                def jv(z, H=H, L=L, c=c, s=s, Sd=Sd, nh=nh):
                    dt = np.zeros((2, m))
                    dt[0, H] = z[:nh]
                    dt[1, H] = z[nh:2 * nh]
                    dt[0, L] = -s * z[2 * nh:]
                    dt[1, L] = c * z[2 * nh:]
                    dS = mv(dt.ravel()).reshape(2, m)
                    return np.concatenate([dS[0, H], dS[1, H],
                                           dS[0, L] * s - dS[1, L] * c + Sd / g[L] * z[2 * nh:]])

                op = spla.LinearOperator((R.size, R.size), matvec=jv, dtype=float)
                # inexact Newton: the residual is exact, so a loose inner tolerance costs only a few extra steps
                dz, _ = spla.gmres(op, -R, rtol=1e-7, atol=0.0, restart=100, maxiter=10)
                dz[2 * nh:] /= g[L]
            nh = H.size
            tau[0, H] += dz[:nh]
            tau[1, H] += dz[nh:2 * nh]
            # damp large direction changes: the slip equation is only locally linear in theta
            dth = dz[2 * nh:]
            theta[L] += np.clip(dth, -0.5, 0.5)
        # active-set update
        over, wrong = set_violations(tau, theta, S, stick, g, tol * scale)
        if not (over.any() or wrong.any()) or it >= max_newton:
            break
        update_sets(tau, theta, stick, over, wrong)
    if it >= max_newton:
        raise TangentialSolveError(f"TANG did not converge in {max_newton} Newton iterations")
    S[:, stick] = 0.0
    return TangSolution(tau, S, stick, it)
