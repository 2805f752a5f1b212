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
