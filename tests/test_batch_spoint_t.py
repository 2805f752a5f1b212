"""The SPOINT-T batch kernel (kernels.batch.spoint_t) against its numpy reference (kernels.contact.spoint_t via
kernels.simulate): the calibration look-up against numpy.interp, whole histories on the default waveguide rail,
SPOINT's kernel as the seed-table limit, lane and batch independence, a failed lane, the registry path."""

import warnings

import numpy as np
import pytest

from kernels import case_dynamics, default_case, friction_curve_for
from kernels.batch import spoint_t as kst
from kernels.batch.simulate import TAICHI_MODELS, simulate_batch
from kernels.contact import spoint_t as spt
from kernels.contact.spoint_t_calibration import calibration_for
from kernels.registry import CONTACT_MODELS, load
from kernels.squeal.metrics import METRIC_NAMES
from kernels.squeal.simulate import simulate

from conftest import hertz_of, one_mode_dynamics

#: default waveguide rail, 0.5 s (measured with the numpy reference): partial slip throughout (0.4, -0.005),
#: stick-slip limit cycles at 889 Hz (0.4, -0.01: case 5, 138 stick/slip transitions; 0.6, -0.01: 330;
#: 0.6, -0.03: 234, squealing at 62 dB), saturated, in full slip at every step (0.3, -0.03); and with a
#: longitudinal creepage, so that F1 and its load term take part (0.6, -0.03, gx = -0.003: stick-slip at 889 Hz,
#: 203 transitions, F1 and F3 swinging by 8 kN)
DEFAULT_RAIL = ((0.4, -0.005), (0.4, -0.01), (0.6, -0.01), (0.6, -0.03), (0.3, -0.03))
GX_CASE = dict(mu=0.6, gy=-0.03, gx=-0.003)


def _seed_calibration(case):
    """SPOINT's constant compliance K = K3/1.2 and no instantaneous load term: SPOINT-T is SPOINT."""
    K = 1.0 / (hertz_of(case).k3 * case.tangential_stiffness_factor)
    return spt.SpointTCalibration(np.array([0.0]), np.array([K]), np.array([0.0]), case.friction_key,
                                  np.zeros(1), np.zeros(1))


def _calibrations():
    real = calibration_for(default_case())
    key = real.key
    three = spt.SpointTCalibration(np.array([0.0, 0.3, 0.9]), np.array([2e-9, 3e-9, 9e-9]),
                                   np.array([0.2, 0.7, 0.4]), key, np.zeros(3), np.zeros(3))
    one = spt.SpointTCalibration(np.array([0.25]), np.array([4e-9]), np.array([0.5]), key, np.zeros(1), np.zeros(1))
    return [real, three, one]


def test_table_lookup_is_numpy_interp():
    """K and beta at nodes, next to them, between them, below the first and beyond the last, for tables of
    8, 3 and 1 nodes packed together (padding exercised): numpy.interp's values to rounding."""
    from kernels.batch.runtime import ensure_taichi

    ti = ensure_taichi()
    cals = _calibrations()
    W = kst.LANES
    table, rows, m = kst.pack_tables([cals[l % 3] for l in range(W)])
    assert m == 9 and list(table) == [0, 1, 2, 0, 1, 2, 0, 1]

    @ti.kernel
    def evaluate(xi: ti.types.ndarray(dtype=ti.f64, ndim=2), out: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 ftab: ti.types.ndarray(dtype=ti.f64, ndim=2), row: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 m: ti.template()):
        for r in range(xi.shape[0]):
            rl = ti.Vector([row[l] for l in ti.static(range(W))])
            kb = kst.table_lanes(ftab, rl, ti.Vector([xi[r, l] for l in ti.static(range(W))]), m)
            for l in ti.static(range(W)):
                out[r, l, 0] = kb[0, l]
                out[r, l, 1] = kb[1, l]

    rng = np.random.default_rng(2)
    pts = []
    for l in range(W):
        x = cals[l % 3].xi
        p = np.concatenate([x, np.nextafter(x, 2.0), np.nextafter(x, -1.0), rng.uniform(0, 1, 300), [0.0, 1.0]])
        pts.append(rng.permutation(np.clip(p, 0.0, 1.0)))
    n = min(len(p) for p in pts)
    xi = np.stack([p[:n] for p in pts], axis=1)
    out = np.zeros((n, W, 2))
    evaluate(xi, out, rows, table, m)
    for l in range(W):
        cal = cals[l % 3]
        np.testing.assert_allclose(out[:, l, 0], np.interp(xi[:, l], cal.xi, cal.K), rtol=1e-15, atol=0)
        np.testing.assert_allclose(out[:, l, 1], np.interp(xi[:, l], cal.xi, cal.beta), rtol=1e-15, atol=1e-16)
        at = np.isin(xi[:, l], cal.xi) | (xi[:, l] <= cal.xi[0]) | (xi[:, l] >= cal.xi[-1])
        assert np.all(out[at, l, 0] == np.interp(xi[at, l], cal.xi, cal.K))  # node and end values exact


