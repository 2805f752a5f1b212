"""The ``squeal`` command line.

Subcommands: ``sweep``, ``status``, ``verify``, ``show``, ``demo`` (the README's main job), ``report``,
``nightly``, ``export``, ``wheel-modes``. Everything heavy is imported inside the handlers, so
``squeal --help`` stays fast. Errors go to stderr.

Exit codes (:data:`EXIT_CODES`): 0 done; 1 ``nightly`` found regressions or ``verify`` found damage;
2 refused before any work (bad spec, argument or path, a store of another sweep, damage a resume
cannot repair); 3 the store is being written by another sweep (its lock); 4 a write failed (disk full,
permission, I/O error); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM: handled as Ctrl-C, queued
chunk writes flushed and the lock released first).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys

#: exit code -> meaning (README, Reliability)
EXIT_CODES = {0: "done", 1: "nightly: regressions; verify: damage found",
              2: "refused before any work: bad spec, argument or path; a store of another sweep; damage "
                 "a resume cannot repair",
              3: "the store is being written by another sweep (its lock)",
              4: "a store write failed (disk full, no permission, I/O error): finished chunks are kept",
              130: "interrupted (Ctrl-C)", 143: "terminated (SIGTERM)"}


#: help of a STORE argument
_STORE_HELP = "results store of `squeal sweep`: a folder or fsspec URL (s3://bucket/run.zarr)"


def _version() -> str:
    """``squeal (curve-squeal) X.Y.Z, Python A.B.C`` from the installed distribution (fast: no import of
    the package's heavy modules)."""
    import importlib.metadata as md  # noqa: PLC0415
    import platform  # noqa: PLC0415
    try:
        v = md.version("curve-squeal")
    except md.PackageNotFoundError:
        v = "unknown (not installed; run from a source tree)"
    return f"squeal (curve-squeal) {v}, Python {platform.python_version()}"


def _add_run_options(p):
    p.add_argument("--scheduler", metavar="ADDR",
                   help="address of a running dask scheduler (tls://host:port, or tcp:// on a trusted "
                        "network: dask pickles task arguments); default: run here, with a local cluster "
                        "for CONTACT cases")
    p.add_argument("--tls-ca-file", metavar="PEM", help="CA certificate that signed the scheduler's")
    p.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (for --scheduler tls://)")
    p.add_argument("--tls-key", metavar="PEM", help="this client's private key (if not in --tls-cert)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPUs)")
    p.add_argument("--threads", type=int, metavar="N", help="Taichi threads per process")
    p.add_argument("--extend", action="store_true",
                   help="allow a store made from another spec: append the cases it lacks")
    p.add_argument("--retry-failed", action="store_true", help="run failed cases again")
    p.add_argument("--quiet", action="store_true",
                   help="no progress lines and no Taichi output; results, warnings and errors only")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``squeal``."""
    ap = argparse.ArgumentParser(prog="squeal", description="Railway curve squeal sweeps: SPOINT and "
                                 "FASTSIM Taichi batches, CONTACT on dask, results in one zarr store.",
                                 epilog="exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()))
    _add_logging_options(ap, argparse.SUPPRESS)
    ap.add_argument("--version", action="version", version=_version(),
                    help="the version of curve-squeal and Python, and exit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("sweep", help="run, resume or extend a sweep into a store")
    p.add_argument("spec", metavar="SPEC", help="shipped spec name (demo, paper, nightly) or TOML path")
    p.add_argument("--store", metavar="URL", help="fsspec URL or directory (default: ./<name>.zarr)")
    _add_run_options(p)
    p.set_defaults(handler=_sweep)

    p = sub.add_parser("status", help="cases done / failed / pending of a store")
    p.add_argument("store", metavar="STORE", help=_STORE_HELP)
    p.set_defaults(handler=_status)

    p = sub.add_parser("verify", help="check a store's integrity: damaged chunks by variable and cases "
                                      "(exit 1 if any)")
    p.add_argument("store", metavar="STORE", help=_STORE_HELP)
    p.set_defaults(handler=_verify)

    p = sub.add_parser("show", help="one case's parameters and metrics")
    p.add_argument("store", metavar="STORE", help=_STORE_HELP)
    p.add_argument("--case", type=int, metavar="K", help="case index (0-based, as `squeal show` and the "
                   "report list them)")
    p.add_argument("--where", nargs="+", default=[], metavar="FIELD=VALUE",
                   help="select by parameter values instead, e.g. mu=0.4 gy=-0.01 model=spoint; a speed "
                        "in km/h as speed_kmh=50 or speed=50km/h (speed=13.8889 is m/s, as stored and "
                        "printed)")
    p.set_defaults(handler=_show)

    p = sub.add_parser("demo", help="run the demo sweep and write its report (the main job)")
    p.add_argument("--store", metavar="DIR", default="demo.zarr",
                   help="store of the demo sweep (default: ./demo.zarr; rerun to resume)")
    p.add_argument("--out", metavar="DIR", default="demo-report",
                   help="folder of its report (default: ./demo-report); new, empty, or an earlier report's")
    _add_run_options(p)
    p.set_defaults(handler=_demo)

    p = sub.add_parser("report", help="static HTML report of a store")
    p.add_argument("store", metavar="STORE", help=_STORE_HELP)
    p.add_argument("--out", metavar="DIR", default="report",
                   help="folder for index.html, report.json and figures/ (default: ./report); new, empty, "
                        "or one an earlier report wrote (never a store or a folder of other files)")
    p.add_argument("--cases", type=int, nargs="+", metavar="K",
                   help="cases whose time histories and spectra to show (default: the seed's case 5, "
                        "mu = 0.4, gy = -0.01, and its counterparts in the other models); see `squeal show`")
    p.set_defaults(handler=_delegate("report"))

    p = sub.add_parser("nightly", help="regression sweep compared with a baseline store")
    p.add_argument("--baseline", metavar="URL", required=True,
                   help="store of an earlier run of the same sweep to compare with (path or fsspec URL)")
    p.add_argument("--spec", default="nightly", metavar="SPEC",
                   help="shipped spec name or TOML path of the regression sweep (default: nightly)")
    p.add_argument("--store", metavar="URL",
                   help="store of tonight's run (default: OUT/current-<UTC time>.zarr)")
    p.add_argument("--out", metavar="DIR",
                   help="folder of the comparison report (default: ./nightly-report); new, empty, or an "
                        "earlier nightly's")
    p.add_argument("--update-baseline", action="store_true",
                   help="accept tonight's run: copy it over --baseline (or create the baseline)")
    p.set_defaults(handler=_delegate("nightly"))

    p = sub.add_parser("export", help="copy a finished store to any fsspec URL")
    p.add_argument("store", metavar="STORE", help=_STORE_HELP)
    p.add_argument("url", metavar="URL", help="destination: a path or fsspec URL (s3://bucket/x.zarr) that "
                   "holds nothing yet")
    p.add_argument("--overwrite", action="store_true",
                   help="replace URL if it holds a sweep store (anything else is never deleted)")
    p.add_argument("--allow-partial", action="store_true", help="copy a store with pending cases too")
    p.set_defaults(handler=_delegate("export"))

    p = sub.add_parser("wheel-modes", help="compute a wheel's FE modes: print them, plot them, save them (.npz)")
    p.add_argument("--section", metavar="FILE", help="a wheel section file (TOML; the default wheel's is "
                   "kernels/data/wheel_c20_section.toml, the example to copy); default: the default wheel")
    p.add_argument("--out", metavar="PATH", help="file to write (default: in the cache folder, "
                   "$CURVE_SQUEAL_CACHE or ~/.cache/curve-squeal, wheel_modes/wheel_c20_modes.npz or "
                   "<name>-<digest>.npz for a section; the shipped file in the package is never overwritten)")
    p.add_argument("--plot", metavar="PNG", help="figure of the section and its modes (default: beside the "
                   ".npz, same name, .png; its data as .csv)")
    p.set_defaults(handler=_wheel_modes)
    for p in sub.choices.values():  # also after the subcommand: `squeal sweep demo -v`
        _add_logging_options(p, argparse.SUPPRESS)
    return ap


def _add_logging_options(p, default):
    p.add_argument("-v", "--verbose", action="store_true", default=default,
                   help="log details too (each chunk, each friction curve, each case) on stderr")
    p.add_argument("--log-file", metavar="PATH", default=default,
                   help="append every log record (progress lines included) with timestamps to PATH")


#: the loggers of this project (the kernels' and the services'); the CLI shows them on stderr
LOGGERS = ("kernels", "services")


class _StderrHandler(logging.StreamHandler):
    """Log records on stderr; on a terminal the progress line drawn in place is cleared first."""

    def format(self, record):
        text = super().format(record)
        tty = getattr(self.stream, "isatty", lambda: False)()
        return "\r\033[K" + text if tty else text


def _setup_logging(args) -> list:
    """Handlers of ``-v/--verbose`` and ``--log-file`` on :data:`LOGGERS`; returns what to undo.

    stderr: INFO (DEBUG with ``-v``; WARNING with ``--quiet``), without the progress logger's records
    (the progress line is written to stderr directly); the log file: everything at DEBUG with timestamps.
    """
    verbose, path = getattr(args, "verbose", False), getattr(args, "log_file", None)
    quiet = getattr(args, "quiet", False)
    err = _StderrHandler(sys.stderr)
    err.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)
    err.setFormatter(logging.Formatter("%(message)s"))
    err.addFilter(lambda r: not r.name.startswith("services.progress"))
    handlers = [err]
    if path:
        fh = logging.FileHandler(path, encoding="utf-8")
        fh.setLevel(logging.DEBUG)
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
        handlers.append(fh)
    levels = {}
    for name in LOGGERS:
        lg = logging.getLogger(name)
        levels[name] = lg.level
        lg.setLevel(logging.DEBUG)
        for h in handlers:
            lg.addHandler(h)
    return [levels] + handlers


def _teardown_logging(installed) -> None:
    """Undo :func:`_setup_logging` (``main`` may run several times in one process, e.g. in tests)."""
    levels, handlers = installed[0], installed[1:]
    for name in LOGGERS:
        lg = logging.getLogger(name)
        for h in handlers:
            lg.removeHandler(h)
        lg.setLevel(levels[name])
    for h in handlers:
        h.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``squeal``; returns the exit code (:data:`EXIT_CODES`)."""
    import warnings  # noqa: PLC0415
    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = _setup_logging(args)
    flags = _boolean_flags(parser, args.command)
    with warnings.catch_warnings(), _taichi_off_stdout(getattr(args, "quiet", False)), _flag_names(flags):
        warnings.showwarning = _warning_line(args.command)
        try:
            with _sigterm_as_interrupt():
                return int(args.handler(args) or 0)
        except ValueError as e:
            print(f"squeal {args.command}: error: {_with_flags(str(e), flags)}", file=sys.stderr)
            return 3 if type(e).__name__ == "StoreLocked" else 2
        except KeyboardInterrupt as e:
            return _interrupted(args.command, e)
        except OSError as e:  # a store write (services.store.StoreWriteError names it), a cache, a log file
            print(f"squeal {args.command}: error: {e}", file=sys.stderr)
            return EXIT_WRITE_FAILED
        finally:
            _teardown_logging(handlers)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C's KeyboardInterrupt is: a sweep unwinds the same way
    (queued chunk writes flushed, the store's lock released) and ``squeal`` exits 143."""


#: exit code of a command whose writes failed (disk full, permission, I/O error; not damage, not a refusal)
EXIT_WRITE_FAILED = 4
#: exit code of a command stopped by SIGTERM (128 + 15, what the shell reports for a terminated process)
EXIT_TERMINATED = 143


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """While a command runs: SIGTERM raises :class:`Terminated`; a second SIGTERM ends it at once."""
    import signal  # noqa: PLC0415
    import threading  # noqa: PLC0415
    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield
        return

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # while unwinding, a second SIGTERM is not ignored
        raise Terminated()
    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _interrupted(command, e) -> int:
    """The message and exit code of an interrupted command (Ctrl-C 130, SIGTERM 143)."""
    what = "terminated (SIGTERM)" if isinstance(e, Terminated) else "interrupted"
    print(f"squeal {command}: {what}; the chunks written are kept (queued writes flushed, the store's lock "
          "released): rerun to resume", file=sys.stderr)
    return EXIT_TERMINATED if isinstance(e, Terminated) else 130

# --------------------------------------------------------------------------------------------------
# what other code prints: Taichi's lines off stdout, Python keyword names as the CLI's flags

#: what Taichi prints on stdout (its banner at import, its arch at init)
_TAICHI_PREFIX = "[Taichi]"


class _Lines:
    """A text stream that passes each line through ``transform`` (which returns the text to write, or
    None to drop the line). A partial line is held only while it could still become a line to
    transform (it starts like ``hold``); anything else is written at once, so prompts are not delayed.
    ``hold=None``: every write is transformed as it comes (a progress line drawn in place has no end)."""

    def __init__(self, stream, transform, hold: str | None = None):
        self._stream, self._transform, self._hold, self._buf = stream, transform, hold, ""

    def write(self, text: str) -> int:
        if self._hold is None:
            self._stream.write(self._transform(text) or "")
            return len(text)
        self._buf += text
        while "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            out = self._transform(line + "\n")
            if out:
                self._stream.write(out)
        if self._buf and not (self._buf.startswith(self._hold) or self._hold.startswith(self._buf)):
            self._stream.write(self._buf)
            self._buf = ""
        return len(text)

    def flush(self) -> None:
        self._stream.flush()

    def __getattr__(self, name):  # isatty, encoding, fileno ... of the wrapped stream
        return getattr(self._stream, name)


@contextlib.contextmanager
def _taichi_off_stdout(quiet: bool):
    """Taichi's banner and arch lines never on stdout (results only) nor inside the progress line: they
    go to the log (stderr, on a line of their own; with ``--quiet`` to ``--log-file`` only). Spawned
    workers inherit ``ENABLE_TAICHI_HEADER_PRINT=0`` under ``--quiet``."""
    log = logging.getLogger("services.cli")
    level = logging.DEBUG if quiet else logging.INFO

    def divert(line):
        if line.startswith(_TAICHI_PREFIX):
            log.log(level, line.rstrip("\n"))
            return None
        return line

    # Taichi buffers kernel prints (and logs "Graphical python shell detected") when sys.stdout is not
    # sys.__stdout__, as with this wrapper; our kernels print nothing
    os.environ.setdefault("TI_ENABLE_PYBUF", "0")
    saved_env = os.environ.get("ENABLE_TAICHI_HEADER_PRINT")
    if quiet:
        os.environ["ENABLE_TAICHI_HEADER_PRINT"] = "0"
    saved, sys.stdout = sys.stdout, _Lines(sys.stdout, divert, _TAICHI_PREFIX)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stdout = saved
        if quiet:
            if saved_env is None:
                os.environ.pop("ENABLE_TAICHI_HEADER_PRINT", None)
            else:
                os.environ["ENABLE_TAICHI_HEADER_PRINT"] = saved_env


def _boolean_flags(parser, command) -> dict:
    """``{dest: "--flag"}`` of the on/off options of ``command`` (e.g. allow_partial: --allow-partial)."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    return {a.dest: a.option_strings[-1] for a in sub._actions
            if isinstance(a, argparse._StoreTrueAction) and a.option_strings}


def _with_flags(text: str, flags: dict) -> str:
    """A message of the Python API in the CLI's words: ``pass allow_partial=True`` -> ``pass
    --allow-partial``."""
    for dest, flag in flags.items():
        text = text.replace(f"{dest}=True", flag)
    return text


@contextlib.contextmanager
def _flag_names(flags: dict):
    """stderr with :func:`_with_flags` applied (the delegated commands print their own errors)."""
    saved, sys.stderr = sys.stderr, _Lines(sys.stderr, lambda line: _with_flags(line, flags))
    try:
        yield
    finally:
        sys.stderr.flush()
        sys.stderr = saved


def _warning_line(command):
    """Warnings of the spec checks (implausible values) as one line on stderr, like the errors."""
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"squeal {command}: warning: {message}", file=sys.stderr)
    return show


# --------------------------------------------------------------------------------------------------
# handlers

def _run(args, spec, store):
    from .cluster import security  # noqa: PLC0415
    from .runner import run_sweep  # noqa: PLC0415
    sec = security(args.tls_ca_file, args.tls_cert, args.tls_key)
    if sec is not None and not args.scheduler:
        raise ValueError("--tls-ca-file/--tls-cert/--tls-key need --scheduler (the local cluster needs none)")
    s = run_sweep(spec, store, scheduler=args.scheduler, workers=args.workers, threads=args.threads,
                  extend=args.extend, retry_failed=args.retry_failed,
                  progress=None if args.quiet else sys.stderr, security=sec)
    t = s.timings
    print(f"{s.spec_name}: {s.done} done, {s.failed} failed, {s.pending} pending of {s.total} cases "
          f"in {s.store} ({s.ran} run now, {t.get('wall', 0):.1f} s; kernels "
          f"{t.get('batch_kernel', 0) + t.get('case_kernel', 0):.1f} s, writes {t.get('write', 0):.2f} s)")
    return s


def _sweep(args):
    _run(args, args.spec, args.store)
    return 0


def _demo(args):
    import importlib.util  # noqa: PLC0415

    from . import outdir  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    st.check_out_dir(args.out)
    outdir.check(args.out)  # before the kernels: never into a store or a folder of other files
    _run(args, "demo", args.store)
    if importlib.util.find_spec("services.report") is None:
        print("services.report is not available: report skipped", file=sys.stderr)
        return 0
    from pathlib import Path  # noqa: PLC0415

    from . import report  # noqa: PLC0415
    from .progress import PHASE_SECONDS, phase  # noqa: PLC0415
    inside = Path(args.store).parent.resolve() == Path(args.out).resolve()  # --store OUT/demo.zarr
    with phase("report", PHASE_SECONDS["report"], stream=None if args.quiet else sys.stderr):
        path = report.write_report(args.store, args.out, own=[Path(args.store).name] if inside else [])
    print(f"report: {path}")
    return 0


def _status(args):
    print(f"store      {args.store}", flush=True)  # at once: opening a store takes seconds
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    ds = st.open_dataset(args.store, check=False)  # lost values are listed below, not refused
    status = st.case_status(ds)
    models = st.values(ds, "model")
    info = st.sweep_info(ds)
    print(f"sweep      {info.spec_name} (spec {info.spec_hash[:12]}), created {info.created}, "
          f"code {info.code_version}")
    print(f"cases      {status.size}: {np.count_nonzero(status == st.DONE)} done, "
          f"{np.count_nonzero(status == st.FAILED)} failed, {np.count_nonzero(status == st.PENDING)} "
          "pending")
    linear = st.values(ds, "analysis") == "linear" if "analysis" in ds.variables else np.zeros(status.size, bool)
    for m in sorted(set(models)):
        for lin in (False, True):  # the pre-screen's cases counted apart: they ran no time loop
            s = status[(models == m) & (linear == lin)]
            if s.size:
                print(f"  {m + (' linear' if lin else ''):15s} {s.size:6d} cases, {np.count_nonzero(s == st.DONE)} "
                      f"done, {np.count_nonzero(s == st.FAILED)} failed")
    if "squeal" in ds:
        timed = (status == st.DONE) & ~linear
        print(f"squealing  {int(np.count_nonzero(st.flags(ds)[timed]))} of the {int(timed.sum())} done "
              "time-domain cases")
    if linear.any():
        done = (status == st.DONE) & linear
        unstable = int(np.count_nonzero(st.flags(ds, "linear_unstable")[done]))
        print(f"pre-screen {int(linear.sum())} linear cases, {int(done.sum())} done: {unstable} linearly unstable, "
              f"{int(done.sum()) - unstable} stable (kernels.linear_stability; not time-domain verdicts)")
    if "state" in ds:
        _status_states(ds, status)
    runtime = st.values(ds, "runtime").astype(float)
    if np.isfinite(runtime).any():
        print(f"kernel     {np.nansum(runtime):.1f} s in total")
    _status_damage(ds, status, args.store)
    reasons = st.values(ds, "reason")[status == st.FAILED]
    for r in sorted(set(reasons))[:5]:
        print(f"failed     {np.count_nonzero(reasons == r)} x {r}")
    return 0


def _status_states(ds, status) -> None:
    """The states the done cases reached (kernels.squeal.state); those whose cap was too short are flagged:
    still growing or undecided is not quiet."""
    import numpy as np  # noqa: PLC0415
    from kernels.squeal.state import GROWING, STATE_NAMES, UNDECIDED  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    code = np.asarray(ds["state"].values, float)[status == st.DONE]
    counts = [(name, int(np.count_nonzero(code == i))) for i, name in enumerate(STATE_NAMES)]
    print("states     " + (", ".join(f"{n} {c}" for n, c in counts if c) or "none recorded"))
    short = int(np.count_nonzero((code == GROWING) | (code == UNDECIDED)))
    if short:
        print(f"not quiet  {short} done cases reached their cap still growing or undecided: their level is not "
              "a verdict; raise [run] duration (the cap) and rerun them")


def _status_damage(ds, status, store) -> None:
    """``squeal status``'s damage lines: the done cases that lost results, then every lost value by
    variable, cases and file (:func:`services.store.lost_values`)."""
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    lost = st.lost_values(ds)
    lacking = np.zeros(status.size, bool)  # done cases with a lost result (not a lost parameter)
    for d in lost:
        if d.start is not None and d.repairable and ds[d.variable].dtype.kind == "f":
            lacking[d.start:d.stop] |= st.missing_result(ds, d.variable)[d.start:d.stop]
    lacking = np.flatnonzero(lacking & (status == st.DONE))
    if lacking.size:
        print(f"damaged    {lacking.size} done cases have lost results (cases {lacking[:10].tolist()}): "
              f"`squeal verify {store}` lists the chunks, and `squeal sweep` on this store recomputes them")
    for d in lost:
        print(f"damaged    {d}")
    if not all(d.repairable for d in lost):
        print("damaged    case parameters are lost: those cases cannot be recomputed; restore the store "
              "from a copy")


def _verify(args):
    from . import store as st  # noqa: PLC0415
    ver = st.verify(args.store)
    print(f"store      {args.store}: {ver.n_cases} cases")
    for line in ver.notes:
        print(f"note       {line}")
    if ver.ok:
        print("verified   no damage: every chunk decodes, every done case has its results, every case "
              "its key")
        return 0
    for d in ver.damage:
        print(f"damaged    {d}")
    if all(d.repairable for d in ver.damage):
        print("repair     `squeal sweep SPEC --store STORE` (same spec) recomputes the damaged cases")
    else:
        print("repair     not all of it can be recomputed: restore the store from a copy, or start a new one")
    return 1


#: rows of the table ``squeal show`` prints when several cases match
_SHOW_MAX_ROWS = 50


def _show(args):
    print(f"reading {args.store} ...", file=sys.stderr, flush=True)  # at once: opening takes seconds
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    ds = st.open_dataset(args.store)
    n = ds.sizes["case"]
    if args.case is not None:
        if not 0 <= args.case < n:
            raise ValueError(f"--case {args.case} is not allowed: the store has cases 0..{n - 1}")
        hits = np.array([args.case])
    else:
        hits = _select(ds, args.where)
    if hits.size == 1:
        _show_case(ds, int(hits[0]), args.store)
    else:
        _show_table(ds, hits, args.where)
    return 0


def _unit(units: str) -> str:
    return "" if units in ("", "1") else units


def _show_case(ds, k: int, store) -> None:
    """One case: every parameter with its units (none for strings), status, metrics."""
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    row = ds.isel(case=k).compute()
    print(f"case {k} of {st.sweep_info(ds).spec_name} ({store})")
    for name in row.coords:
        if row[name].ndim != 0 or name == "case":
            continue
        v = row[name].values.item()
        if isinstance(v, str):
            print(f"  {name:30s} {v:>22s}")
            continue
        extra = f" ({v / _KMH:.4g} km/h)" if name == "speed" else ""
        print(f"  {name:30s} {v!s:>22s} {_unit(row[name].attrs.get('units', ''))}{extra}".rstrip())
    flag = int(row.status.values)
    print(f"  {'status':30s} {st.STATUS_NAMES[flag]:>22s}")
    if flag == st.FAILED:
        print(f"  {'reason':30s} {row.reason.values.item()}")
    analysis = [str(row["analysis"].values.item())] if "analysis" in row.coords else None
    if analysis == ["linear"]:
        print(f"  {'':30s} a pre-screen case: the loop linearised about steady rolling, no time loop (no level, "
              "state or squeal verdict)")
    for name in _results(ds) + ["runtime"]:
        # what this case's analysis does not compute is NaN by design: left out (the linear results are named
        # linear_*, kernels.stability.LINEAR_METRICS; their import would cost seconds here)
        if name != "runtime" and name.startswith("linear_") != (analysis == ["linear"]):
            continue
        v = float(row[name].values)
        meanings = str(row[name].attrs.get("flag_meanings", "")).split()
        flags = list(row[name].attrs.get("flag_values", range(len(meanings))))
        if name == "squeal":
            shown = "—" if np.isnan(v) else ("yes" if v > 0.5 else "no")
            print(f"  {name:30s} {shown:>22s}")
        elif name == "state":
            from kernels.squeal.state import state_name  # noqa: PLC0415
            print(f"  {name:30s} {state_name(v):>22s}")
        elif meanings and v in flags:  # a coded state (e.g. 2 growing): its meaning
            print(f"  {name:30s} {meanings[flags.index(v)]:>22s}")
        else:
            print(f"  {name:30s} {v:22.6g} {_unit(row[name].attrs.get('units', ''))}".rstrip())


#: per-case variables of a store that are not results of the kernels (bookkeeping)
_NOT_RESULTS = ("status", "reason", "runtime", "written_at", "friction_curve")


def _results(ds) -> list[str]:
    """The store's per-case result variables (the metrics it was written with), in store order: read
    from the store rather than from kernels.squeal.metrics (whose import takes seconds)."""
    return [n for n, v in ds.data_vars.items() if v.dims == ("case",) and n not in _NOT_RESULTS
            and v.dtype.kind in "fiub"]


def _show_table(ds, hits, where) -> None:
    """Several matching cases: one line each, the parameters that differ between them, the verdict."""
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    params = [n for n in ds.coords if ds[n].dims == ("case",) and n not in ("case", "case_key")]
    cols = {n: st.values(ds, n)[hits] for n in params}
    vary = [n for n in params if len(set(cols[n].tolist())) > 1]
    status = st.case_status(ds)[hits]
    L = np.asarray(ds["L_F2"].values, float)[hits]
    sq = st.flags(ds)[hits]
    head = ["case"] + [f"{n} ({_unit(ds[n].attrs.get('units', ''))})" if _unit(ds[n].attrs.get("units", ""))
                       and cols[n].dtype.kind == "f" else n for n in vary] + ["status", "L_F2 (dB)", "squeal"]
    rows = []
    for j, k in enumerate(hits[:_SHOW_MAX_ROWS]):
        done = status[j] == st.DONE
        rows.append([str(int(k))] + [f"{cols[n][j]:.6g}" if cols[n].dtype.kind == "f" else str(cols[n][j])
                                     for n in vary]
                    + [st.STATUS_NAMES[int(status[j])], f"{L[j]:.2f}" if done else "—",
                       ("yes" if sq[j] else "no") if done else "—"])
    what = f"--where {' '.join(where)}" if where else "the store"
    print(f"{hits.size} cases match {what}; add FIELD=VALUE to pick one, or use --case K:")
    width = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    for r in [head] + rows:
        print("  " + "  ".join(c.rjust(w) for c, w in zip(r, width)))
    if hits.size > _SHOW_MAX_ROWS:
        print(f"  ... {hits.size - _SHOW_MAX_ROWS} more")


def _select(ds, where):
    """Indices of the cases matching every FIELD=VALUE of ``where`` (numbers to 1e-9 relative).

    Raises ValueError for a malformed item or unknown field, and when nothing matches: then the message
    gives, per field, the nearest stored values (numbers) or the stored values (strings), and which
    values of each field occur together with the other fields' values.
    """
    import numpy as np  # noqa: PLC0415
    from . import store as st  # noqa: PLC0415
    if not where:
        raise ValueError("show needs --case K or --where FIELD=VALUE ...")
    params = [n for n in ds.coords if ds[n].dims == ("case",)]
    masks, hints = {}, {}
    for item in where:
        name, sep, value = item.partition("=")
        name, value, factor = _where_units(item, name, value)
        if not sep or name not in params:
            raise ValueError(f"--where {item!r} is not allowed: use FIELD=VALUE with FIELD a case "
                             f"parameter ({', '.join(params)}; speed_kmh=50 or speed=50km/h for a speed "
                             "in km/h)")
        vals = st.values(ds, name)
        if vals.dtype.kind in "fiu":
            try:
                x = float(value)
            except ValueError:
                raise ValueError(f"--where {item!r} is not allowed: {name} is a number") from None
            shown = vals.astype(float) / factor  # in the unit the value was given in
            masks[item] = _same_number(shown, x, value)
            hints[item] = _nearest(name, np.unique(vals.astype(float)), x, factor)
        else:
            masks[item] = vals == value
            hints[item] = _close_strings(name, np.unique(vals), value)
    hits = np.flatnonzero(np.logical_and.reduce(list(masks.values())))
    if hits.size:
        return hits
    lines = [f"--where {' '.join(where)} matches no case:"]
    for item, m in masks.items():
        if not m.any():
            lines.append(f"  {hints[item]}")
    if all(m.any() for m in masks.values()):  # each matches alone, not together
        for item in masks:
            others = np.logical_and.reduce([m for i, m in masks.items() if i != item] or [np.ones_like(masks[item])])
            name = item.partition("=")[0]
            seen = np.unique(st.values(ds, name)[others])
            rest = " ".join(i for i in masks if i != item)
            lines.append(f"  with {rest}, {name} takes: {_listing(name, seen)}")
    raise ValueError("\n".join(lines))


def _listing(name, vals, limit=12) -> str:
    import numpy as np  # noqa: PLC0415
    vals = list(vals)
    text = [f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v) for v in vals[:limit]]
    return ", ".join(text) + (f", ... ({len(vals)} values)" if len(vals) > limit else "")


#: m/s per km/h (kernels.params.KMH; not imported from there: `import kernels` takes seconds)
_KMH = 1.0 / 3.6
#: --where keys and value suffixes in display units: -> (case parameter, factor to its stored unit)
_WHERE_KEYS = {"speed_kmh": ("speed", _KMH), "speed_ms": ("speed", 1.0)}
_WHERE_SUFFIXES = {"km/h": _KMH, "kmh": _KMH, "m/s": 1.0}


def _where_units(item, name, value):
    """(parameter, number text, factor to the stored unit) of one ``--where`` item: ``speed_kmh=60``,
    ``speed=60km/h`` and ``speed="60 km/h"`` select the speed in km/h, ``speed=16.6667`` in m/s (as
    stored and printed)."""
    if name in _WHERE_KEYS:
        return (*_WHERE_KEYS[name][:1], value, _WHERE_KEYS[name][1])
    text = value.strip().strip("'\"")
    for suffix, factor in _WHERE_SUFFIXES.items():
        if name == "speed" and text.lower().endswith(suffix):
            return name, text[: -len(suffix)].strip(), factor
    return name, value, 1.0


def _same_number(vals, x: float, text: str):
    """Stored numbers equal to ``x`` to 1e-9 relative, or as ``squeal show`` prints them (6 significant
    digits: ``speed=16.6667`` is the 16.666666... m/s it printed)."""
    import numpy as np  # noqa: PLC0415
    exact = np.isclose(vals, x, rtol=1e-9, atol=1e-12)
    printed = np.array([float(f"{v:.6g}") == float(f"{x:.6g}") for v in vals], bool)
    return exact | printed


def _nearest(name, vals, x, factor=1.0) -> str:
    """Hint for a number that no case has: the stored values next to it (in the unit it was given)."""
    import numpy as np  # noqa: PLC0415
    vals = vals / factor
    i = int(np.searchsorted(vals, x))
    near = sorted({float(vals[j]) for j in (i - 1, i) if 0 <= j < len(vals)}, key=lambda v: abs(v - x))
    units = ""
    if name == "speed" and factor == 1.0:
        units = (f" m/s (speeds are stored in m/s: {x:g} km/h is speed_kmh={x:g}, speed={x:g}km/h or "
                 f"speed={x * _KMH:.6g})")
    elif name == "speed":
        name, units = "speed_kmh", " km/h"
    return (f"{name} = {x:g} is not in the store; nearest: {' or '.join(f'{v:.6g}' for v in near)}{units} "
            f"(stored: {_listing(name, vals)})")


def _close_strings(name, vals, value) -> str:
    import difflib  # noqa: PLC0415
    lower = {str(v).lower(): str(v) for v in vals}  # case-blind: 'SPOINT' is 'spoint'
    close = [lower[c] for c in difflib.get_close_matches(value.lower(), list(lower), n=3, cutoff=0.5)]
    did = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return f"{name} = {value!r} is not in the store (stored: {_listing(name, vals)}){did}"


def _delegate(module):
    def handler(args):
        import importlib  # noqa: PLC0415

        from . import outdir  # noqa: PLC0415
        from . import store as st  # noqa: PLC0415
        if getattr(args, "out", None):
            st.check_out_dir(args.out)
            if module == "report":  # nightly checks its own (its store may live there)
                outdir.check(args.out)
        if module == "report":  # at once: importing the figures and reading the store take seconds
            print(f"squeal report: reading {args.store}, writing {args.out}/index.html ...", file=sys.stderr,
                  flush=True)
        try:
            mod = importlib.import_module(f"services.{module}")
        except ModuleNotFoundError as e:
            if e.name != f"services.{module}":
                raise
            raise ValueError(f"services.{module} is not installed in this build") from None
        return mod.main(args)
    return handler


def _wheel_modes(args):
    """Solve a wheel's modes (``--section`` or the default wheel), print their table, write them to
    ``--out`` or the cache folder (never into the installed package, whose shipped file every run
    reads) and draw the section and its modes."""
    from pathlib import Path  # noqa: PLC0415

    from kernels.cache import cache_dir  # noqa: PLC0415
    from kernels.dynamics import wheel_fe, wheel_section  # noqa: PLC0415
    section = wheel_section.read_section(args.section) if args.section else wheel_section.WheelSection()
    stem = (f"{section.name.replace(' ', '_')}-{wheel_section.section_digest(args.section)}" if args.section
            else Path(wheel_fe.DEFAULT_MODES_PATH).stem)
    path = Path(args.out) if args.out else cache_dir() / "wheel_modes" / f"{stem}.npz"
    if path.is_dir():
        raise ValueError(f"--out {str(path)!r} is not allowed: it is a folder; give the .npz file to write")
    if path.resolve() == Path(wheel_fe.DEFAULT_MODES_PATH).resolve() and args.out:
        if args.section:
            raise ValueError(f"--out {str(path)!r} is not allowed with --section: it is the shipped default "
                             "wheel's file, which every run reads")
        print(f"squeal wheel-modes: note: --out is the shipped file {path}: it is replaced", file=sys.stderr)
    path.parent.mkdir(parents=True, exist_ok=True)
    written = (wheel_section.write_section_modes(path, section, args.section) if args.section
               else wheel_fe.write_default_modes(path))
    fe = section.fe()
    print(f"wheel {section.name!r}: {len(fe.n)} modes up to {section.f_max:g} Hz (hub bore clamped)")
    print(fe.table())
    from services import figures  # noqa: PLC0415  (matplotlib only for this command)
    plot = Path(args.plot) if args.plot else path.with_suffix(".png")
    figures.wheel_section_modes(fe, plot, title=f"wheel {section.name!r}")
    print(f"wheel modes: {written}")
    print(f"figure: {plot} (data: {plot.with_suffix('.csv')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
