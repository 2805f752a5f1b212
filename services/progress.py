r"""Progress of a sweep: cases finished, failures, elapsed time from the start of the run, and an ETA
weighted by each model's cost.

The ETA is the remaining work in seconds,

.. math:: T = \sum_m \left(\frac{S_m\, c_m}{p_m} + t_m\right),

with :math:`S_m` the case-steps still to run for model :math:`m` (cases times their time steps),
:math:`c_m` its cost in seconds per case-step and :math:`p_m` the cases of it that run at the same time
(1 for the Taichi-batch models, whose batches run one after the other; the worker count, at most the
cases left, for the case-by-case models). :math:`c_m` is measured as cases finish: the median over the
finished cases of their kernel seconds per step (a median, so that one batch carrying the kernel
compilation does not set the rate of the rest); before the first case of a model has finished it is the stated prior
:func:`prior_step_seconds`, and the line says so. Between updates the estimate counts down with the
clock. :math:`t_m` is a batch model's start-up (kernel compilation, :data:`PRIOR_START_SECONDS`, or the
cold compile of :data:`PHASE_SECONDS` when Taichi's offline cache is empty) until
its first batch has finished, 0 afterwards. The sum is an upper bound when batch and case-by-case
models overlap on a machine with cores to spare, and about right on a loaded one, where they share
the cores.

A line is printed at most every ``every`` seconds, at the end, and as a heartbeat every ``heartbeat``
seconds when nothing finished (a CONTACT case takes minutes); on a terminal it is redrawn in place, in
a log it is one line per update. Every line also goes to the ``services.progress`` logger (INFO when
there is no stream, DEBUG otherwise, so a log file gets it without doubling the terminal's lines).
"""

from __future__ import annotations

import contextlib
import logging
import os
import statistics
import sys
import threading
import time
import weakref
from collections import defaultdict

log = logging.getLogger(__name__)

#: the work of the linear pre-screen's cases (``Case.analysis = "linear"``) in the estimate: one "step" per case
LINEAR_WORK = "linear"
#: prior cost of one linear case, s: a SPOINT case's analysis (kernels.linear_stability) is 5-40 ms on one
#: core (benchmarks/bench_linear.py), its share of a sweep's task and write overhead included
LINEAR_CASE_SECONDS = 0.02


def prior_step_seconds() -> dict:
    """Prior cost of one case-step per model, s, until the model's first case of the run has finished:
    each model's declared ``step_seconds`` (:data:`kernels.registry.CONTACT_MODELS`), and per linear case
    :data:`LINEAR_CASE_SECONDS`."""
    from kernels.registry import CONTACT_MODELS  # noqa: PLC0415  (lazy: kernels imports Taichi)
    return {m.name: m.step_seconds for m in CONTACT_MODELS.values()} | {LINEAR_WORK: LINEAR_CASE_SECONDS}


#: expected wall time of one set of Green's functions per rail model when neither shipped nor cached, s
#: (low, high), 2 shared cores (benchmarks/bench_speed_sweep.py): the waveguide's per (speed, dx, contact
#: position) 8-30 s, after its speed-independent waves (about a minute, once per rail); the beam's ~1 s
GREEN_SECONDS = {"wfe": (8.0, 30.0), "beam": (1.0, 2.0)}


def green_sets_text(keys) -> str:
    """Log text of the Green's function sets of ``keys`` (:attr:`kernels.params.Case.dynamics_key`):
    each set in units people use, and the expected time of a set that must be computed."""
    from kernels.params import KMH, SEED_PAD_LOSS_FACTOR, SEED_PAD_MODULUS  # noqa: PLC0415  (lazy: Taichi)
    keys = sorted(set(keys))
    sets = []
    for rail, dx, speed, offset, rail_offset, (pad_e, pad_eta), damper, *own in keys:
        extra = "".join(f", {n} {v * 1e3:g} mm" for n, v in (("wheel offset", offset),
                                                             ("rail offset", rail_offset)) if v)
        if (pad_e, pad_eta) != (SEED_PAD_MODULUS, SEED_PAD_LOSS_FACTOR):
            extra += f", pad {pad_e / 1e6:g} MPa, loss factor {pad_eta:g}"
        if damper:
            extra += f", wheel damper zeta {damper[0]:g} on {damper[2]} n >= {damper[1]}"
        if own:
            extra += f", wheel {own[0][1]}"
        sets.append(f"{rail} {speed / KMH:.4g} km/h, dx {dx * 1e3:g} mm{extra}")
    rails = sorted({k[0] for k in keys})
    expect = ", ".join(f"{r} {hms(GREEN_SECONDS[r][0])}-{hms(GREEN_SECONDS[r][1])}" for r in rails
                       if r in GREEN_SECONDS)
    waves = ""
    if "wfe" in rails:
        lo, hi = PHASE_SECONDS["wave solutions"]
        waves = (f"; before a waveguide rail's first set, its speed-independent wave solutions unless "
                 f"cached: {hms(lo)}-{hms(hi)}")
    return (f"Green's functions: {len(keys)} set(s) for the cases to run ({'; '.join(sets)}); those "
            f"neither shipped nor cached are computed first, expected per set: {expect or 'unknown'}{waves}")


