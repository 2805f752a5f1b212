r"""Transient FASTSIM as a batch model (:mod:`kernels.batch.common`): many squeal time histories at once.

Loop for loop the algorithm of :func:`kernels.contact.fastsim.fastsim_transient` (uniform grid, three
flexibilities, parabolic bound, radial return; module docstring there) inside the squeal loop of
:class:`kernels.squeal.steppers.FastsimStepper` (dynamics one step behind, Hertz ellipse following the load,
:math:`N = C_H \langle\delta\rangle^{3/2}`, :math:`a, b \propto (N/N_0)^{1/3}`). The numpy reference
:func:`kernels.squeal.simulate.simulate` with ``model="fastsim"`` is the ground truth.

One case per block (``LANES = 1``); the SIMD width is the strips: the ``FASTSIM_NY`` strips of an
element row are independent (the transient memory of element (i, j) is element (i - 1, j) of the previous
step), so each row is one straight line of strip-wise arithmetic the compiler vectorises. The
displacement field lives in the kernel's local memory, ``u[(2 (i + 1) + component) * NY + j]`` after a
row of zeros (the fresh material ahead of the leading edge, so no row needs a branch), and rows are
updated from the trailing edge forward so that the shift by one element (the contact rolls dx per step)
is done in place.
"""

import taichi as ti

from ..squeal.steppers import FASTSIM_NY
from .common import Columns

NAME = "fastsim"
LANES = 1
NY = FASTSIM_NY
#: per-case parameter columns (f64), from kernels.squeal.steppers.fastsim_grid
PRM = ("V", "dt", "gx", "gy", "gw", "mu", "N0", "delta0", "C_H", "a0", "b0", "G", "C11", "C22", "C23",
       "xmax", "ymax", "seed", "dx")
#: per-case integer columns: elements along rolling
IPRM = ("nx",)
C = Columns(PRM)
IC = Columns(IPRM)
#: grid rows are padded to a multiple of this (the static size of the local field)
NX_PAD = 8
#: the local state after the field: the previous step's lateral displacement x2
_X2 = 0
#: strips per SIMD chunk of a row
CHUNK = 4
#: (first strip, end, the strip nearest the centre line) of each chunk: a chunk is inside the ellipse
#: somewhere iff that strip is
_CHUNKS = tuple((j0, min(j0 + CHUNK, NY), min(range(j0, min(j0 + CHUNK, NY)), key=lambda j: abs(2 * j + 1 - NY)))
                for j0 in range(0, NY, CHUNK))


def STATE(dims):
    """Size of the local state: the field (a zero row and ``dims[0]`` rows of two components) and x2."""
    return 2 * (dims[0] + 1) * NY + 1


@ti.func
def _pos(v):
    """max(v, 0) elementwise (as numpy's clip at 0 for finite v)."""
    return ti.select(v > 0.0, v, 0.0 * v)


