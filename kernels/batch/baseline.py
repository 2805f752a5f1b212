r"""The batch kernels as they were before issue 20 (one case per thread, scalar code), kept verbatim
for the same-run comparison of ``benchmarks/bench_batch.py --baseline``. Temporary: remove this module
once the issue-20 kernels (:mod:`kernels.batch.spoint`, :mod:`kernels.batch.fastsim`) have landed.

``BASELINE_RUNNERS[model]`` has the signature of the registry's batch runners.
"""

import taichi as ti

from ..contact.spoint import LINE_SEARCH_HALVINGS, NEWTON_MAX_ITER, NEWTON_RTOL, S_EPS

# -- common pieces --------------------------------------------------------------------------------



TERM_COLUMNS = 10


@ti.func
def advance_state(q: ti.template(), terms: ti.template(), c: ti.i32, gi: ti.i32, nt: ti.i32, d2: ti.f64,
                  d3: ti.f64):
    r"""Commit the force change (d2, d3) of this step: :math:`q_p \leftarrow z_p q_p + \Delta F`, and return
    the history response of the next step, :math:`\mathrm{Re}\sum_p z_p R_p q_p` (one pass over the terms)."""
    h0 = 0.0
    h1 = 0.0
    for p in range(nt):
        t0 = TERM_COLUMNS * p
        zr = terms[gi, t0]
        zi = terms[gi, t0 + 1]
        qa0 = q[c, 4 * p]
        qb0 = q[c, 4 * p + 1]
        qa1 = q[c, 4 * p + 2]
        qb1 = q[c, 4 * p + 3]
        n0 = zr * qa0 - zi * qb0 + d2
        m0 = zr * qb0 + zi * qa0
        n1 = zr * qa1 - zi * qb1 + d3
        m1 = zr * qb1 + zi * qa1
        q[c, 4 * p] = n0
        q[c, 4 * p + 1] = m0
        q[c, 4 * p + 2] = n1
        q[c, 4 * p + 3] = m1
        h0 += terms[gi, t0 + 2] * n0 - terms[gi, t0 + 3] * m0 + terms[gi, t0 + 4] * n1 - terms[gi, t0 + 5] * m1
        h1 += terms[gi, t0 + 6] * n0 - terms[gi, t0 + 7] * m0 + terms[gi, t0 + 8] * n1 - terms[gi, t0 + 9] * m1
    return ti.Vector([h0, h1])


@ti.func
def reset_state(q: ti.template(), c: ti.i32, nt: ti.i32):
    for p in range(4 * nt):
        q[c, p] = 0.0


@ti.func
def record(tail: ti.template(), hist: ti.template(), hist_index: ti.template(), c: ti.i32, k: ti.i32,
           ns: ti.i32, F, s1: ti.f64, s2: ti.f64, slip: ti.f64, is_open: ti.i32):
    """Write step ``k`` of case ``c`` into the tail (last ``tail.shape[1]`` steps) and, if kept, its history."""
    kt = k - (ns - tail.shape[1])
    if kt >= 0:
        tail[c, kt, 0] = F[0]
        tail[c, kt, 1] = F[1]
        tail[c, kt, 2] = F[2]
        tail[c, kt, 3] = s1
        tail[c, kt, 4] = s2
        tail[c, kt, 5] = slip
        tail[c, kt, 6] = ti.cast(is_open, ti.f64)
    hi = hist_index[c]
    if hi >= 0:
        hist[hi, k, 0] = F[0]
        hist[hi, k, 1] = F[1]
        hist[hi, k, 2] = F[2]
        hist[hi, k, 3] = s1
        hist[hi, k, 4] = s2


# -- numpy side: packing the inputs, allocating and reading the outputs --------------------------------

def pack_dynamics(dynamics):
    """Group index per case and the padded term arrays ``(n_terms, terms)`` of the distinct dynamics.

    ``dynamics``: one :class:`kernels.dynamics.case.Dynamics` per case; cases holding the same object
    share a group (one ExponentialGreen of wheel + rail each).
    """
    import numpy as np

    dyn_list, dyn_index, group = [], {}, np.empty(len(dynamics), np.int32)
    for i, d in enumerate(dynamics):
        if id(d) not in dyn_index:
            dyn_index[id(d)] = len(dyn_list)
            dyn_list.append(d)
        group[i] = dyn_index[id(d)]
    totals = [d.total for d in dyn_list]
    P = max(1, max(g.n_terms for g in totals))
    n_terms = np.array([g.n_terms for g in totals], np.int32)
    # flat rows (one per group) keep the kernel's inner loop to unit-stride loads
    terms = np.zeros((len(totals), TERM_COLUMNS * P))
    for gi, g in enumerate(totals):
        zR = (g.z[:, None, None] * g.R).reshape(g.n_terms, 4)  # the history at step k uses z R q_{k-1}
        block = np.zeros((g.n_terms, TERM_COLUMNS))
        block[:, 0], block[:, 1] = g.z.real, g.z.imag
        block[:, 2::2], block[:, 3::2] = zR.real, zR.imag
        terms[gi, :block.size] = block.ravel()
    return group, (n_terms, terms), P


