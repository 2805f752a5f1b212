r"""Taichi batch kernel: many independent SPOINT time histories at once.

Loop structure: the outermost loop runs over cases (parallel over CPU threads); the time loop and the
Newton iteration of each case run serially inside, in f64, with the recursive-convolution state of the
case in its own row of ``q``. The step is the same as :func:`kernels.contact.spoint.spoint_step` (which is the
ground truth this kernel is tested against), the friction curve is evaluated from its PCHIP Hermite
table, and the Green's functions of wheel + rail enter as one :class:`~kernels.dynamics.greens.ExponentialGreen`
per dynamics group.
"""


import taichi as ti

from .common import advance_state, record, reset_state

from ..contact.spoint import LINE_SEARCH_HALVINGS, NEWTON_MAX_ITER, NEWTON_RTOL, S_EPS

#: column layout of the per-case parameter array
PRM = ("V", "dt", "g1", "g2", "K", "N0", "delta0", "C_H", "Fs1", "Fs2", "Fs3",
       "g00", "g01", "g10", "g11", "mu_max", "seed")
NPRM = len(PRM)
#: SPOINT full slip: mu(s) within this fraction of the plateau (kernels.squeal.steppers.FULL_SLIP_FRACTION)
FULL_SLIP_FRACTION = 1.0 - 1e-3


