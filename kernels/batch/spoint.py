r"""SPOINT as a batch model (:mod:`kernels.batch.common`): many independent SPOINT time histories at once.

The step is :func:`kernels.contact.spoint.spoint_step` (the ground truth this kernel is tested against):
Newton-Raphson on the residual of paper eqs. (3.3)-(3.4) with the analytic Jacobian, started from the
previous step's forces, a backtracking line search on :math:`|r|` (full step first, accepted when
:math:`|r_{new}| < (1 - 10^{-4}\lambda)|r|`, halved up to ``LINE_SEARCH_HALVINGS`` times, the last trial
taken anyway; compared here as squares), converged when the full correction is below
``NEWTON_RTOL * max(N0, 1)``, failed after ``NEWTON_MAX_ITER`` corrections. The correction is solved
by :func:`solve_jacobian` (the reference uses LAPACK's LU; the iteration's fixed point is the same, the
corrections agree to rounding).

Written for ``LANES`` cases at once: every lane runs the same residual evaluations in lock step, each
pass one trial point per lane, and a lane's Newton/line-search bookkeeping decides by selection what it
keeps; a lane that has converged keeps its solution while the others finish. So the arithmetic of a lane
is that of the scalar iteration (the same sequence of trial points), and the compiler can put the lanes
into SIMD registers. The friction curve is the numpy reference's PCHIP with an O(1) interval look-up
(:mod:`kernels.batch.friction_table`). The iteration is :func:`newton_lanes`, which SPOINT-T
(:mod:`kernels.batch.spoint_t`) shares with the load term of its slip.

Friction memory (:class:`kernels.contact.spoint.MemoryCurve`): a batch with a memory case is packed with
``dims = (steps, 1)`` and runs a kernel variant whose step multiplies the curve by the memory factor
:math:`R(s) = \theta m'/\mu_L(s) + 1 - \theta` (the local law :math:`\mu_L` per lane, :func:`law_lanes`)
and keeps the level :math:`m` per lane in the local state; a lane without memory there has
:math:`d_c = 0`, so :math:`\theta = 0`, :math:`R = 1`, :math:`R' = 0` exactly. A batch without memory cases
(``dims = (steps, 0)``) compiles the step without any of it: its arithmetic is the one before memory.
"""

import taichi as ti

from ..contact.spoint import (FULL_SLIP_FRACTION, LINE_SEARCH_HALVINGS, NEWTON_MAX_ITER, NEWTON_RTOL, S_EPS,
                              SUFFICIENT_DECREASE)
from ..contact.friction_law import KINDS, _LN2
from .common import Columns, lanes_of
from .friction_table import friction_lanes

NAME = "spoint"
#: cases per block (two AVX2 / one AVX-512 register of f64)
LANES = 8
#: per-case parameter columns (f64), from kernels.contact.spoint.spoint_constants
PRM = ("V", "dt", "g1", "g2", "K", "N0", "delta0", "C_H", "Fs1", "Fs2", "Fs3",
       "g00", "g01", "g10", "g11", "mu_max", "seed",
       # friction memory (read by the memory variant only): d_c (m), s_0 (m/s), the local law's mu_s, mu_k,
       # v (m/s), and the level at the start (the law at the rigid slip)
       "mem_d", "mem_s0", "law_mus", "law_muk", "law_v", "level0")
#: per-case integer columns: the row of the case's friction curve in the tables; the law's kind (index in
#: kernels.contact.friction_law.KINDS)
IPRM = ("curve", "law_kind")
C = Columns(PRM)
IC = Columns(IPRM)
#: the local state per lane: previous forces F1, F2, F3 and relative lateral displacement x2; with memory
#: the level m
_F1, _F2, _F3, _X2, _LEVEL = 0, 1, 2, 3, 4
_LINEAR, _RATIONAL = KINDS.index("linear"), KINDS.index("rational")


def STATE(dims):
    """Size of the local state (previous F1, F2, F3, x2 per lane, and the level m with memory, ``dims[1]``)."""
    return (5 if dims[1] else 4) * LANES