class KernelOutputs:
    """The output arrays every batch kernel fills (layout in the module docstring), and their reading."""

    def __init__(self, cases, n_tail: int, hist_ids, n_state: int):
        import numpy as np

        n = len(cases)
        self.n_steps = np.array([c.n_steps for c in cases], np.int32)
        self.hist_ids = list(hist_ids)
        self.hist_index = np.full(n, -1, np.int32)
        for j, h in enumerate(self.hist_ids):
            self.hist_index[h] = j
        self.hist = np.zeros((max(1, len(self.hist_ids)), int(self.n_steps.max()) if self.hist_ids else 1, 5))
        self.tail = np.zeros((n, n_tail, 7))
        self.q = np.zeros((n, n_state))
        self.n_open = np.zeros(n, np.int32)
        self.status = np.zeros(n, np.int32)
        self.fail_step = np.full(n, -1, np.int32)

    @property
    def arrays(self) -> tuple:
        """(tail, hist_index, hist, n_open, status, fail_step): the kernels' trailing arguments."""
        return self.tail, self.hist_index, self.hist, self.n_open, self.status, self.fail_step

    def result(self, cases, why: str):
        """The :class:`kernels.batch.simulate.BatchRun`; a failed case's reason is ``why`` at its step."""
        from .simulate import BatchRun

        reason = ["" if self.status[i] == 1 else
                  f"{why} at step {self.fail_step[i]} (t = {self.fail_step[i] * c.dt:.6g} s)"
                  for i, c in enumerate(cases)]
        hist = {h: self.hist[j, :self.n_steps[h]].copy() for j, h in enumerate(self.hist_ids)
                if self.status[h] == 1}
        return BatchRun(self.status, reason, self.tail, self.n_open, hist)


# -- SPOINT --------------------------------------------------------------------------------------






#: column layout of the per-case parameter array
SPOINT_PRM = ("V", "dt", "g1", "g2", "K", "N0", "delta0", "C_H", "Fs1", "Fs2", "Fs3",
       "g00", "g01", "g10", "g11", "mu_max", "seed")
SPOINT_NPRM = len(SPOINT_PRM)
#: SPOINT full slip: mu(s) within this fraction of the plateau (kernels.squeal.simulate.full_slip_flag)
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


def spoint_pack_parameters(cases, dynamics, friction):
    """The per-case parameter array, columns :data:`PRM` (from :func:`kernels.squeal.simulate.spoint_constants`)."""
    import numpy as np

    from ..squeal.simulate import spoint_constants

    prm = np.zeros((len(cases), SPOINT_NPRM))
    for i, (c, d, fr) in enumerate(zip(cases, dynamics, friction)):
        k = spoint_constants(c, d, fr)
        row = {"V": k.V, "dt": k.dt, "g1": k.gamma[0], "g2": k.gamma[1], "K": k.K, "N0": k.N0,
               "delta0": k.delta0, "C_H": k.C_H, "Fs1": k.F_static[0], "Fs2": k.F_static[1],
               "Fs3": k.F_static[2], "g00": k.g0[0, 0], "g01": k.g0[0, 1], "g10": k.g0[1, 0],
               "g11": k.g0[1, 1], "mu_max": fr.mu_max, "seed": c.seed_force}
        prm[i] = [row[name] for name in SPOINT_PRM]
    return prm


def spoint_run_batch(cases, dynamics, friction, n_tail, hist_ids, threads):
    """Run SPOINT ``cases`` (with their dynamics and friction curves) as one Taichi kernel call."""
    from .runtime import ensure_taichi

    group, dyn_arrays, P = pack_dynamics(dynamics)
    curve, tables = _pack_curves(friction)
    prm = spoint_pack_parameters(cases, dynamics, friction)
    out = KernelOutputs(cases, n_tail, hist_ids, 4 * P)
    ensure_taichi(threads)
    spoint_batch(out.n_steps, prm, group, curve, *dyn_arrays, *tables, out.q, *out.arrays)
    return out.result(cases, "SPOINT Newton iteration did not converge")


