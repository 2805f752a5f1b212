"""Progress of a sweep: the clock from the start of the run, an ETA weighted by each model's cost
(priors first, measurements as cases finish), a heartbeat while nothing finishes, the logging of the
runner's phases and the CLI's ``-v`` / ``--log-file``."""

from __future__ import annotations

import io
import logging
import time
from pathlib import Path

import pytest

from services import progress as pg
from services.progress import Progress


class Clock:
    """A clock the test moves by hand, s."""

    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


def make(clock, work, **kw):
    out = io.StringIO()
    kw.setdefault("batch", ("spoint",))
    kw.setdefault("heartbeat", 0)
    return Progress("run", len(work), stream=out, work=work, clock=clock, **kw), out


def test_elapsed_counts_from_the_start_of_the_run():
    clock = Clock()
    # the friction curves took 95 s before the progress object was made
    p, out = make(clock, [("spoint", 10)], t0=clock.t - 95.0)
    clock.t += 5.0
    p.advance(1, cases=[("spoint", 10)], runtime=[1.0])
    assert "elapsed 0:01:40" in out.getvalue()


def test_eta_weighs_models_by_their_prior_cost_until_measured(monkeypatch):
    monkeypatch.setattr(pg, "taichi_cache_warm", lambda: True)  # the warm start-up prior
    clock = Clock()
    pr = pg.prior_step_seconds()
    work = [("spoint", 1000)] * 50 + [("contact", 1000)] * 3
    p, out = make(clock, work, workers=2)
    expect = (50 * 1000 * pr["spoint"] + pg.PRIOR_START_SECONDS["spoint"]
              + 3 * 1000 * pr["contact"] / 2)
    assert p.eta() == pytest.approx(expect)
    assert pr["contact"] / pr["spoint"] >= 1000  # a CONTACT step is at least 1000 SPOINT case-steps
    assert "prior cost for contact, spoint" in p.line()
    # the SPOINT batch finishes: its cost is measured (0.5 s for 50 000 case-steps) ...
    clock.t += 0.5
    p.advance(50, cases=[("spoint", 1000)] * 50, runtime=0.5)
    assert p.cost("spoint") == (pytest.approx(1e-5), True)
    # ... and the ETA is CONTACT's alone: 3 cases on 2 workers, not the "50/53 done, ETA 0:00:02" of
    # a case-count rate
    assert p.eta() == pytest.approx(3 * 1000 * pr["contact"] / 2)
    assert "prior cost for contact" in p.line() and "spoint" not in p.line().split("prior")[1]
    # the first CONTACT case took 40 s for its 1000 steps: 2 left, on 2 workers at the same time
    clock.t += 40.0
    p.advance(1, cases=[("contact", 1000)], runtime=[40.0])
    assert p.cost("contact") == (pytest.approx(0.04), True)
    assert p.eta() == pytest.approx(40.0)
    assert "prior" not in p.line()
    # between updates the estimate counts down with the clock, then says when it is exceeded
    clock.t += 15.0
    assert p.eta() == pytest.approx(25.0) and "ETA 0:00:25" in p.line()
    clock.t += 30.0
    assert "ETA 0:00:00 (over the estimate by 0:00:05)" in p.line()
    # one case left: it runs on one worker
    p.advance(1, cases=[("contact", 1000)], runtime=[40.0])
    assert p.eta() == pytest.approx(40.0)
    p.advance(1, cases=[("contact", 1000)], runtime=[40.0])
    assert p.eta() == 0.0 and p.line().startswith("run: 53/53 cases")


def test_measured_cost_is_a_median_so_a_compiling_batch_does_not_set_it():
    clock = Clock()
    p, _ = make(clock, [("spoint", 100)] * 40)
    p.advance(10, cases=[("spoint", 100)] * 10, runtime=5.0)  # the first batch compiled the kernel: 5 s
    assert p.cost("spoint")[0] == pytest.approx(5e-3)
    p.advance(20, cases=[("spoint", 100)] * 20, runtime=0.02)  # then 1e-5 s per case-step
    assert p.cost("spoint")[0] == pytest.approx(1e-5)
    assert p.eta() == pytest.approx(10 * 100 * 1e-5)


def test_lost_cases_do_not_count_towards_the_measured_cost():
    clock = Clock()
    p, _ = make(clock, [("contact", 100)] * 2, workers=1)
    p.advance(1, 1, cases=[("contact", 100)], runtime=[float("nan")])  # its worker died
    assert p.cost("contact") == (pg.prior_step_seconds()["contact"], False)
    assert p.eta() == pytest.approx(100 * pg.prior_step_seconds()["contact"])
    assert "1 failed" in p.line()


