"""Taichi batch kernels against the numpy reference simulator, case by case."""

import functools

import numpy as np
import pytest

from kernels import default_case
from kernels.batch.simulate import simulate_batch
from kernels.squeal.metrics import METRIC_NAMES
from kernels.squeal.simulate import simulate

from conftest import kalker_curve, one_mode_dynamics

KMH = 1 / 3.6


@functools.lru_cache(maxsize=None)
def _dyn(speed, dx, phi3):
    return one_mode_dynamics(default_case(speed=speed, dx=dx), phi3)


def dyn_of(case):
    # coupling tied to mu so that the batch mixes squealing and quiet cases
    return _dyn(case.speed, case.dx, -0.03 if case.mu >= 0.35 else 0.0)


@functools.lru_cache(maxsize=None)
def _curve(mu, speed):
    return kalker_curve(default_case(mu=mu, speed=speed))


def curve_of(case):
    return _curve(case.mu, case.speed)


#: sound metrics in dB or picked by the largest power: meaningless at round-off-level forces
SOUND_SPECTRAL = ("L_W", "L_WA", "L_pA", "sound_mode_frequency", "L_W_rail_max", "L_WA_rail_max",
                  "rail_sound_frequency")


def mixed_cases(duration=0.12):
    return [default_case(mu=mu, gy=gy, speed=v * KMH, duration=duration)
            for v in (50.0, 40.0) for mu in (0.3, 0.4, 0.5) for gy in (-0.003, -0.01, -0.02)]


@pytest.mark.parametrize("model, duration", [("spoint", 0.12), pytest.param("fastsim", 0.08, marks=pytest.mark.slow)])
def test_batch_equals_reference_over_whole_history(model, duration):
    cases = mixed_cases(duration)
    out = simulate_batch(cases, model, dynamics=dyn_of, friction=curve_of, histories=range(len(cases)))
    assert np.all(out["status"] == 1)
    squealing = 0
    for i, c in enumerate(cases):
        ref = simulate(c, model, dynamics=dyn_of(c), friction=curve_of(c))
        H = out["histories"][i]
        for col, name in enumerate(("F1", "F2", "F3")):
            r = getattr(ref, name)
            scale = max(np.abs(r).max(), 1.0)
            assert np.abs(H[:, col] - r).max() <= 1e-9 * scale, (i, name)
        m = ref.metrics()
        squealing += m["squeal"]
        # rms in N, not dB: a quiet case's round-off-level rms has a meaningless dB value
        rms_b, rms_r = 10 ** (out["L_F2"][i] / 20), 10 ** (m["L_F2"] / 20)
        assert abs(rms_b - rms_r) <= 1e-9 * np.abs(ref.F2).max() + 1e-6 * rms_r
        assert out["squeal"][i] == m["squeal"]
        # likewise the sound levels and the frequency of their largest mode or bin (powers are compared)
        spectral = ("dominant_frequency", "tonality", *SOUND_SPECTRAL) if m["L_F2"] > 0 else ()
        for name in set(METRIC_NAMES) - {"L_F2", "squeal", "dominant_frequency", "tonality", *SOUND_SPECTRAL} \
                | set(spectral):
            np.testing.assert_allclose(out[name][i], m[name], rtol=1e-7, atol=1e-9, err_msg=name)
    assert 0 < squealing < len(cases)  # the batch really mixes squealing and quiet cases


def test_case_alone_equals_case_inside_a_batch_of_1000():
    base = default_case(duration=0.04)
    rng = np.random.default_rng(1)
    cases = [base.replace(mu=float(rng.uniform(0.3, 0.6)), gy=float(rng.uniform(-0.05, 0.0)))
             for _ in range(1000)]
    out = simulate_batch(cases, dynamics=dyn_of, friction=curve_of, tail=1000)
    for i in (0, 417, 999):
        alone = simulate_batch([cases[i]], dynamics=dyn_of, friction=curve_of, tail=1000)
        np.testing.assert_array_equal(alone["F2_tail"][0], out["F2_tail"][i])
        np.testing.assert_array_equal(alone["L_F2"][0], out["L_F2"][i])


def _worker_run(cases, threads=None):
    # pickled by reference: the worker imports test_batch from the sys.path that spawn hands it
    import test_batch as tb
    from kernels.batch.simulate import simulate_batch as sb
    return sb(cases, dynamics=tb.dyn_of, friction=tb.curve_of, tail=1000, threads=threads)


@pytest.mark.slow
def test_results_do_not_depend_on_the_thread_count():
    """Taichi's thread count is fixed per process: compare fresh processes with 1 and 2 threads."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    cases = mixed_cases(duration=0.06)
    outs = []
    for threads in (1, 2):
        with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            outs.append(pool.submit(_worker_run, cases, threads).result())
    np.testing.assert_array_equal(outs[0]["F2_tail"], outs[1]["F2_tail"])
    np.testing.assert_array_equal(outs[0]["L_F2"], outs[1]["L_F2"])


@pytest.mark.slow
def test_batch_inside_dask_worker_process_gives_same_numbers():
    import dask
    from distributed import Client, LocalCluster

    cases = mixed_cases(duration=0.06)
    local = simulate_batch(cases, dynamics=dyn_of, friction=curve_of, tail=1000)
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
                Client(lc) as client:
            remote = client.submit(_worker_run, cases).result()
    np.testing.assert_array_equal(remote["F2_tail"], local["F2_tail"])
    np.testing.assert_array_equal(remote["L_F2"], local["L_F2"])


@pytest.mark.parametrize("kwargs, match", [
    (dict(cases=[]), "cases is empty"),
    (dict(cases=[1.0]), r"cases\[0\]"),
    (dict(model="spot"), "model"),
    (dict(tail=-1), "tail"),
    (dict(histories=[5]), "histories"),
    (dict(cases=[default_case(duration=0.01)]), "duration"),
])
def test_bad_batch_input(kwargs, match):
    args = dict(cases=[default_case(duration=0.05)], model="spoint", dynamics=dyn_of, friction=curve_of)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate_batch(args.pop("cases"), **args)