@ti.func
def init(cst: ti.template(), icst: ti.template(), ms: ti.template(), ftab: ti.template(), itab: ti.template(),
         dims: ti.template()):
    """Start every lane in its static state (steady creep forces, preload); return (F2, F3) of it."""
    for l in ti.static(range(LANES)):
        ms[_F1 * LANES + l] = cst[C.Fs1, l]
        ms[_F2 * LANES + l] = cst[C.Fs2, l]
        ms[_F3 * LANES + l] = cst[C.Fs3, l]
        ms[_X2 * LANES + l] = 0.0
        if ti.static(dims[1]):
            ms[_LEVEL * LANES + l] = cst[C.level0, l]
    return ti.Matrix.rows([lanes_of(cst, C.Fs2), lanes_of(cst, C.Fs3)])


@ti.func
def law_lanes(kind, mus, muk, v, s):
    r"""The local law :math:`\mu_L(s)` and :math:`\mu_L'(s)` of every lane (lane vectors; ``kind`` the index
    in ``KINDS`` of a falling kind), as :meth:`kernels.contact.friction_law.FrictionLaw.mu` and ``dmu_ds``:
    :math:`\mu_k + (\mu_s - \mu_k) f(s/v)`."""
    r = s / v
    one = ti.Vector([1.0] * LANES)
    zero = ti.Vector([0.0] * LANES)
    rp = 1.0 + r
    ex = ti.exp(-_LN2 * r)
    f = ti.select(kind == _LINEAR, ti.max(0.0, 1.0 - 0.5 * r), ti.select(kind == _RATIONAL, 1.0 / rp, ex))
    df = ti.select(kind == _LINEAR, ti.select(r < 2.0, -0.5 * one, zero),
                   ti.select(kind == _RATIONAL, -1.0 / (rp * rp), -_LN2 * ex))
    return muk + (mus - muk) * f, (mus - muk) / v * df


@ti.func
def memory_factor(d, s0, dt, level, L, dL, s):
    r"""The memory factor :math:`R = \theta m'/\mu_L + 1 - \theta`, its derivative :math:`R'` (s/m) and
    :math:`\theta` of every lane (:class:`kernels.contact.spoint.MemoryCurve`)."""
    se = ti.max(s, s0)
    den = d + dt * se
    theta = d / den
    dtheta = ti.select(s > s0, -d * dt / (den * den), 0.0 * s)
    R = theta * level / L + 1.0 - theta
    dR = dtheta * (level / L - 1.0) - theta * level * dL / (L * L)
    return R, dR, theta


@ti.func
def _state(ms: ti.template(), j: ti.template()):
    return ti.Vector([ms[j * LANES + l] for l in ti.static(range(LANES))])


@ti.func
def solve_jacobian(j00, j01, j02, j10, j11, j12, j21, j22, b0, b1, b2):
    r"""x with J x = b for the SPOINT Jacobian of every lane (lane vectors; :math:`J_{20} = 0`).

    The normal row is eliminated first, :math:`x_2 = (b_2 - J_{21} x_1)/J_{22}`, which is safe because
    :math:`J_{22} = 1 + \tfrac32 C_H \sqrt{\delta}\, g_{0,33} \ge 1` (the instantaneous vertical
    flexibility :math:`g_{0,33} \ge 0`, checked by the packer); the remaining 2 x 2 system is solved by
    Cramer's rule, forward stable for n = 2 (Higham, *Accuracy and Stability of Numerical Algorithms*,
    2002, sec. 1.10.1). One division on the critical path instead of the six of an LU solve; the Newton
    iteration's fixed point does not depend on how the correction is computed.
    """
    w = 1.0 / j22
    a01 = j01 - j02 * j21 * w
    a11 = j11 - j12 * j21 * w
    c0 = b0 - j02 * b2 * w
    c1 = b1 - j12 * b2 * w
    idet = 1.0 / (j00 * a11 - a01 * j10)
    x0 = (c0 * a11 - a01 * c1) * idet
    x1 = (j00 * c1 - j10 * c0) * idet
    return ti.Matrix.rows([x0, x1, (b2 - j21 * x1) * w])