def test_default_rail_whole_history_equals_reference():
    """Default waveguide rail + wheel, CONTACT-derived friction curves and calibrations, through
    simulate_batch: F1, F2, F3 at every step within 1e-9 of the largest force of the numpy reference
    (measured 3e-13 at 0.5 s), the same metrics."""
    cases = [default_case(mu=mu, gy=gy, duration=0.5) for mu, gy in DEFAULT_RAIL]
    cases.append(default_case(duration=0.5, **GX_CASE))
    dyn = case_dynamics(cases[0])
    out = simulate_batch(cases, "spoint-t", dynamics=dyn, histories=range(len(cases)))
    assert np.all(out["status"] == 1)
    transitions = []
    for i, c in enumerate(cases):
        ref = simulate(c, "spoint-t", dynamics=dyn)
        scale = max(np.abs(ref.F1).max(), np.abs(ref.F2).max(), np.abs(ref.F3).max())
        for col, name in enumerate(("F1", "F2", "F3")):
            assert np.abs(out["histories"][i][:, col] - getattr(ref, name)).max() <= 1e-9 * scale, (c.mu, c.gy, name)
        m = ref.metrics()
        rms_b, rms_r = 10 ** (out["L_F2"][i] / 20), 10 ** (m["L_F2"] / 20)
        assert abs(rms_b - rms_r) <= 1e-9 * np.abs(ref.F2).max() + 1e-6 * rms_r
        assert out["squeal"][i] == m["squeal"]
        for name in ("stick_fraction", "slip_fraction", "loss_of_contact", "F2_mean", "F3_mean"):
            np.testing.assert_allclose(out[name][i], m[name], rtol=1e-9, atol=1e-9, err_msg=name)
        if m["L_F2"] > 0:
            assert out["dominant_frequency"][i] == m["dominant_frequency"]
        transitions.append(np.count_nonzero(np.diff(ref.full_slip.astype(int))))
    # the cases do what they are chosen for: stick-slip, saturation (full slip throughout)
    assert min(transitions[1:4]) > 50 and transitions[0] == transitions[4] == 0
    assert out["slip_fraction"][0] == 0.0 and out["slip_fraction"][4] == 1.0
    assert transitions[5] > 50 and np.ptp(out["histories"][5][:, 0]) > 1e3  # F1 takes part in the stick-slip


def test_contact_opening_equals_reference():
    """A 50 kN lateral kick on a strongly coupled wheel mode opens the contact (measured: 5 open steps, 2
    openings; an open contact releases its tractions, so the next step's table is read at xi = 0): the
    same openings, the same forces to 1e-9 as the numpy reference."""
    c = default_case(duration=0.05, seed_impulse=50e3 * 3.6e-5)
    dyn = one_mode_dynamics(c, -3.0, phi2=3.0)
    ref = simulate(c, "spoint-t", dynamics=dyn)
    out = simulate_batch([c], "spoint-t", dynamics=dyn, histories=[0])
    assert ref.contact_open.sum() >= 2 and out["loss_of_contact"][0] == ref.metrics()["loss_of_contact"] >= 1
    H = out["histories"][0]
    for col, name in enumerate(("F1", "F2", "F3")):
        assert np.abs(H[:, col] - getattr(ref, name)).max() <= 1e-9 * np.abs(ref.F3).max(), name
    np.testing.assert_array_equal(H[:, 2] <= 0.0, ref.contact_open)


def test_seed_table_kernel_is_spoints_kernel():
    """With SPOINT's compliance and beta = 0 the SPOINT-T kernel is the SPOINT kernel (an independent
    implementation): the same records to 1e-9 of the largest force on the default rail over 0.5 s, stick-slip
    included (measured: bitwise in 4 of the 5 cases, 2.2e-15 in the fifth)."""
    cases = [default_case(mu=mu, gy=gy, duration=0.5) for mu, gy in DEFAULT_RAIL]
    dyn = case_dynamics(cases[0])
    frs = [friction_curve_for(c) for c in cases]
    seed = [_seed_calibration(c) for c in cases]
    t_run = kst.run_batch(cases, [dyn] * len(cases), frs, 2000, list(range(len(cases))), None, calibrations=seed)
    s_run = load(CONTACT_MODELS["spoint"].batch)(cases, [dyn] * len(cases), frs, 2000, list(range(len(cases))),
                                                 None)
    assert np.all(t_run.status == 1) and np.all(s_run.status == 1)
    for i in range(len(cases)):
        a, b = t_run.histories[i], s_run.histories[i]
        assert np.abs(a[:, :3] - b[:, :3]).max() <= 1e-9 * np.abs(b[:, :3]).max(), i
    np.testing.assert_array_equal(t_run.n_open, s_run.n_open)


