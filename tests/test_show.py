"""``squeal show``: one case with units where they apply, a table when several cases match, hints with
the nearest stored values when none does. The store is written with known values (no kernels run)."""

from __future__ import annotations

import numpy as np
import pytest

from kernels.squeal.metrics import METRICS
from services import cli
from services import store as st
from sweeps import parse_spec

SPEC = """
[sweep]
name = "show-test"

[axes]
mu = [0.3, 0.4]
gy = {start = 0.0, stop = -0.027, num = 4}

[[reference]]
model = "contact"
gy = [-0.009]

[run]
duration = 0.1
chunk = 4
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    spec = parse_spec(SPEC, "show-test.toml")
    cases = spec.cases()
    url = str(tmp_path_factory.mktemp("show") / "s.zarr")
    st.create(url, cases, spec)
    for s in st.chunk_slices(len(cases), spec.chunk):
        idx = np.arange(s.start, s.stop)
        res = {m: 10.0 * idx + j for j, m in enumerate(METRICS)}
        res["squeal"] = (idx % 2).astype(float)
        res["status"] = np.full(idx.size, st.DONE, np.int8)
        st.write_chunk(url, s, res)
    return url, cases


def _find(cases, **kw):
    return next(k for k, c in enumerate(cases) if all(np.isclose(getattr(c, f), v) if isinstance(v, float)
                                                       else getattr(c, f) == v for f, v in kw.items()))


def test_one_case_units_only_on_numbers(store, capsys):
    url, cases = store
    k = _find(cases, mu=0.4, gy=-0.009, model="spoint")
    assert cli.main(["show", url, "--where", "mu=0.4", "gy=-0.009", "model=spoint"]) == 0
    lines = {ln.split()[0]: ln.split()[1:] for ln in capsys.readouterr().out.splitlines()[1:]}
    assert lines["model"] == ["spoint"] and lines["rail_model"] == ["wfe"]  # strings: no unit
    assert len(lines["case_key"]) == 1
    assert lines["squeal"] == ["yes" if k % 2 else "no"] and lines["status"] == ["done"]  # flags: no unit
    assert lines["mu"] == ["0.4"] and lines["gy"] == ["-0.009"]  # dimensionless: no "1"
    assert lines["preload"][1:] == ["N"] and lines["L_F2"] == [f"{10.0 * k:g}", "dB", "re", "1", "N"]
    assert lines["speed"][1:] == ["m/s", "(50", "km/h)"]


def test_several_matches_give_a_table(store, capsys):
    url, cases = store
    assert cli.main(["show", url, "--where", "mu=0.4"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "5 cases match --where mu=0.4; add FIELD=VALUE to pick one, or use --case K:"
    head = out[1].split()
    assert head == ["case", "gy", "model", "status", "L_F2", "(dB)", "squeal"]  # only what differs
    rows = [ln.split() for ln in out[2:]]
    want = [k for k, c in enumerate(cases) if c.mu == 0.4]
    assert [int(r[0]) for r in rows] == want
    for r in rows:
        k = int(r[0])
        assert float(r[1]) == pytest.approx(cases[k].gy) and r[2] == cases[k].model
        assert r[3] == "done" and float(r[4]) == pytest.approx(10.0 * k) and r[5] == ("yes" if k % 2 else "no")


def test_no_match_names_the_nearest_values(store, capsys):
    url, _ = store
    assert cli.main(["show", url, "--where", "gy=-0.01", "mu=0.4"]) == 2
    err = capsys.readouterr().err
    assert "gy = -0.01 is not in the store; nearest: -0.009 or -0.018" in err
    assert "mu = " not in err  # mu = 0.4 exists
    assert cli.main(["show", url, "--where", "model=SPOINT"]) == 2
    assert "did you mean 'spoint'?" in capsys.readouterr().err
    assert cli.main(["show", url, "--where", "speed=50"]) == 2
    assert "50 km/h is speed_kmh=50, speed=50km/h or speed=13.8889" in capsys.readouterr().err
    assert cli.main(["show", url, "--where", "speed_kmh=60"]) == 2
    assert "speed_kmh = 60 is not in the store; nearest: 50 km/h" in capsys.readouterr().err


@pytest.mark.parametrize("given", ["speed_kmh=50", "speed=50km/h", "speed=50 km/h", "speed='50 km/h'",
                                   "speed=13.8889", "speed=13.88888888888889", "speed_ms=13.8889"])
def test_where_takes_display_units_and_the_values_it_printed(store, capsys, given):
    """issue 30: `--where speed=16.6667` was refused with "nearest: 16.6667", `speed_kmh=60` not accepted."""
    url, cases = store
    assert cli.main(["show", url, "--where", "mu=0.4", "gy=-0.009", "model=spoint", given]) == 0, \
        capsys.readouterr().err
    out = capsys.readouterr().out
    assert out.startswith(f"case {_find(cases, mu=0.4, gy=-0.009, model='spoint')} of show-test")


def test_where_does_not_match_a_value_it_did_not_print(store, capsys):
    """The printed-value rule is 6 significant digits, not a loose tolerance: 13.888 is no stored speed."""
    url, _ = store
    assert cli.main(["show", url, "--where", "mu=0.4", "gy=-0.009", "model=spoint", "speed=13.888"]) == 2
    assert "speed = 13.888 is not in the store; nearest: 13.8889" in capsys.readouterr().err


def test_no_match_together_names_what_goes_with_what(store, capsys):
    url, _ = store
    assert cli.main(["show", url, "--where", "model=contact", "gy=-0.018"]) == 2
    err = capsys.readouterr().err
    assert "with gy=-0.018, model takes: spoint" in err
    assert "with model=contact, gy takes: -0.009" in err


def test_bad_requests(store, capsys):
    url, _ = store
    assert cli.main(["show", url, "--where", "mue=0.4"]) == 2
    assert "--where 'mue=0.4' is not allowed" in capsys.readouterr().err
    assert cli.main(["show", url, "--where", "mu=high"]) == 2
    assert "mu is a number" in capsys.readouterr().err
    assert cli.main(["show", url, "--case", "99"]) == 2
    assert "--case 99 is not allowed" in capsys.readouterr().err