@ti.func
def _march(ms: ti.template(), nx: ti.i32, N: ti.f64, scale: ti.f64, a0: ti.f64, b0: ti.f64, G: ti.f64,
           C11: ti.f64, C22: ti.f64, C23: ti.f64, mu: ti.f64, gx: ti.f64, gy: ti.f64, gw: ti.f64, dx: ti.f64,
           xmax: ti.f64, ymax: ti.f64):
    """One transient FASTSIM step in place on the field in ``ms`` at the load ``N`` (semi-axes ``scale``
    times the static ones); returns (F1, F2, adhesion count).

    Chunks of strips of a row entirely outside the ellipse hold no traction (the bound is 0 there), so
    they are only cleared.
    """
    a = a0 * scale
    b = b0 * scale
    L1 = 8.0 * a / (3.0 * C11 * G)
    L2 = 8.0 * a / (3.0 * C22 * G)
    L3 = ti.math.pi * a * ti.sqrt(a / b) / (4.0 * C23 * G)
    iL1 = 1.0 / L1
    iL2 = 1.0 / L2
    dy = 2.0 * ymax / NY
    dA = dx * dy
    y = ti.Vector([-ymax + (j + 0.5) * dy for j in ti.static(range(NY))])
    yb2 = (y / b) ** 2
    aj = a * ti.sqrt(_pos(1.0 - yb2))
    w1 = gx - gw * y * (L1 / L3)
    zero = ti.Vector([0.0] * NY)
    tot = zero
    for i in range(nx):
        xa2 = ((xmax - (i + 0.5) * dx) / a) ** 2
        if xa2 < 1.0:
            tot += _pos(1.0 - xa2 - yb2)
    total = 0.0
    for j in ti.static(range(NY)):
        total += tot[j]
    total *= dA
    pscale = mu * (N / total)
    gw2 = gw * (L2 / L3)
    F1 = zero  # per strip: independent sums
    F2 = zero
    n_adh = ti.Vector([0] * NY)
    for ii in range(nx):
        i = nx - 1 - ii
        xi = xmax - (i + 0.5) * dx
        xa2 = (xi / a) ** 2
        row = 2 * NY * (i + 1)
        for cs in ti.static(_CHUNKS):
            js = ti.static(range(cs[0], cs[1]))
            # a chunk of strips with no element inside the ellipse holds no traction: only cleared
            if xa2 < 1.0 and xa2 + yb2[cs[2]] < 1.0:
                up1 = ti.Vector([ms[row - 2 * NY + j] for j in js])
                up2 = ti.Vector([ms[row - NY + j] for j in js])
                shp = _pos(1.0 - xa2 - ti.Vector([yb2[j] for j in js]))
                inside = shp > 0.0
                ell = ti.select(inside, ti.min(_pos(ti.Vector([aj[j] for j in js]) - xi), dx), 0.0 * shp)
                w2 = gy + (xi + 0.5 * ell) * gw2
                pt1 = (up1 - ell * ti.Vector([w1[j] for j in js])) * iL1
                pt2 = (up2 - ell * w2) * iL2
                bound = pscale * shp
                mag = ti.sqrt(pt1 * pt1 + pt2 * pt2)
                slide = mag > bound
                k = ti.select(slide, bound / mag, 0.0 * mag + 1.0)
                adh = ti.select(slide, 0, inside)
                p1 = k * pt1
                p2 = k * pt2
                for m in ti.static(range(len(js))):
                    ms[row + cs[0] + m] = L1 * p1[m]
                for m in ti.static(range(len(js))):
                    ms[row + NY + cs[0] + m] = L2 * p2[m]
                for m in ti.static(range(len(js))):
                    F1[cs[0] + m] += p1[m]
                    F2[cs[0] + m] += p2[m]
                    n_adh[cs[0] + m] += adh[m]
            else:
                for j in ti.static(js):
                    ms[row + j] = 0.0
                    ms[row + NY + j] = 0.0
    s1 = 0.0
    s2 = 0.0
    adh = 0
    for j in ti.static(range(NY)):
        s1 += F1[j]
        s2 += F2[j]
        adh += n_adh[j]
    return ti.Vector([s1 * dA, s2 * dA, ti.cast(adh, ti.f64)])


@ti.func
def _reset_field(ms: ti.template(), nx: ti.i32):
    for e in range(2 * NY, 2 * NY * (nx + 1)):
        ms[e] = 0.0


@ti.func
def _march_case(cst: ti.template(), ms: ti.template(), nx: ti.i32, N: ti.f64, scale: ti.f64, gy: ti.f64):
    return _march(ms, nx, N, scale, cst[C.a0, 0], cst[C.b0, 0], cst[C.G, 0], cst[C.C11, 0],
                  cst[C.C22, 0], cst[C.C23, 0], cst[C.mu, 0], cst[C.gx, 0], gy, cst[C.gw, 0], cst[C.dx, 0],
                  cst[C.xmax, 0], cst[C.ymax, 0])