# -- transient FASTSIM ----------------------------------------------------------------------------




#: column layout of the per-case parameter array
FASTSIM_PRM = ("V", "dt", "gx", "gy", "gw", "mu", "N0", "delta0", "C_H", "a0", "b0", "G", "C11", "C22", "C23",
       "xmax", "ymax", "seed", "dx")
FASTSIM_NPRM = len(FASTSIM_PRM)


@ti.func
def fastsim_step(c, u: ti.template(), nx: ti.i32, ny: ti.i32, N: ti.f64, N0: ti.f64, a0: ti.f64,
                 b0: ti.f64, G: ti.f64, C11: ti.f64, C22: ti.f64, C23: ti.f64, mu: ti.f64, gx: ti.f64,
                 gy: ti.f64, gw: ti.f64, dx: ti.f64, xmax: ti.f64, ymax: ti.f64):
    """One transient FASTSIM step of case ``c`` in place on ``u[c]``; returns (F1, F2, adhesion count)."""
    scale = ti.pow(N / N0, 1.0 / 3.0)
    a = a0 * scale
    b = b0 * scale
    L1 = 8.0 * a / (3.0 * C11 * G)
    L2 = 8.0 * a / (3.0 * C22 * G)
    L3 = ti.math.pi * a * ti.sqrt(a / b) / (4.0 * C23 * G)
    dy = 2.0 * ymax / ny
    dA = dx * dy
    total = 0.0
    for j in range(ny):
        yj = -ymax + (j + 0.5) * dy
        for i in range(nx):
            xi = xmax - (i + 0.5) * dx
            total += ti.max(1.0 - (xi / a) ** 2 - (yj / b) ** 2, 0.0) * dA
    F1 = 0.0
    F2 = 0.0
    n_adh = 0
    for j in range(ny):
        yj = -ymax + (j + 0.5) * dy
        aj = a * ti.sqrt(ti.max(1.0 - (yj / b) ** 2, 0.0))
        w1 = gx - gw * yj * (L1 / L3)
        for ii in range(nx):
            i = nx - 1 - ii
            xi = xmax - (i + 0.5) * dx
            shp = ti.max(1.0 - (xi / a) ** 2 - (yj / b) ** 2, 0.0)
            up1 = 0.0
            up2 = 0.0
            if i > 0:
                up1 = u[c, i - 1, j, 0]
                up2 = u[c, i - 1, j, 1]
            ell = 0.0
            if shp > 0.0:
                ell = ti.min(ti.max(aj - xi, 0.0), dx)
            xm = xi + 0.5 * ell
            w2 = gy + gw * xm * (L2 / L3)
            pt1 = (up1 - ell * w1) / L1
            pt2 = (up2 - ell * w2) / L2
            bound = mu * shp * (N / total)
            mag = ti.sqrt(pt1 * pt1 + pt2 * pt2)
            k = 1.0
            if mag > bound:
                k = bound / mag
            elif shp > 0.0:
                n_adh += 1
            p1 = k * pt1
            p2 = k * pt2
            u[c, i, j, 0] = L1 * p1
            u[c, i, j, 1] = L2 * p2
            F1 += p1 * dA
            F2 += p2 * dA
    return ti.Vector([F1, F2, ti.cast(n_adh, ti.f64)])


