"""The lane-blocked batch kernels (issue 20): friction look-up against scipy, lane independence, the
default rail against the numpy reference, failed cases inside a block, the CUDA path (SPOINT, SPOINT-T,
FASTSIM)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from kernels import case_dynamics, default_case, friction_curve_for
from kernels.batch.friction_table import MAX_CELLS, lookup_reference, pack_friction
from kernels.batch.simulate import TAICHI_MODELS, simulate_batch
from kernels.contact.friction import FrictionCurve
from kernels.errors import SolveError
from kernels.registry import CONTACT_MODELS, load
from kernels.squeal.simulate import simulate

from conftest import kalker_curve, one_mode_dynamics


def _curves():
    kalker = kalker_curve(default_case())
    # nodes clustered near 0: the cell grid hits MAX_CELLS, so the look-up takes several forward steps
    s = np.concatenate([np.arange(12) * 1e-9, np.linspace(1e-3, 0.7, 40)])
    clustered = FrictionCurve(s, 0.4 * np.tanh(s / 0.02), 0.4)
    return {"kalker": kalker, "contact": friction_curve_for(default_case()), "clustered": clustered}


def _probe_points(curve, rng):
    s = curve.s
    pts = [s, np.nextafter(s, np.inf), np.nextafter(s, -np.inf), rng.uniform(0, s[-1], 2000),
           s[-1] * rng.uniform(0, 1e-6, 200), np.array([0.0, s[-1], 2 * s[-1], 1e3])]
    pts = np.concatenate(pts)
    return pts[pts >= 0]


@pytest.mark.parametrize("name", ["kalker", "contact", "clustered"])
def test_interval_lookup_is_searchsorted(name):
    curve = _curves()[name]
    _, ftab, itab, steps = pack_friction([curve])
    if name == "clustered":
        assert itab[0, 0] == MAX_CELLS and steps > 1  # the capped grid really is exercised
    rng = np.random.default_rng(3)
    s = _probe_points(curve, rng)
    s = s[s < curve.s[-1]]
    # cell edges, where s * (1/w) rounds either way
    edges = np.arange(int(itab[0, 0])) / ftab[0, 0]
    s = np.concatenate([s, edges[edges < curve.s[-1]], np.nextafter(edges, -np.inf)[1:]])
    got = np.array([lookup_reference(ftab, itab, 0, x) for x in s])
    np.testing.assert_array_equal(got, np.searchsorted(curve.s, s, side="right") - 1)


def test_kernel_friction_equals_the_pchip_of_the_curve():
    from kernels.batch.friction_table import friction_lanes
    from kernels.batch.runtime import ensure_taichi

    ti = ensure_taichi()
    curves = list(_curves().values())
    curve_of_lane, ftab, itab, steps = pack_friction([curves[i % 3] for i in range(8)])
    W = 8

    @ti.kernel
    def evaluate(s: ti.types.ndarray(dtype=ti.f64, ndim=2), out: ti.types.ndarray(dtype=ti.f64, ndim=3),
                 ftab: ti.types.ndarray(dtype=ti.f64, ndim=2), itab: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 curve: ti.types.ndarray(dtype=ti.i32, ndim=1), steps: ti.template()):
        for r in range(s.shape[0]):
            c = ti.Vector([curve[l] for l in ti.static(range(W))])
            md = friction_lanes(ftab, itab, c, ti.Vector([s[r, l] for l in ti.static(range(W))]), steps)
            for l in ti.static(range(W)):
                out[r, l, 0] = md[0, l]
                out[r, l, 1] = md[1, l]

    rng = np.random.default_rng(4)
    pts = [_probe_points(curves[i % 3], rng) for i in range(W)]
    n = min(len(p) for p in pts)
    s = np.stack([rng.permutation(p)[:n] for p in pts], axis=1)
    out = np.zeros((n, W, 2))
    evaluate(s, out, ftab, itab, curve_of_lane, steps)
    for l in range(W):
        fr = curves[l % 3]
        mu, dmu = fr.value(s[:, l]), fr.derivative(s[:, l])
        np.testing.assert_allclose(out[:, l, 0], mu, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(out[:, l, 1], dmu, rtol=1e-12, atol=1e-12 * np.abs(dmu).max())
        flat = s[:, l] >= fr.s[-1]
        assert np.all(out[flat, l, 0] == fr.mu[-1]) and np.all(out[flat, l, 1] == 0.0)


def _default_rail_cases(model, duration):
    return [default_case(mu=mu, gy=gy, duration=duration, model=model)
            for mu, gy in ((0.3, -0.005), (0.4, -0.01), (0.5, -0.03), (0.6, -0.02))]


@pytest.mark.parametrize("model, duration", [("spoint", 0.1), pytest.param("fastsim", 0.04, marks=pytest.mark.slow)])
def test_default_rail_batch_equals_reference(model, duration):
    """49 terms of the default waveguide rail + wheel, CONTACT-derived curves: the whole history."""
    cases = _default_rail_cases(model, duration)
    dyn = case_dynamics(cases[0])
    assert dyn.total.n_terms > 40
    out = simulate_batch(cases, model, dynamics=dyn, histories=range(len(cases)))
    assert np.all(out["status"] == 1)
    for i, c in enumerate(cases):
        ref = simulate(c, model, dynamics=dyn)
        for col, name in enumerate(("F1", "F2", "F3")):
            r = getattr(ref, name)
            assert np.abs(out["histories"][i][:, col] - r).max() <= 1e-9 * max(np.abs(r).max(), 1.0), (i, name)


def test_a_case_gives_the_same_numbers_in_every_lane():
    """The same case in each of the 8 lanes of a block, among different neighbours (and durations),
    and alone: bitwise the same records."""
    base = default_case(duration=0.04, mu=0.4, gy=-0.01)
    rng = np.random.default_rng(5)
    dyn = case_dynamics(base)
    cases = []
    for lane in range(8):
        block = [base.replace(mu=float(rng.choice([0.3, 0.4, 0.5, 0.6])), gy=float(rng.uniform(-0.05, 0.0)))
                 for _ in range(8)]
        block[lane] = base
        cases += block
    out = simulate_batch(cases, dynamics=dyn, tail=800)
    alone = simulate_batch([base], dynamics=dyn, tail=800)
    for lane in range(8):
        np.testing.assert_array_equal(out["F2_tail"][8 * lane + lane], alone["F2_tail"][0])
        np.testing.assert_array_equal(out["F3_tail"][8 * lane + lane], alone["F3_tail"][0])
    # a longer neighbour in the block does not change the case either
    mixed = simulate_batch([base, base.replace(duration=0.06, gy=-0.02)], dynamics=dyn, tail=800)
    np.testing.assert_array_equal(mixed["F2_tail"][0], alone["F2_tail"][0])


@pytest.mark.parametrize("model", ["spoint", "spoint-t"])
def test_a_failed_lane_leaves_its_block_alone(model):
    """The point models: a case whose friction curve overflows the forces (NaN from step 0) fails as in the
    numpy reference, named; the 7 other lanes of its block are bitwise as without it, and right."""
    cases = [default_case(duration=0.02, mu=0.4, gy=-0.01 - 0.002 * i) for i in range(8)]
    dyn = one_mode_dynamics(cases[0], -0.03)
    good = kalker_curve(cases[0])
    huge = FrictionCurve(good.s, good.mu * 1e304, 0.4)
    frs = [good] * 8
    frs[3] = huge
    with pytest.raises(SolveError), np.errstate(over="ignore", invalid="ignore"):
        simulate(cases[3], model, dynamics=dyn, friction=huge)
    runner = load(CONTACT_MODELS[model].batch)
    with np.errstate(over="ignore", invalid="ignore"):  # the packer's static state of the poisoned case
        run = runner(cases, [dyn] * 8, frs, 500, [], None)
    assert list(run.status) == [1, 1, 1, 2, 1, 1, 1, 1]
    assert "at step 0 " in run.reason[3] and model.upper() in run.reason[3]
    ok = [i for i in range(8) if i != 3]
    clean = runner([cases[i] for i in ok], [dyn] * 7, [good] * 7, 500, [], None)
    np.testing.assert_array_equal(run.tail[ok], clean.tail)
    ref = simulate(cases[0], model, dynamics=dyn, friction=good)
    assert np.abs(run.tail[0, :, 1] - ref.F2[-500:]).max() <= 1e-9 * np.abs(ref.F2).max()


def test_fastsim_failure_at_the_reference_step():
    """A kick that grows the contact beyond its grid fails at the step the numpy reference fails at;
    the other case of the batch is as alone."""
    # the largest seed a case allows (its preload) on a strongly coupled wheel mode
    kicked = default_case(duration=0.01, seed_impulse=50e3 * 3.6e-5, model="fastsim")
    calm = default_case(duration=0.01, model="fastsim", seed_impulse=99.0 * 3.6e-5)
    strong, weak = one_mode_dynamics(kicked, 3.0), one_mode_dynamics(calm, 0.3)

    def dyn(c):
        return strong if c.seed_force == kicked.seed_force else weak

    with pytest.raises(SolveError, match=r"step (\d+)") as err:
        simulate(kicked, dynamics=strong)
    step = int(err.value.args[0].split("step ")[1].split(" ")[0])
    out = simulate_batch([kicked, calm], "fastsim", dynamics=dyn, tail=200, n_window=200)
    alone = simulate_batch([calm], "fastsim", dynamics=dyn, tail=200, n_window=200)
    assert list(out["status"]) == [2, 1]
    assert f"at step {step} " in out["reason"][0]
    np.testing.assert_array_equal(out["F2_tail"][1], alone["F2_tail"][0])


def test_negative_vertical_flexibility_is_refused():
    from kernels import Dynamics

    c = default_case(duration=0.01)
    d = one_mode_dynamics(c, 0.0)
    flipped = Dynamics(d.wheel, type(d.rail)(d.rail.z, -10 * d.rail.R, d.rail.D, d.rail.dt, d.rail.directions))
    assert flipped.total.g0[1, 1] < 0
    with pytest.raises(ValueError, match=r"g0\[1, 1\]"):
        simulate_batch([c], dynamics=flipped, friction=kalker_curve(c), n_window=100)


def _cuda_available() -> bool:
    probe = ("import taichi as ti; ti.init(arch=ti.cuda, log_level=ti.ERROR); "
             "print(ti.lang.impl.current_cfg().arch == ti.cuda)")
    try:
        r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                           env={**os.environ, "TI_SKIP_VERSION_CHECK": "ON"})
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.stdout.strip().endswith("True")


_CUDA_RUN = """
import json
import numpy as np
from conftest import kalker_curve, one_mode_dynamics
from kernels import default_case
from kernels.batch.simulate import simulate_batch
import taichi as ti
out = {{}}
for model in {models!r}:
    cases = [default_case(mu=mu, gy=gy, duration=0.03) for mu in (0.3, 0.5) for gy in (-0.005, -0.02)]
    dyn = one_mode_dynamics(cases[0], -0.03)
    out[model] = simulate_batch(cases, model, dynamics=dyn, friction=kalker_curve, tail=500)["F2_tail"].tolist()