@ti.func
def init(cst: ti.template(), icst: ti.template(), ms: ti.template(), ftab: ti.template(), itab: ti.template(),
         dims: ti.template()):
    """Static start: roll over the grid once at the preload and the rigid creepage; return (F2, F3) of it."""
    nx = icst[IC.nx, 0]
    Fs = ti.Vector([0.0, 0.0, 0.0])
    for _ in range(nx + 1):
        Fs = _march_case(cst, ms, nx, cst[C.N0, 0], 1.0, cst[C.gy, 0])
    ms[2 * (dims[0] + 1) * NY + _X2] = 0.0
    return ti.Matrix([[Fs[1]], [cst[C.N0, 0]]])


@ti.func
def step(cst: ti.template(), icst: ti.template(), ms: ti.template(), h, active, ftab: ti.template(),
         itab: ti.template(), dims: ti.template()):
    """One squeal-loop step (kernels.squeal.steppers): the dynamics one step late, then FASTSIM."""
    nx = icst[IC.nx, 0]
    xs = 2 * (dims[0] + 1) * NY + _X2
    x0 = h[0, 0]
    dx2 = x0 - ms[xs]
    delta = cst[C.delta0, 0] - h[1, 0]
    N = 0.0
    if delta > 0.0:
        N = cst[C.C_H, 0] * delta * ti.sqrt(delta)
    F = ti.Vector([0.0, 0.0, 0.0])
    slip = 0.0
    ok = 1.0
    gy = cst[C.gy, 0] + dx2 / cst[C.dx, 0]
    if active[0] == 1:
        if N > 0.0:
            scale = ti.pow(N / cst[C.N0, 0], 1.0 / 3.0)
            if cst[C.a0, 0] * scale > cst[C.xmax, 0] or cst[C.b0, 0] * scale > cst[C.ymax, 0]:
                ok = 0.0
            else:
                r = _march_case(cst, ms, nx, N, scale, gy)
                F = ti.Vector([r[0], r[1], N])
                if r[2] == 0.0:
                    slip = 1.0
        else:
            _reset_field(ms, nx)
        ms[xs] = x0
    V = cst[C.V, 0]
    return ti.Matrix([[F[0]], [F[1]], [F[2]], [V * cst[C.gx, 0]], [V * gy], [slip], [ok]])


# -- packer ------------------------------------------------------------------------------------------

def pack_parameters(cases):
    """The per-case parameter arrays (columns :data:`PRM`, :data:`IPRM`) and the padded grid length."""
    import numpy as np

    from ..squeal.steppers import fastsim_grid
    from .common import pack_columns

    rows, irows = [], []
    for c in cases:
        hz, (C11, C22, C23), xmax, ymax, nx = fastsim_grid(c)
        rows.append({"V": c.speed, "dt": c.dt, "gx": c.gx, "gy": c.gy, "gw": c.gw, "mu": c.mu, "N0": c.preload,
                     "delta0": hz.delta, "C_H": hz.C_H, "a0": hz.a, "b0": hz.b, "G": c.material.G, "C11": C11,
                     "C22": C22, "C23": C23, "xmax": xmax, "ymax": ymax, "seed": c.seed_force, "dx": c.dx})
        irows.append({"nx": nx})
    iprm = pack_columns(irows, IPRM, np.int32)
    nx_max = -(-int(iprm[:, IC.nx].max()) // NX_PAD) * NX_PAD
    return pack_columns(rows, PRM, np.float64), iprm, nx_max


def run_batch(cases, dynamics, friction, n_tail, hist_ids, threads, n_window=None, sound=True):
    """Run transient-FASTSIM ``cases`` (with their dynamics; no friction curve) as one Taichi kernel call."""
    import sys

    import numpy as np

    from .common import run_model

    prm, iprm, nx_max = pack_parameters(cases)
    none_f, none_i = np.zeros((1, 1)), np.zeros((1, 1), np.int32)
    return run_model(sys.modules[__name__], cases, dynamics, prm=prm, iprm=iprm, ftab=none_f, itab=none_i,
                     dims=(nx_max,), n_tail=n_tail, hist_ids=hist_ids, threads=threads,
                     why="FASTSIM: the normal load grew the contact beyond its grid", n_window=n_window, sound=sound)
