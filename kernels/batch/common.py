"""Pieces shared by the Taichi batch kernels: the recursive-convolution state update and the output
records. Layouts are set by :mod:`kernels.batch.simulate` (the packer) and documented here once.

* ``terms[group, TERM_COLUMNS * p + ...]``: per Green's-function term ``p`` of wheel + rail,
  ``z`` (re, im), then ``z R`` row by row (re, im) for (0,0), (0,1), (1,0), (1,1) — flat rows keep the
  inner loop to unit-stride loads;
* ``q[case, 4 p + (re_2, im_2, re_3, im_3)]``: the complex state per term and input direction;
* ``tail[case, k, :]`` = (F1, F2, F3, s1, s2, full_slip, open) of the last steps; ``hist[h, k, :]`` =
  (F1, F2, F3, s1, s2) over the whole run for the cases with ``hist_index >= 0``.
"""

import taichi as ti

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
