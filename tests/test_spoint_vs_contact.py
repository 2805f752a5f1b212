"""The point models against CONTACT in the full squeal model (paper §4.2, Fig. 2; issue 15), on both rails
(the waveguide default and the beam).

CONTACT's squeal runs cost 1-10 min each, so they are stored results of ``references/contact_references.py``
(``references/contact_references.json``); the point models run here (Taichi batch kernels) and are compared with
them, and a staleness test reruns the first 500 steps of stored CONTACT rows with today's code.

The reference is CONTACT coupled implicitly (``"contact-implicit"``: the dynamics' instantaneous term g(0)
in every step). The paper's one-step-lagged coupling (``"contact"``) is not converged in the time step on the
waveguide rail: at dx = 0.5 mm it squeals at the 2.16 kHz (4, 0) axial wheel mode or its harmonic, at
dx = 0.25 mm that oscillation is gone and lagged CONTACT, implicit CONTACT, SPOINT and SPOINT-T agree
(:func:`test_lagged_contact_converges_in_dx_to_the_implicit_coupling`).
"""

import functools

import numpy as np
import pytest

from kernels import default_case, simulate_batch
from references import contact_references


@functools.cache
def _refs():
    """The reference generator (its case list, key and run_case) and its stored rows."""
    return contact_references, contact_references._load()["rows"]


def _row(rail, model, mu, gy, dx=0.5e-3):
    mod, rows = _refs()
    k = mod.key(rail, model, mu, gy, dx)
    if k not in rows:
        pytest.fail(f"no stored reference {k!r}: run `python -m references.contact_references grid dx`")
    row = rows[k]
    assert row.get("error") is None, (k, row["error"])
    return row


GRID = [(mu, gy) for mu in (0.3, 0.4, 0.6) for gy in (-0.005, -0.01, -0.03)]
RAILS = ("wfe", "beam")
POINT_MODELS = ("spoint", "spoint-t")
#: relative tolerance of "the same wheel mode": dominant frequencies within 5 % or a harmonic of each other
MODE_RTOL = 0.05
#: the highest harmonic that counts as the same mode (the largest peaks are the fundamental and its 2nd)
MAX_HARMONIC = 3

#: (model, rail, mu, gy) -> why the target is not met, with the measured numbers
NOT_MET = {}


def same_mode(fa: float, fb: float, rtol: float = MODE_RTOL, max_harmonic: int = MAX_HARMONIC) -> bool:
    r"""Dominant frequencies of the same wheel mode: :math:`|f_\mathrm{hi} - k f_\mathrm{lo}| \le
    \mathrm{rtol}\, k f_\mathrm{lo}` with :math:`k \le` ``max_harmonic`` (k = 1: the same frequency; k > 1: a
    harmonic of the mode's stick-slip cycle; higher k would pair unrelated modes: 444 Hz x 5 is within 2.5 % of
    the 2.16 kHz mode)."""
    hi, lo = max(fa, fb), min(fa, fb)
    if lo <= 0:
        return False
    k = round(hi / lo)
    return 1 <= k <= max_harmonic and abs(hi - k * lo) <= rtol * k * lo


@functools.cache
def _point(model, rail, dx=0.5e-3):
    """The point model over the grid, DURATION and window of the stored references."""
    mod, _ = _refs()
    cases = [mod.reference_case(rail, mu, gy, dx) for mu, gy in GRID]
    return simulate_batch(cases, model, n_window=mod.window(dx))


def _params():
    out = []
    for model in POINT_MODELS:
        for rail in RAILS:
            for mu, gy in GRID:
                reason = NOT_MET.get((model, rail, mu, gy))
                marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
                out.append(pytest.param(model, rail, mu, gy, marks=marks, id=f"{model}-{rail}-mu{mu}-gy{gy}"))
    return out


def test_same_mode():
    assert same_mode(444.4, 888.9) and same_mode(2166.7, 4333.3) and same_mode(2166.7, 2222.2)
    assert not same_mode(444.4, 2166.7) and not same_mode(888.9, 2166.7) and not same_mode(0.0, 444.4)


def test_references_are_complete():
    """Every grid case of both couplings on both rails is stored, computed without error."""
    mod, rows = _refs()
    for rail in RAILS:
        for model in ("contact", "contact-implicit"):
            for mu, gy in GRID:
                _row(rail, model, mu, gy)
    assert all(r["duration"] == mod.DURATION for r in rows.values() if "duration" in r
               and r.get("run_until", "duration") == "duration")