@ti.kernel
def fastsim_batch(n_steps: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  prm: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  grid_n: ti.types.ndarray(dtype=ti.i32, ndim=2),
                  group: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  n_terms: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  terms: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  q: ti.types.ndarray(dtype=ti.f64, ndim=2),
                  u: ti.types.ndarray(dtype=ti.f64, ndim=4),
                  tail: ti.types.ndarray(dtype=ti.f64, ndim=3),
                  hist_index: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  hist: ti.types.ndarray(dtype=ti.f64, ndim=3),
                  n_open: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  status: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Run every case (status 1 done, 2 failed: the load grew the contact beyond its grid)."""
    for c in range(n_steps.shape[0]):
        V = prm[c, 0]
        gx = prm[c, 2]
        gy = prm[c, 3]
        gw = prm[c, 4]
        mu = prm[c, 5]
        N0 = prm[c, 6]
        delta0 = prm[c, 7]
        C_H = prm[c, 8]
        a0 = prm[c, 9]
        b0 = prm[c, 10]
        G = prm[c, 11]
        C11 = prm[c, 12]
        C22 = prm[c, 13]
        C23 = prm[c, 14]
        xmax = prm[c, 15]
        ymax = prm[c, 16]
        dx = prm[c, 18]
        nx = grid_n[c, 0]
        ny = grid_n[c, 1]
        gi = group[c]
        nt = n_terms[gi]
        ns = n_steps[c]
        reset_state(q, c, nt)
        for i in range(nx):
            for j in range(ny):
                u[c, i, j, 0] = 0.0
                u[c, i, j, 1] = 0.0
        # static start: roll over the grid once at the preload and the rigid creepage
        Fs = ti.Vector([0.0, 0.0, 0.0])
        for _ in range(nx + 1):
            Fs = fastsim_step(c, u, nx, ny, N0, N0, a0, b0, G, C11, C22, C23, mu, gx, gy, gw, dx, xmax, ymax)
        Fs2 = Fs[1]
        xp0 = 0.0
        was_open = 0
        opened = 0
        st = 1
        h0 = 0.0  # history response at the coming step (zero state)
        h1 = 0.0
        for k in range(ns):
            x0 = h0
            x1 = h1
            dx2 = x0 - xp0
            delta = delta0 - x1
            N = 0.0
            if delta > 0.0:
                N = C_H * delta * ti.sqrt(delta)
            F = ti.Vector([0.0, 0.0, 0.0])
            slip = 0.0
            if N > 0.0:
                scale = ti.pow(N / N0, 1.0 / 3.0)
                if a0 * scale > xmax or b0 * scale > ymax:
                    st = 2
                    fail_step[c] = k
                    break
                r = fastsim_step(c, u, nx, ny, N, N0, a0, b0, G, C11, C22, C23, mu, gx, gy + dx2 / dx, gw,
                                 dx, xmax, ymax)
                F = ti.Vector([r[0], r[1], N])
                if r[2] == 0.0:
                    slip = 1.0
            else:
                for i in range(nx):
                    for j in range(ny):
                        u[c, i, j, 0] = 0.0
                        u[c, i, j, 1] = 0.0
            d2 = F[1] - Fs2
            d3 = F[2] - N0
            if k == 0:
                d2 += prm[c, 17]
            h = advance_state(q, terms, c, gi, nt, d2, d3)
            h0 = h[0]
            h1 = h[1]
            is_open = 1 if F[2] <= 0.0 else 0
            if is_open == 1 and was_open == 0:
                opened += 1
            was_open = is_open
            s1 = V * gx
            s2 = V * (gy + dx2 / dx)
            record(tail, hist, hist_index, c, k, ns, F, s1, s2, slip, is_open)
            xp0 = x0
        n_open[c] = opened
        status[c] = st


# -- packer ------------------------------------------------------------------------------------------

def fastsim_pack_parameters(cases):
    """The per-case parameter array (columns :data:`PRM`) and the grid sizes (nx, ny) per case."""
    import numpy as np

    from ..squeal.multipoint import FASTSIM_NY, fastsim_grid

    prm = np.zeros((len(cases), FASTSIM_NPRM))
    grid_n = np.zeros((len(cases), 2), np.int32)
    for i, c in enumerate(cases):
        hz, (C11, C22, C23), xmax, ymax, nx = fastsim_grid(c)
        row = {"V": c.speed, "dt": c.dt, "gx": c.gx, "gy": c.gy, "gw": c.gw, "mu": c.mu, "N0": c.preload,
               "delta0": hz.delta, "C_H": hz.C_H, "a0": hz.a, "b0": hz.b, "G": c.material.G, "C11": C11,
               "C22": C22, "C23": C23, "xmax": xmax, "ymax": ymax, "seed": c.seed_force, "dx": c.dx}
        prm[i] = [row[name] for name in FASTSIM_PRM]
        grid_n[i] = nx, FASTSIM_NY
    return prm, grid_n


def fastsim_run_batch(cases, dynamics, friction, n_tail, hist_ids, threads):
    """Run transient-FASTSIM ``cases`` (with their dynamics; no friction curve) as one Taichi kernel call."""
    import numpy as np

    from .runtime import ensure_taichi

    group, dyn_arrays, P = pack_dynamics(dynamics)
    prm, grid_n = fastsim_pack_parameters(cases)
    out = KernelOutputs(cases, n_tail, hist_ids, 4 * P)
    u = np.zeros((len(cases), int(grid_n[:, 0].max()), int(grid_n[:, 1].max()), 2))
    ensure_taichi(threads)
    fastsim_batch(out.n_steps, prm, grid_n, group, *dyn_arrays, out.q, u, *out.arrays)
    return out.result(cases, "FASTSIM: the normal load grew the contact beyond its grid")


BASELINE_RUNNERS = {"spoint": spoint_run_batch, "fastsim": fastsim_run_batch}
