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
conjugate gradients (the iteration of ``scipy.sparse.linalg.cg``, written out: :class:`_NewtonSystem`)
with the products :math:`C v` and a preconditioner: the restricted Strang-circulant inverse of C (Vollebregt, J. Comput. Phys. 257, 2014)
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

Issue 26, the partial-slip step as fast as Vollebregt's (profiled: Python around scipy's ``cg`` and the
gathers of the stick and slip sets were a third of TANG). The CG runs in the full (2, m) space of
tractions with a per-element projector (:class:`_NewtonSystem`): every operation one elementwise numpy
expression into buffers, no gathers, no ``LinearOperator`` wrappers; the same iterates as scipy's
(``tests/test_contact_solvers.py``). The residual :math:`S = C\tau + b` is updated instead of recomputed
where that is exact or certified:

* after a set update only the moved elements' tractions change: :math:`C\tau` plus their columns'
  product (float64);
* after a Newton step whose traction change d is small, by the float32 product :math:`\tilde C d` with
  Higham's bound :math:`|\tilde C d - Cd| \le (n+3)u_{32}/(1 - n u_{32}) \max_i\sum_j|C_{ij}|
  \max|d|` (n = 2m, the rounding of C and d to float32 included; ``row_abs``), taken while the
  accumulated bound stays below :data:`BUDGET` of the tolerance. Convergence is then declared only
  when the residual plus 1.5 times the bound (:math:`\sqrt 2` for the slip component) is below the
  tolerance, and where that, or a slip element's direction test, is undecided within the bound, the
  exact product decides: the stopping criterion keeps its meaning (the true residual below
  ``tol`` times the slip scale). In the squeal loop's partial-slip step this takes the last
  verification product of most steps.
"""

from __future__ import annotations

import math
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
#: unit round-off of float32
U32 = 2.0 ** -24
#: float32 updates of the residual are taken while their error bound stays below this fraction of the
#: tolerance (tol times the slip scale)
BUDGET = 0.1


def solve_tang_krylov(apply: Callable, b: np.ndarray, g: np.ndarray, *, apply_fast: Callable | None = None,
                      precondition: Callable | None = None, apply_columns: Callable | None = None,
                      diag: tuple[float, float] = (1.0, 1.0), tau0: np.ndarray | None = None,
                      stick0: np.ndarray | None = None, tol: float = 1e-10, max_newton: int = 200,
                      row_abs: float | None = None, b_err: float = 0.0) -> TangSolution:
    r"""Solve :math:`S = C\tau + b`, :math:`|\tau_i| \le g_i` (module docstring) without a matrix.

    Parameters
    ----------
    apply : callable
        ``apply(t)``: the slip :math:`C t` (2, m) of tractions t (2, m) on the contact elements, m/Pa * Pa.
        C must be symmetric positive definite (a transient step). It decides convergence.
    apply_fast : callable, optional
        An approximation of ``apply`` (e.g. float32, relative error about 1e-7) for the Krylov
        iterations of the Newton steps, ``apply_fast(t, out)`` with ``out`` a float32 (2 m,) buffer the
        result may be written to (:meth:`kernels.contact.restricted.RestrictedTangential.apply_fast`);
        default ``apply``.
    b : ndarray (2, m)
        Slip at zero traction, m.
    g : ndarray (m,)
        Traction bound :math:`\mu p`, Pa (> 0).
    apply_columns : callable, optional
        ``apply_columns(d, elems)``: :math:`C d` (2, m) exactly (as ``apply``) for d (2, m) that vanishes
        outside the elements ``elems`` (from their columns of C); used after a set update, which moves
        few elements; default ``apply``.
    precondition : callable, optional
        ``precondition(r, out)``: an approximation of :math:`C^{-1}` applied to r (2, m) (the restricted
        Strang-circulant inverse), ``out`` as for ``apply_fast``; default the inverse diagonal.
    diag : (float, float)
        :math:`C_{xx}`, :math:`C_{yy}` of an element on itself, m/Pa (the slip-element preconditioner).
    tau0, stick0 : ndarray, optional
        Warm start (previous step): tractions (2, m) and stick mask (m,).
    tol : float
        Convergence: largest residual below ``tol`` times the slip scale (as ``solve_tang``).
    max_newton : int
        Limit on the Newton steps over all active-set passes.
    row_abs : float, optional
        :math:`\max_i \sum_j |C_{ij}|`, m/Pa, when ``apply_fast`` is a float32 matrix-vector product
        (BLAS, the float32 matrix of C): then a small traction change updates the residual by it, within a
        certified error bound (module docstring); default: every residual by ``apply``.
    b_err : float
        A bound on the error of b, m (a memory taken from an earlier certified product); counted in the
        convergence test.

    Returns
    -------
    TangSolution
        ``iterations`` = Newton steps; ``u`` the product :math:`C\tau` of the last residual and
        ``u_err`` its error bound, m (0 when exact).

    Raises
    ------
    TangentialSolveError
        No convergence within ``max_newton`` Newton steps, or an inner solve that failed.
    """
    m = g.size
    b = np.asarray(b, float).reshape(2, m)
    if m == 0:
        return TangSolution(np.zeros((2, 0)), b.copy(), np.zeros(0, bool), 0)
    w = _Work(m, np.float64 if apply_fast is None else np.float32)
    if apply_fast is None:
        apply_fast = lambda t, out=None: apply(t)  # noqa: E731 (the exact product, buffer unused)
    tau, stick, theta = warm_start(g, tau0, stick0)
    scale = None
    cxx, cyy = diag
    it = 0
    early_left = EARLY_UPDATES
    fprev = np.inf
    ts = w.ts  # t = (-sin, cos) of each element: the direction across its traction
    changed = None  # elements whose traction a set update changed (the others' did not)
    tau_u, e_u, exact = None, 0.0, False  # tractions of the product u = C tau_u, u's error bound (m)
    if row_abs is not None:
        n32 = 2 * m
        kfac = 1.01 * (n32 + 3) * U32 / (1.0 - n32 * U32) * row_abs
    while True:
        slip = ~stick
        # directions of all elements (cheaper than gathering the slip ones); used on the slip elements
        c, s = np.cos(theta), np.sin(theta)
        np.negative(s, out=ts[0])
        np.copyto(ts[1], c)
        np.multiply(g, c, out=tau[0], where=slip)
        np.multiply(g, s, out=tau[1], where=slip)
        if changed is not None and apply_columns is not None:
            # after a set update only the moved elements' tractions changed: C tau = u + C (tau - tau_u)
            # from their columns (float64, exact as the whole product)
            u = u + apply_columns(tau - tau_u, changed)
        elif tau_u is not None and row_abs is not None and not exact:
            # a small change of the tractions: its product in float32 is certified by Higham's bound,
            # |fl(C d) - C d| <= (n + 3) u32 / (1 - n u32) * max_i sum_j |C_ij| * max |d| (n = 2m terms,
            # the rounding of C and d to float32 included); taken while the bound stays inside the budget
            d = tau - tau_u
            bound = kfac * float(np.abs(d).max())
            if e_u + bound <= BUDGET * tol * scale:
                u = u + apply_fast(d, w.out32)
                e_u += bound
            else:
                u, e_u = apply(tau), 0.0
        else:
            u, e_u = apply(tau), 0.0
        tau_u = tau.copy()
        changed, exact = None, False
        S = u + b
        if scale is None:
            # the slip scale of the start (as solve_tang, there before the slip tractions follow the bound)
            scale = max(np.abs(b).max(), np.abs(S).max(), 1e-300)
        # residual F: stick S_i (both components), slip t_i . S_i (the slip across the traction)
        np.multiply(ts, S, out=w.tmp)
        tS = w.tmp[0] + w.tmp[1]
        np.abs(S, out=w.tmp)
        fmax = float(np.where(stick, np.maximum(w.tmp[0], w.tmp[1]), np.abs(tS)).max())
        # the residual's error bound: |S - S_true| <= e componentwise, |t.S - t.S_true| <= sqrt(2) e
        e = 1.5 * (e_u + b_err)
        if e_u > 0.0 and fmax - e <= tol * scale < fmax + e:
            exact = True  # convergence undecided within the bound: the exact product decides
            continue
        converged = fmax + e <= tol * scale
        # Newton on a wrong set may not converge (elements slipping along their traction): update the
        # sets once the residual is small or Newton stalls
        stalled = fmax > STALL * fprev
        fprev = fmax
        if converged or (early_left > 0 and (fmax <= EARLY * scale or stalled)):
            # active-set update (as solve_tang); before convergence only the changes that the
            # residual cannot undo (margins of the residual's size), the rest once converged
            margin = 0.0 if converged else fmax
            if e_u > 0.0:
                # a slip element's direction test undecided within the bound: the exact product decides
                Sd = c * S[0] + s * S[1]
                if np.any(slip & (np.abs(Sd - (tol * scale + margin)) <= e)):
                    exact = True
                    continue
            over, wrong = set_violations(tau, theta, S, stick, g, tol * scale + margin, margin / cxx, (c, s))
            if over.any() or wrong.any():
                update_sets(tau, theta, stick, over, wrong)
                changed = np.flatnonzero(over | wrong)
                early_left -= not converged
                fprev = np.inf
                if it < max_newton:
                    continue
            if converged:
                break
        if it >= max_newton:
            break
        it += 1
        DL = c * S[0]
        DL += s * S[1]
        DL /= g
        np.negative(DL, out=DL)
        system = _NewtonSystem(apply_fast, precondition, stick, c, s, DL, cxx, cyy, w)
        # forcing term: Newton's error is quadratic, so no more accuracy than the residual (relative to
        # the slip scale) promises, and none beyond what the tolerance needs (in the spirit of
        # Eisenstat & Walker, SIAM J. Sci. Comput. 17, 1996)
        eta = max(min(ETA_MAX, fmax / scale), min(ETA_MAX, 0.1 * tol * scale / fmax), 1e-14)
        # right-hand side -F / cxx in the full space: -S on stick, -(t . S) t on slip
        rhs = np.where(stick, S, tS * ts)
        rhs *= -1.0 / cxx
        nh = int(np.count_nonzero(stick))
        maxiter = 10 * (m + nh) + 50
        x = system.cg(rhs, eta, maxiter)
        if x is None:
            # K is indefinite where elements slip along their traction (DL < 0) and C does not
            # outweigh it: the symmetric indefinite solver
            x = system.minres(rhs, eta, maxiter)
        np.add(tau, x, out=tau, where=stick)
        # damp large direction changes: the slip equation is only locally linear in theta
        x *= ts
        dth = x[0] + x[1]
        dth /= g
        np.minimum(dth, 0.5, out=dth)
        np.add(theta, np.maximum(dth, -0.5, out=dth), out=theta, where=slip)
    if it >= max_newton:
        raise TangentialSolveError(f"TANG did not converge in {max_newton} Newton iterations")
    S[:, stick] = 0.0
    return TangSolution(tau, S, stick, it, u, e_u)


class _Work:
    """Buffers of the Newton and Krylov loops for m contact elements (allocated once per solve); the
    products' input and output buffers in ``dtype`` (float32 for the fast products, float64 with the
    exact ones)."""

    def __init__(self, m, dtype=np.float32):
        self.in32 = np.empty(2 * m, dtype)
        self.out32 = np.empty(2 * m, dtype)
        self.in32v = self.in32.reshape(2, m)
        self.z, self.q, self.tmp, self.p, self.ts, self.A2, self.diag = (np.empty((2, m)) for _ in range(7))
        self.B, self.L, self.dsc = (np.empty(m) for _ in range(3))


class _NewtonSystem:
    r"""The Newton step's system :math:`K z = -F` solved in the full (2, m) space of tractions.

    The reduced unknowns :math:`z = Q^T x` are the traction changes of the stick elements and
    :math:`g_i\,\delta\theta_i` of the slip ones; with the orthonormal columns of Q,
    :math:`x = Q z` lies in the range of the projector :math:`\Pi = QQ^T` (identity on a stick element,
    :math:`t_it_i^T` on a slip one) and CG on :math:`Q K Q^T = \Pi C \Pi + \Lambda`
    (:math:`\Lambda = DL_i` on the slip elements) in that range is CG on K: the same iterates, dot
    products and norms. Each operation is then one elementwise expression over all elements
    (no gathers of the stick and slip sets), per element i
    :math:`(\Pi y)_i = (a_i y_{i1} + b_i y_{i2},\ b_i y_{i1} + c_i y_{i2})`.
    Scaled by :math:`1/C_{xx}` (C ~ 1e-13 m/Pa: MINRES' stopping test is not scale-free).
    The preconditioner: the restricted Strang inverse :math:`P^{-1}` seen through the projector,
    :math:`\Pi_d P^{-1} \Pi_d` with :math:`\Pi_d = D^{1/2}\Pi`, :math:`D = 1` on the stick elements and
    :math:`t^TC_0t / (t^TC_0t + DL)` on the slip ones (their own flexibility :math:`t^TC_0t` against
    the direction term DL of K); without stick elements (full slip, K dominated by its diagonal) or
    without ``precondition``, the inverse diagonal of K.
    """

    def __init__(self, fast, precondition, stick, c, s, DL, cxx, cyy, work):
        self.fast, self.prec, self.w = fast, precondition, work
        self.stick, self.c, self.s = stick, c, s
        f = 1.0 / cxx
        # projector coefficients per element: (a, c) in A2, b in B; Lambda in L; all times the scale f
        A2, B, L = work.A2, work.B, work.L
        np.multiply(s, s, out=A2[0])
        np.multiply(c, c, out=A2[1])
        t0 = A2[0] * cxx + A2[1] * cyy
        np.copyto(A2, 1.0, where=stick)
        A2 *= f
        np.multiply(s, c, out=B)
        B *= -f
        np.copyto(B, 0.0, where=stick)
        np.multiply(DL, f, out=L)
        np.copyto(L, 0.0, where=stick)
        self.A2, self.B, self.L = A2, B, L
        aDL = np.abs(DL)
        if precondition is None or not stick.any():
            diag = self.diag = work.diag
            np.divide(cxx, t0 + aDL, out=diag[0])
            np.copyto(diag[1], diag[0])
            np.copyto(diag[0], 1.0, where=stick)
            np.copyto(diag[1], cxx / cyy, where=stick)
        else:
            self.diag = None
            dsc = work.dsc
            t0 /= t0 + aDL
            np.sqrt(t0, out=dsc)
            np.copyto(dsc, 1.0, where=stick)
            self.dsc = dsc
            self.PA2 = A2 * (dsc * (cxx * cxx))
            self.PB = B * (dsc * (cxx * cxx))

    def matvec(self, p, q):
        """q = f (Pi C Pi + Lambda) p for p in the range of Pi (float32 product)."""
        w = self.w
        np.copyto(w.in32v, p, casting="same_kind")
        y = self.fast(w.in32v, w.out32)
        np.multiply(self.A2, y, out=q)
        np.multiply(self.B, y[::-1], out=w.tmp)
        q += w.tmp
        np.multiply(self.L, p, out=w.tmp)
        q += w.tmp
        return q

    def psolve(self, r, z):
        """z = the preconditioner applied to r (in the range of Pi)."""
        if self.diag is not None:
            return np.multiply(self.diag, r, out=z)
        w = self.w
        np.multiply(r, self.dsc, out=w.in32v)
        y = self.prec(w.in32v, w.out32)
        np.multiply(self.PA2, y, out=z)
        np.multiply(self.PB, y[::-1], out=w.tmp)
        z += w.tmp
        return z

    def cg(self, rhs, eta, maxiter):
        """Preconditioned CG from zero to ``||r|| < eta ||rhs||``, the iteration of ``scipy.sparse.linalg.cg``
        (same updates and stopping test) without its per-iteration wrappers; None if it did not converge.

        :meth:`matvec` and :meth:`psolve` inlined on local names (a few microseconds of Python per
        iteration, against some 20 us of products at the squeal loop's sizes)."""
        w = self.w
        atol2 = (eta * eta) * float(np.vdot(rhs, rhs))
        if atol2 == 0.0:
            return np.zeros_like(rhs)
        x = np.zeros_like(rhs)
        r = rhs.copy()
        p, q, z, tmp = w.p, w.q, w.z, w.tmp
        in32, in32v, out32 = w.in32, w.in32v, w.out32
        fast, prec, A2, B, L = self.fast, self.prec, self.A2, self.B, self.L
        diag = self.diag
        if diag is None:
            dsc, PA2, PB = self.dsc, self.PA2, self.PB
        vdot, mul, copyto = np.vdot, np.multiply, np.copyto
        rho_prev = None
        for _ in range(maxiter):
            if float(vdot(r, r)) < atol2:
                break
            # z = preconditioner r
            if diag is not None:
                mul(diag, r, out=z)
            else:
                mul(r, dsc, out=in32v)
                y = prec(in32v, out32)
                mul(PA2, y, out=z)
                mul(PB, y[::-1], out=tmp)
                z += tmp
            rho = float(vdot(r, z))
            if rho_prev is None:
                copyto(p, z)
            else:
                p *= rho / rho_prev
                p += z
            # q = f (Pi C Pi + Lambda) p
            copyto(in32v, p, casting="same_kind")
            y = fast(in32v, out32)
            mul(A2, y, out=q)
            mul(B, y[::-1], out=tmp)
            q += tmp
            mul(L, p, out=tmp)
            q += tmp
            alpha = rho / float(vdot(p, q))
            mul(p, alpha, out=tmp)
            x += tmp
            mul(q, alpha, out=tmp)
            r -= tmp
            rho_prev = rho
        else:
            return None
        # a non-finite iterate shows in the scalars it went through
        return x if rho_prev is None or (math.isfinite(rho_prev) and math.isfinite(alpha)) else None

    def minres(self, rhs, eta, maxiter):
        """MINRES (K indefinite) on the reduced unknowns :math:`z = Q^T x`; returns :math:`x = Q z`."""
        H, L = np.flatnonzero(self.stick), np.flatnonzero(~self.stick)
        nh, m = H.size, self.stick.size
        t = np.stack([-self.s[L], self.c[L]])

        def expand(z):
            x = np.zeros((2, m))
            x[:, H] = z[:2 * nh].reshape(2, nh)
            x[:, L] = t * z[2 * nh:]
            return x

        def reduce(x):
            return np.concatenate([x[0, H], x[1, H], (t * x[:, L]).sum(axis=0)])

        n = 2 * nh + L.size
        K = spla.LinearOperator((n, n), matvec=lambda z: reduce(self.matvec(expand(z), np.empty((2, m)))),
                                dtype=float)
        M = spla.LinearOperator((n, n), matvec=lambda r: reduce(self.psolve(expand(r), np.empty((2, m)))),
                                dtype=float)
        z, info = spla.minres(K, reduce(rhs), rtol=eta, maxiter=maxiter, M=M)
        if info < 0 or not np.all(np.isfinite(z)):
            raise TangentialSolveError("TANG: the Krylov solve of a Newton step failed")
        return expand(z)
