r"""SPOINT-T as a batch model (:mod:`kernels.batch.common`): many SPOINT-T time histories at once.

The step is :func:`kernels.contact.spoint_t.step` (the ground truth this kernel is tested against): this step's
constants, then SPOINT's lock-step Newton over ``LANES`` cases, :func:`kernels.batch.spoint.newton_lanes` (the
same trial points, line search, convergence test, Jacobian solve and PCHIP friction look-up) with its load term,
the slip of SPOINT-T,

.. math::
    s_t = V\gamma_t + \dot x_t + a\Big[F_t - F_t' - \beta f_t'\,(F_3 - F_3')\Big], \qquad
    a = \frac{K(\xi')}{\Delta t}, \quad f_t' = \frac{F_t'}{F_3'}, \quad \xi' = \min\Big(\frac{|f'|}{\mu_{max}}, 1\Big),

so :math:`\partial s_t/\partial F_3` gains the column :math:`-a\beta f_t'`. :math:`K(\xi')` and
:math:`\beta(\xi')` are the case's calibration tables (:class:`kernels.contact.spoint_t.SpointTCalibration`)
read once per step at the previous step's utilisation, by the rule of ``numpy.interp`` (linear between nodes,
the end values beyond them, the node value at a node), so the per-step constants are those of
:func:`kernels.contact.spoint_t.step_coefficients` to rounding. Full slip as in
:class:`kernels.squeal.steppers.SpointTStepper`: :math:`|F_t| / \max(F_3, 10^{-300}) \ge (1 - 10^{-3})\mu_{max}`
with :math:`F_3 > 0`.

Tables: ``ftab`` holds the friction curves' rows (:func:`kernels.batch.friction_table.pack_friction`), then
one row per distinct calibration: ``m`` nodes ``xi``, then per table (K, beta) ``m`` values and ``m`` interval
slopes :math:`(y_{j+1} - y_j)/(x_{j+1} - x_j)` (computed by numpy as ``numpy.interp`` computes them, so
bitwise its slopes, and the kernel has no division to do), ``m`` the largest node count plus one; a shorter
table is padded with ``xi = XI_PAD`` (above every utilisation, so the search never passes it) and its last
K and beta (so the slope to the pad is exactly 0 and the value beyond the last node is the last node's, as
in ``numpy.interp``).
"""

import taichi as ti

from ..contact.spoint import FULL_SLIP_FRACTION
from . import spoint as sp
from .common import Columns, lanes_of

NAME = "spoint-t"
LANES = sp.LANES
#: per-case parameter columns (f64), from kernels.contact.spoint_t.constants
PRM = ("V", "dt", "g1", "g2", "N0", "delta0", "C_H", "Fs1", "Fs2", "Fs3", "g00", "g01", "g10", "g11", "mu_max",
       "seed")
#: per-case integer columns: the rows of the case's friction curve and of its calibration in ``ftab``
IPRM = ("curve", "table")
C = Columns(PRM)
IC = Columns(IPRM)
#: utilisation of the padding nodes of a calibration row (the utilisation of a step is <= 1)
XI_PAD = 2.0


def STATE(dims):
    """Size of the local state: SPOINT's without memory (previous F1, F2, F3, x2 per lane)."""
    return 4 * LANES



@ti.func
def init(cst: ti.template(), icst: ti.template(), ms: ti.template(), ftab: ti.template(), itab: ti.template(),
         dims: ti.template()):
    """Start every lane in its static state (steady creep forces, preload); return (F2, F3) of it."""
    for l in ti.static(range(LANES)):
        ms[sp._F1 * LANES + l] = cst[C.Fs1, l]
        ms[sp._F2 * LANES + l] = cst[C.Fs2, l]
        ms[sp._F3 * LANES + l] = cst[C.Fs3, l]
        ms[sp._X2 * LANES + l] = 0.0
    return ti.Matrix.rows([lanes_of(cst, C.Fs2), lanes_of(cst, C.Fs3)])


