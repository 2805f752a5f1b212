"""The README's Python examples run as written, and their printed claims hold."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_block(after: str, nth: int = 0) -> str:
    text = README.read_text()
    start = text.index(after)
    return re.findall(r"```python\n(.*?)```", text[start:], re.S)[nth]


@pytest.mark.slow
def test_readme_example_runs():
    ns: dict = {}
    exec(compile(_python_block("## Using it from Python"), "README.md", "exec"), ns)
    th, out = ns["th"], ns["out"]
    # the seed's case 5 squeals (paper Fig. 3), and the batch path agrees with it on its own case
    assert th.metrics()["squeal"]
    assert np.all(out["status"] == 1) and len(out["L_F2"]) == 9


def test_quickstart_has_the_two_commands():
    text = README.read_text()
    quick = text[text.index("## Quickstart"):text.index("## Using it from Python")]
    cmds = re.findall(r"```bash\n(.*?)\n```", quick, re.S)
    assert cmds == ['pip install . && squeal demo', 'pip install ".[test]" && python -m pytest']
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python3 -m pytest" in ci and '".[test]"' in ci


@pytest.fixture
def demo_like_store(tmp_path, monkeypatch):
    """``demo.zarr`` in the working directory, written by the store as a sweep does (the demo spec's
    cases, known metrics, two pending and one failed case): real dtypes (variable-width strings) and
    holes in the grid (FASTSIM on four cells only), no kernels run."""
    from kernels.squeal.metrics import METRICS
    from services import store as st
    from sweeps import load_spec

    spec = load_spec("demo")
    from services.runner import plan
    cases = plan(spec.cases())
    monkeypatch.chdir(tmp_path)
    st.create("demo.zarr", cases, spec)
    n = len(cases)
    L = np.arange(n, dtype=float)
    status = np.full(n, st.DONE, np.int8)
    status[[5, 6]] = st.PENDING
    status[7] = st.FAILED
    for s in st.chunk_slices(n, spec.chunk):
        res = {m: np.full(s.stop - s.start, 1.0) for m in METRICS}
        res["L_F2"] = L[s]
        res["squeal"] = (L[s] % 2 == 0).astype(float)
        res["status"] = status[s]
        res["reason"] = np.array(["NormalSolveError: made up" if x == st.FAILED else "" for x in status[s]],
                                 dtype=object)
        res["F2_tail"] = np.ones((s.stop - s.start, spec.tail))
        st.write_chunk("demo.zarr", s, res)
    return cases, L, status


def test_xarray_snippet_runs_on_a_store(demo_like_store, capsys):
    cases, L, status = demo_like_store
    ns: dict = {}
    exec(compile(_python_block("A colleague needs only xarray"), "README.md", "exec"), ns)
    done, grid = ns["done"], ns["grid"]
    assert done.sizes["case"] == int((status == 1).sum()) == len(cases) - 3
    np.testing.assert_array_equal(done.L_F2.values, L[status == 1])
    printed = capsys.readouterr().out
    assert "L_F2" in printed and "squeal" in printed and "spoint" in printed
    spoint = grid.L_F2.sel(model="spoint")
    assert spoint.shape == (8, 10)
    for k, c in enumerate(cases):
        cell = grid.L_F2.sel(model=c.model, mu=c.mu, gy=c.gy).values
        assert (cell == L[k]) if status[k] == 1 else np.isnan(cell)


def test_open_grid_snippet(demo_like_store, capsys):
    cases, L, status = demo_like_store
    ns: dict = {}
    exec(compile(_python_block("A colleague needs only xarray", 1), "README.md", "exec"), ns)
    g = ns["g"]
    assert list(g.L_F2.dims) == ["model", "mu", "gy"] and g.sizes == {"model": 2, "mu": 8, "gy": 10}
    k5 = {c.model: k for k, c in enumerate(cases) if c.mu == 0.4 and c.gy == -0.01}
    got = g.L_F2.sel(mu=0.4, gy=-0.01, method="nearest")
    assert {str(m): float(got.sel(model=m)) for m in got.model.values} == {m: L[k] for m, k in k5.items()}
    printed = capsys.readouterr().out
    assert "fastsim" in printed and "spoint" in printed
    # nearest: gy = -0.011 is not on the grid, -0.01 is next to it (pandas has no "nearest" string:
    # a string dimension is selected exactly, in its own .sel)
    assert float(g.L_F2.sel(model="spoint").sel(mu=0.41, gy=-0.011, method="nearest")) == L[k5["spoint"]]
    # strings are plain numpy strings, "" where a cell has no case; xarray operations work on them
    assert g.reason.dtype.kind == "U" and g.case_key.dtype.kind == "U"
    assert g.reason.sel(model="fastsim", mu=0.3, gy=0.0).item() == ""
    f = [k for k, s in enumerate(status) if s == 2][0]
    assert g.reason.sel(model=cases[f].model, mu=cases[f].mu, gy=cases[f].gy).item() == "NormalSolveError: made up"
    done = g.where(g.status == 1)  # NaN-padding strings raised a DTypePromotionError on the flat store
    assert int(np.isfinite(done.L_F2).sum()) == len(cases) - 3
    assert len(g.reset_coords()[["L_F2", "squeal"]].to_dataframe()) == 2 * 8 * 10
    assert float(g.speed) == cases[0].speed  # not swept: a scalar coordinate
    assert "F2_tail" not in g
    from services.store import open_grid
    tails = open_grid("demo.zarr", tails=True)
    assert tails.F2_tail.dims == ("model", "mu", "gy", "tail_step") and tails.F2_tail.chunks is not None
