"""A measured traction curve as SPOINT's global friction curve (issue 28, ``Case.traction_curve``).

The CSV (:func:`kernels.contact.friction_fit.read_traction_curve`) becomes the curve's nodes as they are
(:func:`kernels.contact.global_friction.friction_curve_from_traction`), so a file written from case 5's
CONTACT-derived curve (its nodes, slip velocity, ``repr`` digits) is that curve again, and case 5 run on it
is case 5 bit for bit (its ``mu`` the curve's peak, 0.3999952: CONTACT's Coulomb curve for 0.4 ends at
gy = -0.05 just below it); written as creepage (s / V, read back as creepage times V) the nodes may move by
round-off and the run by as little (measured: not at all).
"""

import shutil

import numpy as np
import pytest

from kernels import default_case, simulate, simulate_batch
from kernels.contact.friction import FrictionCurve
from kernels.contact.friction_fit import read_traction_curve
from kernels.contact.global_friction import check_friction, friction_curve_for, friction_curve_from_traction
from kernels.params import case_from_record, case_key, case_record
from kernels.squeal.metrics import lateral_force_level

#: case 5 (the seed's gy = -0.01, mu = 0.4, SPOINT), short: 0.1 s, the fixed-duration protocol
CASE5 = default_case(duration=0.1, run_until="duration")


def _write(path, header, x, t):
    path.write_text("# written from case 5's CONTACT-derived curve\n" + header + "\n"
                    + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(x, t)))
    return str(path)


@pytest.fixture(scope="module")
def case5_curve():
    return friction_curve_for(CASE5)


def test_case5_from_its_own_curve_is_case5_bitwise(tmp_path, case5_curve):
    """The CSV of case 5's curve (the origin left out: it is added) as Case.traction_curve: the same nodes,
    the same PCHIP, so the same SPOINT run to the bit, in the numpy loop and in the batch kernel."""
    c = case5_curve
    path = _write(tmp_path / "case5.csv", "slip_velocity [m/s],traction [1]", c.s[1:], c.mu[1:])
    measured = CASE5.replace(traction_curve=path, mu=float(c.mu.max()))
    curve = friction_curve_for(measured)
    assert curve.source == "measured" and np.array_equal(curve.s, c.s) and np.array_equal(curve.mu, c.mu)
    assert np.array_equal(curve.pchip_table()[2], c.pchip_table()[2])
    check_friction(measured, curve)
    ref, got = simulate(CASE5), simulate(measured)
    for f in ("F1", "F2", "F3"):
        assert np.array_equal(getattr(got, f), getattr(ref, f)), f
    b = simulate_batch([CASE5, measured])
    assert b["L_F2"][0] == b["L_F2"][1] and np.isfinite(b["L_F2"][0])
    assert b["L_F2"][1] == pytest.approx(lateral_force_level(got.F2), abs=1e-6)  # batch = numpy, as for a law


def test_case5_from_its_creepage_curve_to_round_off(tmp_path, case5_curve):
    """The same curve written as creepage |gy| = s / V: the nodes come back as (s / V) V, two roundings, so
    within 2 ulp of s, and the run within 1e-9 of the creep force (a 0.1 s run of a growing case amplifies a
    node error by less than e^(0.1 s x 19 1/s) = 7). Measured: all 47 nodes come back exactly, the forces
    bitwise equal (2026-12-25)."""
    c = case5_curve
    V = CASE5.speed
    path = _write(tmp_path / "case5_creepage.csv", "creepage [1],traction", c.s[1:] / V, c.mu[1:])
    measured = CASE5.replace(traction_curve=path, mu=float(c.mu.max()))
    curve = friction_curve_for(measured)
    np.testing.assert_allclose(curve.s, c.s, rtol=4.5e-16, atol=0.0)
    assert np.array_equal(curve.mu, c.mu)
    ref, got = simulate(CASE5), simulate(measured)
    for f in ("F1", "F2", "F3"):
        assert np.max(np.abs(getattr(got, f) - getattr(ref, f))) <= 1e-9 * abs(np.mean(ref.F3)) * CASE5.mu, f


def test_key_is_the_files_bytes_and_defaults_stay_out(tmp_path, case5_curve):
    """The case key holds the file's digest (params.wheel_digest): the same bytes elsewhere, the same key;
    other bytes, another key; without a traction curve every key is as before (default 2e2746441a280e2f)."""
    c = case5_curve
    a = _write(tmp_path / "a.csv", "slip_velocity,traction", c.s[1:], c.mu[1:])
    (tmp_path / "sub").mkdir()
    b = shutil.copy(a, tmp_path / "sub" / "b.csv")
    mu = float(c.mu.max())
    ka, kb = (case_key(CASE5.replace(traction_curve=p, mu=mu)) for p in (a, str(b)))
    assert ka == kb != case_key(CASE5.replace(mu=mu))
    other = _write(tmp_path / "c.csv", "slip_velocity,traction", c.s[1:], np.minimum(c.mu[1:], 0.39))
    assert case_key(CASE5.replace(traction_curve=other, mu=0.39)) != ka
    assert case_key(default_case()) == "2e2746441a280e2f"
    m = CASE5.replace(traction_curve=a, mu=mu)
    assert m.friction_key[:8] == CASE5.replace(mu=mu).friction_key[:8]
    assert m.friction_key[8][0] == "traction_curve" and len(m.friction_key) == 9
    assert case_from_record(case_record(m)) == m


