r"""Matrix-free transient TANG: active-set Newton with conjugate-gradient inner solves (no matrix built).

The problem is that of :mod:`kernels.contact.tang` for a transient step, :math:`S = C\tau + b` on the
m contact elements with Coulomb's law :math:`|\tau_i| \le g_i`, stick :math:`S_i = 0`, slip
:math:`\tau_i = -g_i S_i/|S_i|`, and the same unknowns and active-set iteration: stick tractions
:math:`\tau_H`, slip angles :math:`\theta_L` (:math:`\tau_i = g_i(\cos\theta_i, \sin\theta_i)`), equations
:math:`F_H = S_H = 0`, :math:`F_i = t_i\cdot S_i = 0` on L with :math:`t_i = (-\sin\theta_i, \cos\theta_i)`.
With the unknowns :math:`z = (\delta\tau_H, g_L\,\delta\theta_L)` the Newton matrix is

.. math::
    K = Q^T C Q + \mathrm{diag}\big(0_H,\ -d_L\cdot S_L / g_L\big), \qquad
    Q = \mathrm{blockdiag}(I_2 \text{ on } H,\ t_i \text{ on } L),

symmetric, and positive definite because C is (elastic energy) and :math:`-d_i\cdot S_i = |S_i| > 0`
when element i slips against its traction (a negative value, met while the sets or directions are
still wrong, can make K indefinite: then the step is solved by MINRES). So each Newton step is solved by
conjugate gradients (``scipy.sparse.linalg.cg``) with the products :math:`C v` by FFT and a
preconditioner: the restricted Strang-circulant inverse of C (Vollebregt, J. Comput. Phys. 257, 2014)
seen through Q, or the diagonal of K in full slip. The Newton steps are inexact (forcing term below);
the residual that decides convergence is always the true one, to the same tolerance as
:func:`kernels.contact.tang.solve_tang`, whose dense Newton stays as the cross-check and fallback.

The stick/slip sets are updated as in ``solve_tang`` once Newton has converged on them, and earlier,
for the elements whose violation exceeds the current residual, when the residual is below ``EARLY`` of
the slip scale or a Newton step stalls (an element slipping along its traction can keep Newton on a
wrong set from converging); at most ``EARLY_UPDATES`` such updates per solve, then Kalker's order.

The role of Vollebregt's TangCG (CONTACT user guide, solver G = 0) is the same: matrix-free, FFT
products, nothing assembled or factorised; here the outer iteration is Newton's so that the tolerance
of the dense solver is reached in a few outer steps.

Issue 26: the products come from :class:`kernels.contact.restricted.RestrictedTangential` (dense
BLAS matrices for the small contact sets of the squeal loop, pruned FFTs for large ones), and the
Krylov iterations of a Newton step use its float32 product ``apply_fast`` (relative error ~1e-7, far
below the forcing term); the residual that decides convergence stays float64, so the converged
solution does not depend on it (forces within 5e-11 of mu F3 of the previous float64 solver over
2000 steps of 24 x 22, measured with ``benchmarks/bench_contact.py --issue26``).
The tolerance policy in force terms is stated in :mod:`kernels.contact.contact`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.sparse.linalg as spla

from ..errors import TangentialSolveError
from .tang import TangSolution, set_violations, update_sets, warm_start

#: cap of the inner relative tolerance (forcing term) of a Newton step
ETA_MAX = 1e-2
#: residual (relative to the slip scale) below which the stick/slip sets are updated before convergence
EARLY = 1e-4
#: a Newton step that leaves more than this fraction of the residual has stalled: sets are updated
STALL = 0.5
#: at most this many such early updates per solve (then Kalker's: converge on each set first)
EARLY_UPDATES = 10


def solve_tang_krylov(apply: Callable, b: np.ndarray, g: np.ndarray, *, apply_fast: Callable | None = None,
                      precondition: Callable | None = None,
                      diag: tuple[float, float] = (1.0, 1.0), tau0: np.ndarray | None = None,
                      stick0: np.ndarray | None = None, tol: float = 1e-10, max_newton: int = 200) -> TangSolution:
    r"""Solve :math:`S = C\tau + b`, :math:`|\tau_i| \le g_i` (module docstring) without a matrix.

    Parameters
    ----------
    apply : callable
        ``apply(t)``: the slip :math:`C t` (2, m) of tractions t (2, m) on the contact elements, m/Pa * Pa.
        C must be symmetric positive definite (a transient step). It decides convergence.
    apply_fast : callable, optional
        An approximation of ``apply`` (e.g. float32, relative error about 1e-7) for the Krylov
        iterations of the Newton steps; default ``apply``.
    b : ndarray (2, m)
        Slip at zero traction, m.
    g : ndarray (m,)
        Traction bound :math:`\mu p`, Pa (> 0).
    precondition : callable, optional
        ``precondition(r)``: an approximation of :math:`C^{-1}` applied to r (2, m) (the restricted
        Strang-circulant inverse); default the inverse diagonal.
    diag : (float, float)
        :math:`C_{xx}`, :math:`C_{yy}` of an element on itself, m/Pa (the slip-element preconditioner).
    tau0, stick0 : ndarray, optional
        Warm start (previous step): tractions (2, m) and stick mask (m,).
    tol : float
        Convergence: largest residual below ``tol`` times the slip scale (as ``solve_tang``).
    max_newton : int
        Limit on the Newton steps over all active-set passes.

    Returns
    -------
    TangSolution
        ``iterations`` = Newton steps.

    Raises
    ------
    TangentialSolveError
        No convergence within ``max_newton`` Newton steps, or an inner solve that failed.
    """
    m = g.size
    b = np.asarray(b, float).reshape(2, m)
    if m == 0:
        return TangSolution(np.zeros((2, 0)), b.copy(), np.zeros(0, bool), 0)
    apply_fast = apply if apply_fast is None else apply_fast
    tau, stick, theta = warm_start(g, tau0, stick0)
    scale = None
    cxx, cyy = diag
    it = 0
    early_left = EARLY_UPDATES
    fprev = np.inf
    while True:
        H = np.flatnonzero(stick)
        L = np.flatnonzero(~stick)
        nh = H.size
        c, s = np.cos(theta[L]), np.sin(theta[L])
        tau[0, L] = g[L] * c
        tau[1, L] = g[L] * s
        S = apply(tau) + b
        if scale is None:
            # the slip scale of the start (as solve_tang, there before the slip tractions follow the bound)
            scale = max(np.abs(b).max(), np.abs(S).max(), 1e-300)
        F = np.concatenate([S[0, H], S[1, H], c * S[1, L] - s * S[0, L]])
        fmax = np.abs(F).max()
        converged = fmax <= tol * scale
        # Newton on a wrong set may not converge (elements slipping along their traction): update the
        # sets once the residual is small or Newton stalls
        stalled = fmax > STALL * fprev
        fprev = fmax
        if converged or (early_left > 0 and (fmax <= EARLY * scale or stalled)):
            # active-set update (as solve_tang); before convergence only the changes that the
            # residual cannot undo (margins of the residual's size), the rest once converged
            margin = 0.0 if converged else fmax
            over, wrong = set_violations(tau, theta, S, stick, g, tol * scale + margin, margin / cxx)
            if over.any() or wrong.any():
                update_sets(tau, theta, stick, over, wrong)
                early_left -= not converged
                fprev = np.inf
                if it < max_newton:
                    continue
            if converged:
                break
        if it >= max_newton:
            break
        it += 1
        DL = -(c * S[0, L] + s * S[1, L]) / g[L]
        # scaled to O(1) (C ~ 1e-13 m/Pa): MINRES' stopping test is not scale-free
        K = _newton_matrix(apply_fast, m, H, L, c, s, DL, 1.0 / cxx)
        P = _preconditioner(precondition, m, H, L, c, s, DL, cxx, cyy, cxx)
        # forcing term: Newton's error is quadratic, so no more accuracy than the residual (relative to
        # the slip scale) promises, and none beyond what the tolerance needs (in the spirit of
        # Eisenstat & Walker, SIAM J. Sci. Comput. 17, 1996)
        eta = max(min(ETA_MAX, fmax / scale), min(ETA_MAX, 0.1 * tol * scale / fmax), 1e-14)
        rhs = -F / cxx
        z, info = spla.cg(K, rhs, rtol=eta, atol=0.0, maxiter=10 * F.size + 50, M=P)
        if info != 0 or not np.all(np.isfinite(z)):
            # K is indefinite where elements slip along their traction (DL < 0) and C does not
            # outweigh it: the symmetric indefinite solver
            z, info = spla.minres(K, rhs, rtol=eta, maxiter=10 * F.size + 50, M=P)
            if info < 0 or not np.all(np.isfinite(z)):
                raise TangentialSolveError("TANG: the Krylov solve of a Newton step failed")
        tau[0, H] += z[:nh]
        tau[1, H] += z[nh:2 * nh]
        # damp large direction changes: the slip equation is only locally linear in theta
        theta[L] += np.clip(z[2 * nh:] / g[L], -0.5, 0.5)
    if it >= max_newton:
        raise TangentialSolveError(f"TANG did not converge in {max_newton} Newton iterations")
    S[:, stick] = 0.0
    return TangSolution(tau, S, stick, it)


def _newton_matrix(apply, m, H, L, c, s, DL, f):
    """f K z = f (Q^T C Q z + diag(0, DL) z) as a LinearOperator (one product with C per call).

    Q and Q^T by one scatter and one gather over flat indices (few numpy calls: for the small sets of
    the squeal loop their overhead is of the order of the product itself)."""
    nh, nl = H.size, L.size
    n = 2 * nh + nl
    hi, li, tl = _flat_indices(m, H, L, c, s)
    dt = np.zeros(2 * m)

    def mv(z):
        dt[hi] = z[:2 * nh]
        zl = z[2 * nh:]
        dt[li] = tl * np.concatenate([zl, zl])
        w = apply(dt.reshape(2, m)).reshape(-1)
        out = np.empty(n)
        out[:2 * nh] = w[hi]
        wl = w[li] * tl
        out[2 * nh:] = wl[:nl] + wl[nl:] + DL * zl
        out *= f
        return out

    return spla.LinearOperator((n, n), matvec=mv, dtype=float)


def _flat_indices(m, H, L, c, s):
    """Flat indices of (2, m) fields: stick components [H, m + H], slip [L, m + L], and t = (-s, c) on L."""
    return np.concatenate([H, m + H]), np.concatenate([L, m + L]), np.concatenate([-s, c])


def _preconditioner(precondition, m, H, L, c, s, DL, cxx, cyy, f):
    r"""Preconditioner of f K (SPD): the Strang inverse :math:`P^{-1} \approx C^{-1}` seen through Q.

    :math:`D^{1/2} Q^T P^{-1} Q D^{1/2}` with :math:`D = 1` on the stick elements and
    :math:`t^TC_0t / (t^TC_0t + DL)` on the slip ones (their own flexibility :math:`t^TC_0t` against
    the direction term DL of K); without stick elements (full slip, K dominated by its diagonal) or
    without ``precondition``, the inverse diagonal of K.
    """
    nh, n = H.size, 2 * H.size + L.size
    t0 = s * s * cxx + c * c * cyy
    if nh == 0 or precondition is None:
        inv = np.concatenate([np.full(nh, 1.0 / cxx), np.full(nh, 1.0 / cyy), 1.0 / (t0 + np.abs(DL))]) * f
        return spla.LinearOperator((n, n), matvec=lambda r: r * inv, dtype=float)
    dh = np.sqrt(t0 / (t0 + np.abs(DL)))
    nl = L.size
    hi, li, tl = _flat_indices(m, H, L, c, s)
    tdh = tl * np.concatenate([dh, dh])
    r2 = np.zeros(2 * m)

    def mv(r):
        r2[hi] = r[:2 * nh]
        rl = r[2 * nh:]
        r2[li] = tdh * np.concatenate([rl, rl])
        z = precondition(r2.reshape(2, m)).reshape(-1)
        out = np.empty(n)
        out[:2 * nh] = z[hi]
        zl = z[li] * tdh
        out[2 * nh:] = zl[:nl] + zl[nl:]
        out *= f
        return out

    return spla.LinearOperator((n, n), matvec=mv, dtype=float)
