"""``--out DIR`` of report/demo/nightly (issue 30, issue 31 item 3): written only into a new or empty
folder or one a squeal command wrote before (its marker), never into a store; a file the command did
not write is never deleted."""

from __future__ import annotations

import json

import pytest

from services import cli, outdir
from services import report
from tests.test_report import synthetic_results, write_store


def _tree(path):
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_store(synthetic_results(models=("spoint",), tails=False), tmp_path_factory.mktemp("o") / "s.zarr")


def test_a_folder_of_other_files_is_refused_untouched(tmp_path, store, capsys):
    out = tmp_path / "mine"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "holiday.png").write_bytes(b"not a report figure")
    (out / "notes.csv").write_text("a,b\n")
    before = _tree(out)
    assert cli.main(["report", store, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {str(out)!r} is not allowed: it holds files no squeal command wrote (figures, notes.csv)" in err
    assert _tree(out) == before  # nothing deleted, nothing written


@pytest.mark.parametrize("where", ["store", "inside"])
def test_never_into_a_store(tmp_path, store, capsys, where):
    target = store if where == "store" else f"{store}/L_F2/report"
    assert cli.main(["report", store, "--out", target]) == 2
    err = capsys.readouterr().err
    assert ("is a sweep store" if where == "store" else "is inside the sweep store") in err, err
    with pytest.raises(ValueError, match="never written into a store"):
        report.write_report(store, target)


def test_a_second_report_replaces_only_what_the_first_wrote(tmp_path, store):
    out = tmp_path / "r"
    report.write_report(store, out)
    mark = json.loads((out / outdir.MARKER).read_text())
    assert set(mark["entries"]) == {"index.html", "report.json", "figures", "cases.csv"}
    assert "figures/stability_L_F2.png" in mark["files"]
    # a figure of an earlier report that this store no longer has goes; a file the user put there stays
    (out / "figures" / "old_map.png").write_bytes(b"x")
    outdir.record(out, set(mark["files"]) | {"figures/old_map.png"})
    (out / "figures" / "my_sketch.png").write_bytes(b"mine")
    report.write_report(store, out)
    assert not (out / "figures" / "old_map.png").exists()
    assert (out / "figures" / "my_sketch.png").read_bytes() == b"mine"
    assert "figures/old_map.png" not in json.loads((out / outdir.MARKER).read_text())["files"]


def test_an_empty_folder_is_taken(tmp_path, store):
    out = tmp_path / "empty"
    out.mkdir()
    assert report.write_report(store, out).exists()
    assert outdir.read_marker(out)["written_by"] == "curve-squeal report"
