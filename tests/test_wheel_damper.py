"""The wheel damper (issue 29): added modal damping on the n >= 2 modes, in the linear analysis and the time loop."""

import dataclasses
import math

import numpy as np
import pytest

from kernels import default_case, linear_stability, simulate
from kernels.batch.simulate import simulate_batch
from kernels.dynamics.case import case_dynamics
from kernels.dynamics.wheel_damper import damped_modes, with_damper
from kernels.dynamics.wheel_fe import default_wheel
from kernels.params import case_from_record, case_key, case_record
from kernels.squeal.state import DECAYING, LIMIT_CYCLE
from sweeps import parse_spec

#: the (2, 0) axial mode that squeals in case 5, Hz (kernels/data/wheel_c20_modes.npz)
F20 = 444.83


def _root_near(res, f_hz):
    """The loop root nearest to f_hz, 1/s + i rad/s."""
    r = res.roots[np.isfinite(res.roots) & (res.roots.imag > 0)]
    return r[np.argmin(np.abs(r.imag - 2 * np.pi * f_hz))]


def test_the_damper_acts_on_the_chosen_modes_only():
    w = default_wheel()
    n, kind = w.mode_n, np.array(w.mode_kind)
    for family, kinds in (("all", ("axial", "radial", "circumferential")), ("axial", ("axial",)),
                          ("radial", ("radial", "circumferential"))):
        for n_min in (2, 3):
            d = with_damper(w, 0.003, n_min, family)
            which = (n >= n_min) & np.isin(kind, kinds)
            assert which.sum() > 0 and np.array_equal(damped_modes(w, n_min, family), which)
            assert np.array_equal(d.damping_ratio[~which], w.damping_ratio[~which])
            np.testing.assert_allclose(d.damping_ratio[which], w.damping_ratio[which] + 0.003, rtol=0, atol=1e-15)
            assert np.array_equal(d.frequency_hz, w.frequency_hz) and np.array_equal(d.shape, w.shape)
    assert with_damper(w, 0.0) is w  # no damper: the very same wheel, so results stay bitwise


def test_no_damper_leaves_the_case_and_its_dynamics_as_before():
    c = default_case()
    assert c.dynamics_key[-1] == () and case_dynamics(c) is case_dynamics(c.replace(wheel_damper_family="axial"))
    d = case_dynamics(c.replace(wheel_damper_zeta=0.002))
    assert d.rail is case_dynamics(c).rail  # the rail's Green's function is shared, only the wheel differs
    rec = case_record(c.replace(wheel_damper_zeta=0.002, wheel_damper_n_min=3))
    assert case_from_record(rec) == c.replace(wheel_damper_zeta=0.002, wheel_damper_n_min=3)
    assert case_key(c.replace(wheel_damper_zeta=0.002)) != case_key(c)


@pytest.mark.parametrize("zeta", [0.0005, 0.002, 0.005, 0.01])
def test_linear_growth_falls_by_zeta_omega(zeta):
    r"""Added damping :math:`2\zeta_d\omega_n\dot\eta` in the equation of a mode that dominates the unstable
    root lowers its growth by :math:`\zeta_d\omega_n` (first order; the (2, 0) mode holds 98.6 % of the
    root's wheel share). Measured 1.398 / 5.597 / 13.99 / 27.99 1/s against 1.398 / 5.590 / 13.97 / 27.95."""
    base = _root_near(linear_stability(default_case(), "spoint"), F20)
    damped = _root_near(linear_stability(default_case(wheel_damper_zeta=zeta), "spoint"), F20)
    shift = base.real - damped.real
    assert shift == pytest.approx(zeta * 2 * math.pi * F20, rel=0.01)
    assert damped.imag == pytest.approx(base.imag, rel=1e-3)


def test_time_loop_growth_and_verdict_follow_the_damper():
    """Case 5, SPOINT, run to its decided state: the envelope's growth rate equals the linear one with the
    damper (issue 29 asks 25 %; measured 0.15 % at zeta = 0.002 and 0.1 % at 0.005); zeta = 0.01 moves the
    (2, 0) root to -8.8 1/s and the case decays (no squeal). The limit cycle barely moves while the root stays
    unstable (43.1, 42.4, 42.3 dB): a damper works by making the mode stable, not by a lower level."""
    zetas = (0.002, 0.005, 0.01)
    cases = [default_case(wheel_damper_zeta=z) for z in zetas]
    out = simulate_batch(cases, "spoint")
    lin = [_root_near(linear_stability(c, "spoint"), F20).real for c in cases]
    for k in range(2):
        assert out["state"][k] == LIMIT_CYCLE and out["squeal"][k]
        assert out["growth_rate"][k] == pytest.approx(lin[k], rel=0.03)
    assert out["state"][2] == DECAYING and not out["squeal"][2] and lin[2] < 0
    assert out["growth_rate"][2] == pytest.approx(lin[2], rel=0.05)


def test_batch_equals_the_numpy_loop_with_a_damper():
    c = default_case(wheel_damper_zeta=0.002, wheel_damper_family="axial", duration=0.05, run_until="duration")
    th = simulate(c, "spoint")
    out = simulate_batch([c], "spoint", tail=len(th.F2))
    np.testing.assert_allclose(out["F2_tail"][0], th.F2, rtol=1e-9, atol=1e-9 * abs(th.F2).max())


@pytest.mark.parametrize("field, value, allowed", [
    ("wheel_damper_zeta", -0.001, ">= 0 and <= 0.2"), ("wheel_damper_zeta", 0.5, ">= 0 and <= 0.2"),
    ("wheel_damper_n_min", 2.5, "integer"), ("wheel_damper_n_min", -1, "integer"),
    ("wheel_damper_family", "ring", "one of"),
])
def test_bad_damper_values_are_refused_by_name(field, value, allowed):
    with pytest.raises(ValueError, match=rf"Case\.{field} = .*{allowed}"):
        default_case(**{field: value})


def test_a_wheel_without_mode_data_refuses_a_damper():
    w = default_wheel()
    bare = dataclasses.replace(w, mode_n=None, mode_kind=None)
    with pytest.raises(ValueError, match="nodal diameters and mode kinds"):
        with_damper(bare, 0.002)


def test_the_damper_is_a_sweep_axis():
    spec = parse_spec("""
[sweep]
name = "damper"
[axes]
mu = [0.4]
wheel_damper_zeta = [0.0, 0.002, 0.01]
[fixed]
wheel_damper_family = "axial"
[run]
duration = 0.1
""")
    cases = spec.cases()
    assert [c.wheel_damper_zeta for c in cases] == [0.0, 0.002, 0.01]
    assert {c.wheel_damper_family for c in cases} == {"axial"}
