"""The ``squeal`` CLI: the demo end to end, status/show, bad specs that leave a store untouched, the
delegated subcommands, and a fast ``--help``."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from kernels.squeal.metrics import METRICS
from services import cli
from services import store as st
from kernels.params import case_key
from sweeps import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]


def _str(a):
    return np.array([str(x) for x in np.asarray(a, dtype=object).ravel()])


def test_help_is_fast_and_imports_nothing_heavy():
    code = ("import sys; from services import cli; cli.build_parser().format_help(); "
            "print(sorted(m for m in ('xarray', 'zarr', 'dask', 'taichi', 'kernels', 'numpy') if m in sys.modules))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == "[]"
    helptext = subprocess.run([sys.executable, "-m", "services.cli", "--help"], env=env, cwd=ROOT,
                              capture_output=True, text=True, timeout=60, check=True).stdout
    for sub in ("sweep", "status", "show", "demo", "report", "nightly", "export", "wheel-modes"):
        assert sub in helptext


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """``squeal demo`` run once (the README's main job) into a temporary store."""
    tmp = tmp_path_factory.mktemp("demo")
    store, out = str(tmp / "demo.zarr"), tmp / "report"
    rc = cli.main(["demo", "--store", store, "--out", str(out), "--workers", "1", "--quiet"])
    return rc, store, out


@pytest.mark.slow
def test_demo_end_to_end_equals_direct_kernel_calls(demo):
    rc, store, out = demo
    assert rc == 0
    spec = load_spec("demo")
    ds = xr.open_zarr(store).load()  # xarray alone opens it
    assert ds.sizes["case"] == len(spec.cases()) == 84
    assert sorted(_str(ds.case_key.values)) == sorted(case_key(c) for c in spec.cases())
    assert (ds.status.values == st.DONE).all(), _str(ds.reason.values)
    import kernels.batch.simulate as kb
    for model, picks in (("spoint", [(0.4, -0.01), (0.5, -0.03), (0.3, 0.0)]), ("fastsim", [(0.5, -0.01)])):
        cases = [c for c in spec.cases() if c.model == model and (c.mu, c.gy) in picks]
        res = kb.simulate_batch(cases, model, tail=spec.tail)
        for j, c in enumerate(cases):
            k = int(np.flatnonzero(_str(ds.case_key.values) == case_key(c))[0])
            for name in METRICS:
                np.testing.assert_allclose(ds[name].values[k], float(res[name][j]), rtol=1e-9, atol=1e-9,
                                           err_msg=f"{name} {model} mu={c.mu} gy={c.gy}")
            np.testing.assert_allclose(ds.F2_tail.values[k], res["F2_tail"][j], rtol=1e-9, atol=1e-6)
    if importlib.util.find_spec("services.report") is not None:
        assert any(out.rglob("*.html")), "squeal demo writes the report"


@pytest.mark.slow
def test_status_and_show(demo, capsys):
    _, store, _ = demo
    capsys.readouterr()
    assert cli.main(["status", store]) == 0
    text = capsys.readouterr().out
    assert "cases      84: 84 done, 0 failed, 0 pending" in text
    assert "spoint" in text and "fastsim" in text
    ds = xr.open_zarr(store)
    assert cli.main(["show", store, "--where", "mu=0.4", "gy=-0.01", "model=spoint"]) == 0
    text = capsys.readouterr().out
    k = int(np.flatnonzero((ds.mu.values == 0.4) & (ds.gy.values == -0.01) &
                           (_str(ds.model.values) == "spoint"))[0])
    assert text.startswith(f"case {k} of demo")
    line = next(ln for ln in text.splitlines() if ln.split()[:1] == ["L_F2"])
    assert float(line.split()[1]) == pytest.approx(float(ds.L_F2.values[k]), rel=1e-5)
    assert cli.main(["show", store, "--case", str(k)]) == 0
    assert capsys.readouterr().out == text
    assert cli.main(["show", store, "--where", "mu=0.4"]) == 0  # a table of the 12 matches
    assert capsys.readouterr().out.startswith("12 cases match --where mu=0.4")
    assert cli.main(["show", store, "--where", "mue=0.4"]) == 2
    assert "--where 'mue=0.4' is not allowed" in capsys.readouterr().err


GOOD = """
[sweep]
name = "cli-test"

[axes]
mu = [0.3, 0.4]
gy = [-0.01, -0.02]

[run]
duration = 0.1
tail = 10
chunk = 2
"""

BAD = [
    ("impossible value", GOOD.replace("0.4]", "4.0]"), ["[axes] mu", "4.0"]),
    ("unknown key", GOOD.replace("tail = 10", "tial = 10"), ["'tial'", "[run]", "did you mean 'tail'"]),
    ("wrong type", GOOD.replace("chunk = 2", 'chunk = "2"'), ["[run] chunk", "'2'", "integer"]),
    ("empty axis", GOOD.replace("gy = [-0.01, -0.02]", "gy = []"), ["[axes] gy", "[]"]),
    ("other spec, no --extend", GOOD.replace("0.4]", "0.5]"), ["holds sweep 'cli-test'", "--extend"]),
]


def _snapshot(path):
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(Path(path).rglob("*")) if p.is_file()}


