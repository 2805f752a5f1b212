r"""What every Taichi batch kernel shares: blocks of cases, the recursive convolution, the time loop.

A batch model (:mod:`kernels.batch.spoint`, :mod:`kernels.batch.fastsim`) is one contact step written for
a block of ``LANES`` cases at once plus its packer; :func:`batch_kernel` wraps it in the one time loop
(state reset, step, commit of the force change to the recursion state, contact openings, records) and
:func:`run_model` packs, runs and reads a batch. Outermost loop over blocks (parallel over threads), time
loop inside, f64.

Layouts (packed by the functions below and the models' packers):

* blocks and the queue: the cases sharing one set of Green's functions (a dynamics group) stand in a queue,
  ``queue[group_next[g] .. group_end[g] - 1]`` (:func:`pack_queue`); each block of ``LANES`` lanes belongs to
  one group, and whenever one of its lanes has no case (at the start, and each time its case stops: decided
  and its analysis window done, at its cap, or failed) it hands that case's results over and takes the
  group's next one (an atomic increment of ``group_next[g]``), started in its static state. So a lane never
  idles while its group has cases left, however early its neighbours' cases stop (run to the decided state,
  a decaying case stops at 0.23 s and a limit cycle up to 1.2 s); on the CPU a group gets one block per
  thread. Lanes never mix: every lane runs the same instructions on its own data, counting its own steps,
  so a case's numbers do not depend on its neighbours, its lane, when it started, the batch or the thread
  count;
* ``prm[case, j]`` (f64) and ``iprm[case, j]`` (i32): per-case parameters, the columns named once by the
  model's ``PRM`` / ``IPRM`` tuples (:class:`Columns`), read by name in the kernels;
* ``terms[group, TERM_COLUMNS * c + ...]``: per recursion channel ``c`` of wheel + rail
  (:func:`channels`), ``z`` (re, im), the real input vector ``v`` (directions 2, 3) and the output vector
  ``w = z u`` (re, im for direction 2, then 3);
* the recursion state, the complex :math:`s_c` of every channel and lane, lives in the kernel's local
  memory for the whole run (``(2 c + (re, im)) * LANES + l``): it never makes a round trip through
  global memory;
* ``tail[case, k % n_tail, :]`` = (F1, F2, F3, s1, s2, full_slip, open), a ring buffer over the run whose
  last ``n_tail`` steps are read back (:meth:`KernelOutputs.result`); ``hist[h, k, :]`` =
  (F1, F2, F3, s1, s2) over the whole run for the cases with ``hist_index >= 0``;
* the state (:mod:`kernels.squeal.state`, the numpy loop's :class:`~kernels.squeal.state.StateMonitor`
  step for step): per lane the envelope sums over windows of ``env_steps[case]`` steps, each window's
  ln rms and frequency written to ``env_a[case, j]``, ``env_w[case, j]``, the last ``STATE_WINDOWS``
  levels kept in local memory for the decision (:func:`decide_lane`); once decided (or at the cap) a lane
  runs its ``n_window`` analysis steps and stops (``stop[case]``, ``k_decided[case]``, ``state[case]``),
  and the block's time loop ends when its last lane stops;
* the wheel's modal velocities and powers (:mod:`kernels.squeal.wheel_power`; static flag ``sound``): the
  wheel's modes are the first ``n_wheel[group]`` channels (one per mode, :func:`pack_sound`), with
  ``snd[group, SOUND_COLUMNS * c + ...]`` = (a, b_2, b_3) (re, im each) so that the modal velocity is
  :math:`\dot\eta_c = \mathrm{Im}(a_c s_c)` and the wheel's modal displacement
  :math:`u_j = \sum_c \mathrm{Im}(b_{c,j} s_c)`; over the last ``n_window`` steps of a case the kernel
  sums :math:`\dot\eta_c^2` into ``vel[block, LANES * c + lane]`` (handed over to ``vel_case[case, c]`` when
  the lane frees) and :math:`\Delta F\cdot(u_k - u_{k-1})` into ``work[case]`` (local accumulators, written
  once per case; no per-step storage);

A model namespace provides ``NAME``, ``LANES``, ``PRM``, ``IPRM``, ``STATE(dims)`` (size of its local
state for the static sizes ``dims``) and two ``ti.func``\ s on lane vectors:
``init(cst, icst, ms, ftab, itab, dims)`` -> static forces (F2, F3) per lane (2 x LANES), and
``step(cst, icst, ms, h, active, ftab, itab, dims)`` -> (F1, F2, F3, s1, s2, full_slip, ok) per lane
(7 x LANES), given the history response ``h`` (2 x LANES) of wheel + rail at the step; ``ok = 0`` fails
the lane (its case is reported failed at this step).
"""

import taichi as ti

from ..squeal import state as st

TERM_COLUMNS = 8
#: columns per wheel channel of ``snd``: a (re, im), b_2 (re, im), b_3 (re, im)
SOUND_COLUMNS = 6
#: columns of ``tail`` and the first five of ``hist`` (kernels.batch.simulate.TAIL_COLUMNS)
RECORD = ("F1", "F2", "F3", "s1", "s2", "full_slip", "open")
#: channels are padded to a multiple of this, so that few kernel variants are compiled
TERM_PAD = 8
#: a term's residue counts as rank one with a real input vector within this relative error
RANK_ONE_RTOL = 1e-13