#: prior fixed cost of a batch model's first batch in a process, s: loading its Taichi kernel from a warm
#: offline cache (2-4 s measured on the demo, 2 shared cores; from a cold one the middle of
#: PHASE_SECONDS["kernel compile, cold"]); measured costs include it
PRIOR_START_SECONDS = {"spoint": 2.0, "fastsim": 2.0}


def hms(seconds: float) -> str:
    """``H:MM:SS`` of a duration in seconds (rounded)."""
    s = int(round(max(seconds, 0.0)))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


def _model_steps(case) -> tuple[str, int]:
    """(model, time steps) of a :class:`kernels.Case` or of a ``(model, steps)`` pair; a linear case is
    (:data:`LINEAR_WORK`, 1): no time loop."""
    if isinstance(case, tuple):
        return str(case[0]), int(case[1])
    if getattr(case, "analysis", "time") == "linear":
        return LINEAR_WORK, 1
    return str(case.model), int(case.n_steps)


class Progress:
    """Counts the finished cases of a run and estimates the time left.

    Parameters
    ----------
    name : str
        Sweep name shown in the line.
    total : int
        Cases in the store.
    done : int
        Cases already finished before this run (resume); they count towards ``done`` only.
    stream : file, optional
        Default ``sys.stderr``; ``None``: no stream, the lines go to the logger at INFO.
    every : float
        Minimum seconds between lines, s.
    t0 : float, optional
        ``time.perf_counter()`` at the start of the run (default: now): the elapsed time counts the
        phases before the first case (friction curves, store creation) too.
    work : sequence, optional
        The cases this run computes (:class:`kernels.Case`, or ``(model, steps)`` pairs): the ETA's
        remaining case-steps per model.
    batch : sequence of str
        Models that run as Taichi batches one after the other (parallelism 1).
    workers : int, optional
        Processes running the other models' cases at the same time (default: the CPU count).
    heartbeat : float, optional
        Seconds without a line after which the line is printed anyway (default 1 s on a terminal,
        :data:`PHASE_HEARTBEAT` (10 s) otherwise); ``0``: no heartbeat thread.
    priors : dict, optional
        Seconds per case-step per model until measured; default :func:`prior_step_seconds`.
    clock : callable
        Time source, s (tests pass a fake one).
    """

    def __init__(self, name: str, total: int, done: int = 0, stream=sys.stderr, every: float = 1.0, *,
                 t0: float | None = None, work=(), batch=("spoint", "fastsim"), workers: int | None = None,
                 heartbeat: float | None = None, priors: dict | None = None, clock=time.perf_counter):
        self.name, self.total, self.start_done = name, int(total), int(done)
        self.done, self.failed = int(done), 0
        self.stream, self.every, self.clock = stream, every, clock
        self.t0 = clock() if t0 is None else t0
        self.batch = tuple(batch)
        self.workers = max(int(workers or os.cpu_count() or 1), 1)
        self.priors = dict(prior_step_seconds() if priors is None else priors)
        # a model without a prior gets the dearest one, so the ETA errs long
        self._dearest = max(self.priors.values(), default=max(prior_step_seconds().values()))
        self._start = dict(PRIOR_START_SECONDS)
        if any(m in self.batch for m in (_model_steps(c)[0] for c in work)) and not taichi_cache_warm():
            # a cold offline cache: the first batch compiles the kernel (issue 30: 30-100 s, not 2)
            cold = sum(PHASE_SECONDS["kernel compile, cold"]) / 2
            self._start = {m: cold for m in self._start}
        self._left_steps, self._left_cases = defaultdict(int), defaultdict(int)
        for c in work:
            m, s = _model_steps(c)
            self._left_steps[m] += s
            self._left_cases[m] += 1
        self._costs = defaultdict(list)  # seconds per step of each finished case, per model
        self._last = -1e18
        self._shown = None
        self._lock = threading.RLock()
        self._tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._estimate, self._estimated_at = self._remaining(), self.clock()
        if self._left_cases:
            log.info("%s: %d cases to run (%s); estimated %s from %s", name, sum(self._left_cases.values()),
                     ", ".join(f"{n} {m}" for m, n in sorted(self._left_cases.items())),
                     hms(self._estimate), "priors" if self._prior_models() else "measurements")
        beat = (1.0 if self._tty else PHASE_HEARTBEAT) if heartbeat is None else heartbeat
        self._stop = threading.Event()
        self._thread = None
        if beat > 0 and self.done < self.total:
            # the thread holds the Progress weakly: a run that raised before close() does not beat on
            self._thread = threading.Thread(target=_beat, args=(weakref.ref(self), self._stop, beat),
                                            daemon=True, name="progress-heartbeat")
            self._thread.start()

    # -- the estimate ------------------------------------------------------------------------------
    def cost(self, model: str) -> tuple[float, bool]:
        """(seconds per case-step of ``model``, whether measured in this run rather than the prior)."""
        with self._lock:
            if self._costs[model]:
                return statistics.median(self._costs[model]), True
            return self.priors.get(model, self._dearest), False

    def _prior_models(self) -> list[str]:
        return sorted(m for m, n in self._left_cases.items() if n > 0 and not self.cost(m)[1])

    def _remaining(self) -> float:
        total = 0.0
        for m, steps in self._left_steps.items():
            if self._left_cases[m] <= 0:
                continue
            par = 1 if m in self.batch else min(self.workers, self._left_cases[m])
            c, measured = self.cost(m)
            total += steps * c / par + (0.0 if measured else self._start.get(m, 0.0))
        return total

    def eta(self) -> float | None:
        """Seconds left: the last estimate counted down with the clock; None when nothing is known
        to be left (no ``work`` given) and cases remain."""
        with self._lock:
            if self.done >= self.total:
                return 0.0
            if not self._left_cases:
                return None
            return self._estimate - (self.clock() - self._estimated_at)

    @property
    def elapsed(self) -> float:
        """Seconds since the start of the run."""
        return self.clock() - self.t0

    @property
    def rate(self) -> float:
        """Cases per second finished in this run (over the elapsed time)."""
        dt = self.elapsed
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def line(self) -> str:
        """The current progress line."""
        with self._lock:
            eta = self.eta()
            if eta is None:
                shown = "--:--:--"
            elif eta < 0:
                shown = f"0:00:00 (over the estimate by {hms(-eta)})"
            else:
                shown = hms(eta)
            prior = self._prior_models() if self.done < self.total else []
            basis = f" (prior cost for {', '.join(prior)})" if prior else ""
            fail = f", {self.failed} failed" if self.failed else ""
            return (f"{self.name}: {self.done}/{self.total} cases{fail}, elapsed {hms(self.elapsed)}, "
                    f"ETA {shown}{basis}")

    # -- updates -----------------------------------------------------------------------------------
    def advance(self, n: int, failed: int = 0, *, cases=None, runtime=None) -> None:
        """``n`` more cases finished, ``failed`` of them failed.

        Parameters
        ----------
        cases : sequence, optional
            The finished cases (:class:`kernels.Case` or ``(model, steps)``), for the ETA.
        runtime : float or sequence of float, optional
            Their kernel seconds: one per case, or the total of all; NaN entries (a case lost with its
            worker) do not count towards the measured cost.
        """
        with self._lock:  # the store-writer thread and the coordinator both report
            self.done += n
            self.failed += failed
            if cases is not None:
                self._account(list(cases), runtime)
            now = self.clock()
            if now - self._last >= self.every or self.done >= self.total:
                self._emit()

    def _account(self, cases, runtime):
        ms = [_model_steps(c) for c in cases]
        if runtime is None:
            rt = [float("nan")] * len(ms)
        elif hasattr(runtime, "__len__"):
            rt = [float(r) for r in runtime]
        else:  # a total: shared in proportion to the steps
            steps = sum(s for _, s in ms) or 1
            rt = [float(runtime) * s / steps for _, s in ms]
        for (m, s), r in zip(ms, rt):
            self._left_steps[m] -= s
            self._left_cases[m] -= 1
            if r == r and r > 0 and s > 0:  # finite and positive
                self._costs[m].append(r / s)
        self._estimate, self._estimated_at = self._remaining(), self.clock()

    def close(self) -> None:
        """Stop the heartbeat; print the final line (unless the last line already showed it)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._lock:
            if self._shown != (self.done, self.failed) or self._tty:
                self._emit(final=True)

    def _emit(self, final: bool = False) -> None:
        self._last = self.clock()
        self._shown = (self.done, self.failed)
        text = self.line()
        log.log(logging.INFO if self.stream is None else logging.DEBUG, text)
        if self.stream is None:
            return
        if self._tty:
            self.stream.write("\r\033[K" + text + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def _beat(ref, stop: threading.Event, period: float) -> None:
    """Heartbeat of a :class:`Progress` (held weakly): its line after ``period`` s without one."""
    while not stop.wait(min(period, 1.0)):
        prog = ref()
        if prog is None:
            return
        with prog._lock:
            if prog.clock() - prog._last >= period and prog.done < prog.total:
                prog._emit()
        del prog


# --------------------------------------------------------------------------------------------------
# phases before and between the cases: friction curves, wave solutions, Green's functions, kernel
# compilation, the report

#: measured cost of the phases (low, high), s, cold cache (issue 30, README "First run"): low from a quiet
#: 2-core AMD EPYC (2026-12-25 15:13: a friction curve 0.6 s, the FASTSIM and SPOINT compiles with their first
#: batch 28 and 41 s, the demo's report 4-6 s), high from 2 cores shared at load 3-12 (2026-12-21: a friction
#: curve up to 10.5 s, compiles 30-113 s, the report 20-40 s); the waveguide rail's speed-independent wave
#: solutions ~52 s of CPU, 242 s wall loaded; one (speed, dx) set 8-30 s; a compile from a warm offline
#: cache 2-14 s
PHASE_SECONDS = {
    "friction curve": (0.5, 10.0),
    "wave solutions": (52.0, 250.0),
    "Green's functions": (8.0, 30.0),
    "kernel compile, cold": (25.0, 120.0),
    "kernel compile, warm": (2.0, 20.0),
    "report": (4.0, 40.0),
}
#: seconds between the heartbeat lines of a phase (issue 30: at least every 10 s)
PHASE_HEARTBEAT = 10.0

_phase_out = {"stream": None}


def set_phase_stream(stream) -> None:
    """Where the phase lines go (the sweep's progress stream; None: the log only)."""
    _phase_out["stream"] = stream


def _say(text: str, stream) -> None:
    log.info(text) if stream is None else log.debug(text)
    if stream is not None:
        tty = bool(getattr(stream, "isatty", lambda: False)())
        stream.write(("\r\033[K" if tty else "") + text + "\n")
        stream.flush()


#: the heartbeat process: a line every period until its stdin closes (its parent finished the phase or
#: died). A separate process, because a Taichi compile holds the GIL: a thread would freeze with it.
_BEAT = r"""
import os, select, sys, time
name, period, expect = sys.argv[1], float(sys.argv[2]), sys.argv[3]
t0 = time.monotonic() - float(sys.argv[4])
tty = os.isatty(2)
while True:
    r, _, _ = select.select([sys.stdin], [], [], period)
    if r and not sys.stdin.buffer.read1(1):
        break
    s = int(time.monotonic() - t0)
    os.write(2, (("\r\033[K" if tty else "") + f"{name}: {s // 3600}:{s // 60 % 60:02d}:{s % 60:02d} elapsed, "
                 f"expected {expect} (still running)\n").encode())
"""


class _Heartbeat:
    """A child process writing the phase's heartbeat to fd 2 (stderr) while the phase runs."""

    def __init__(self, name: str, expect: str, period: float):
        import subprocess  # noqa: PLC0415
        self._t0 = time.monotonic()
        self._proc = subprocess.Popen([sys.executable, "-S", "-c", _BEAT, name, str(period), expect, "0"],
                                      stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, close_fds=True)

    def stop(self) -> None:
        try:
            self._proc.stdin.close()
            self._proc.wait(timeout=5)
        except Exception:  # noqa: BLE001  (never fail a sweep for its heartbeat)
            self._proc.kill()


def _fd2(stream) -> bool:
    """Whether ``stream`` writes to this process' fd 2 (where the heartbeat process writes)."""
    try:
        return stream is not None and stream.fileno() == 2
    except (AttributeError, OSError, ValueError):
        return False


@contextlib.contextmanager
def phase(name: str, expected: tuple, *, what: str = "", stream="default", heartbeat: float = PHASE_HEARTBEAT):
    """One phase of a run, announced with its measured-prior duration, a heartbeat line at least every
    ``heartbeat`` s while it runs (from a separate process: it beats while this one holds the GIL,
    as a Taichi compile does) and its measured duration when done.

    Parameters
    ----------
    name : str
        What runs, e.g. ``"compiling the SPOINT Taichi kernel"``.
    expected : (float, float)
        Its expected duration, s (low, high): :data:`PHASE_SECONDS` times the count of its items.
    what : str
        Detail for the first line (why it runs, what makes it shorter next time).
    stream : file or None
        Default: the sweep's (:func:`set_phase_stream`); None: the log only, no heartbeat.
    """
    stream = _phase_out["stream"] if stream == "default" else stream
    expect = f"{hms(expected[0])}-{hms(expected[1])}"
    _say(f"{name}: started, expected {expect}" + (f" ({what})" if what else ""), stream)
    beat = _Heartbeat(name, expect, heartbeat) if heartbeat > 0 and _fd2(stream) else None
    t = time.perf_counter()
    try:
        yield
    finally:
        if beat is not None:
            beat.stop()
        _say(f"{name}: done in {hms(time.perf_counter() - t)} (expected {expect})", stream)


#: batch models whose Taichi kernel this process has compiled (a compile is once per process), and the
#: Green's function sets (``Case.dynamics_key``) each has run with
_compiled: set = set()
_sets: dict = {}


def taichi_cache_warm() -> bool:
    """Whether Taichi's offline cache folder (in the cache folder) holds compiled kernels."""
    from kernels.cache import cache_dir  # noqa: PLC0415
    folder = cache_dir() / "taichi"
    return folder.is_dir() and any(folder.glob("*.tic"))


def first_batch(model: str, n: int, keys=()):
    """The phase of a batch that may compile a Taichi kernel: a batch model's first batch in this
    process (offline cache cold: tens of seconds, warm: seconds), and a later one with Green's function
    sets (``keys``: their ``Case.dynamics_key``) the model has not run with here -- the kernel is
    specialised on the number of Green's function terms (padded to a multiple of 8, kernels.batch.common
    TERM_PAD), so another speed, step or rail may compile it
    again. A null context for the other batches."""
    new = set(keys) - _sets.setdefault(model, set())
    _sets[model] |= set(keys)
    if model in _compiled and not new:
        return contextlib.nullcontext()
    warm = taichi_cache_warm()
    if model in _compiled:  # compiled here before: only a new Green's function length compiles again
        lo, hi = PHASE_SECONDS["kernel compile, warm"][0], PHASE_SECONDS["kernel compile, cold"][1]
        return phase(f"running {model.upper()} on {len(new)} new Green's function set(s), {n} cases", (lo, hi + 1.0),
                     what="compiles the kernel again if its Green's function term count (padded to 8) is new, "
                          "else seconds")
    _compiled.add(model)
    lo, hi = PHASE_SECONDS["kernel compile, warm" if warm else "kernel compile, cold"]
    how = ("offline cache warm: loaded, not compiled" if warm else
           "first run: Taichi compiles it once, then it is cached in the cache folder's taichi/")
    return phase(f"compiling the {model.upper()} Taichi kernel and running its first {n} cases", (lo, hi + 1.0),
                 what=how)
