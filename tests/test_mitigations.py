"""Measures in a sweep (issue 29): [[measure]] specs, the store, and the report's mitigation table."""

import pytest

from kernels import default_case, linear_stability
from services import runner
from services import store as st
from services.mitigations import mitigation_rows
from sweeps import load_spec, parse_spec

SPEC = """
[sweep]
name = "measures"
[axes]
mu = [0.4, 0.5]
[fixed]
gy = -0.01
[[measure]]
name = "damper 0.002"
wheel_damper_zeta = 0.002
[[measure]]
name = "damper 0.01"
wheel_damper_zeta = 0.01
[run]
duration = 3.0
"""


def test_measures_expand_the_whole_grid_once_each():
    spec = parse_spec(SPEC)
    cases = spec.cases()
    assert [(c.mu, c.wheel_damper_zeta) for c in cases] == [(0.4, 0.0), (0.5, 0.0), (0.4, 0.002), (0.5, 0.002),
                                                            (0.4, 0.01), (0.5, 0.01)]
    pairs = spec.measure_pairs()
    assert [p[0] for p in pairs] == ["damper 0.002"] * 2 + ["damper 0.01"] * 2
    assert load_spec("mitigation").measure_pairs()  # the shipped mitigation sweep parses


@pytest.mark.parametrize("bad, why", [
    ('[[measure]]\nname = "x"\nmu = 0.3\n', "not an axis"),
    ('[[measure]]\nname = "x"\n', "at least one Case field"),
    ('[[measure]]\nwheel_damper_zeta = 0.1\n', "name"),
    ('[[measure]]\nname = "x"\nwheel_damper_zeta = 0.3\n', r"\[measure 2\] wheel_damper_zeta = 0.3"),
    ('[[measure]]\nname = "damper 0.01"\nwheel_damper_zeta = 0.1\n', "its own name"),
])
def test_bad_measures_are_refused_naming_the_section(bad, why):
    with pytest.raises(ValueError, match=why):
        parse_spec(SPEC.replace("[run]", bad + "[run]"), "m.toml")


def test_mitigation_table_ranks_the_measures(tmp_path):
    """Case 5 and mu = 0.5 squeal without a damper (43.1, 40.3 dB); zeta = 0.002 only slows the growth (linear
    13.6 and 20.4 1/s) and both still reach limit cycles, at 42.4 and 39.6 dB -- the second just under the
    40 dB verdict, so half still squeal; zeta = 0.01 makes both decay: the table ranks it first, nothing
    squeals, and the levels fall by tens of dB."""
    url = str(tmp_path / "m.zarr")
    runner.run_sweep(parse_spec(SPEC), url, workers=1, progress=None)
    ds = st.open_dataset(url)
    rows = {r["measure"]: r for r in mitigation_rows(ds)}
    assert [r["measure"] for r in mitigation_rows(ds)] == ["damper 0.01", "damper 0.002"]
    strong, weak = rows["damper 0.01"], rows["damper 0.002"]
    assert strong["cases"] == weak["cases"] == 2 and strong["squeal_baseline"] == weak["squeal_baseline"] == 1.0
    assert strong["squeal"] == 0.0 and weak["squeal"] == 0.5
    assert strong["growth_max"] < 0 and strong["L_WA"] < -20 and strong["L_pA"] < -20
    assert abs(weak["L_pA"]) < 3  # the limit cycle hardly moves while the mode stays unstable
    lin = [linear_stability(default_case(mu=mu, wheel_damper_zeta=0.002), "spoint").growth_rate for mu in (0.4, 0.5)]
    assert weak["growth_max"] == pytest.approx(max(lin), rel=0.05)
    from services.report import write_report
    index = write_report(url, tmp_path / "report")
    html = index.read_text()
    assert 'id="mitigation-table"' in html and html.index("damper 0.01") < html.index("damper 0.002")
    assert (tmp_path / "report" / "figures" / "mitigations.png").stat().st_size > 0