out["arch"] = str(ti.lang.impl.current_cfg().arch)
print(json.dumps(out))
"""


@pytest.mark.slow
def test_cuda_path_equals_cpu():
    """CURVE_SQUEAL_TI_ARCH=cuda in a fresh process: the same records as the CPU to 1e-9 for every batch
    model (SPOINT, SPOINT-T with its CONTACT-derived calibrations, FASTSIM; the GPU contracts multiply-adds
    differently, so not bitwise)."""
    import json

    if not _cuda_available():
        pytest.skip("no CUDA device for Taichi on this machine")
    tests = os.path.dirname(os.path.abspath(__file__))  # conftest's body models, for the fresh process
    env = {**os.environ, "CURVE_SQUEAL_TI_ARCH": "cuda", "TI_SKIP_VERSION_CHECK": "ON",
           "PYTHONPATH": os.pathsep.join([tests, os.path.dirname(tests), os.environ.get("PYTHONPATH", "")])}
    script = _CUDA_RUN.format(models=TAICHI_MODELS)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    gpu = json.loads(r.stdout.strip().splitlines()[-1])
    assert gpu["arch"].endswith("cuda"), gpu["arch"]
    assert sorted(gpu) == sorted(TAICHI_MODELS + ("arch",))
    for model in TAICHI_MODELS:
        cases = [default_case(mu=mu, gy=gy, duration=0.03) for mu in (0.3, 0.5) for gy in (-0.005, -0.02)]
        dyn = one_mode_dynamics(cases[0], -0.03)
        cpu = simulate_batch(cases, model, dynamics=dyn, friction=kalker_curve, tail=500)["F2_tail"]
        g = np.array(gpu[model])
        assert np.abs(g - cpu).max() <= 1e-9 * np.abs(cpu).max(), model


def test_packed_hertz_contact_is_each_cases_own():
    """The packers' Hertz contacts (cached by value since issue 32) against a fresh HertzContact per case,
    bitwise: two geometries and two preloads interleaved in one batch, so that a cache keyed on fewer than
    all five inputs (or answering a neighbour's contact) gives another case's delta0 / C_H / K / a / b."""
    from kernels.batch import fastsim, spoint
    from kernels.contact.hertz import HertzContact
    from kernels.params import ContactGeometry

    geos = (ContactGeometry(), ContactGeometry(wheel_radius=0.45, rail_crown_radius=0.5))
    cases = [default_case(geometry=geos[i % 2], preload=(60e3, 75e3)[i // 2 % 2], gy=-0.01 - 0.001 * i)
             for i in range(8)]
    direct = [HertzContact(c.geometry.A, c.geometry.B, c.preload, c.material.G, c.material.nu) for c in cases]
    assert len({(h.delta, h.C_H) for h in direct}) == 4  # the four contacts differ
    dyn = case_dynamics(cases[0])
    prm = spoint.pack_parameters(cases, [dyn] * len(cases), [kalker_curve(c) for c in cases])[0]
    C = spoint.C
    for i, (c, h) in enumerate(zip(cases, direct)):
        assert (prm[i, C.delta0], prm[i, C.C_H]) == (h.delta, h.C_H), i
        assert prm[i, C.K] == 1.0 / (h.k3 * c.tangential_stiffness_factor), i
    fprm = fastsim.pack_parameters(cases)[0]
    for i, h in enumerate(direct):
        assert tuple(fprm[i, [fastsim.C.delta0, fastsim.C.C_H, fastsim.C.a0, fastsim.C.b0]]) == \
            (h.delta, h.C_H, h.a, h.b), i