@pytest.mark.parametrize("model, rail, mu, gy", _params())
def test_point_model_agrees_with_implicit_contact(model, rail, mu, gy):
    """Issue 15's targets against the reference: the same squeal verdict; where both squeal, L_F2 within 3 dB
    and the same wheel mode (:func:`same_mode`)."""
    ref = _row(rail, "contact-implicit", mu, gy)
    res = _point(model, rail)
    i = GRID.index((mu, gy))
    assert res["status"][i] == 1, res["reason"][i]
    got = {k: float(res[k][i]) for k in ("L_F2", "dominant_frequency")}
    assert bool(res["squeal"][i]) == ref["squeal"], (got, ref["L_F2"], ref["dominant_frequency"])
    if ref["squeal"]:
        assert abs(got["L_F2"] - ref["L_F2"]) < 3.0, (got, ref["L_F2"])
        assert same_mode(got["dominant_frequency"], ref["dominant_frequency"]), (got, ref["dominant_frequency"])


def test_lagged_contact_converges_in_dx_to_the_implicit_coupling():
    """Where lagged CONTACT and SPOINT disagreed at dx = 0.5 mm (case 5; mu = 0.3, gy = -0.01), halving dx
    brings lagged CONTACT onto implicit CONTACT (same verdict, L_F2 within 2 dB, same dominant frequency), and
    the 2.16 kHz wheel mode no longer dominates: the lagged coupling's oscillation is a time-step error."""
    for mu, gy in ((0.4, -0.01), (0.3, -0.01)):
        lag = _row("wfe", "contact", mu, gy, 0.25e-3)
        imp = _row("wfe", "contact-implicit", mu, gy, 0.25e-3)
        assert lag["squeal"] == imp["squeal"], (mu, gy, lag["L_F2"], imp["L_F2"])
        assert abs(lag["L_F2"] - imp["L_F2"]) < 2.0, (mu, gy, lag["L_F2"], imp["L_F2"])
        assert lag["dominant_frequency"] == pytest.approx(imp["dominant_frequency"], rel=MODE_RTOL)
        assert not same_mode(lag["dominant_frequency"], 2166.7), lag["dominant_frequency"]


@pytest.mark.parametrize("model", POINT_MODELS)
def test_point_models_agree_with_contact_at_the_fine_step(model):
    """At dx = 0.25 mm (both CONTACT couplings converged, previous test) the point models give CONTACT's
    verdict, L_F2 within 1 dB and its dominant frequency in case 5 and at mu = 0.3, gy = -0.01."""
    cases = [(0.4, -0.01), (0.3, -0.01)]
    mod, _ = _refs()
    res = simulate_batch([mod.reference_case("wfe", mu, gy, 0.25e-3) for mu, gy in cases], model,
                         n_window=mod.window(0.25e-3))
    for i, (mu, gy) in enumerate(cases):
        ref = _row("wfe", "contact-implicit", mu, gy, 0.25e-3)
        assert bool(res["squeal"][i]) == ref["squeal"]
        assert abs(res["L_F2"][i] - ref["L_F2"]) < 1.0, (mu, gy, res["L_F2"][i], ref["L_F2"])
        assert res["dominant_frequency"][i] == pytest.approx(ref["dominant_frequency"], rel=MODE_RTOL)


@pytest.mark.parametrize("rail, model, mu, gy", [
    ("wfe", "contact", 0.4, -0.01),
    ("wfe", "contact-implicit", 0.3, -0.01),
    ("beam", "contact", 0.4, -0.01),
])
def test_stored_references_are_current(rail, model, mu, gy):
    """Staleness: the first 500 steps of a stored CONTACT row, recomputed with today's code, equal the stored
    prefix (F2 every 25th step) to 1e-7 relative; a change of the contact, the coupling or the Green's
    functions moves them by far more, round-off between BLAS builds by ~1e-12. On failure rerun the script
    with ``--redo``."""
    from threadpoolctl import threadpool_limits

    from kernels import simulate

    mod, _ = _refs()
    row = _row(rail, model, mu, gy)
    base = mod.reference_case(rail, mu, gy, row["dx"])
    case = base.replace(duration=mod.PREFIX_STEPS * base.dt)
    with threadpool_limits(1):
        th = simulate(case, model)
    np.testing.assert_allclose(th.F2[:mod.PREFIX_STEPS:mod.PREFIX_EVERY], row["prefix"], rtol=1e-7)


# -- the point model's own dx convergence (cheap: SPOINT alone) ----------------------------------------

@pytest.fixture(scope="module", params=RAILS)
def case5_pair(request):
    base = default_case(duration=0.5, rail_model=request.param, run_until="duration", seed_impulse=100 * 3.6e-5)
    fine = base.replace(dx=base.dx / 2, seed_impulse=100 * 1.8e-5)  # the paper protocol: 100 N for one step
    # same analysis time window: twice the samples at half the step
    return base, simulate_batch([base], "spoint", n_window=1000, tail=1000), \
        simulate_batch([fine], "spoint", n_window=2000, tail=2000)