def test_a_falling_measured_curve(tmp_path):
    """A measured curve may fall past its peak (friction management's negative slope); mu is its peak;
    the origin is added before a first point above zero slip, and kept when the file has it."""
    p = tmp_path / "falling.csv"
    p.write_text("slip_velocity [m/s],traction [-]\n0.0,0.0\n0.01,0.2\n0.05,0.35\n0.2,0.33\n1.0,0.28\n")
    curve = friction_curve_from_traction(p, 13.9)
    assert curve.source == "measured" and curve.coulomb_mu == 0.35 and list(curve.s) == [0.0, 0.01, 0.05, 0.2, 1.0]
    assert curve.value(2.0) == 0.28 and curve.derivative(0.5) < 0
    case = CASE5.replace(traction_curve=str(p), mu=0.35)
    assert friction_curve_for(case) == curve
    assert FrictionCurve.from_dict(curve.to_dict()) == curve
    # a measured curve is not another case's, and a derived curve not a measured case's
    with pytest.raises(ValueError, match="measured"):
        check_friction(CASE5.replace(mu=0.35), curve)
    with pytest.raises(ValueError, match="traction curve"):
        check_friction(case, FrictionCurve.from_table(curve.s, np.maximum.accumulate(curve.mu), coulomb_mu=0.35))


def test_header_units(tmp_path):
    """Units in brackets are optional and checked: m/s for slip velocity, 1 or - for creepage and traction."""
    for head in ("slip_velocity,traction", "slip_velocity [m/s],traction [1]", " slip_velocity[m/s] , traction[-]"):
        p = tmp_path / "ok.csv"
        p.write_text(head + "\n0.01,0.1\n0.1,0.3\n1,0.4\n")
        assert read_traction_curve(p).quantity == "slip_velocity"
    for head, words in (("slip_velocity [km/h],traction", ["slip_velocity [km/h]", "m/s"]),
                        ("creepage [%],traction", ["creepage [%]", "1 or -"]),
                        ("slip_velocity,traction [N]", ["traction [N]", "1 or -"]),
                        ("slip velocity [m/s],traction", ["header", "slip_velocity [m/s],traction [1]"])):
        p = tmp_path / "bad.csv"
        p.write_text(head + "\n0.01,0.1\n0.1,0.3\n1,0.4\n")
        with pytest.raises(ValueError) as e:
            read_traction_curve(p)
        for w in words + [str(p)]:
            assert w in str(e.value)


@pytest.mark.parametrize("text, kw, words", [
    (None, dict(traction_curve="/no/such/curve.csv"), ["Case.traction_curve", "no such file"]),
    ("ok", dict(model="contact"), ["Case.traction_curve", "model 'contact'", "spoint"]),
    ("ok", dict(model="fastsim"), ["Case.traction_curve", "model 'fastsim'"]),
    ("ok", dict(friction_law="exponential", mu_kinetic=0.3), ["Case.traction_curve", "friction_law = 'exponential'"]),
])
def test_bad_case_refused(tmp_path, text, kw, words):
    kw = dict(kw)
    if text is not None:
        p = tmp_path / "ok.csv"
        p.write_text("slip_velocity,traction\n0.01,0.1\n0.1,0.3\n1,0.4\n")
        kw.setdefault("traction_curve", str(p))
    with pytest.raises(ValueError) as e:
        default_case(**kw)
    for w in words:
        assert w in str(e.value)


@pytest.mark.parametrize("text, mu, words", [
    ("slip_velocity,traction\n0.01,0.1\n0.1,0.3\n1,0.4\n", 0.35, ["Case.mu = 0.35", "largest traction", "0.4"]),
    ("slip_velocity,traction\n0.0,0.05\n0.1,0.3\n1,0.4\n", 0.4, ["traction = 0.05", "slip_velocity = 0", "must be 0"]),
    ("slip_velocity,traction\n0.1,0.3\n0.05,0.4\n1,0.4\n", 0.4, ["slip_velocity = 0.05", "increasing"]),
    ("slip_velocity,traction\n0.01,-0.1\n0.1,0.3\n1,0.4\n", 0.4, ["traction = -0.1", "[0, 2)"]),
])
def test_bad_curve_refused_before_the_run(tmp_path, text, mu, words):
    """The file's contents and the case's mu are checked where the curve is read, before any step."""
    p = tmp_path / "bad.csv"
    p.write_text(text)
    case = CASE5.replace(traction_curve=str(p), mu=mu)
    with pytest.raises(ValueError) as e:
        simulate(case)
    for w in words:
        assert w in str(e.value)