class Columns:
    """Column index by name, from a model's column tuple: ``Columns(("V", "dt")).dt == 1``."""

    def __init__(self, names):
        if len(set(names)) != len(names):
            raise ValueError(f"column names {names} are not unique")
        self.names = tuple(names)
        for i, n in enumerate(self.names):
            setattr(self, n, i)

    def __len__(self):
        return len(self.names)


@ti.func
def lanes_of(cst: ti.template(), j: ti.template()):
    """Row ``j`` (a static column index) of a (columns x lanes) constant matrix, as a lane vector."""
    return ti.Vector([cst[j, l] for l in ti.static(range(cst.m))])


@ti.func
def advance_lanes(q: ti.template(), terms: ti.template(), gi: ti.i32, nt: ti.i32, d2, d3):
    r"""Commit the force changes (d2, d3) of this step of every lane, :math:`s_c \leftarrow z_c s_c +
    v_c \cdot \Delta F`, and return the history response of the next step,
    :math:`h = \mathrm{Re}\sum_c w_c s_c` (2 x lanes), over the ``nt`` channels (:func:`channels`).

    The exact recursion of :class:`kernels.dynamics.greens.RecursiveConvolution` in channel form; one pass
    over the channels with the lanes innermost (a channel's loads and stores are contiguous over lanes).
    """
    W = ti.static(d2.n)
    h0 = ti.Vector([0.0] * W)
    h1 = ti.Vector([0.0] * W)
    for c in range(nt):
        t0 = TERM_COLUMNS * c
        zr = terms[gi, t0]
        zi = terms[gi, t0 + 1]
        v2 = terms[gi, t0 + 2]
        v3 = terms[gi, t0 + 3]
        w2r = terms[gi, t0 + 4]
        w2i = terms[gi, t0 + 5]
        w3r = terms[gi, t0 + 6]
        w3i = terms[gi, t0 + 7]
        base = 2 * W * c
        for l in ti.static(range(W)):
            sr = q[base + l]
            si = q[base + W + l]
            nr = zr * sr + (v2 * d2[l] + v3 * d3[l] - zi * si)
            ni = zr * si + zi * sr
            q[base + l] = nr
            q[base + W + l] = ni
            h0[l] += w2r * nr - w2i * ni
            h1[l] += w3r * nr - w3i * ni
    return ti.Matrix.rows([h0, h1])


@ti.func
def window_sound(q: ti.template(), snd: ti.template(), vel: ti.template(), b: ti.i32, gi: ti.i32, nw: ti.i32,
                 win):
    r"""One window step of the wheel's sound quantities (module docstring): add
    ``win`` :math:`\cdot\dot\eta_c^2` of the wheel channels to ``vel[b, W c + l]`` (block ``b``, zero on
    entry; lanes innermost, so that the sums are contiguous like the state) and return the wheel's modal
    displacement at the contact, :math:`u_j = \sum_c \mathrm{Im}(b_{c,j} s_c)` (2 x lanes), read
    from the committed recursion state ``q`` (:func:`advance_lanes`)."""
    W = ti.static(win.n)
    u2 = ti.Vector([0.0] * W)
    u3 = ti.Vector([0.0] * W)
    for c in range(nw):
        t0 = SOUND_COLUMNS * c
        ar = snd[gi, t0]
        ai = snd[gi, t0 + 1]
        b2r = snd[gi, t0 + 2]
        b2i = snd[gi, t0 + 3]
        b3r = snd[gi, t0 + 4]
        b3i = snd[gi, t0 + 5]
        base = 2 * W * c
        for l in ti.static(range(W)):
            sr = q[base + l]
            si = q[base + W + l]
            ed = ar * si + ai * sr
            vel[b, W * c + l] += win[l] * ed * ed
            u2[l] += b2r * si + b2i * sr
            u3[l] += b3r * si + b3i * sr
    return ti.Matrix.rows([u2, u3])


@ti.func
def _fit_ring(ring: ti.template(), W: ti.template(), K: ti.template(), l, j, n):
    """Least-squares line through the lane's last ``n`` levels (windows j-n+1 .. j, ring of ``K`` per lane):
    (slope per window, rms residual), :func:`kernels.squeal.state.fit_line`."""
    jb = 0.5 * ti.cast(n - 1, ti.f64)
    sxx = ti.cast(n * (n * n - 1), ti.f64) / 12.0
    am = 0.0
    for i in range(n):
        am += ring[((j - n + 1 + i) % K) * W + l]
    am = am / ti.cast(n, ti.f64)
    b = 0.0
    for i in range(n):
        b += (ti.cast(i, ti.f64) - jb) * ring[((j - n + 1 + i) % K) * W + l]
    b = b / sxx
    r2 = 0.0
    for i in range(n):
        res = ring[((j - n + 1 + i) % K) * W + l] - am - b * (ti.cast(i, ti.f64) - jb)
        r2 += res * res
    return b, ti.sqrt(r2 / ti.cast(n, ti.f64))


@ti.func
def _drift_ring(ring: ti.template(), W: ti.template(), K: ti.template(), l, j):
    """Mean of the lane's last K levels less the mean of the K before (ring of 2 K per lane), or inf before
    there are 2 K: :meth:`kernels.squeal.state.StateMonitor._drift`."""
    d = ti.math.inf
    if j + 1 >= 2 * K:
        s_new = 0.0
        s_old = 0.0
        for i in range(K):
            s_new += ring[((j - K + 1 + i) % (2 * K)) * W + l]
            s_old += ring[((j - 2 * K + 1 + i) % (2 * K)) * W + l]
        d = (s_new - s_old) / ti.cast(K, ti.f64)
    return d