@ti.func
def newton_lanes(cst: ti.template(), icst: ti.template(), C: ti.template(), IC: ti.template(), ms: ti.template(), h,
                 active, ftab: ti.template(), itab: ti.template(), dims: ti.template(), a, b1, b2,
                 load_term: ti.template(), memory: ti.template()):
    r"""The lock-step Newton iteration of a point model's step (module docstring), every lane, for the slip

    .. math::
        s_1 = V\gamma_1 + a\,(F_1 - F_1' - b_1 e_3), \qquad
        s_2 = V\gamma_2 + \frac{x_2 - x_2'}{\Delta t} + a\,(F_2 - F_2' - b_2 e_3), \qquad e_3 = F_3 - F_3',

    :math:`x_2 = h_0 + g_{00}(F_2 - F_{s2}) + g_{01}(F_3 - F_{s3})`, so that
    :math:`\partial s/\partial F = \begin{pmatrix} a & 0 & -a b_1 \\ 0 & g_{00}/\Delta t + a &
    g_{01}/\Delta t - a b_2 \end{pmatrix}`: SPOINT's slip (paper eq. 3.3) with :math:`b_t = 0`, SPOINT-T's
    (:func:`kernels.contact.spoint_t.step`) with :math:`b_t = \beta f_t'`.

    Parameters
    ----------
    cst, icst : template
        The model's per-lane constants (columns x lanes), named by its column sets ``C`` and ``IC`` (those of
        :data:`PRM` but ``K``, and ``curve``).
    ms, h, active, ftab, itab, dims
        As for :func:`step`.
    a : lane vector
        Tangential compliance over the time step, K/dt, m/(N s).
    b1, b2 : lane vectors
        Load-term coefficients :math:`b_t` (1); read only with ``load_term``.
    load_term : static bool
        False for SPOINT (:func:`step`): no arithmetic is spent on the term, so SPOINT's rounding is its own;
        True for SPOINT-T (:func:`kernels.batch.spoint_t.step`).
    memory : static bool
        Friction memory (SPOINT's, module docstring): the curve times the memory factor, and the level of
        the active lanes committed to ``ms`` after the step; False compiles none of it.

    Returns
    -------
    (7, LANES) matrix
        Rows F1, F2, F3 (N), s1, s2 (m/s), mu and ok (0 where the lane failed) at the accepted point; F and
        x2 of the active lanes are committed to ``ms``.
    """
    V = lanes_of(cst, C.V)
    dt = lanes_of(cst, C.dt)
    Vg1 = V * lanes_of(cst, C.g1)
    Vg2 = V * lanes_of(cst, C.g2)
    delta0 = lanes_of(cst, C.delta0)
    C_H = lanes_of(cst, C.C_H)
    Fs2 = lanes_of(cst, C.Fs2)
    Fs3 = lanes_of(cst, C.Fs3)
    g00 = lanes_of(cst, C.g00)
    g01 = lanes_of(cst, C.g01)
    g10 = lanes_of(cst, C.g10)
    g11 = lanes_of(cst, C.g11)
    tol = NEWTON_RTOL * ti.max(lanes_of(cst, C.N0), 1.0)
    curve = ti.Vector([icst[IC.curve, l] for l in ti.static(range(LANES))])
    d0 = ti.Vector([ftab[curve[l], 3] for l in ti.static(range(LANES))])  # mu'(0)
    h0 = ti.Vector([h[0, l] for l in ti.static(range(LANES))])
    h1 = ti.Vector([h[1, l] for l in ti.static(range(LANES))])
    Fp1 = _state(ms, _F1)
    Fp2 = _state(ms, _F2)
    Fp3 = _state(ms, _F3)
    xp0 = _state(ms, _X2)
    one = ti.Vector([1.0] * LANES)
    zero = ti.Vector([0.0] * LANES)
    # ds/dF = [[a, 0, S02], [0, S11, S12]]
    idt = 1.0 / dt
    S11 = g00 * idt + a
    S02 = zero
    S12 = g01 * idt
    if ti.static(load_term):
        S02 = -a * b1
        S12 = S12 - a * b2
    # friction memory: the lanes' laws and previous levels (zero-cost placeholders without memory)
    mem_d, mem_s0, lmus, lmuk, lv, lvl = zero, zero, zero, zero, one, zero
    lkind = ti.Vector([0] * LANES)
    if ti.static(memory):
        mem_d = lanes_of(cst, C.mem_d)
        mem_s0 = lanes_of(cst, C.mem_s0)
        lmus = lanes_of(cst, C.law_mus)
        lmuk = lanes_of(cst, C.law_muk)
        lv = lanes_of(cst, C.law_v)
        lvl = _state(ms, _LEVEL)
        lkind = ti.Vector([icst[IC.law_kind, l] for l in ti.static(range(LANES))])
    L_acc, th_acc = zero, zero
    # the accepted point, its residual, Jacobian row data, displacement, slip, mu; the correction
    F1, F2, F3 = Fp1, Fp2, Fp3
    x0, s1, s2, mu_acc = zero, zero, zero, zero
    st0, st1, st2 = zero, zero, zero
    norm0 = zero
    lam = one
    trials = ti.Vector([0] * LANES)  # failed trials of the running line search
    solves = ti.Vector([0] * LANES)
    done = 1 - active
    ok = ti.Vector([1] * LANES)
    first = 1
    while True:
        # trial point (the first pass: the previous step's forces)
        T1 = F1 + lam * st0
        T2 = F2 + lam * st1
        T3 = ti.max(F3 + lam * st2, 0.0)
        d2 = T2 - Fs2
        d3 = T3 - Fs3
        tx0 = h0 + g00 * d2 + g01 * d3
        tx1 = h1 + g10 * d2 + g11 * d3
        delta = delta0 - tx1
        u1 = T1 - Fp1
        u2 = T2 - Fp2
        if ti.static(load_term):  # - b_t (F3 - F3')
            e3 = T3 - Fp3
            u1 = u1 - b1 * e3
            u2 = u2 - b2 * e3
        ts1 = Vg1 + a * u1
        ts2 = Vg2 + (tx0 - xp0) * idt + a * u2
        s = ti.sqrt(ts1 * ts1 + ts2 * ts2)
        small = s < S_EPS
        md = friction_lanes(ftab, itab, curve, ti.select(small, zero, s), dims[0])
        mu = ti.Vector([md[0, l] for l in ti.static(range(LANES))])
        dmu = ti.Vector([md[1, l] for l in ti.static(range(LANES))])
        i_s = ti.select(small, zero, 1.0 / ti.select(small, one, s))
        L, th = zero, zero
        q, dq = zero, zero
        if ti.static(memory):
            # mu(s) R(s) and its derivative; at s ~ 0 the limit mu'(0) R(0) + mu(0) R'(0)
            se = ti.select(small, zero, s)
            L, dL = law_lanes(lkind, lmus, lmuk, lv, se)
            R, dR, th = memory_factor(mem_d, mem_s0, dt, lvl, L, dL, se)
            mum = mu * R
            q = ti.select(small, d0 * R + mu * dR, mum * i_s)
            dq = ti.select(small, zero, dmu * R + mu * dR - q)
        else:
            q = ti.select(small, d0, mu * i_s)
            dq = ti.select(small, zero, dmu - q)
        f1 = q * ts1
        f2 = q * ts2
        dp = ti.max(delta, 0.0)
        sdp = ti.sqrt(dp)
        e1 = ts1 * i_s
        e2 = ts2 * i_s
        D00 = q + dq * e1 * e1
        D01 = dq * e1 * e2
        D11 = q + dq * e2 * e2
        tr0 = T1 + T3 * f1
        tr1 = T2 + T3 * f2
        tr2 = T3 - C_H * dp * sdp
        nrm2 = tr0 * tr0 + tr1 * tr1 + tr2 * tr2
        sq = 1.5 * C_H * sdp
        # accept: the first pass, a sufficient decrease |r| < (1 - c lam) |r_0| (as squares), or the last halving
        shrink = 1.0 - SUFFICIENT_DECREASE * lam
        acc = (1 - done) * ti.cast((nrm2 < shrink * shrink * norm0) | (trials == LINE_SEARCH_HALVINGS), ti.i32)
        if first == 1:
            acc = 1 - done
            first = 0
        take = acc == 1
        F1 = ti.select(take, T1, F1)
        F2 = ti.select(take, T2, F2)
        F3 = ti.select(take, T3, F3)
        x0 = ti.select(take, tx0, x0)
        s1 = ti.select(take, ts1, s1)
        s2 = ti.select(take, ts2, s2)
        mu_acc = ti.select(take, mu, mu_acc)  # the curve's (full slip is its plateau, with memory too)
        if ti.static(memory):
            L_acc = ti.select(take, L, L_acc)
            th_acc = ti.select(take, th, th_acc)
        norm0 = ti.select(take, nrm2, norm0)  # |r|^2 at the accepted point
        # the Newton correction at the trial point (kept by the lanes that accept it); the F3 column is
        # T3 (D_t0 S02 + D_t1 S12) + f_t, and T3 D_t1 S12 + f_t without the load term (S02 = 0)
        J02 = T3 * (D00 * S02 + D01 * S12) if ti.static(load_term) else T3 * D01 * S12
        J12 = T3 * (D01 * S02 + D11 * S12) if ti.static(load_term) else T3 * D11 * S12
        x = solve_jacobian(T3 * D00 * a + 1.0, T3 * D01 * S11, J02 + f1,
                           T3 * D01 * a, T3 * D11 * S11 + 1.0, J12 + f2,
                           sq * g10, 1.0 + sq * g11, -tr0, -tr1, -tr2)
        n0 = ti.Vector([x[0, l] for l in ti.static(range(LANES))])
        n1 = ti.Vector([x[1, l] for l in ti.static(range(LANES))])
        n2 = ti.Vector([x[2, l] for l in ti.static(range(LANES))])
        st0 = ti.select(take, n0, st0)
        st1 = ti.select(take, n1, st1)
        st2 = ti.select(take, n2, st2)
        solves += acc
        converged = ti.cast(ti.max(ti.abs(n0), ti.abs(n1), ti.abs(n2)) <= tol, ti.i32)
        failed = acc * (1 - converged) * ti.cast(solves >= NEWTON_MAX_ITER, ti.i32)
        ok = ok * (1 - failed)
        done = done | (acc * converged) | failed
        restart = take | (done == 1)  # a done lane's lam stays 1 (no underflow while others search)
        lam = ti.select(restart, one, 0.5 * lam)
        trials = ti.select(restart, 0 * trials, trials + 1)
        n_done = 0
        for l in ti.static(range(LANES)):
            n_done += done[l]
        if n_done == LANES:
            break
    for l in ti.static(range(LANES)):
        if active[l] == 1:
            ms[_F1 * LANES + l] = F1[l]
            ms[_F2 * LANES + l] = F2[l]
            ms[_F3 * LANES + l] = F3[l]
            ms[_X2 * LANES + l] = x0[l]
            if ti.static(memory):  # FrictionLaw.relax at the accepted slip: the next step's level
                ms[_LEVEL * LANES + l] = th_acc[l] * lvl[l] + (1.0 - th_acc[l]) * L_acc[l]
    return ti.Matrix.rows([F1, F2, F3, s1, s2, mu_acc, ti.cast(ok, ti.f64)])


