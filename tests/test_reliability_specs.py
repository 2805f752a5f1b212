"""Issue 17, the shipped specs run end to end with the real kernels: ``nightly`` as shipped (it was
invalid: "[reference 1] mu = 0.4 ... not a value of the axis", so `squeal nightly` always exited 2) and
``paper`` with short durations (its 12 CONTACT cases of 0.5 s take an hour); ``demo`` runs in
``tests/test_cli.py``."""

from __future__ import annotations

import re

import numpy as np
import pytest
import xarray as xr

from services import cli, report
from services import store as st
from sweeps import load_spec, parse_spec


@pytest.mark.slow
def test_shipped_nightly_runs_and_passes_against_its_own_baseline(tmp_path, capsys):
    spec = load_spec("nightly")
    cases = spec.cases()
    assert len(cases) == 25 and {(c.mu, c.gy, c.model) for c in cases if c.model == "contact"} == {
        (0.4, -0.01, "contact")}  # the seed's case 5
    base, store = str(tmp_path / "baseline.zarr"), str(tmp_path / "out" / "current.zarr")
    argv = ["nightly", "--baseline", base, "--store", store, "--out", str(tmp_path / "out")]
    assert cli.main(argv + ["--update-baseline"]) == 0, capsys.readouterr().err
    ds = xr.open_zarr(base).load()
    assert ds.sizes["case"] == 25 and (ds.status.values == st.DONE).all(), ds.reason.values
    assert st.verify(base).ok and (tmp_path / "out" / "index.html").is_file()
    capsys.readouterr()
    assert cli.main(argv[:-2] + ["--out", str(tmp_path / "again")]) == 0  # resumes: nothing to run
    assert "PASS: 25 cases matched" in capsys.readouterr().out


@pytest.mark.slow
def test_shipped_paper_spec_runs_end_to_end_with_short_durations(tmp_path):
    text = load_spec("paper").text
    short = re.sub(r"duration = 3\.0", "duration = 0.004", text).replace("tail = 2000", "tail = 50")
    spec = parse_spec(short + "\n[metrics]\nwindow = 100\n", "paper-short.toml")
    cases = spec.cases()
    assert len(cases) == 7 * 11 + 12 + 12
    url = str(tmp_path / "paper.zarr")
    assert cli.main(["sweep", str(_write(tmp_path, spec)), "--store", url, "--quiet", "--workers", "2"]) == 0
    ds = xr.open_zarr(url).load()
    assert (ds.status.values == st.DONE).all(), sorted(set(ds.reason.values.tolist()))
    assert sorted(set(np.asarray(ds.model.values).tolist())) == ["contact", "fastsim", "spoint"]
    assert st.verify(url).ok
    index = report.write_report(url, tmp_path / "report")
    assert index.is_file()


def _write(tmp_path, spec):
    p = tmp_path / "paper-short.toml"
    p.write_text(spec.text)
    return p