@ti.func
def pchip_eval(cs: ti.template(), cm: ti.template(), cd: ti.template(), cn: ti.template(), ic: ti.i32,
               s: ti.f64):
    """(mu, dmu/ds) of curve ``ic`` at slip speed ``s >= 0``: cubic Hermite on its nodes, flat beyond."""
    n = cn[ic]
    mu = 0.0
    dmu = 0.0
    if s >= cs[ic, n - 1]:
        mu = cm[ic, n - 1]
    else:
        lo = 0
        hi = n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if cs[ic, mid] <= s:
                lo = mid
            else:
                hi = mid
        h = cs[ic, hi] - cs[ic, lo]
        t = (s - cs[ic, lo]) / h
        y0 = cm[ic, lo]
        y1 = cm[ic, hi]
        d0 = cd[ic, lo] * h
        d1 = cd[ic, hi] * h
        t2 = t * t
        t3 = t2 * t
        mu = (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * d0 + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * d1
        dmu = ((6 * t2 - 6 * t) * y0 + (3 * t2 - 4 * t + 1) * d0 + (-6 * t2 + 6 * t) * y1
               + (3 * t2 - 2 * t) * d1) / h
    return ti.Vector([mu, dmu])


@ti.func
def solve3(J, r):
    """x with J x = r, Gaussian elimination with partial pivoting (as LAPACK getrf/getrs).

    Only static indices are used (row swaps are unrolled), so no dynamic matrix indexing is needed.
    """
    A = J
    b = r
    for col in ti.static(range(3)):
        piv = col
        best = ti.abs(A[col, col])
        for row in ti.static(range(col + 1, 3)):
            if ti.abs(A[row, col]) > best:
                piv = row
                best = ti.abs(A[row, col])
        for row in ti.static(range(col + 1, 3)):
            if piv == row:
                for k in ti.static(range(3)):
                    tmp = A[col, k]
                    A[col, k] = A[row, k]
                    A[row, k] = tmp
                tmpb = b[col]
                b[col] = b[row]
                b[row] = tmpb
        for row in ti.static(range(col + 1, 3)):
            f = A[row, col] / A[col, col]
            for k in ti.static(range(col, 3)):
                A[row, k] -= f * A[col, k]
            b[row] -= f * b[col]
    x = ti.Vector([0.0, 0.0, 0.0])
    for ii in ti.static(range(3)):
        i = ti.static(2 - ii)
        acc = b[i]
        for k in ti.static(range(i + 1, 3)):
            acc -= A[i, k] * x[k]
        x[i] = acc / A[i, i]
    return x


@ti.func
def spoint_residual(F, Fp, h0: ti.f64, h1: ti.f64, xp0: ti.f64, V: ti.f64, dt: ti.f64, g1: ti.f64,
                    g2: ti.f64, a: ti.f64, delta0: ti.f64, C_H: ti.f64, Fs1: ti.f64, Fs2: ti.f64,
                    G00: ti.f64, G01: ti.f64, G10: ti.f64, G11: ti.f64, cs: ti.template(), cm: ti.template(),
                    cd: ti.template(), cn: ti.template(), ic: ti.i32):
    """[J | r | x | s] (3 x 6) of the SPOINT equations at F, as kernels.contact.spoint._residual."""
    d2 = F[1] - Fs1
    d3 = F[2] - Fs2
    x0 = h0 + G00 * d2 + G01 * d3
    x1 = h1 + G10 * d2 + G11 * d3
    delta = delta0 - x1
    s1 = V * g1 + a * (F[0] - Fp[0])
    s2 = V * g2 + (x0 - xp0) / dt + a * (F[1] - Fp[1])
    s = ti.sqrt(s1 * s1 + s2 * s2)
    q = 0.0
    dq = 0.0
    if s < S_EPS:
        q = pchip_eval(cs, cm, cd, cn, ic, 0.0)[1]
    else:
        md = pchip_eval(cs, cm, cd, cn, ic, s)
        q = md[0] / s
        dq = md[1] - md[0] / s
    f1 = q * s1
    f2 = q * s2
    dp = ti.max(delta, 0.0)
    D00 = q
    D01 = 0.0
    D11 = q
    if s >= S_EPS:
        e1 = s1 / s
        e2 = s2 / s
        D00 += dq * e1 * e1
        D01 = dq * e1 * e2
        D11 += dq * e2 * e2
    # ds/dF = [[a, 0, 0], [0, G00/dt + a, G01/dt]]
    S11 = G00 / dt + a
    S12 = G01 / dt
    sq = 1.5 * C_H * ti.sqrt(dp)
    M = ti.Matrix([[0.0] * 6 for _ in ti.static(range(3))])
    M[0, 0] = F[2] * D00 * a + 1.0
    M[0, 1] = F[2] * D01 * S11
    M[0, 2] = F[2] * D01 * S12 + f1
    M[1, 0] = F[2] * D01 * a
    M[1, 1] = F[2] * D11 * S11 + 1.0
    M[1, 2] = F[2] * D11 * S12 + f2
    M[2, 1] = sq * G10
    M[2, 2] = 1.0 + sq * G11
    M[0, 3] = F[0] + F[2] * f1
    M[1, 3] = F[1] + F[2] * f2
    M[2, 3] = F[2] - C_H * dp * ti.sqrt(dp)
    M[0, 4] = x0
    M[1, 4] = x1
    M[0, 5] = s1
    M[1, 5] = s2
    return M


@ti.kernel
def spoint_batch(n_steps: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 prm: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 group: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 curve: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 n_terms: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 terms: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 cs: ti.types.ndarray(dtype=ti.f64, ndim=2), cm: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 cd: ti.types.ndarray(dtype=ti.f64, ndim=2), cn: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 q: ti.types.ndarray(dtype=ti.f64, ndim=2),
                 tail: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 hist_index: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 hist: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 n_open: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 status: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Run every case; per case write the last ``tail.shape[1]`` steps of (F1, F2, F3, s1, s2,
    full_slip, open) into ``tail``, full histories for ``hist_index >= 0``, contact openings, status
    (1 done, 2 failed) and the failing step."""
    for c in range(n_steps.shape[0]):
        V = prm[c, 0]
        dt = prm[c, 1]
        g1 = prm[c, 2]
        g2 = prm[c, 3]
        a = prm[c, 4] / dt
        N0 = prm[c, 5]
        delta0 = prm[c, 6]
        C_H = prm[c, 7]
        Fs1 = prm[c, 9]
        Fs2 = prm[c, 10]
        G00 = prm[c, 11]
        G01 = prm[c, 12]
        G10 = prm[c, 13]
        G11 = prm[c, 14]
        mu_max = prm[c, 15]
        gi = group[c]
        ic = curve[c]
        nt = n_terms[gi]
        ns = n_steps[c]
        scale = ti.max(N0, 1.0)
        reset_state(q, c, nt)
        Fp = ti.Vector([prm[c, 8], Fs1, Fs2])
        xp0 = 0.0
        was_open = 0
        opened = 0
        st = 1
        h0 = 0.0  # history response at the coming step (zero state)
        h1 = 0.0
        for k in range(ns):
            F = Fp
            done = 0
            M = spoint_residual(F, Fp, h0, h1, xp0, V, dt, g1, g2, a, delta0, C_H, Fs1, Fs2, G00, G01, G10, G11,
                                cs, cm, cd, cn, ic)
            for it in range(NEWTON_MAX_ITER):
                J = ti.Matrix([[M[i, j] for j in ti.static(range(3))] for i in ti.static(range(3))])
                r = ti.Vector([M[0, 3], M[1, 3], M[2, 3]])
                step = solve3(J, -r)
                if ti.max(ti.abs(step[0]), ti.abs(step[1]), ti.abs(step[2])) <= NEWTON_RTOL * scale:
                    done = 1
                    break
                norm0 = r.norm()
                lam = 1.0
                Fn = F
                for _ls in range(LINE_SEARCH_HALVINGS + 1):
                    Fn = F + lam * step
                    if Fn[2] < 0.0:
                        Fn[2] = 0.0
                    M = spoint_residual(Fn, Fp, h0, h1, xp0, V, dt, g1, g2, a, delta0, C_H, Fs1, Fs2, G00, G01,
                                        G10, G11, cs, cm, cd, cn, ic)
                    rn = ti.Vector([M[0, 3], M[1, 3], M[2, 3]])
                    if rn.norm() < (1.0 - 1e-4 * lam) * norm0:
                        break
                    lam *= 0.5
                F = Fn
            x0 = M[0, 4]
            x1 = M[1, 4]
            s1 = M[0, 5]
            s2 = M[1, 5]
            if done == 0:
                st = 2
                fail_step[c] = k
                break
            d2 = F[1] - Fs1
            d3 = F[2] - Fs2
            if k == 0:
                d2 += prm[c, 16]
            h = advance_state(q, terms, c, gi, nt, d2, d3)
            h0 = h[0]
            h1 = h[1]
            is_open = 1 if F[2] <= 0.0 else 0
            if is_open == 1 and was_open == 0:
                opened += 1
            was_open = is_open
            smag = ti.sqrt(s1 * s1 + s2 * s2)
            slip = 1.0 if pchip_eval(cs, cm, cd, cn, ic, smag)[0] >= FULL_SLIP_FRACTION * mu_max else 0.0
            record(tail, hist, hist_index, c, k, ns, F, s1, s2, slip, is_open)
            Fp = F
            xp0 = x0
        n_open[c] = opened
        status[c] = st


# -- packer ------------------------------------------------------------------------------------------

def _pack_curves(friction):
    """Curve index per case and the PCHIP node tables (s, mu, d, n) of the distinct curves."""
    import numpy as np

    cur_list, cur_index, curve = [], {}, np.empty(len(friction), np.int32)
    for i, fr in enumerate(friction):
        if id(fr) not in cur_index:
            cur_index[id(fr)] = len(cur_list)
            cur_list.append(fr)
        curve[i] = cur_index[id(fr)]
    tables = [fr.pchip_table() for fr in cur_list]
    M = max(len(t[0]) for t in tables)
    cs, cm, cd = (np.zeros((len(tables), M)) for _ in range(3))
    cn = np.array([len(t[0]) for t in tables], np.int32)
    for k, (s, mu, d) in enumerate(tables):
        cs[k, :len(s)], cm[k, :len(s)], cd[k, :len(s)] = s, mu, d
    return curve, (cs, cm, cd, cn)


def pack_parameters(cases, dynamics, friction):
    """The per-case parameter array, columns :data:`PRM` (from :func:`kernels.contact.spoint.spoint_constants`)."""
    import numpy as np

    from ..contact.spoint import spoint_constants

    prm = np.zeros((len(cases), NPRM))
    for i, (c, d, fr) in enumerate(zip(cases, dynamics, friction)):
        k = spoint_constants(c, d.total.g0, fr)
        row = {"V": k.V, "dt": k.dt, "g1": k.gamma[0], "g2": k.gamma[1], "K": k.K, "N0": k.N0,
               "delta0": k.delta0, "C_H": k.C_H, "Fs1": k.F_static[0], "Fs2": k.F_static[1],
               "Fs3": k.F_static[2], "g00": k.g0[0, 0], "g01": k.g0[0, 1], "g10": k.g0[1, 0],
               "g11": k.g0[1, 1], "mu_max": fr.mu_max, "seed": c.seed_force}
        prm[i] = [row[name] for name in PRM]
    return prm


def run_batch(cases, dynamics, friction, n_tail, hist_ids, threads):
    """Run SPOINT ``cases`` (with their dynamics and friction curves) as one Taichi kernel call."""
    from .runtime import ensure_taichi
    from .common import KernelOutputs, pack_dynamics

    group, dyn_arrays, P = pack_dynamics(dynamics)
    curve, tables = _pack_curves(friction)
    prm = pack_parameters(cases, dynamics, friction)
    out = KernelOutputs(cases, n_tail, hist_ids, 4 * P)
    ensure_taichi(threads)
    spoint_batch(out.n_steps, prm, group, curve, *dyn_arrays, *tables, out.q, *out.arrays)
    return out.result(cases, "SPOINT Newton iteration did not converge")
