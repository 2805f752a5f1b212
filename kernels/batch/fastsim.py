r"""Taichi batch kernel: many independent transient-FASTSIM squeal time histories at once.

Loop for loop the algorithm of :func:`kernels.contact.fastsim.fastsim_transient` (uniform grid, three
flexibilities, parabolic bound, radial return; module docstring there) inside the squeal loop of
:mod:`kernels.squeal.steppers` (dynamics one step behind, Hertz ellipse following the load). The
numpy reference :func:`kernels.squeal.simulate.simulate` with ``model="fastsim"`` is the ground truth.
Outermost loop over cases (parallel), time loop inside; each case's displacement field lives in its
row of ``u``. Elements are updated from the trailing edge forward so that the shift by one element
(the contact rolls dx per step) can be done in place.
"""

import taichi as ti

from .common import advance_state, record, reset_state

#: column layout of the per-case parameter array
PRM = ("V", "dt", "gx", "gy", "gw", "mu", "N0", "delta0", "C_H", "a0", "b0", "G", "C11", "C22", "C23",
       "xmax", "ymax", "seed", "dx")
NPRM = len(PRM)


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

def pack_parameters(cases):
    """The per-case parameter array (columns :data:`PRM`) and the grid sizes (nx, ny) per case."""
    import numpy as np

    from ..squeal.steppers import FASTSIM_NY, fastsim_grid

    prm = np.zeros((len(cases), NPRM))
    grid_n = np.zeros((len(cases), 2), np.int32)
    for i, c in enumerate(cases):
        hz, (C11, C22, C23), xmax, ymax, nx = fastsim_grid(c)
        row = {"V": c.speed, "dt": c.dt, "gx": c.gx, "gy": c.gy, "gw": c.gw, "mu": c.mu, "N0": c.preload,
               "delta0": hz.delta, "C_H": hz.C_H, "a0": hz.a, "b0": hz.b, "G": c.material.G, "C11": C11,
               "C22": C22, "C23": C23, "xmax": xmax, "ymax": ymax, "seed": c.seed_force, "dx": c.dx}
        prm[i] = [row[name] for name in PRM]
        grid_n[i] = nx, FASTSIM_NY
    return prm, grid_n


def run_batch(cases, dynamics, friction, n_tail, hist_ids, threads):
    """Run transient-FASTSIM ``cases`` (with their dynamics; no friction curve) as one Taichi kernel call."""
    import numpy as np

    from .runtime import ensure_taichi
    from .common import KernelOutputs, pack_dynamics

    group, dyn_arrays, P = pack_dynamics(dynamics)
    prm, grid_n = pack_parameters(cases)
    out = KernelOutputs(cases, n_tail, hist_ids, 4 * P)
    u = np.zeros((len(cases), int(grid_n[:, 0].max()), int(grid_n[:, 1].max()), 2))
    ensure_taichi(threads)
    fastsim_batch(out.n_steps, prm, grid_n, group, *dyn_arrays, out.q, u, *out.arrays)
    return out.result(cases, "FASTSIM: the normal load grew the contact beyond its grid")
