"""The friction-management sweep (issue 28): the shipped spec, a 2-case version of it end to end into a store
(a falling and a rising traction curve at mu = 0.4), and the report's local-law figure of that store."""

import re
from pathlib import Path

import numpy as np
import pytest

from kernels import linear_stability
from services import runner
from services import store as st
from sweeps import load_spec, parse_spec

SHIPPED = Path(__file__).parents[1] / "sweeps" / "friction_management.toml"


def test_shipped_spec_spans_falling_flat_and_rising_curves():
    spec = load_spec("friction_management")
    cases = spec.cases()
    spoint = [c for c in cases if c.model == "spoint"]
    assert len(spoint) == 18 and {c.rail_model for c in spoint} == {"wfe"}
    # the local slope at zero slip, (mu_k - mu_s) ln2 / v (kernels.contact.friction_law)
    slopes = {(c.mu, c.mu_kinetic): c.local_friction.dmu_ds(0.0) for c in spoint}
    for mu in (0.3, 0.4, 0.5):
        assert slopes[(mu, 0.2)] < 0 < slopes[(mu, 0.6)]  # falling and rising at every level
    assert slopes[(0.4, 0.4)] == 0.0 and spoint[0].local_friction.kind == "exponential"
    # inside the unique-solution regime of CONTACT's slip-velocity iteration (|mu'| < 1 s/m, README)
    assert max(abs(s) for s in slopes.values()) < 0.25
    ref = [c for c in cases if c.model == "contact"]
    assert [(c.mu, c.mu_kinetic, c.gy, c.duration) for c in ref] == [(0.4, 0.2, -0.01, 0.05), (0.4, 0.6, -0.01, 0.05)]


def _two_case_spec():
    """The shipped spec cut to mu = 0.4, mu_kinetic = 0.2 / 0.6, gy = -0.01, without the CONTACT references."""
    text = SHIPPED.read_text()
    for old, new in (("mu = [0.3, 0.4, 0.5]", "mu = [0.4]"), ("mu_kinetic = [0.2, 0.4, 0.6]", "mu_kinetic = [0.2, 0.6]"),
                     ("gy = [-0.01, -0.03]", "gy = [-0.01]")):
        assert old in text
        text = text.replace(old, new)
    text = re.sub(r"\[\[reference\]\].*?\n\n", "", text, flags=re.S)
    spec = parse_spec(text, "friction_management-2.toml")
    assert len(spec.cases()) == 2
    return spec


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """About 15 s on 2 cores (two CONTACT-derived global curves of 52 nodes, 3 s each, and SPOINT)."""
    url = str(tmp_path_factory.mktemp("fm") / "fm.zarr")
    runner.run_sweep(_two_case_spec(), url, workers=1, progress=None)
    return url


def test_two_case_sweep_runs_into_a_store(store):
    """The falling curve squeals and the rising one decays, as the linear analysis predicts for these laws:
    the falling case's time-domain growth rate is the linear one's (79.8 1/s) within 10 %."""
    ds = st.open_dataset(store)
    assert list(ds.mu_kinetic.values) == [0.2, 0.6]
    assert list(ds.friction_law.values) == ["exponential"] * 2
    assert list(ds.friction_source.values) == ["contact-law"] * 2
    spec = _two_case_spec()
    falling, rising = spec.cases()
    lin = [linear_stability(c, "spoint").growth_rate for c in (falling, rising)]
    assert lin[0] > 0 > lin[1]
    assert list(ds.squeal.values) == [1.0, 0.0]
    assert ds.L_F2.values[0] > ds.L_F2.values[1] + 40 and ds.L_WA.values[0] > ds.L_WA.values[1] + 40
    assert ds.growth_rate.values[0] == pytest.approx(lin[0], rel=0.1) and ds.growth_rate.values[1] < 0
    # each case's stored global curve rises to a peak and goes to the law's kinetic level
    k = ds.friction_curve.values
    mus = ds.friction_mu.values
    assert np.max(mus[k[0]]) < 0.4 and mus[k[0]][-1] == pytest.approx(0.2, abs=2e-3)
    assert mus[k[1]][-1] > 0.55


def test_report_draws_each_local_law_beside_its_global_curve(store, tmp_path):
    """The report of the falling/rising store has the local-law figure and its CSV: per law, the global
    curve at its stored nodes next to the law there. In full slip (the last node, s = 11 m/s) every element
    slips at about s, so the global curve meets the law; a falling law's global curve never exceeds mu_s."""
    import json

    import pandas as pd

    from services.report import write_report

    index = write_report(store, tmp_path / "report")
    html = index.read_text()
    assert 'id="friction-laws"' in html and "figures/friction_laws.csv" in html
    assert (tmp_path / "report" / "figures" / "friction_laws.png").stat().st_size > 0
    man = json.loads((tmp_path / "report" / "report.json").read_text())
    assert [g["law"][:3] for g in man["friction_laws"]] == [["exponential", 0.4, 0.2], ["exponential", 0.4, 0.6]]
    assert all(g["global_curve"] for g in man["friction_laws"])
    rows = pd.read_csv(tmp_path / "report" / "figures" / "friction_laws.csv")
    ds = st.open_dataset(store)
    for k, muk in enumerate((0.2, 0.6)):
        g = rows[rows.group == k]
        np.testing.assert_array_equal(g["global mu(s)"], ds.friction_mu.values[ds.friction_curve.values[k]])
        local = muk + (0.4 - muk) * 2.0 ** (-g["s [m/s]"].to_numpy() / 1.0)  # the law, written out
        np.testing.assert_allclose(g["local mu(s)"], local, rtol=1e-12)
        last = g.iloc[-1]
        assert last["global mu(s)"] == pytest.approx(last["local mu(s)"], abs=5e-3)
    falling = rows[rows.group == 0]
    assert falling["global mu(s)"].max() < 0.4
