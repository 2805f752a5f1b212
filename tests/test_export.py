"""Export: a copy of a finished dataset that xarray alone opens, identical to the source."""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr

from services import export as ex
from test_report import s3, synthetic_results, write_store  # noqa: F401  (s3 is a fixture)


def _open(url, **kw):
    return xr.open_zarr(str(url), **kw).load()


def test_export_local_identical_and_no_silent_overwrite(tmp_path):
    src = write_store(synthetic_results(failed=[4]), tmp_path / "src.zarr")
    dst = tmp_path / "shared" / "run.zarr"
    ex.export(src, dst)
    xr.testing.assert_identical(_open(dst), _open(src))
    assert (dst / "zarr.json").is_file()  # a zarr v3 group ...
    assert "consolidated_metadata" in (dst / "zarr.json").read_text()  # ... with consolidated metadata
    with pytest.raises(FileExistsError, match="already exists.*overwrite"):
        ex.export(src, dst)
    # overwrite replaces the whole group: nothing of the earlier dataset survives
    other = write_store(synthetic_results(models=("spoint",), tails=False), tmp_path / "other.zarr")
    ex.export(other, dst, overwrite=True)
    got = _open(dst)
    assert got.sizes["case"] == 20 and "F2_tail" not in got
    xr.testing.assert_identical(got, _open(other))


def test_export_refuses_partial_and_self(tmp_path):
    src = write_store(synthetic_results(pending=[1, 2]), tmp_path / "src.zarr")
    with pytest.raises(ValueError, match="2 pending cases"):
        ex.export(src, tmp_path / "dst.zarr")
    assert not (tmp_path / "dst.zarr").exists()
    ex.export(src, tmp_path / "dst.zarr", allow_partial=True)
    np.testing.assert_array_equal(_open(tmp_path / "dst.zarr").status.values[:3], [1, 0, 0])
    with pytest.raises(ValueError, match="is the source itself"):
        ex.export(src, src, overwrite=True, allow_partial=True)
    assert _open(src).sizes["case"] == 40  # source untouched


def test_export_main_exit_codes(tmp_path, capsys):
    src = write_store(synthetic_results(models=("spoint",)), tmp_path / "src.zarr")
    args = argparse.Namespace(store=src, url=str(tmp_path / "dst.zarr"))
    assert ex.main(args) == 0
    assert "xr.open_zarr" in capsys.readouterr().out
    assert ex.main(args) == 2
    assert "already exists" in capsys.readouterr().err
    assert ex.main(argparse.Namespace(store=str(tmp_path / "missing.zarr"), url=str(tmp_path / "x"))) == 2
    assert "no sweep store at" in capsys.readouterr().err
    cli = pytest.importorskip("services.cli", reason="services/cli.py (sweep engineer) not there yet")
    assert cli.main(["export", src, str(tmp_path / "cli.zarr")]) == 0
    xr.testing.assert_identical(_open(tmp_path / "cli.zarr"), _open(src))
    assert cli.main(["export", src, str(tmp_path / "cli.zarr")]) == 2  # no silent overwrite


@pytest.mark.slow
def test_export_to_s3_read_back_with_xarray_alone(tmp_path, s3, monkeypatch):  # noqa: F811
    ds = synthetic_results(failed=[3])
    src = write_store(ds, tmp_path / "src.zarr")
    ex.export(src, "s3://bucket/shared/run.zarr", dst_storage_options=s3)
    with pytest.raises(FileExistsError):
        ex.export(src, "s3://bucket/shared/run.zarr", dst_storage_options=s3)
    # a colleague's interpreter: isolated (-I), no project on the path, only xarray (+ s3fs) imported
    script = textwrap.dedent(f"""
        import sys, xarray as xr
        assert "services" not in sys.modules and "kernels" not in sys.modules
        remote = xr.open_zarr("s3://bucket/shared/run.zarr", storage_options={s3!r}).load()
        local = xr.open_zarr({src!r}).load()
        xr.testing.assert_identical(remote, local)
        print("IDENTICAL", remote.sizes["case"], int(remote.squeal.sum()))
    """)
    r = subprocess.run([sys.executable, "-I", "-c", script], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split() == ["IDENTICAL", "40", str(int(ds.squeal.sum()))]
    # the CLI path: endpoint from the environment, as a user with an S3-compatible server sets it
    import s3fs
    s3fs.S3FileSystem.clear_instance_cache()
    monkeypatch.setenv("AWS_ENDPOINT_URL", s3["endpoint_url"])
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", s3["key"])
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", s3["secret"])
    assert ex.main(argparse.Namespace(store=src, url="s3://bucket/cli/run.zarr")) == 0
    xr.testing.assert_identical(_open("s3://bucket/cli/run.zarr", storage_options=s3), _open(src))


def test_overwrite_replaces_only_a_sweep_store(tmp_path, capsys):
    """Was: export(..., overwrite=True) deleted any destination (a folder that was no zarr store lost
    its files), also through `nightly --update-baseline`; the CLI refused the --overwrite it advertised."""
    src = write_store(synthetic_results(models=("spoint",)), tmp_path / "src.zarr")
    folder = tmp_path / "thesis"
    folder.mkdir()
    (folder / "chapter1.tex").write_text("months of work")
    import zarr
    other = tmp_path / "other.zarr"
    zarr.open_group(str(other), mode="w").attrs["owner"] = "somebody else"
    for dst in (folder, other):
        with pytest.raises(ValueError, match="not a sweep store of curve-squeal .* refusing to delete it"):
            ex.export(src, dst, overwrite=True)
        assert cli_main(["export", src, str(dst), "--overwrite"]) == 2
        assert "refusing to delete it, even with --overwrite" in capsys.readouterr().err
    assert (folder / "chapter1.tex").read_text() == "months of work"
    assert zarr.open_group(str(other), mode="r").attrs["owner"] == "somebody else"
    dst = tmp_path / "shared.zarr"
    assert cli_main(["export", src, str(dst)]) == 0
    assert cli_main(["export", src, str(dst)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert cli_main(["export", src, str(dst), "--overwrite"]) == 0  # the flag it advertises exists
    xr.testing.assert_identical(_open(dst), _open(src))


def cli_main(argv):
    from services import cli
    return cli.main(argv)


def test_export_through_a_link_to_the_source_is_refused(tmp_path):
    """Issue 31 item 2: `squeal export src.zarr via/src.zarr --overwrite` with ``via`` a symbolic link to
    the source's folder deleted the source before copying it (tails NaN, exit 0 "exported"): the
    same-path check compared the text of the paths. Now real paths are compared, and nesting is refused."""
    src = write_store(synthetic_results(), tmp_path / "src.zarr")
    before = _open(src)
    (tmp_path / "via").symlink_to(tmp_path, target_is_directory=True)
    for dst, why in ((tmp_path / "via" / "src.zarr", "is the source itself"),
                     (tmp_path / "via" / "src.zarr" / "inner.zarr", "lies inside the source"),
                     (tmp_path, "the source .* lies inside it")):
        with pytest.raises(ValueError, match=why):
            ex.export(src, dst, overwrite=True)
    args = argparse.Namespace(store=str(src), url=str(tmp_path / "via" / "src.zarr"), overwrite=True)
    assert ex.main(args) == 2
    xr.testing.assert_identical(_open(src), before)  # tails and all: untouched
    assert np.isfinite(before.F2_tail.values).any()