def test_green_sets_are_named_in_units_people_use():
    pad = (4.8e6, 0.25)
    keys = [("wfe", 0.5e-3, 80 / 3.6, 0.0, 0.005, pad, ()), ("wfe", 0.5e-3, 20 / 3.6, 0.0, 0.0, pad, ()),
            ("beam", 0.25e-3, 20 / 3.6, 0.0, 0.0, pad, ()), ("wfe", 0.5e-3, 20 / 3.6, 0.0, 0.0, pad, ()),
            ("wfe", 0.5e-3, 20 / 3.6, 0.0, 0.0, pad, (0.002, 2, "axial")),
            ("beam", 0.25e-3, 20 / 3.6, 0.0, 0.0, (19.2e6, 0.25), ())]
    text = pg.green_sets_text(keys)
    assert text.startswith("Green's functions: 5 set(s) for the cases to run (beam 20 km/h, dx 0.25 mm; "
                           "beam 20 km/h, dx 0.25 mm, pad 19.2 MPa, loss factor 0.25; "
                           "wfe 20 km/h, dx 0.5 mm; wfe 20 km/h, dx 0.5 mm, wheel damper zeta 0.002 on axial "
                           "n >= 2; wfe 80 km/h, dx 0.5 mm, rail offset 5 mm)")
    assert "expected per set: beam 0:00:01-0:00:02, wfe 0:00:08-0:00:30" in text
    # issue 30: "expected per set 0:00:08-0:00:30" preceded 242 s of the rail's one-off wave solutions
    assert text.endswith("its speed-independent wave solutions unless cached: 0:00:52-0:04:10")
    assert "wave solutions" not in pg.green_sets_text([("beam", 0.25e-3, 20 / 3.6, 0.0, 0.0, (4.8e6, 0.25), ())])


def test_cases_as_kernel_cases():
    from kernels.params import default_case
    c = default_case(model="contact", duration=0.01)
    p, _ = make(Clock(), [c, c], workers=4)
    assert p.eta() == pytest.approx(c.n_steps * pg.prior_step_seconds()["contact"])  # 2 cases, 2 at once


def test_heartbeat_prints_while_nothing_finishes_and_stops_on_close():
    out = io.StringIO()
    p = Progress("beat", 3, stream=out, work=[("contact", 10)] * 3, heartbeat=0.05, every=0.0)
    deadline = time.monotonic() + 10
    while out.getvalue().count("\n") < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert out.getvalue().count("beat: 0/3 cases") >= 2
    p.close()
    n = out.getvalue().count("\n")
    time.sleep(0.3)
    assert out.getvalue().count("\n") == n  # no beat after close


def test_lines_go_to_the_logger_at_info_without_a_stream(caplog):
    caplog.set_level(logging.DEBUG, logger="services.progress")
    p = Progress("quiet", 2, stream=None, work=[("spoint", 5)] * 2, heartbeat=0)
    p.advance(2, cases=[("spoint", 5)] * 2, runtime=[0.1, 0.1])
    p.close()
    recs = [r for r in caplog.records if r.name == "services.progress"]
    assert any(r.levelno == logging.INFO and "quiet: 2/2 cases" in r.getMessage() for r in recs)
    assert any("2 cases to run (2 spoint); estimated" in r.getMessage() for r in recs)


def test_terminal_line_is_redrawn_in_place():
    class Tty(io.StringIO):
        def isatty(self):
            return True
    out = Tty()
    p = Progress("tty", 2, stream=out, work=[("spoint", 5)] * 2, heartbeat=0, every=0.0)
    p.advance(1)
    p.close()
    text = out.getvalue()
    assert text.startswith("\r\033[Ktty: 1/2 cases") and text.endswith("\n") and text.count("\n") == 1


# ---------------------------------------------------------------- runner and CLI ------------

SPEC = """
[sweep]
name = "logged"

[axes]
mu = [0.3, 0.4]
gy = [-0.01]

[run]
duration = 0.1
tail = 0
chunk = 2
"""


