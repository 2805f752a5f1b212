"""SPOINT with friction memory (issue 28, memory item 3): the Case fields, the relaxed global curve, batch =
numpy, the no-memory path bitwise unchanged, and what memory does to a falling law's step-to-step chatter."""

import numpy as np
import pytest

from kernels import default_case, simulate, simulate_batch
from kernels.contact.global_friction import check_friction, friction_curve_for
from kernels.contact.spoint import MemoryCurve
from kernels.dynamics.case import case_dynamics
from kernels.params import case_key
from kernels.squeal.metrics import lateral_force_level
from kernels.squeal.steppers import SpointStepper

LAW = dict(friction_law="exponential", mu_kinetic=0.3, friction_velocity=1.0)
#: a steep falling law at the default slip s0 = |gy| V = 0.139 m/s: mu' = -0.5 s/m from 0.4 to 0.3 by 0.2 m/s
STEEP = dict(friction_law="linear", mu_kinetic=0.3, friction_velocity=0.1)


def test_memory_fields_keys_and_curve():
    base = default_case(**LAW)
    mem = base.replace(friction_memory=1e-3)
    assert mem.local_friction.has_memory and mem.local_friction.memory_velocity == 0.01
    assert not mem.curve_friction.has_memory
    # the curve is the one of the case without memory: same friction key, no new curve
    assert mem.friction_key == base.friction_key
    check_friction(mem, friction_curve_for(base))
    # the memory velocity is out of the key without memory, in it with
    assert case_key(base.replace(friction_memory_velocity=0.05)) == case_key(base)
    assert case_key(mem.replace(friction_memory_velocity=0.05)) != case_key(mem)
    assert case_key(mem) != case_key(base)
    # a constant law has nothing to remember: memory is unused there (Coulomb's key)
    assert case_key(default_case(friction_memory=1e-3)) == case_key(default_case())