@ti.func
def decide_lane(b, spread, drift, a_j, a_min, a_max, rough, calm, n_windows, M, dt, at_cap):
    """:func:`kernels.squeal.state.classify`, the same rules and arithmetic: (state, rough, calm)."""
    rate = b / (ti.cast(M, ti.f64) * dt)
    flat = ti.abs(rate) <= st.FLAT_RATE
    smooth = spread * st.DB <= st.FLAT_SPREAD_DB
    grown = (a_j - a_min) * st.DB >= st.GROWN_DB
    state = st.UNDECIDED
    r = 0
    c = 0
    if rate < -st.FLAT_RATE and (at_cap or (n_windows >= 2 * st.STATE_WINDOWS
                                            and (a_max - a_j) * st.DB >= st.DECAY_DROP_DB
                                            and (smooth or a_j * st.DB <= st.QUIET_FLOOR_DB))):
        state = st.DECAYING
    elif flat and grown and smooth:
        state = st.LIMIT_CYCLE
    elif grown and not smooth and ti.abs(drift) * st.DB <= st.IRREGULAR_BAND_DB:
        r = rough + 1
        if at_cap or r >= st.IRREGULAR_WINDOWS:
            state = st.IRREGULAR
    elif flat and smooth and not grown and n_windows >= 2 * st.STATE_WINDOWS:
        c = calm + 1
        if c >= st.STATIONARY_WINDOWS:
            state = st.STATIONARY
    elif at_cap and rate > st.FLAT_RATE:
        state = st.GROWING
    return state, r, c