@ti.func
def step(cst: ti.template(), icst: ti.template(), ms: ti.template(), h, active, ftab: ti.template(),
         itab: ti.template(), dims: ti.template()):
    """One SPOINT step of every lane (module docstring); commits F and x2 of the active lanes to ``ms``."""
    a = lanes_of(cst, C.K) / lanes_of(cst, C.dt)
    zero = ti.Vector([0.0] * LANES)
    r = newton_lanes(cst, icst, C, IC, ms, h, active, ftab, itab, dims, a, zero, zero, False, dims[1])
    for l in ti.static(range(LANES)):  # full slip: mu at the saturation of the curve
        r[5, l] = ti.select(r[5, l] >= FULL_SLIP_FRACTION * cst[C.mu_max, l], 1.0, 0.0)
    return r


# -- packer ------------------------------------------------------------------------------------------

def checked_g0(dynamics, seen: dict):
    """``dynamics.total.g0``, checked once per dynamics (``seen``: id -> g0 of those already checked; cases
    sharing one dynamics share it): its vertical term must be >= 0, as :func:`solve_jacobian` divides by
    1 + 1.5 C_H sqrt(delta) g11."""
    g0 = seen.get(id(dynamics))
    if g0 is None:
        g0 = seen[id(dynamics)] = dynamics.total.g0
        if not g0[1, 1] >= 0.0:
            raise ValueError(f"Dynamics.total.g0[1, 1] = {g0[1, 1]!r} is not allowed: the instantaneous "
                             "vertical flexibility of wheel + rail must be >= 0 (a passive body)")
    return g0