def test_runner_logs_its_phases_and_the_cli_writes_them_to_a_log_file(tmp_path, capsys):
    from services import cli
    spec = tmp_path / "logged.toml"
    spec.write_text(SPEC)
    log_file = tmp_path / "run.log"
    store = tmp_path / "s.zarr"
    assert cli.main(["sweep", str(spec), "--store", str(store), "--log-file", str(log_file)]) == 0
    err = capsys.readouterr().err
    # stderr: the phases at INFO (the friction curves: the count, then each as it finishes) ...
    lo, hi = pg.PHASE_SECONDS["friction curve"]
    assert f"friction curves (2): started, expected {pg.hms(2 * lo)}-{pg.hms(2 * hi)} (CONTACT steady states" in err
    assert "friction curves (2): done in " in err
    assert err.count("friction curve mu = ") == 2 and "at 50 km/h ready in" in err
    # ... and the progress line once per update (not doubled by its log records); no DEBUG lines
    assert err.count("logged: 2/2 cases") == 1 and "chunk 0-1" not in err
    assert ("Green's functions: 1 set(s) for the cases to run (wfe 50 km/h, dx 0.5 mm); those neither shipped "
            "nor cached are computed first, expected per set: wfe 0:00:08-0:00:30") in err
    lines = log_file.read_text().splitlines()
    assert any("INFO    services.runner: friction curves: 2 of 2 ready" in ln for ln in lines)
    assert any("DEBUG   services.progress: logged: 2/2 cases" in ln for ln in lines)
    assert any("DEBUG   services.runner: chunk 0-1: 2 spoint cases" in ln for ln in lines)
    # -v shows the details on stderr too; the handlers of the first call are gone
    assert cli.main(["-v", "sweep", str(spec), "--store", str(tmp_path / "t.zarr")]) == 0
    err = capsys.readouterr().err
    assert "chunk 0-1: 2 spoint cases" in err and err.count("friction curves: 2 of 2 ready") == 1
    # --quiet: warnings only
    assert cli.main(["sweep", str(spec), "--store", str(tmp_path / "u.zarr"), "--quiet"]) == 0
    assert "friction curve" not in capsys.readouterr().err
    assert not logging.getLogger("services").handlers and not logging.getLogger("kernels").handlers


def test_a_phase_beats_while_this_process_holds_the_gil(tmp_path):
    """issue 30: the progress line froze for 30-100 s while Taichi compiled (a compile holds the GIL, so a
    heartbeat thread cannot run). A phase's heartbeat comes from a child process: here the parent holds
    the GIL for 2.5 s (a switch interval of 100 s) and the child still writes a line every 0.5 s."""
    import subprocess
    import sys
    code = ("import sys, time; from services import progress as pg\n"
            "with pg.phase('busy', (1.0, 2.0), stream=sys.stderr, heartbeat=0.5):\n"
            "    sys.setswitchinterval(100.0)\n"
            "    t = time.perf_counter()\n"
            "    while time.perf_counter() - t < 2.5: pass\n"
            "    sys.setswitchinterval(0.005)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       cwd=Path(__file__).resolve().parents[1])
    lines = r.stderr.splitlines()
    assert r.returncode == 0, r.stderr
    assert lines[0] == "busy: started, expected 0:00:01-0:00:02"
    beats = [ln for ln in lines if "elapsed, expected 0:00:01-0:00:02 (still running)" in ln]
    assert len(beats) >= 3, lines
    assert lines[-1].startswith("busy: done in 0:00:0") and lines[-1].endswith("(expected 0:00:01-0:00:02)")


def test_first_batch_of_a_model_is_announced_once_with_the_cold_or_warm_compile(monkeypatch):
    out = io.StringIO()
    pg.set_phase_stream(out)
    monkeypatch.setattr(pg, "_compiled", set())
    monkeypatch.setattr(pg, "_sets", {})
    try:
        monkeypatch.setattr(pg, "taichi_cache_warm", lambda: False)
        with pg.first_batch("spoint", 12, {"wfe 50"}):
            pass
        with pg.first_batch("spoint", 16, {"wfe 50"}):
            pass
        monkeypatch.setattr(pg, "taichi_cache_warm", lambda: True)
        with pg.first_batch("fastsim", 4):
            pass
        with pg.first_batch("spoint", 16, {"wfe 50", "beam 50"}):  # a new Green's function set
            pass
    finally:
        pg.set_phase_stream(None)
    lines = out.getvalue().splitlines()
    assert lines[4].startswith("running SPOINT on 1 new Green's function set(s), 16 cases: started, expected "
                               "0:00:02-0:02:01 (compiles the kernel again if its Green's function term count")
    lines = lines[:4]
    cold = pg.hms(pg.PHASE_SECONDS["kernel compile, cold"][0])
    assert lines[0] == ("compiling the SPOINT Taichi kernel and running its first 12 cases: started, expected "
                        f"{cold}-0:02:01 (first run: Taichi compiles it once, then it is cached in the cache "
                        "folder's taichi/)")
    assert lines[2].startswith("compiling the FASTSIM Taichi kernel and running its first 4 cases: started, "
                               "expected 0:00:02-0:00:21 (offline cache warm")
    assert len(lines) == 4  # the second SPOINT batch is no phase


def test_eta_counts_the_cold_compile_when_the_offline_cache_is_empty(monkeypatch):
    monkeypatch.setattr(pg, "taichi_cache_warm", lambda: False)
    p, _ = make(Clock(), [("spoint", 1000)] * 50)
    cold = sum(pg.PHASE_SECONDS["kernel compile, cold"]) / 2
    assert p.eta() == pytest.approx(50 * 1000 * pg.prior_step_seconds()["spoint"] + cold)