def _peaks(F2, dt, k=2):
    from scipy import signal
    f, P = signal.periodogram(F2, fs=1 / dt, window="hann", detrend="constant")
    return np.sort(f[1:][np.argsort(P[1:])[::-1][:k]])


@pytest.mark.slow
def test_halving_dx_changes_case5_level_by_less_than_1_db(case5_pair):
    base, coarse, fine = case5_pair
    assert coarse["squeal"][0] and fine["squeal"][0]
    assert abs(coarse["L_F2"][0] - fine["L_F2"][0]) < 1.0, (coarse["L_F2"][0], fine["L_F2"][0])


@pytest.mark.slow
def test_halving_dx_keeps_the_stick_slip_spectrum(case5_pair):
    """The two largest spectral peaks (fundamental and first harmonic of the stick-slip cycle) stay put."""
    base, coarse, fine = case5_pair
    bin_hz = 1 / (1000 * base.dt)
    np.testing.assert_allclose(_peaks(coarse["F2_tail"][0], base.dt), _peaks(fine["F2_tail"][0], base.dt / 2),
                               atol=bin_hz * 1.0001)


@pytest.mark.slow
def test_halving_dx_keeps_the_dominant_frequency(case5_pair):
    """The 444 Hz fundamental and the 889 Hz harmonic are close in level (beam rail, measured at 0.3 s:
    2.0 dB apart at dx = 0.5 mm, 0.2 dB the other way round at 0.25 mm, so the largest peak jumped an
    octave); by 0.5 s the limit cycle has settled and the largest peak is the same at both dx."""
    base, coarse, fine = case5_pair
    bin_hz = 1 / (1000 * base.dt)
    assert abs(coarse["dominant_frequency"][0] - fine["dominant_frequency"][0]) <= bin_hz * 1.0001


# -- at the decided state (issue 25): every case run until its state is decided -------------------------

def _decided_rows(rail):
    mod, rows = _refs()
    out = {}
    for mu, gy in GRID:
        k = mod.key(rail, "contact-implicit", mu, gy, 0.5e-3, True)
        if k in rows and rows[k].get("error") is None:
            out[(mu, gy)] = rows[k]
    return out


@functools.cache
def _point_decided(model, rail):
    mod, _ = _refs()
    cases = [mod.reference_case(rail, mu, gy, 0.5e-3, True) for mu, gy in GRID]
    return simulate_batch(cases, model, n_window=mod.window(0.5e-3))


#: (model, rail, mu, gy) -> why the decided-state target is not met, with the measured numbers
NOT_MET_DECIDED = {
    (m, "wfe", 0.6, -0.01): "not the same state (both quiet): the point model reaches a 27.4 dB limit cycle "
                            "(growth 20 1/s), implicit CONTACT falls to -15.7 dB, rises 6 dB and then rings flat "
                            "at -10.0 dB, stationary from 0.96 s (it never grew GROWN_DB; linearly it is unstable "
                            "at 5.5 1/s against SPOINT's 26.6: CONTACT's micro-slip saturates the growth at 0.3 N)"
    for m in ("spoint", "spoint-t")}


def _decided_params():
    out = []
    for model in POINT_MODELS:
        for rail in RAILS:
            for mu, gy in GRID:
                reason = NOT_MET_DECIDED.get((model, rail, mu, gy))
                marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
                out.append(pytest.param(model, rail, mu, gy, marks=marks, id=f"{model}-{rail}-mu{mu}-gy{gy}"))
    return out


@pytest.mark.parametrize("rail", RAILS)
def test_decided_references_are_stored(rail):
    """The grid's implicit CONTACT runs to the decided state are stored for both rails
    (references/contact_references.py limit), each with the state, growth rate and envelope it reached."""
    rows = _decided_rows(rail)
    missing = [k for k in GRID if k not in rows]
    assert not missing, f"no decided CONTACT rows for {missing}: run `python -m references.contact_references limit`"
    for r in rows.values():
        assert r["run_until"] == "decided" and r["simulated_time"] <= r["duration"] and len(r["envelope_db"]) > 1


def _assert_agrees_at_the_decided_state(res, i, ref):
    """Case ``i`` of the point model's batch ``res`` against CONTACT's decided row ``ref``: the same state and
    verdict; where they squeal, L_F2 within 1 dB, the same wheel mode and the growth rate within 5 %."""
    assert res["status"][i] == 1, res["reason"][i]
    got = {k: float(res[k][i]) for k in ("L_F2", "dominant_frequency", "state", "growth_rate")}
    assert got["state"] == ref["state"], (got, ref["state"], ref["L_F2"])
    assert bool(res["squeal"][i]) == ref["squeal"], (got, ref["L_F2"])
    if ref["squeal"]:
        assert abs(got["L_F2"] - ref["L_F2"]) <= 1.0, (got, ref["L_F2"])
        assert same_mode(got["dominant_frequency"], ref["dominant_frequency"]), (got, ref["dominant_frequency"])
        assert got["growth_rate"] == pytest.approx(ref["growth_rate"], rel=0.05), (got, ref["growth_rate"])