def batch_kernel(model):
    """The Taichi kernel of ``model`` (module docstring): one time loop for every batch model."""
    from .runtime import taichi_config

    W = model.LANES
    C, IC = Columns(model.PRM), Columns(model.IPRM)
    # CPU: one block per task, taken by the threads one by one, so that they share out even a few blocks
    # (Taichi's default is 32 iterations per task: 32 blocks would run on one thread; and only with its
    # make_cpu_multithreading_loop off, kernels.batch.runtime, does block_dim decide); GPU: threads per
    # CUDA block
    block_dim = 1 if (taichi_config() or {}).get("arch", "cpu") == "cpu" else 32

    @ti.kernel
    def run(n_steps: ti.types.ndarray(dtype=ti.i32, ndim=1),
            prm: ti.types.ndarray(dtype=ti.f64, ndim=2),
            iprm: ti.types.ndarray(dtype=ti.i32, ndim=2),
            queue: ti.types.ndarray(dtype=ti.i32, ndim=1),
            group_next: ti.types.ndarray(dtype=ti.i32, ndim=1),
            group_end: ti.types.ndarray(dtype=ti.i32, ndim=1),
            block_group: ti.types.ndarray(dtype=ti.i32, ndim=1),
            n_terms: ti.types.ndarray(dtype=ti.i32, ndim=1),
            terms: ti.types.ndarray(dtype=ti.f64, ndim=2),
            ftab: ti.types.ndarray(dtype=ti.f64, ndim=2),
            itab: ti.types.ndarray(dtype=ti.i32, ndim=2),
            tail: ti.types.ndarray(dtype=ti.f64, ndim=3),
            hist_index: ti.types.ndarray(dtype=ti.i32, ndim=1),
            hist: ti.types.ndarray(dtype=ti.f64, ndim=3),
            n_open: ti.types.ndarray(dtype=ti.i32, ndim=1),
            status: ti.types.ndarray(dtype=ti.i32, ndim=1),
            fail_step: ti.types.ndarray(dtype=ti.i32, ndim=1),
            n_wheel: ti.types.ndarray(dtype=ti.i32, ndim=1),
            snd: ti.types.ndarray(dtype=ti.f64, ndim=2),
            n_window: ti.i32,
            vel: ti.types.ndarray(dtype=ti.f64, ndim=2),
            vel_case: ti.types.ndarray(dtype=ti.f64, ndim=2),
            work: ti.types.ndarray(dtype=ti.f64, ndim=1),
            env_steps: ti.types.ndarray(dtype=ti.i32, ndim=1),
            decide: ti.types.ndarray(dtype=ti.i32, ndim=1),
            env_a: ti.types.ndarray(dtype=ti.f64, ndim=2),
            env_w: ti.types.ndarray(dtype=ti.f64, ndim=2),
            state: ti.types.ndarray(dtype=ti.i32, ndim=1),
            k_decided: ti.types.ndarray(dtype=ti.i32, ndim=1),
            stop: ti.types.ndarray(dtype=ti.i32, ndim=1),
            max_terms: ti.template(), dims: ti.template(), sound: ti.template()):
        ti.loop_config(block_dim=block_dim)
        for b in range(block_group.shape[0]):
            gi = block_group[b]
            nt = n_terms[gi]
            nw = n_wheel[gi]
            # the lanes (module docstring): a lane takes its group's next case from the queue whenever it
            # has none; until then it holds the constants of one of the group's cases, inactive
            first = queue[group_end[gi] - 1]
            case = ti.Vector([first] * W)
            busy = ti.Vector([0] * W)
            cst = ti.Matrix([[prm[first, j] for l in ti.static(range(W))] for j in ti.static(range(len(C)))])
            icst = ti.Matrix([[iprm[first, j] for l in ti.static(range(W))] for j in ti.static(range(len(IC)))])
            q = ti.Vector.zero(ti.f64, 2 * max_terms * W)
            ms = ti.Vector.zero(ti.f64, ti.static(model.STATE(dims)))
            static = model.init(cst, icst, ms, ftab, itab, dims)
            h = ti.Matrix.zero(ti.f64, 2, W)
            kl = ti.Vector([0] * W)  # the steps the lane's case has run
            alive = ti.Vector([0] * W)
            was_open = ti.Vector([0] * W)
            opened = ti.Vector([0] * W)
            # sound: the previous modal displacement and the work per lane (the sums of eta_dot^2 go to
            # vel directly: a local array for them made every step of the kernel 16 % slower, measured)
            up2 = ti.Vector([0.0] * W)
            up3 = ti.Vector([0.0] * W)
            wk = ti.Vector([0.0] * W)
            # the state (module docstring): envelope sums, the last levels, the decision and the stop
            dt = lanes_of(cst, C.dt)
            Mv = ti.Vector([2] * W)
            dec = ti.Vector([0] * W)
            kstop = ti.Vector([0] * W)
            kcap = ti.Vector([0] * W)
            wstart = ti.Vector([0] * W)  # first step of the analysis window (the decision moves it)
            kdec = ti.Vector([-1] * W)
            lstate = ti.Vector([st.UNDECIDED] * W)
            rough = ti.Vector([0] * W)
            calm = ti.Vector([0] * W)
            e_cnt = ti.Vector([0] * W)
            e_j = ti.Vector([0] * W)
            e_s1 = ti.Vector([0.0] * W)
            e_s2 = ti.Vector([0.0] * W)
            e_prev = ti.Vector([0.0] * W)
            e_nc = ti.Vector([0] * W)
            e_tc0 = ti.Vector([0.0] * W)
            e_tc1 = ti.Vector([0.0] * W)
            amin = ti.Vector([ti.math.inf] * W)
            amax = ti.Vector([-ti.math.inf] * W)
            ring = ti.Vector.zero(ti.f64, 2 * st.STATE_WINDOWS * W)  # the last 2 K levels per lane
            fresh = ti.Matrix.zero(ti.f64, 2, W)
            ms_new = ti.Vector.zero(ti.f64, ti.static(model.STATE(dims) if W > 1 else 1))
            fresh_lane = ti.Vector([0] * W)
            more = 1
            while True:
                # a lane whose case has stopped (decided and its window done, at its cap, or failed) hands
                # its results over and takes its group's next case. Unrolled per lane: the vectors the step
                # reads (constants, static forces, history, sound sums) keep static indices, so that they
                # stay in registers (a dynamic index puts a vector in memory: measured 30 % slower per step)
                running = 0
                for l in ti.static(range(W)):
                    if busy[l] == 1 and (alive[l] == 0 or kl[l] >= kstop[l]):
                        c = case[l]
                        n_open[c] = opened[l]
                        status[c] = 1 if alive[l] == 1 else 2
                        state[c] = lstate[l]
                        k_decided[c] = kdec[l]
                        stop[c] = kstop[l]
                        if ti.static(sound):
                            work[c] = wk[l]
                            for m in range(nw):
                                vel_case[c, m] = vel[b, W * m + l]
                                vel[b, W * m + l] = 0.0
                        busy[l] = 0
                        alive[l] = 0
                    if busy[l] == 0 and more == 1:
                        i = ti.atomic_add(group_next[gi], 1)
                        if i >= group_end[gi]:
                            more = 0
                        else:
                            c = queue[i]
                            case[l] = c
                            for j in ti.static(range(len(C))):
                                cst[j, l] = prm[c, j]
                            for j in ti.static(range(len(IC))):
                                icst[j, l] = iprm[c, j]
                            # the lane's static start: the model's init of every lane from a zero state,
                            # this lane's taken
                            if ti.static(W == 1):
                                for j in range(ti.static(model.STATE(dims))):
                                    ms[j] = 0.0
                                fresh = model.init(cst, icst, ms, ftab, itab, dims)
                            else:
                                for j in range(ti.static(model.STATE(dims))):
                                    ms_new[j] = 0.0
                                fresh = model.init(cst, icst, ms_new, ftab, itab, dims)
                                for j in ti.static(range(model.STATE(dims) // W)):
                                    ms[j * W + l] = ms_new[j * W + l]
                            static[0, l] = fresh[0, l]
                            static[1, l] = fresh[1, l]
                            for m in range(2 * nt):
                                q[m * W + l] = 0.0
                            h[0, l] = 0.0
                            h[1, l] = 0.0
                            busy[l] = 1
                            alive[l] = 1
                            kl[l] = 0
                            was_open[l] = 0
                            opened[l] = 0
                            up2[l] = 0.0
                            up3[l] = 0.0
                            wk[l] = 0.0
                            dt[l] = cst[C.dt, l]
                            fresh_lane[l] = 1
                    running += busy[l]
                if running == 0:
                    break
                for l in range(W):  # the decision's state of a lane just started (too large to unroll)
                    if fresh_lane[l] == 1:
                        c = case[l]
                        Mv[l] = env_steps[c]
                        dec[l] = decide[c]
                        kstop[l] = n_steps[c]
                        kcap[l] = n_steps[c] - n_window - 1
                        wstart[l] = n_steps[c] - n_window
                        kdec[l] = -1
                        lstate[l] = st.UNDECIDED
                        rough[l] = 0
                        calm[l] = 0
                        e_cnt[l] = 0
                        e_j[l] = 0
                        e_s1[l] = 0.0
                        e_s2[l] = 0.0
                        e_prev[l] = 0.0
                        e_nc[l] = 0
                        e_tc0[l] = 0.0
                        e_tc1[l] = 0.0
                        amin[l] = ti.math.inf
                        amax[l] = -ti.math.inf
                        for j in range(2 * st.STATE_WINDOWS):
                            ring[j * W + l] = 0.0
                        fresh_lane[l] = 0
                active = busy
                r = model.step(cst, icst, ms, h, active, ftab, itab, dims)
                d2 = ti.Vector([r[1, l] - static[0, l] for l in ti.static(range(W))])
                d3 = ti.Vector([r[2, l] - static[1, l] for l in ti.static(range(W))])
                for l in ti.static(range(W)):
                    if kl[l] == 0:
                        d2[l] += cst[C.seed, l]
                for l in range(W):  # a dynamic loop: the decision is too large to unroll per lane
                    if active[l] == 1:
                        k = kl[l]
                        x = d2[l]
                        e_s1[l] += x
                        e_s2[l] += x * x
                        y0 = e_prev[l]
                        if k > 0 and (y0 < 0.0) != (x < 0.0) and ti.abs(y0 - x) > st.CROSSING_JUMP:
                            tc = ti.cast(k - 1, ti.f64) + y0 / (y0 - x)
                            if e_nc[l] == 0:
                                e_tc0[l] = tc
                            e_tc1[l] = tc
                            e_nc[l] += 1
                        e_prev[l] = x
                        e_cnt[l] += 1
                        window_end = 0
                        if e_cnt[l] == Mv[l]:
                            Mf = ti.cast(Mv[l], ti.f64)
                            mean = e_s1[l] / Mf
                            a = 0.5 * ti.log(ti.max(e_s2[l] / Mf - mean * mean, st.VAR_FLOOR))
                            w = 0.0  # kernels.squeal.state.crossing_frequency
                            if e_nc[l] >= 2 and e_tc1[l] > e_tc0[l]:
                                w = ti.math.pi * ti.cast(e_nc[l] - 1, ti.f64) / ((e_tc1[l] - e_tc0[l]) * dt[l])
                            j = e_j[l]
                            if j < env_a.shape[1]:
                                env_a[case[l], j] = a
                                env_w[case[l], j] = w
                            ring[(j % (2 * st.STATE_WINDOWS)) * W + l] = a
                            amin[l] = ti.min(amin[l], a)
                            amax[l] = ti.max(amax[l], a)
                            e_s1[l] = 0.0
                            e_s2[l] = 0.0
                            e_nc[l] = 0
                            e_cnt[l] = 0
                            e_j[l] = j + 1
                            window_end = 1
                        # the decision (kernels.squeal.state.StateMonitor.step): at a window end from the
                        # STATE_WINDOWS-th on, or at the cap (the last chance, whatever the windows say)
                        early = window_end == 1 and lstate[l] == st.UNDECIDED and dec[l] == 1 \
                            and e_j[l] >= st.STATE_WINDOWS and k < kcap[l]
                        cap = kdec[l] < 0 and k == kcap[l]
                        if early or cap:
                            nf = ti.min(st.STATE_WINDOWS, e_j[l])
                            s_new = st.UNDECIDED
                            if nf >= 2:
                                jl = e_j[l] - 1
                                slope, spread = _fit_ring(ring, W, 2 * st.STATE_WINDOWS, l, jl, nf)
                                drift = _drift_ring(ring, W, st.STATE_WINDOWS, l, jl)
                                s_new, r_new, c_new = decide_lane(slope, spread, drift,
                                                                  ring[(jl % (2 * st.STATE_WINDOWS)) * W + l],
                                                                  amin[l], amax[l], rough[l], calm[l], e_j[l],
                                                                  Mv[l], dt[l], cap)
                                rough[l] = r_new
                                calm[l] = c_new
                            if s_new != st.UNDECIDED or cap:
                                lstate[l] = s_new
                                kdec[l] = k
                                if not cap:
                                    kstop[l] = k + 1 + n_window
                                    wstart[l] = k + 1
                h = advance_lanes(q, terms, gi, nt, d2, d3)
                if ti.static(sound):
                    # the window's sound work for every lane whenever one needs it: run to the decided state
                    # some lane is in its window in 43 % of a block's steps (demo grid; 1.2 % to the cap), and
                    # that costs the decided run 10-14 % of its case-steps/s (without the sound work decided /
                    # cap is 1.01), but the work for the needing lanes alone (a per-lane loop, a per-lane branch,
                    # or the vel stores skipped) measured 1.09-1.25x slower per step, to the cap too, and the
                    # first two moved P_wheel's rounding (2e-14) (issue 25, branch queue2)
                    need = 0  # a lane needs its modal displacement from the step before its window
                    for l in ti.static(range(W)):
                        if active[l] == 1 and kl[l] >= wstart[l] - 1 and kl[l] < kstop[l]:
                            need = 1
                    if need == 1:
                        win = ti.Vector([0.0] * W)
                        for l in ti.static(range(W)):
                            if active[l] == 1 and kl[l] >= wstart[l] and kl[l] < kstop[l]:
                                win[l] = 1.0
                        u = window_sound(q, snd, vel, b, gi, nw, win)
                        for l in ti.static(range(W)):
                            wk[l] += win[l] * (d2[l] * (u[0, l] - up2[l]) + d3[l] * (u[1, l] - up3[l]))
                            up2[l] = u[0, l]
                            up3[l] = u[1, l]
                for l in ti.static(range(W)):
                    if active[l] == 1:
                        k = kl[l]
                        if r[6, l] == 0.0:
                            alive[l] = 0
                            fail_step[case[l]] = k
                        else:
                            is_open = 1 if r[2, l] <= 0.0 else 0
                            if is_open == 1 and was_open[l] == 0:
                                opened[l] += 1
                            was_open[l] = is_open
                            c = case[l]
                            # the tail's steps: those before the stop, which a decision moves (the
                            # analysis window's steps follow it; a longer tail reaches back before it)
                            if k >= kstop[l] - tail.shape[1] or tail.shape[1] > n_window + 1:
                                kt = k % tail.shape[1]
                                for j in ti.static(range(6)):
                                    tail[c, kt, j] = r[j, l]
                                tail[c, kt, 6] = ti.cast(is_open, ti.f64)
                            hi = hist_index[c]
                            if hi >= 0:
                                for j in ti.static(range(5)):
                                    hist[hi, k, j] = r[j, l]
                        kl[l] = k + 1

    return run


# -- numpy side: packing the inputs, allocating and reading the outputs --------------------------------

def channels(green):
    r"""The recursion channels of an :class:`kernels.dynamics.greens.ExponentialGreen`: ``(z, v, w)``
    with :math:`g[m] = \mathrm{Re}\sum_c u_c v_c^T z_c^m` (+ D at m = 0), real ``v``, ``w = z u``.

    A term whose residue is rank one with a real input vector, :math:`R_p = u v^T` (a wheel mode:
    :math:`R_p \propto \varphi\varphi^T`), is one channel with the state :math:`s = v \cdot q_p`; any other
    term is one channel per nonzero input column, :math:`v = e_j`, :math:`u = R_p[:, j]`. The history is
    then :math:`h = \mathrm{Re}\sum_c w_c s_c`: fewer operations and state than the 2 x 2 per term.
    """
    import numpy as np

    out = []
    for z, R in zip(green.z, green.R):
        scale = np.abs(R).max()
        if scale == 0.0:
            continue
        U, S, Vh = np.linalg.svd(R)
        k = int(np.argmax(np.abs(Vh[0])))
        phase = Vh[0, k] / abs(Vh[0, k])
        v = (Vh[0] / phase).real
        u = S[0] * U[:, 0] * phase
        if np.abs(R - np.outer(u, v)).max() <= RANK_ONE_RTOL * scale:
            out.append((z, v, z * u))
            continue
        for j in range(R.shape[1]):
            if np.any(R[:, j] != 0.0):
                out.append((z, np.eye(R.shape[1])[j], z * R[:, j]))
    return out


def pack_dynamics(dynamics):
    """Group index per case and the padded channel arrays ``(n_channels, terms)`` of the distinct dynamics.

    ``dynamics``: one :class:`kernels.dynamics.case.Dynamics` per case; cases holding the same object
    share a group (one ExponentialGreen of wheel + rail each). Returns ``group, (n_channels, terms), P``
    with ``P`` the largest channel count padded to a multiple of :data:`TERM_PAD`.
    """
    import numpy as np

    dyn_list, dyn_index, group = [], {}, np.empty(len(dynamics), np.int32)
    for i, d in enumerate(dynamics):
        if id(d) not in dyn_index:
            dyn_index[id(d)] = len(dyn_list)
            dyn_list.append(d)
        group[i] = dyn_index[id(d)]
    chans = [channels(d.total) for d in dyn_list]
    P = max(1, max(len(c) for c in chans))
    P = -(-P // TERM_PAD) * TERM_PAD
    n_channels = np.array([len(c) for c in chans], np.int32)
    # flat rows (one per group) keep the kernel's inner loop to unit-stride loads
    terms = np.zeros((len(chans), TERM_COLUMNS * P))
    for gi, cs in enumerate(chans):
        for c, (z, v, w) in enumerate(cs):
            terms[gi, TERM_COLUMNS * c:TERM_COLUMNS * (c + 1)] = [z.real, z.imag, v[0], v[1], w[0].real,
                                                                   w[0].imag, w[1].real, w[1].imag]
    return group, (n_channels, terms), P


def pack_sound(dyn_list):
    r"""The wheel channels' coefficients of the distinct dynamics ``dyn_list`` (one per group):
    ``(n_wheel, snd, terms)``, ``terms`` the :class:`kernels.squeal.wheel_power.WheelTerms` per group
    (None where the wheel has no modal data: no channels, NaN results).

    A wheel mode's term :math:`R_p \propto \varphi_p\varphi_p^T` is one channel (:func:`channels`) with
    state :math:`s = v\cdot q_p`, :math:`\varphi_p = \alpha v`, so the modal state is
    :math:`Q_p = \alpha s` and :math:`a_c = \alpha a_p`, :math:`b_{c,j} = \alpha\varphi_{p,j} b_p`; the
    wheel's terms come first in ``wheel + rail``, so its channels are the first ``n_wheel``.
    """
    import numpy as np

    from ..squeal.wheel_power import WheelTerms

    wt = [WheelTerms.of(d.wheel) for d in dyn_list]
    n_wheel = np.array([0 if t is None else len(t.z) for t in wt], np.int32)
    snd = np.zeros((len(dyn_list), SOUND_COLUMNS * max(1, int(n_wheel.max()))))
    for gi, (d, t) in enumerate(zip(dyn_list, wt)):
        if t is None:
            continue
        ch = channels(d.wheel)
        if len(ch) != len(t.z) or not np.array_equal([c[0] for c in ch], t.z):
            raise ValueError(f"wheel of dynamics group {gi}: {len(ch)} channels for {len(t.z)} modes, every "
                             "mode must be one rank-one channel")
        for c, ((z, v, w), phi, a, b) in enumerate(zip(ch, t.phi, t.a, t.b)):
            alpha = float(phi @ v)
            bc = alpha * phi * b
            snd[gi, SOUND_COLUMNS * c:SOUND_COLUMNS * (c + 1)] = [(alpha * a).real, (alpha * a).imag, bc[0].real,
                                                                   bc[0].imag, bc[1].real, bc[1].imag]
    return n_wheel, snd, wt


def pack_queue(group, lanes: int, key=None, blocks_per_group: int | None = None):
    """The cases in the order the blocks take them, and the blocks: ``(queue, group_start, group_end,
    block_group)``.

    ``queue`` holds the cases group by group (one dynamics group each), in order within a group after sorting by
    ``key`` (e.g. the step count); group ``g``'s cases are ``queue[group_start[g]:group_end[g]]``. Each block
    belongs to one group and its ``lanes`` lanes take that group's cases one after another as they free
    (module docstring). ``blocks_per_group``: at most this many blocks per group (the CPU's threads: every
    block runs from the start, so the lanes stay full until the group's queue is empty); None: one block per
    ``lanes`` cases (a GPU, whose blocks all run at once).
    """
    import numpy as np

    group = np.asarray(group)
    order = np.lexsort((np.arange(len(group)),) + (() if key is None else (np.asarray(key),)) + (group,))
    groups = np.unique(group)
    counts = np.array([np.count_nonzero(group == g) for g in groups])
    group_end = np.zeros(int(groups.max()) + 1 if len(groups) else 0, np.int32)
    group_start = np.zeros_like(group_end)
    group_start[groups] = np.concatenate([[0], np.cumsum(counts)[:-1]])
    group_end[groups] = np.cumsum(counts)
    nb = -(-counts // lanes)
    if blocks_per_group is not None:
        nb = np.minimum(nb, max(1, int(blocks_per_group)))
    block_group = np.repeat(groups, nb)
    return order.astype(np.int32), group_start, group_end, block_group.astype(np.int32)


class KernelOutputs:
    """The output arrays every batch kernel fills (layout in the module docstring), and their reading."""

    def __init__(self, cases, n_tail: int, hist_ids, vel_shape=(1, 1), n_wheel: int = 1):
        import numpy as np

        n = len(cases)
        self.n_steps = np.array([c.n_steps for c in cases], np.int32)
        self.env_steps = np.array([st.envelope_steps(c.dt) for c in cases], np.int32)
        self.decide = np.array([c.run_until == "decided" for c in cases], np.int32)
        n_env = int(np.max(self.n_steps // self.env_steps)) + 1
        self.env_a = np.full((n, n_env), np.nan)
        self.env_w = np.full((n, n_env), np.nan)
        self.state = np.zeros(n, np.int32)
        self.k_decided = np.full(n, -1, np.int32)
        self.stop = self.n_steps.copy()
        self.hist_ids = list(hist_ids)
        self.hist_index = np.full(n, -1, np.int32)
        for j, h in enumerate(self.hist_ids):
            self.hist_index[h] = j
        self.hist = np.zeros((max(1, len(self.hist_ids)), int(self.n_steps.max()) if self.hist_ids else 1, 5))
        self.tail = np.zeros((n, n_tail, len(RECORD)))
        self.n_open = np.zeros(n, np.int32)
        self.status = np.zeros(n, np.int32)
        self.fail_step = np.full(n, -1, np.int32)
        self.vel = np.zeros(vel_shape)  # the blocks' lanes' sums while they run
        self.vel_case = np.zeros((n, n_wheel))  # each case's, handed over when its lane frees
        self.work = np.zeros(n)

    @property
    def arrays(self) -> tuple:
        """(tail, hist_index, hist, n_open, status, fail_step): the kernels' trailing arguments."""
        return self.tail, self.hist_index, self.hist, self.n_open, self.status, self.fail_step

    @property
    def state_arrays(self) -> tuple:
        """(env_steps, decide, env_a, env_w, state, k_decided, stop): the kernels' state arguments."""
        return self.env_steps, self.decide, self.env_a, self.env_w, self.state, self.k_decided, self.stop

    def result(self, cases, why: str, sound=None):
        """The :class:`kernels.batch.simulate.BatchRun`; a failed case's reason is ``why`` at its step.
        Once only: it puts ``tail`` in time order in place (the run's ``tail`` is that array).

        ``sound``: ``(group, wheel_terms, n_window)`` when the kernel accumulated the
        wheel's sound quantities (the run's ``modal_velocity_ms``, ``P_wheel``, ``P_wheel_damping``), else
        None."""
        import numpy as np

        from .simulate import BatchRun

        reason = ["" if self.status[i] == 1 else
                  f"{why} at step {self.fail_step[i]} (t = {self.fail_step[i] * c.dt:.6g} s)"
                  for i, c in enumerate(cases)]
        hist = {h: self.hist[j, :self.stop[h]].copy() for j, h in enumerate(self.hist_ids)
                if self.status[h] == 1}
        # the ring buffer's last n_tail steps before each case's stop, in time order: ring rows r.. then
        # ..r-1 (r = stop % n_tail), rotated in place case by case (issue 32: a gather of every (case, step,
        # column) into a new array took 0.04 s of 1000 cases on reused memory, and 0.3 s on fresh memory,
        # whose first touch is slow; the ring is touched already)
        n_tail = self.tail.shape[1]
        tail = self.tail
        for c, r in enumerate((self.stop % n_tail).tolist() if n_tail else ()):
            if r:
                head = tail[c, :r].copy()
                tail[c, :n_tail - r] = tail[c, r:]
                tail[c, n_tail - r:] = head
        run = BatchRun(self.status, reason, tail, self.n_open, hist, state=self.state, k_decided=self.k_decided,
                       stop=self.stop, envelope=self.env_a, envelope_frequency=self.env_w,
                       envelope_steps=self.env_steps)
        if sound is None:
            return run
        group, wt, n_window = sound
        vel = self.vel_case
        n_modes = max([0] + [t.n_modes for t in wt if t is not None])
        run.modal_velocity_ms = np.full((len(cases), n_modes), np.nan)
        run.P_wheel = np.full(len(cases), np.nan)
        run.P_wheel_damping = np.full(len(cases), np.nan)
        dt = np.array([c.dt for c in cases])
        for g, t in enumerate(wt):
            idx = np.flatnonzero((group == g) & (self.status == 1))
            if t is None or not len(idx):
                continue
            ms = vel[idx, :len(t.z)] / n_window
            run.modal_velocity_ms[idx, :t.n_modes] = t.modal_ms(ms)
            run.P_wheel[idx] = self.work[idx] / (n_window * dt[idx])
            run.P_wheel_damping[idx] = ms @ t.damping
        return run


def pack_columns(rows, names, dtype):
    """``rows`` (one dict per case) as an array with the columns ``names``; a missing or extra name raises."""
    import numpy as np

    out = np.zeros((len(rows), max(1, len(names))), dtype)
    for i, row in enumerate(rows):
        if set(row) != set(names):
            raise ValueError(f"parameter row has columns {sorted(row)}, the kernel reads {sorted(names)}")
        out[i, :len(names)] = [row[n] for n in names]
    return out


_KERNELS: dict = {}


def run_model(model, cases, dynamics, *, prm, iprm, ftab, itab, dims, n_tail, hist_ids, threads, why: str,
              key=None, n_window: int | None = None, sound: bool = True):
    """Run ``model``'s kernel on ``cases`` (packed parameters ``prm``/``iprm``, tables ``ftab``/``itab``,
    static sizes ``dims``) and return the :class:`kernels.batch.simulate.BatchRun`.

    ``sound``: accumulate the wheel's modal velocities and powers over the last ``n_window`` steps
    (default :data:`kernels.squeal.metrics.N_WINDOW`, or the shortest case's steps if fewer); off, the
    kernel variant without them runs."""
    import numpy as np

    from ..squeal.wheel_power import check_window
    from .runtime import ensure_taichi, taichi_config

    group, (n_terms, terms), P = pack_dynamics(dynamics)
    ensure_taichi(threads)
    cfg = taichi_config()
    # on the CPU one block per thread and group keeps every lane busy until the group's queue is empty (a
    # single-lane model gains nothing from sharing a queue); a GPU runs one block per LANES cases at once
    queue, group_next, group_end, block_group = pack_queue(
        group, model.LANES, key, cfg["threads"] if cfg["arch"] == "cpu" and model.LANES > 1 else None)
    sound = bool(sound)
    n_window = check_window(n_window, min(c.n_steps for c in cases))
    first = {}
    for i, g in enumerate(group):
        first.setdefault(int(g), i)
    n_wheel, snd, wt = pack_sound([dynamics[first[g]] for g in range(len(first))]) if sound else \
        (np.zeros(len(first), np.int32), np.zeros((1, SOUND_COLUMNS)), None)
    out = KernelOutputs(cases, n_tail, hist_ids, (len(block_group), model.LANES * max(1, int(n_wheel.max()))),
                        max(1, int(n_wheel.max())))
    if model.NAME not in _KERNELS:
        _KERNELS[model.NAME] = batch_kernel(model)
    _KERNELS[model.NAME](out.n_steps, np.ascontiguousarray(prm), np.ascontiguousarray(iprm), queue, group_next,
                         group_end, block_group, n_terms, terms, np.ascontiguousarray(ftab),
                         np.ascontiguousarray(itab), *out.arrays, n_wheel, snd, n_window, out.vel, out.vel_case,
                         out.work,
                         *out.state_arrays, P, tuple(int(d) for d in dims), sound)
    return out.result(cases, why, (group, wt, n_window) if sound else None)