def pack_parameters(cases, dynamics, friction):
    """The per-case parameter arrays (columns :data:`PRM` from :func:`kernels.contact.spoint.spoint_constants`,
    :data:`IPRM`), the friction tables, their look-up's forward steps and whether a case has memory (the
    kernel variant, ``dims[1]``). A case without memory has d_c = 0 (theta = 0: its lane's factor is 1)."""
    from ..contact.spoint import spoint_constants
    from .common import pack_columns
    from .friction_table import pack_friction

    for i, c in enumerate(cases):
        if c.local_friction.has_memory and c.local_friction.terms:  # law_lanes has one term
            raise ValueError(f"cases[{i}].friction_amplitude2 = {c.friction_amplitude2!r} is not allowed with "
                             f"friction_memory = {c.friction_memory!r} in SPOINT's batch kernel (kernels.batch.spoint: "
                             "a one-term law's memory only): must be 0, or run the case with the numpy reference "
                             "(kernels.simulate)")
    curve, ftab, itab, steps = pack_friction(friction)
    rows, g0s = [], {}
    for c, d, fr in zip(cases, dynamics, friction):
        g0 = checked_g0(d, g0s)
        k = spoint_constants(c, g0, fr)
        rows.append({"V": k.V, "dt": k.dt, "g1": k.gamma[0], "g2": k.gamma[1], "K": k.K, "N0": k.N0,
                     "delta0": k.delta0, "C_H": k.C_H, "Fs1": k.F_static[0], "Fs2": k.F_static[1],
                     "Fs3": k.F_static[2], "g00": k.g0[0, 0], "g01": k.g0[0, 1], "g10": k.g0[1, 0],
                     "g11": k.g0[1, 1], "mu_max": fr.mu_max, "seed": c.seed_force, **_memory_columns(c, k)})
    import numpy as np

    kinds = [{"curve": i, "law_kind": _law_kind(c)} for i, c in zip(curve, cases)]
    memory = int(any(c.local_friction.has_memory for c in cases))
    return (pack_columns(rows, PRM, np.float64), pack_columns(kinds, IPRM, np.int32), ftab, itab, steps, memory)