@ti.func
def table_lanes(ftab: ti.template(), row, xi, m: ti.template()):
    r"""(K in m/N, :math:`\beta`) of each lane's calibration row at its utilisation ``xi`` in [0, 1] (lane
    vectors): ``numpy.interp`` on the row's nodes, :math:`\frac{y_{j+1} - y_j}{x_{j+1} - x_j}(\xi - x_j) + y_j`
    with :math:`x_j \le \xi < x_{j+1}` (so :math:`y_j` at a node), :math:`y_0` below the first."""
    W = ti.static(xi.n)
    K = ti.Vector([0.0] * W)
    beta = ti.Vector([0.0] * W)
    for l in ti.static(range(W)):
        r = row[l]
        x = xi[l]
        j = 0
        for k in ti.static(range(1, m - 1)):  # node m - 1 is always a pad, above any xi
            j += ti.select(x >= ftab[r, k], 1, 0)
        d = x - ftab[r, j]
        below = x < ftab[r, 0]
        for t in ti.static(range(2)):
            o = (2 * t + 1) * m
            y = ftab[r, o + m + j] * d + ftab[r, o + j]
            y = ti.select(below, ftab[r, o], y)
            if ti.static(t == 0):
                K[l] = y
            else:
                beta[l] = y
    return ti.Matrix.rows([K, beta])


@ti.func
def step(cst: ti.template(), icst: ti.template(), ms: ti.template(), h, active, ftab: ti.template(),
         itab: ti.template(), dims: ti.template()):
    """One SPOINT-T step of every lane (module docstring); commits F and x2 of the active lanes to ``ms``."""
    mu_max = lanes_of(cst, C.mu_max)
    Fp1 = sp._state(ms, sp._F1)
    Fp2 = sp._state(ms, sp._F2)
    Fp3 = sp._state(ms, sp._F3)
    one = ti.Vector([1.0] * LANES)
    zero = ti.Vector([0.0] * LANES)
    # this step's constants from the previous forces (an open contact has released its tractions)
    loaded = Fp3 > 0.0
    P3 = ti.select(loaded, Fp3, one)
    pf1 = ti.select(loaded, Fp1 / P3, zero)
    pf2 = ti.select(loaded, Fp2 / P3, zero)
    row = ti.Vector([icst[IC.table, l] for l in ti.static(range(LANES))])
    kb = table_lanes(ftab, row, ti.min(ti.sqrt(pf1 * pf1 + pf2 * pf2) / mu_max, 1.0), dims[1])
    a = ti.Vector([kb[0, l] for l in ti.static(range(LANES))]) / lanes_of(cst, C.dt)
    beta = ti.Vector([kb[1, l] for l in ti.static(range(LANES))])
    r = sp.newton_lanes(cst, icst, C, IC, ms, h, active, ftab, itab, dims, a, beta * pf1, beta * pf2, True,
                        False)
    for l in ti.static(range(LANES)):  # full slip: the utilisation of the accepted forces
        F3 = r[2, l]
        util = ti.sqrt(r[0, l] * r[0, l] + r[1, l] * r[1, l]) / ti.max(F3, 1e-300)
        r[5, l] = ti.select((F3 > 0.0) & (util >= FULL_SLIP_FRACTION * mu_max[l]), 1.0, 0.0)
    return r


# -- packer ------------------------------------------------------------------------------------------

def pack_tables(calibrations):
    """Calibration row per entry of ``calibrations`` (entries holding the same object share a row), the rows
    (module docstring) and their node count ``m``."""
    import numpy as np

    rows, index, table = [], {}, np.empty(len(calibrations), np.int32)
    for i, cal in enumerate(calibrations):
        if id(cal) not in index:
            index[id(cal)] = len(rows)
            rows.append(cal)
        table[i] = index[id(cal)]
    m = max(len(cal.xi) for cal in rows) + 1
    out = np.zeros((len(rows), 5 * m))
    for r, cal in enumerate(rows):
        n = len(cal.xi)
        x = np.full(m, XI_PAD)
        x[:n] = cal.xi
        out[r, :m] = x
        for t, y in enumerate((cal.K, cal.beta)):
            o = (2 * t + 1) * m
            yp = np.full(m, y[-1])
            yp[:n] = y
            out[r, o:o + m] = yp
            # numpy.interp's slopes, bitwise; 0 from the last node on (the pads repeat its value)
            out[r, o + m:o + m + n - 1] = np.diff(y) / np.diff(cal.xi)
    return table, out, m