def test_a_case_gives_the_same_numbers_in_every_lane():
    """The same case in each of the 8 lanes of a block, among neighbours of other friction, creepage,
    calibration and duration, and alone: bitwise the same records."""
    base = default_case(duration=0.04, mu=0.4, gy=-0.01)
    rng = np.random.default_rng(5)
    dyn = case_dynamics(base)
    cases = []
    for lane in range(8):
        block = [base.replace(mu=float(rng.choice([0.4, 0.6])), gy=float(rng.uniform(-0.05, 0.0)),
                              duration=float(rng.choice([0.04, 0.05])))
                 for _ in range(8)]
        block[lane] = base
        cases += block
    out = simulate_batch(cases, "spoint-t", dynamics=dyn, tail=800)
    alone = simulate_batch([base], "spoint-t", dynamics=dyn, tail=800)
    assert np.all(out["status"] == 1)
    for lane in range(8):
        i = 8 * lane + lane
        for key in ("F2_tail", "F3_tail", "L_F2", "slip_fraction"):
            np.testing.assert_array_equal(out[key][i], alone[key][0])
    # another batch around it: the case first among longer cases of another friction coefficient
    mixed = simulate_batch([base] + [base.replace(mu=0.6, gy=-0.02, duration=0.06)] * 9, "spoint-t",
                           dynamics=dyn, tail=800)
    np.testing.assert_array_equal(mixed["F2_tail"][0], alone["F2_tail"][0])


def test_simulate_batch_runs_the_kernel(monkeypatch):
    """spoint-t is a Taichi model: simulate_batch hands all its cases to kernels.batch.spoint_t.run_batch in
    one call (no case-by-case warning), each with its own calibration and friction curve."""
    assert CONTACT_MODELS["spoint-t"].batch == "kernels.batch.spoint_t:run_batch" and "spoint-t" in TAICHI_MODELS
    calls = []
    real = kst.run_batch

    def spy(cases, dynamics, friction, *args, **kw):
        calls.append((list(cases), list(friction)))
        return real(cases, dynamics, friction, *args, **kw)

    monkeypatch.setattr(kst, "run_batch", spy)
    cases = [default_case(mu=mu, gy=-0.01, duration=0.04) for mu in (0.4, 0.6, 0.4)]
    dyn = one_mode_dynamics(cases[0], -0.03)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = simulate_batch(cases, "spoint-t", dynamics=dyn, histories=[1])
    assert len(calls) == 1 and [c.mu for c in calls[0][0]] == [0.4, 0.6, 0.4]
    assert all(c.model == "spoint-t" for c in calls[0][0])
    assert [fr.coulomb_mu for fr in calls[0][1]] == [0.4, 0.6, 0.4]
    ref = simulate(cases[1], "spoint-t", dynamics=dyn)
    assert np.abs(out["histories"][1][:, 1] - ref.F2).max() <= 1e-9 * np.abs(ref.F2).max()
    assert set(METRIC_NAMES) <= set(out)


def test_calibrations_are_grouped_and_checked():
    """Cases sharing a calibration share its table row; a calibration for another contact, or a list of the
    wrong length, is refused before any step."""
    cases = [default_case(mu=mu, duration=0.01) for mu in (0.4, 0.6, 0.4, 0.4)]
    dyn = one_mode_dynamics(cases[0], -0.03)
    frs = [friction_curve_for(c) for c in cases]
    cals = [calibration_for(c) for c in cases]
    _, iprm, ftab, _, (_, m) = kst.pack_parameters(cases, [dyn] * 4, frs, cals)
    rows = iprm[:, kst.IC.table]
    assert rows[0] == rows[2] == rows[3] != rows[1] and len(ftab) == 2 + 2  # 2 curves, 2 calibrations
    np.testing.assert_array_equal(ftab[rows[1], :len(cals[1].xi)], cals[1].xi)
    n = len(cals[1].xi)
    np.testing.assert_array_equal(ftab[rows[1], m:m + n], cals[1].K)
    np.testing.assert_array_equal(ftab[rows[1], 3 * m:3 * m + n], cals[1].beta)
    with pytest.raises(ValueError, match="friction_key"):
        kst.run_batch(cases, [dyn] * 4, frs, 100, [], None, calibrations=[cals[1]] * 4)
    with pytest.raises(ValueError, match="calibrations has 3 entries"):
        kst.run_batch(cases, [dyn] * 4, frs, 100, [], None, calibrations=cals[:3])