def _law_kind(case) -> int:
    law = case.local_friction
    return KINDS.index(law.kind) if law.has_memory else _LINEAR


def _memory_columns(case, k) -> dict:
    """The memory columns of a case: its law and starting level with memory; without, d_c = 0 and a
    constant law mu_s = mu_k = 1 (theta = 0, R = 1 exactly; s_0 = 1 keeps theta's 0 / (0 + dt s_0) defined)."""
    import numpy as np

    law = case.local_friction
    if not law.has_memory:
        return {"mem_d": 0.0, "mem_s0": 1.0, "law_mus": 1.0, "law_muk": 1.0, "law_v": 1.0, "level0": 1.0}
    return {"mem_d": law.memory_distance, "mem_s0": law.memory_velocity, "law_mus": law.mu_static,
            "law_muk": law.mu_kinetic, "law_v": law.velocity,
            "level0": float(law.mu(float(np.hypot(*(k.V * k.gamma)))))}


def run_batch(cases, dynamics, friction, n_tail, hist_ids, threads, n_window=None, sound=True):
    """Run SPOINT ``cases`` (with their dynamics and friction curves) as one Taichi kernel call."""
    import sys

    from .common import run_model

    prm, iprm, ftab, itab, steps, memory = pack_parameters(cases, dynamics, friction)
    return run_model(sys.modules[__name__], cases, dynamics, prm=prm, iprm=iprm, ftab=ftab, itab=itab,
                     dims=(steps, memory), n_tail=n_tail, hist_ids=hist_ids, threads=threads,
                     why="SPOINT Newton iteration did not converge", key=[c.n_steps for c in cases],
                     n_window=n_window, sound=sound)