def pack_parameters(cases, dynamics, friction, calibrations):
    """The per-case parameter arrays (columns :data:`PRM` from :func:`kernels.contact.spoint_t.constants`,
    :data:`IPRM`), the friction and calibration tables in one ``ftab`` (module docstring), ``itab`` and the
    static sizes (friction look-up's forward steps, calibration nodes ``m``)."""
    import numpy as np

    from ..contact.spoint_t import constants
    from .common import pack_columns
    from .friction_table import pack_friction

    curve, fr_tab, itab, steps = pack_friction(friction)
    table, cal_tab, m = pack_tables(calibrations)
    ftab = np.zeros((len(fr_tab) + len(cal_tab), max(fr_tab.shape[1], cal_tab.shape[1])))
    ftab[:len(fr_tab), :fr_tab.shape[1]] = fr_tab
    ftab[len(fr_tab):, :cal_tab.shape[1]] = cal_tab
    rows, checked, g0s = [], set(), {}
    for c, d, fr, cal in zip(cases, dynamics, friction, calibrations):
        g0 = sp.checked_g0(d, g0s)
        # the friction curve and the calibration checked against the case once per (curve, calibration, key)
        key = (id(fr), id(cal), c.friction_key)
        k = constants(c, cal, g0, fr, checked=key in checked)
        checked.add(key)
        rows.append({"V": k.V, "dt": k.dt, "g1": k.gamma[0], "g2": k.gamma[1], "N0": k.N0, "delta0": k.delta0,
                     "C_H": k.C_H, "Fs1": k.F_static[0], "Fs2": k.F_static[1], "Fs3": k.F_static[2],
                     "g00": k.g0[0, 0], "g01": k.g0[0, 1], "g10": k.g0[1, 0], "g11": k.g0[1, 1],
                     "mu_max": k.mu_max, "seed": c.seed_force})
    irows = [{"curve": int(i), "table": len(fr_tab) + int(t)} for i, t in zip(curve, table)]
    return pack_columns(rows, PRM, np.float64), pack_columns(irows, IPRM, np.int32), ftab, itab, (steps, m)


def run_batch(cases, dynamics, friction, n_tail, hist_ids, threads, calibrations=None, n_window=None,
              sound=True):
    """Run SPOINT-T ``cases`` (with their dynamics and friction curves) as one Taichi kernel call.

    ``calibrations``: one :class:`kernels.contact.spoint_t.SpointTCalibration` per case; default each case's
    own, :func:`kernels.contact.spoint_t_calibration.calibration_for` (derived from CONTACT once per
    ``Case.friction_key``, cached; cases sharing a key share the object, so one table row).
    """
    import sys

    from ..contact.spoint_t_calibration import calibration_for
    from .common import run_model

    if calibrations is None:
        calibrations = [calibration_for(c) for c in cases]
    calibrations = list(calibrations)
    if len(calibrations) != len(cases):
        raise ValueError(f"calibrations has {len(calibrations)} entries: must have one per case ({len(cases)})")
    prm, iprm, ftab, itab, dims = pack_parameters(cases, dynamics, friction, calibrations)
    return run_model(sys.modules[__name__], cases, dynamics, prm=prm, iprm=iprm, ftab=ftab, itab=itab, dims=dims,
                     n_tail=n_tail, hist_ids=hist_ids, threads=threads,
                     why="SPOINT-T Newton iteration did not converge", key=[c.n_steps for c in cases],
                     n_window=n_window, sound=sound)