@pytest.mark.parametrize("model, rail, mu, gy", _decided_params())
def test_point_model_agrees_with_implicit_contact_at_the_decided_state(model, rail, mu, gy):
    """Issue 25's targets against implicit CONTACT run to its decided state: the same state and verdict; where
    both reach a limit cycle, L_F2 within 1 dB, the same wheel mode and the growth rate within 5 %."""
    ref = _decided_rows(rail).get((mu, gy))
    if ref is None:
        pytest.fail(f"no decided CONTACT row for {rail} mu={mu} gy={gy}: run "
                    "`python -m references.contact_references limit`")
    res = _point_decided(model, rail)
    i = GRID.index((mu, gy))
    _assert_agrees_at_the_decided_state(res, i, ref)


# -- falling friction (issue 28): SPOINT's global curve derived from CONTACT with the local law ---------------

def _falling_rows():
    mod, rows = _refs()
    return {(mu, gy): rows[k] for mu, gy in GRID
            if (k := mod.key("wfe", "contact-implicit", mu, gy, 0.5e-3, True, True)) in rows
            and rows[k].get("error") is None}


@functools.cache
def _point_falling(model):
    mod, _ = _refs()
    cases = [mod.reference_case("wfe", mu, gy, 0.5e-3, True, True) for mu, gy in GRID]
    return simulate_batch(cases, model, n_window=mod.window(0.5e-3))


#: (mu, gy) -> why the falling-law target is not met, with the measured numbers
NOT_MET_FALLING = {
    (0.3, -0.005): "not the same state (both quiet): SPOINT decays (-11.1 1/s, linearly -5.5 1/s at the (2, 1) "
                   "mode), implicit CONTACT with the local falling law grows from its trough to a 19.7 dB limit "
                   "cycle at 889 Hz (0.86 1/s). In partial slip the law falls in CONTACT's slip zone element by "
                   "element, while SPOINT sees only the steady-rolling global curve, which still rises at this "
                   "creepage; not examined further",
    (0.6, -0.01): "growth rate only: SPOINT's envelope grows at 39.7 1/s (its linear root 37.3), implicit "
                  "CONTACT's at 48.7 1/s; the verdict, the level (41.5 against 41.9 dB) and the mode (889 Hz) "
                  "agree. The case that saturates lowest of the squealing ones; not examined further",
}


def test_falling_references_are_stored():
    """Implicit CONTACT with the falling law (references/contact_references.py falling) on the waveguide grid,
    each row run to its decided state with the law it used."""
    rows = _falling_rows()
    missing = [k for k in GRID if k not in rows]
    assert not missing, f"no falling-law CONTACT rows for {missing}: run `python -m references.contact_references falling`"
    mod, _ = _refs()
    for (mu, gy), r in rows.items():
        assert r["friction_law"] == mod.FALLING["friction_law"] and r["mu_kinetic"] == pytest.approx(mod.KINETIC_RATIO * mu)
        assert r["run_until"] == "decided" and r["simulated_time"] <= r["duration"]


@pytest.mark.parametrize("mu, gy", [pytest.param(mu, gy, marks=[pytest.mark.xfail(strict=True, reason=r)]
                                                 if (r := NOT_MET_FALLING.get((mu, gy))) else [],
                                                 id=f"mu{mu}-gy{gy}") for mu, gy in GRID])
def test_spoint_agrees_with_implicit_contact_with_falling_friction(mu, gy):
    """Issue 28's target: with the exponential local law mu_k = 3/4 mu (halved at 1 m/s), SPOINT on its global
    curve derived from CONTACT with that law against implicit CONTACT with the law element by element, both run
    to the decided state: the same state and verdict; where they squeal, L_F2 within 1 dB, the same wheel mode
    and the growth rate within 5 % (measured: within 0.4 dB and 0.3 %, every squealing case at 889 Hz, the
    second harmonic of the (2, 0) mode's stick-slip cycle)."""
    ref = _falling_rows().get((mu, gy))
    if ref is None:
        pytest.fail(f"no falling-law CONTACT row for mu={mu} gy={gy}: run `python -m references.contact_references falling`")
    res = _point_falling("spoint")
    i = GRID.index((mu, gy))
    _assert_agrees_at_the_decided_state(res, i, ref)