@pytest.mark.parametrize("text, fragments", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_spec_gives_clear_error_and_leaves_store_untouched(tmp_path, capsys, text, fragments):
    good = parse_spec(GOOD, "good.toml")
    store = tmp_path / "s.zarr"
    st.create(str(store), good.cases(), good)
    st.write_chunk(str(store), slice(0, 2), {"L_F2": np.array([1.0, 2.0]),
                                             "status": np.array([1, 1], np.int8)})
    before = _snapshot(store)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert cli.main(["sweep", str(bad), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"squeal sweep: error: {bad}"), err
    for f in fragments:
        assert f in err, (f, err)
    assert _snapshot(store) == before


def test_extend_with_other_settings_is_refused_untouched(tmp_path, capsys):
    good = parse_spec(GOOD, "good.toml")
    store = tmp_path / "s.zarr"
    st.create(str(store), good.cases(), good)
    before = _snapshot(store)
    bad = tmp_path / "tail.toml"
    bad.write_text(GOOD.replace("tail = 10", "tail = 20").replace("0.4]", "0.5]"))
    assert cli.main(["sweep", str(bad), "--store", str(store), "--extend"]) == 2
    err = capsys.readouterr().err
    assert "cannot extend" in err and "'tail': (10, 20)" in err
    assert _snapshot(store) == before


@pytest.mark.parametrize("argv, module, fields", [
    (["report", "S", "--out", "R"], "report", {"store": "S", "out": "R"}),
    (["nightly", "--baseline", "s3://b/base.zarr", "--store", "N", "--update-baseline"], "nightly",
     {"baseline": "s3://b/base.zarr", "spec": "nightly", "store": "N", "out": None, "update_baseline": True}),
    (["export", "S", "s3://b/x.zarr"], "export", {"store": "S", "url": "s3://b/x.zarr"}),
])
def test_delegated_subcommands_call_their_module(monkeypatch, argv, module, fields):
    seen = {}
    fake = types.ModuleType(f"services.{module}")
    fake.main = lambda args: seen.setdefault("args", args) and 7
    monkeypatch.setitem(sys.modules, f"services.{module}", fake)
    assert cli.main(argv) == 7
    for k, v in fields.items():
        assert getattr(seen["args"], k) == v, k


def test_wheel_modes_subcommand(monkeypatch, tmp_path, capsys):
    import kernels.dynamics.wheel_fe as wf
    calls = []
    monkeypatch.setattr(wf, "write_default_modes", lambda path=None: calls.append(path) or Path(path))
    assert cli.main(["wheel-modes", "--out", str(tmp_path / "m.npz")]) == 0
    assert calls == [tmp_path / "m.npz"]
    assert str(tmp_path / "m.npz") in capsys.readouterr().out
    # issue 30: by default into the cache folder, never into the installed package
    monkeypatch.setenv("CURVE_SQUEAL_CACHE", str(tmp_path / "cache"))
    assert cli.main(["wheel-modes"]) == 0
    assert calls[-1] == tmp_path / "cache" / "wheel_modes" / "wheel_c20_modes.npz"
    assert Path(wf.DEFAULT_MODES_PATH).resolve() != calls[-1].resolve()
    assert cli.main(["wheel-modes", "--out", str(tmp_path)]) == 2
    assert "--out" in capsys.readouterr().err


def test_version_and_help_for_every_option():
    """issue 30: `--version`; every option and argument of every subcommand has a help text."""
    import argparse
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", "services.cli", "--version"], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.startswith("squeal (curve-squeal) ") and "Python" in out
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    lacking = [f"{name} {a.dest}" for name, p in sub.choices.items() for a in p._actions
               if a.help in (None, "") and a.dest != "help"]
    assert lacking == []


def test_taichi_lines_stay_off_stdout(capsys, caplog):
    """What Taichi prints on stdout (its banner, its arch) goes to the log, not between the results; a
    partial line that is not Taichi's is written at once; with --quiet Taichi's header is switched off
    for the processes a sweep spawns."""
    import logging
    with caplog.at_level(logging.DEBUG, logger="services.cli"):
        with cli._taichi_off_stdout(quiet=False):
            print("[Taichi] version 1.7.4, llvm 15.0.4, commit b4b956fd, linux, python 3.11.7")
            print("result 1")
            sys.stdout.write("[Tai")
            sys.stdout.write("chi] Starting on arch=x64\n")
            sys.stdout.write("prompt> ")
            assert capsys.readouterr().out == "result 1\nprompt> "
        with cli._taichi_off_stdout(quiet=True):
            assert os.environ["ENABLE_TAICHI_HEADER_PRINT"] == "0"
            print("[Taichi] Starting on arch=x64")
    assert "ENABLE_TAICHI_HEADER_PRINT" not in os.environ or os.environ["ENABLE_TAICHI_HEADER_PRINT"] != "0"
    assert capsys.readouterr().out == ""
    levels = [(r.levelno, r.getMessage()) for r in caplog.records]
    assert levels == [(logging.INFO, "[Taichi] version 1.7.4, llvm 15.0.4, commit b4b956fd, linux, python 3.11.7"),
                      (logging.INFO, "[Taichi] Starting on arch=x64"), (logging.DEBUG, "[Taichi] Starting on arch=x64")]


def test_messages_name_the_cli_flags(tmp_path, capsys):
    """issue 30: `export` said "pass allow_partial=True"; the CLI says --allow-partial."""
    from tests.test_report import synthetic_results, write_store
    url = write_store(synthetic_results(models=("spoint",), tails=False, pending=[3]), tmp_path / "p.zarr")
    assert cli.main(["export", url, str(tmp_path / "copy.zarr")]) == 2
    err = capsys.readouterr().err
    assert "--allow-partial" in err and "allow_partial=True" not in err, err


def test_read_only_commands_speak_before_the_heavy_imports(tmp_path):
    """issue 30: `status`/`show` took 4-12 s before printing anything. Their first line is printed
    before xarray, zarr or the kernels are imported (checked in the import trace, not by a timer)."""
    from tests.test_report import synthetic_results, write_store
    url = write_store(synthetic_results(models=("spoint",), tails=False), tmp_path / "q.zarr")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    for argv, first in ((["status", url], f"store      {url}"), (["show", url, "--case", "0"], f"reading {url}"),
                        (["report", url, "--out", str(tmp_path / "r")], f"squeal report: reading {url}")):
        r = subprocess.run([sys.executable, "-X", "importtime", "-m", "services.cli", *argv], env=env, cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
        lines = r.stdout.splitlines()
        at = next(i for i, ln in enumerate(lines) if ln.startswith(first))
        heavy = [i for i, ln in enumerate(lines) if ln.startswith("import time:")
                 and ln.rsplit("|", 1)[-1].strip() in ("xarray", "zarr", "kernels", "taichi", "dask")]
        assert heavy and at < min(heavy), (argv, lines[at], heavy[:3])