@pytest.mark.parametrize("kw, field", [
    (dict(LAW, friction_memory=-1e-3), "Case.friction_memory"),
    (dict(LAW, friction_memory=2.0), "Case.friction_memory"),
    (dict(LAW, friction_memory_velocity=-1.0), "Case.friction_memory_velocity"),
    (dict(LAW, friction_memory=1e-3, model="fastsim"), "Case.friction_memory"),
    (dict(LAW, friction_memory=1e-3, model="spoint-t"), "Case.friction_memory"),
    (dict(LAW, friction_memory=1e-3, analysis="linear"), "Case.friction_memory"),
])
def test_bad_memory_fields(kw, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.") + " = "):
        default_case(**kw)


def test_linear_stability_refuses_memory():
    from kernels.stability import linear_stability

    with pytest.raises(ValueError, match=r"Case\.friction_memory = 0\.001 is not allowed"):
        linear_stability(default_case(friction_memory=1e-3, **LAW))


def test_memory_curve_values_and_derivative():
    """MemoryCurve: mu_g R with R = theta m'/mu_L + 1 - theta; checked against its definition, its limits and
    central differences of its value."""
    case = default_case(friction_memory=1e-3, **LAW)
    curve = friction_curve_for(case)
    law = case.local_friction
    dt = case.dt
    s = np.array([0.003, 0.02, 0.139, 0.8, 3.0])
    for level in (0.33, law.mu(0.139), 0.39):
        mc = MemoryCurve(curve, law, level, dt)
        theta = 1e-3 / (1e-3 + dt * np.maximum(s, 0.01))
        assert np.allclose(mc.value(s), curve.value(s) * (theta * level + (1 - theta) * law.mu(s)) / law.mu(s),
                           rtol=1e-14)
        h = 1e-7
        fd = (mc.value(s + h) - mc.value(s - h)) / (2 * h)
        assert np.allclose(mc.derivative(s), fd, rtol=1e-6, atol=1e-9)
        assert mc.value(0.0) == 0.0  # the creep shape: no jump at zero slip
        # the relaxed level is FrictionLaw.relax's, and the curve at it is mu_g * m / mu_L
        m = mc.relaxed(0.139)
        assert m == pytest.approx(law.relax(level, 0.139, dt), rel=1e-15)
    # in steady slip (the level at the law) the curve is the global curve
    mc = MemoryCurve(curve, law, law.mu(0.139), dt)
    assert mc.value(0.139) == pytest.approx(curve.value(0.139), rel=1e-14)


def test_memory_zero_is_the_old_stepper_and_batch_equals_numpy():
    """d_c = 0 takes the path without memory bitwise (the memory velocity alone changes nothing); with memory
    the batch kernel's histories and levels are numpy's."""
    base = default_case(duration=0.05, run_until="duration", **LAW)
    h0 = simulate(base)
    same = simulate(base.replace(friction_memory_velocity=0.05))
    assert np.array_equal(h0.F2, same.F2) and np.array_equal(h0.F3, same.F3)
    cases = [base.replace(friction_memory=1e-4),
             base.replace(friction_memory=1e-3, friction_memory_velocity=0.0),
             default_case(duration=0.05, run_until="duration", friction_memory=2e-5, **STEEP),
             default_case(duration=0.05, run_until="duration", friction_memory=1e-4, friction_law="rational",
                          mu_kinetic=0.25, friction_velocity=0.3, gy=-0.02)]
    b = simulate_batch(cases, histories=range(len(cases)))
    assert np.all(b["status"] == 1)
    for i, c in enumerate(cases):
        h = simulate(c)
        hb = b["histories"][i]
        scale = np.abs(h.F2).max()
        assert np.abs(hb[:, 1] - h.F2).max() < 1e-9 * scale, i
        assert np.abs(hb[:, 2] - h.F3).max() < 1e-9 * scale, i
        assert b["L_F2"][i] == pytest.approx(lateral_force_level(h.F2), abs=1e-6)
    # the memory damps the falling law's growth: 0.1 mm is far above 0 mm's level
    assert lateral_force_level(simulate(cases[0]).F2) < lateral_force_level(h0.F2) - 10.0


def test_batch_without_memory_is_bitwise_in_the_memory_kernel():
    """Cases without memory (Coulomb and falling, 20) give bitwise the same outputs in a batch with a memory
    case (the kernel variant with memory, their lanes at d_c = 0) as in a batch without (the kernel of
    before memory; checked once against main's outputs by the author: all 58 arrays equal)."""
    cases = []
    for law in (dict(), LAW, STEEP, dict(friction_law="rational", mu_kinetic=0.35, friction_velocity=2.0),
                dict(friction_law="exponential", mu_kinetic=0.45, friction_velocity=0.5)):
        for mu, gy in ((0.3, -0.005), (0.4, -0.01), (0.4, -0.02), (0.5, -0.01)):
            cases.append(default_case(duration=0.04, run_until="duration", mu=mu, gy=gy, **law))
    # the same number of cases in both (a last one with memory or without): the wheel's damping power is a
    # BLAS product over the batch's cases, whose rounding may depend on how many rows it has
    plain = simulate_batch(cases + [cases[5]], tail=20, histories=range(len(cases)))
    mixed = simulate_batch(cases + [cases[5].replace(friction_memory=1e-3)], tail=20,
                           histories=range(len(cases)))
    assert mixed["status"][-1] == 1
    assert (plain["status"] == 2).sum() == 1  # the steep law at gy = -0.02 fails Newton: a failure is kept too
    n = len(cases)
    for k, a in plain.items():
        if k == "kernel_seconds":
            continue
        if k == "histories":
            assert sorted(a) == sorted(mixed[k])  # a failed case has none
            for i in a:
                assert np.array_equal(a[i], mixed[k][i]), (k, i)
            continue
        a, m = np.asarray(a)[:n], np.asarray(mixed[k])[:n]
        assert np.array_equal(a, m, equal_nan=a.dtype.kind == "f"), k


def _step_multiplier(case, curve):
    r"""The quasi-static step map of SPOINT's lateral force at steady slip s0 (history held):
    :math:`\lambda = -k/(1 - k)`, :math:`k = -F_3\,\mu'(s_0)\,(K + g_{0,22})/\Delta t`, with :math:`\mu'` the
    step's instantaneous slope (the curve's, or the memory curve's at the steady level)."""
    st = SpointStepper(case, case_dynamics(case), curve)
    s0 = abs(case.gy) * case.speed
    law = case.local_friction
    slope = MemoryCurve(curve, law, law.mu(s0), case.dt).derivative(s0) if law.has_memory else curve.derivative(s0)
    k = -case.preload * slope * (st.c.K + st.c.g0[0, 0]) / case.dt
    return -k / (1.0 - k)


def test_memory_removes_the_step_to_step_chatter_of_a_steep_falling_law():
    """A steep falling law makes SPOINT's step map unstable at the Nyquist frequency: lambda = -53 (k = 0.98)
    from the curve's slope -0.49 s/m at s0, and F2 alternates every step. A memory of 0.01 mm leaves the
    step only (1 - theta) = 0.3 of the falling slope (theta = d / (d + dt s0), the step's 5 um of slip):
    lambda = -0.44, no alternation (the wheel-mode squeal stays); 1 mm (a time constant d/s0 = 7 ms, far
    above a kHz period) also removes the squeal: F2 steady within 1 N."""
    base = default_case(duration=0.02, run_until="duration", **STEEP)
    curve = friction_curve_for(base)

    def alternation(F2):  # share of steps where the force change flips sign, over the last 300 steps
        d = np.diff(F2[-301:])
        return float(np.mean(np.sign(d[1:]) != np.sign(d[:-1])))

    assert _step_multiplier(base, curve) < -1.0
    h = simulate(base)
    assert alternation(h.F2) > 0.95
    assert np.abs(np.diff(h.F2[-300:])).mean() > 1e3  # N per step
    small = base.replace(friction_memory=1e-5)
    assert -1.0 < _step_multiplier(small, curve) < 0.0
    hs = simulate(small)
    assert alternation(hs.F2) < 0.1
    assert np.abs(np.diff(hs.F2[-300:])).mean() < 0.05 * np.abs(np.diff(h.F2[-300:])).mean()
    hl = simulate(base.replace(friction_memory=1e-3))
    assert hl.F2[-300:].std() < 1.0


def test_two_term_law_with_memory():
    """A two-term law's memory: the curve is the one without memory; the numpy stepper takes it (its level
    from the law's mu(s) at the rigid slip), the batch kernel, whose law has one term, refuses it before work."""
    two = dict(friction_law="rational", mu_kinetic=0.3, friction_velocity=0.5, friction_amplitude2=0.04,
               friction_velocity2=3.0)
    base = default_case(duration=0.01, run_until="duration", **two)
    mem = base.replace(friction_memory=1e-4)
    assert mem.local_friction.terms and mem.local_friction.has_memory
    assert mem.friction_key == base.friction_key and not mem.curve_friction.has_memory
    h = simulate(mem)
    st = SpointStepper(mem, case_dynamics(mem), friction_curve_for(mem))
    assert st.level == mem.local_friction.mu(abs(mem.gy) * mem.speed)
    assert np.all(np.isfinite(h.F2))
    with pytest.raises(ValueError, match=r"cases\[0\]\.friction_amplitude2 = 0\.04 is not allowed"):
        simulate_batch([mem.replace(duration=0.04)])
