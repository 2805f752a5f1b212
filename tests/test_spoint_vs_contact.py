"""SPOINT against CONTACT in the full squeal model (paper §4.2, Fig. 2): the engineering model's claim,
on both rails (the waveguide default and the beam).

Slow: every CONTACT case is ~14 000 steps of NORM + TANG; they run in two spawned processes.
"""

from concurrent.futures import ProcessPoolExecutor
import functools
import multiprocessing as mp

import numpy as np
import pytest

from kernels import default_case, simulate_batch

DURATION = 0.5  # s: case 5 reaches its stick-slip limit cycle after ~0.25 s, slower-growing cases later
FULL = [(mu, gy) for mu in (0.3, 0.4, 0.6) for gy in (-0.005, -0.01, -0.03)]
#: (mu, gy) per rail: the default waveguide rail over the whole 3 x 3 grid; the beam, measured over the
#: same grid (README), here only where the waveguide's verdicts differ and at case 5, as a CONTACT case
#: costs 4-20 min and CI has to fit in its time
GRIDS = {"wfe": FULL, "beam": [(0.3, -0.01), (0.3, -0.03), (0.4, -0.01)]}

#: (rail, mu, gy) where the verdicts are measured to differ (L_F2 in dB over the last 1000 samples)
DISAGREE = {
    ("wfe", 0.3, -0.01): "CONTACT squeals at the 2.16 kHz wheel mode (45.6 dB, stick fraction 0.20); "
                         "SPOINT stays below the threshold (31.9 dB)",
    ("wfe", 0.3, -0.03): "CONTACT squeals in full slip at the 2.16 kHz wheel mode (49.4 dB); SPOINT stays "
                         "below the threshold (33.4 dB at 444 Hz)",
}


def _contact(case):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # one BLAS thread per process, as on the sweep's dask workers (2 on 2 cores)
        return simulate_batch([case], "contact")


@functools.cache  # once for the module: the tests are parametrized by case
def _results():
    cases = [default_case(mu=mu, gy=gy, duration=DURATION, rail_model=rail)
             for rail, pairs in GRIDS.items() for mu, gy in pairs]
    sp = {rail: simulate_batch([c for c in cases if c.rail_model == rail], "spoint") for rail in GRIDS}
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        ct = list(pool.map(_contact, cases))
    out, index = {}, {rail: 0 for rail in GRIDS}
    print("\nrail  mu     gy     L_F2 SPOINT  L_F2 CONTACT  f SPOINT  f CONTACT  squeal S/C")
    for c, r in zip(cases, ct):
        i, s = index[c.rail_model], sp[c.rail_model]
        index[c.rail_model] += 1
        out[(c.rail_model, c.mu, c.gy)] = (s, i, r)
        print(f"{c.rail_model:4s} {c.mu:4.2f} {c.gy:7.3f} {s['L_F2'][i]:10.1f} {r['L_F2'][0]:12.1f} "
              f"{s['dominant_frequency'][i]:9.0f} {r['dominant_frequency'][0]:10.0f}    "
              f"{bool(s['squeal'][i])!s:5} {bool(r['squeal'][0])!s:5}")
    return out


def _grid_params():
    out = []
    for rail, pairs in GRIDS.items():
        for mu, gy in pairs:
            reason = DISAGREE.get((rail, mu, gy))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            out.append(pytest.param(rail, mu, gy, marks=marks, id=f"{rail}-mu{mu}-gy{gy}"))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("rail, mu, gy", _grid_params())
def test_spoint_verdict_and_level_agree_with_contact(rail, mu, gy):
    """Same squeal verdict; where both squeal, L_F2 within 3 dB (the paper claims this for moderate
    friction and finds the models apart at high friction; measured cases that differ are strict xfails)."""
    sp, i, ct = _results()[(rail, mu, gy)]
    assert sp["status"][i] == 1 and ct["status"][0] == 1, (sp["reason"][i], ct["reason"][0])
    assert bool(sp["squeal"][i]) == bool(ct["squeal"][0]), (sp["L_F2"][i], ct["L_F2"][0])
    if sp["squeal"][i]:
        assert abs(sp["L_F2"][i] - ct["L_F2"][0]) < 3.0, (sp["L_F2"][i], ct["L_F2"][0])


@pytest.mark.slow
@pytest.mark.parametrize("rail", tuple(GRIDS))
def test_case5_squeals_in_both(rail):
    """The seed's case 5 squeals in SPOINT and in CONTACT (paper Fig. 3)."""
    sp, i, ct = _results()[(rail, 0.4, -0.01)]
    assert sp["squeal"][i] and ct["squeal"][0], (sp["L_F2"][i], ct["L_F2"][0])


@pytest.mark.slow
@pytest.mark.parametrize("rail", [
    "beam",
    pytest.param("wfe", marks=pytest.mark.xfail(strict=True, reason=(
        "measured: SPOINT 889 Hz (the 444 Hz stick-slip cycle's harmonic, stick fraction 0.32), CONTACT "
        "4333 Hz (harmonic of the 2.16 kHz n = 4 axial wheel mode, stick fraction 0.39); levels agree "
        "(43.1 / 45.3 dB). The mode's wavelength V/f = 6.4 mm is shorter than the contact (2a = 10.5 mm), "
        "where a steady friction curve cannot follow the creep force"))),
])
def test_case5_dominant_frequency_agrees(rail):
    """Paper Fig. 4: SPOINT and CONTACT have the same stick-slip oscillation in case 5 (one FFT bin)."""
    sp, i, ct = _results()[(rail, 0.4, -0.01)]
    bin_hz = 1 / (1000 * default_case().dt)
    assert abs(sp["dominant_frequency"][i] - ct["dominant_frequency"][0]) <= bin_hz * 1.0001, \
        (sp["dominant_frequency"][i], ct["dominant_frequency"][0])


@pytest.fixture(scope="module", params=tuple(GRIDS))
def case5_pair(request):
    base = default_case(duration=DURATION, rail_model=request.param)
    fine = base.replace(dx=base.dx / 2)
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
