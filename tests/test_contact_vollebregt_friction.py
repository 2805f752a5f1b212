r"""CONTACT with falling friction against Vollebregt's CONTACT: steady and transient rolling (issue 28).

The laws. Vollebregt's ``m_friclaw.f90`` (revision 2707), ``fric_veldep_mu_steady`` (lines 397-450),
with his slip velocity ``slpvel`` and halving velocities ``sabsh1, sabsh2`` in mm/s:

* L = 2 (linear): ``fkin + flin1 max(0, 1 - 0.5 s/sabsh1) + flin2 max(0, 1 - 0.5 s/sabsh2)``;
* L = 3 (rational): ``fkin + frat1 / (1 + s/sabsh1) + frat2 / (1 + (s/sabsh2)**2)``;
* L = 4 (exponential): ``fkin + fexp1 exp(-log(2) s/sabsh1) + fexp2 exp(-log(2) s/sabsh2)``;

and ``fstat = fkin + flin1 + flin2`` etc. (``fric_update``, lines 303-305). One term of each is our
:class:`kernels.contact.friction_law.FrictionLaw` with ``mu_kinetic = fkin``, ``mu_static - mu_kinetic =
flin1 / frat1 / fexp1``, ``velocity = sabsh1 / 1000`` (m/s); nothing had to change. Two terms are our
``terms = ((flin1, sabsh1 / 1000), (flin2, sabsh2 / 1000))``, his rational second term's squared ratio
included (``two_term_cases`` below). The slip velocity: his ``|S| / dt``,
``dt = dq / veloc`` (``m_stang.f90`` line 562, ``m_sdis.f90`` line 202), ours ``V |S| / dx`` with
``dq = dx``: the same. MEMDST = 0 gives his ``theta = 0`` (``m_stang.f90`` line 320): no memory.

The references (``tests/data/contact_vollebregt.json``, ``friction_cases``, written by
``tests/data/make_contact_vollebregt.py``): the default contact and grid of the Coulomb references
(24 x 22, 40 kN), V = 50 km/h, mu_s = 0.4, mu_k = 0.25, v = 0.5 and 0.1 m/s, each kind; steady
rolling at 7 creepages (partial slip, full slip, longitudinal, spin with both signs of eta) and 3
transient runs from rest (12-16 steps, one with the creepage reversed).

Tolerance. His TANG stops at EPS = 1e-6 and prints 6 digits (2e-6 of mu F3, as for Coulomb), but his
outer iteration over the slip velocity stops much earlier: when the RMS change of the slip velocity
over the contact, ``dslip``, is at most 1e-3 of its RMS (``m_stang.f90`` lines 577-612). His last
tractions belong to the bound mu(s^{k-1}); with the contraction q of the fixed point (estimated as the
ratio of his last two changes, stored in the JSON from his screen log) the slip velocity is off by
about ``dslip / (1 - q)`` (RMS), the bound by ``|mu'|`` times that, and the force (a sum of bounds times
pressures in slip; Cauchy-Schwarz from the RMS to the pressure-weighted sum) by

.. math::
    \epsilon = \frac{\max|\mu'|}{\mu_s}\,\frac{\mathrm{dslip}}{1 - q}\,
               \frac{\sqrt{n \sum p_i^2}}{\sum p_i} \quad (\text{of } \mu F_3),

``max|mu'|`` = ``|mu'(0)|``. Transient steps carry earlier steps' errors in the rolling memory, so a
step's tolerance is 2e-6 plus the sum of its own and the earlier steps' estimates; the spin moment's
that times the largest lever arm of the window. Stick counts are equal up to one borderline element
plus the elements whose slip velocity (his or ours) is below the summed slip-velocity error. Ours
solves to ``tang_tol`` = 1e-10. Measured (570 steps, Krylov and Newton TANG alike): largest force
difference 1.8e-3 of mu F3 (the chattering run below), at most 0.37 of the tolerance; v = 0.5 m/s:
1.6e-5 steady, 1.1e-4 transient (full slip from rest, where his last outer contraction q reaches 0.6);
v = 0.1 m/s without chatter: 1.4e-5 steady, 2.4e-5 transient; stick counts equal except in the
chattering run (a symmetric pair of elements at the sixth and eighth steps that slip at 0.3-0.45 mm/s in his, stick
at 99.1-99.9 % of the bound in ours). Changing our halving velocity by 0.1 % fails 8 of the 60 cases,
by 1 % 44 (the rest hardly depend on it: small creepages, or the linear law's floor).

Chatter: at v = 0.1 m/s (slope |mu'(0)| = 1.04 s/m exponential, 0.75 linear) the transient from rest
at eta = -0.01 does not settle in either code: from the fifth step on the steps alternate between
full slip (Fy/Fz 0.277 exponential, 0.252 linear) and stick-slip (0.355, 0.336; rational: a
damped alternation 0.313 - 0.316), as the issue expects without friction memory. Ours follows his
step by step; it needed the Aitken relaxation of the outer iteration
(``TransientContact._friction_iteration``): the previous halving rule stalled at the fifth step.

Friction memory (``friction_memory_cases``, 32 cases): his ``m_stang.f90`` lines 311-333,
``theta = memdst / (memdst + dt max(slpvel, mem_s0))``, ``mus = theta muv + (1 - theta) mu_steady(slpvel)``,
``muv`` the previous step's ``mus`` one element ahead (``gf3_dq_shift`` in ``m_sdis.f90`` lines 287-303, fstat entering
at the leading edge; fstat after a new initiation, P = 2) in transient rolling, and in steady rolling the
element upstream in the same solution (fstat upstream of the leading element): our
``FrictionLaw.relax`` and ``TransientContact._memory_target``. The exponential and linear laws at v = 0.1
m/s (the chatter laws) with MEMDST = 10 um at MEM_S0 = 10 mm/s (his default) and 100 um at 50 mm/s; the
steady creepages eta -0.001, -0.003, -0.01, -0.05, xi +0.002, eta -0.002 with spin 0.5 1/m, and the
chatter run and the reversal. Tolerance: the same estimate, the bound's sensitivity |mu'(0)| replaced by
that of the relaxed coefficient (:func:`_memory_slope`). Measured (32 cases, Krylov and Newton): largest
force difference 3.8e-4 of mu F3 (the 10 um chatter run, linear), at most 0.21 of the tolerance; steady at
most 5.6e-5; stick counts all equal. Changing our memory distance by 1 % fails 12 of the 32 cases, by 10 %
27. The memory removes the chatter in both codes (:func:`test_friction_memory_removes_the_chatter_in_both_codes`).

Two terms (``two_term_cases``, 60 cases): mu_k = 0.25 with a mild pair (0.1 over 0.5 m/s, 0.05 over 0.2
m/s) and a steep pair (0.05 over 2 m/s, 0.1 over 0.1 m/s), each kind, at the steady creepages and transient
runs above. Tolerance: the one-term cases', with the law's largest slope (:func:`_max_slope`; a rational
second term is flat at zero slip). Measured (load 3.4 on 2 shared cores, 2026-12-25; Krylov and Newton): largest
force difference 1.2e-5 of mu F3 steady (mild) and 1.7e-5 (steep), at most 0.17 of the tolerance; transient
5.6e-4 (mild, at most 0.55 of the tolerance) and 2.2e-3 (steep, at most 0.38); stick counts all equal.
Changing our second term's velocity by 0.1 % fails 7 of the 60 cases (Krylov), by 1 % 40.
The steep linear and rational pairs chatter at eta = -0.01 from rest in both codes (full slip 0.30 / 0.31
against stick-slip 0.37 / 0.38 of F3, from the fifth step on), the exponential pair damps out.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from kernels.contact.contact import TransientContact
from kernels.contact.friction_law import FrictionLaw

DATA = json.loads((Path(__file__).parent / "data" / "contact_vollebregt.json").read_text())
D = DATA["default_contact"]
CASES = DATA["friction_cases"]
#: his TANG accuracy (6 printed digits per element, EPS = 1e-6) as for Coulomb, of mu F3
F_TOL = 2e-6
#: spin moment scale of F_TOL (as tests/test_contact_vollebregt.py), m
M_ARM = 6e-3
#: largest lever arm of an element about the grid origin (the window's corner), m
R_MAX = float(np.hypot(max(map(abs, D["window"][:2])), max(map(abs, D["window"][2:]))))

_spec = importlib.util.spec_from_file_location("make_contact_vollebregt",
                                               Path(__file__).parent / "data" / "make_contact_vollebregt.py")
MAKE = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(MAKE)


def _vollebregt_mu(L, fkin, f1, sabsh1, f2, sabsh2, slpvel):
    """``fric_veldep_mu_steady`` of Vollebregt's ``m_friclaw.f90`` (lines 397-450), transcribed: slip
    velocity and halving velocities in mm/s."""
    if L == 2:
        return (fkin + f1 * np.maximum(0.0, 1.0 - 0.5 * slpvel / sabsh1)
                + f2 * np.maximum(0.0, 1.0 - 0.5 * slpvel / sabsh2))
    if L == 3:
        return fkin + f1 / (1.0 + slpvel / sabsh1) + f2 / (1.0 + (slpvel / sabsh2) ** 2)
    return fkin + f1 * np.exp(-np.log(2.0) * slpvel / sabsh1) + f2 * np.exp(-np.log(2.0) * slpvel / sabsh2)


def _law(c):
    L = c["law"]
    if "terms" in L:  # two_term_cases
        return FrictionLaw(L["kind"], mu_kinetic=L["mu_kinetic"], terms=tuple(map(tuple, L["terms"])),
                           memory_distance=L["memory_distance"])
    return FrictionLaw(L["kind"], L["mu_static"], L["mu_kinetic"], velocity=L["velocity"],
                       memory_distance=L["memory_distance"], memory_velocity=L.get("memory_velocity", 0.01))


def _max_slope(law):
    """max |mu'(s)| over s >= 0 (s/m): on 0 and 40001 geometric points from 1e-6 to 100 times the largest
    term velocity. A one-term law's is |mu'(0)| exactly (0 is on the grid and the slope is largest there);
    a two-term rational law's second term is flat at 0 and steepest at s = v_2 / sqrt(3)."""
    s = np.concatenate([[0.0], np.geomspace(1e-6, 100.0 * max(law.velocities), 40001)])
    return float(np.abs(law.dmu_ds(s)).max())


@pytest.mark.parametrize("kind", ["linear", "rational", "exponential"])
@pytest.mark.parametrize("mu_k, vel", [(0.25, 0.5), (0.25, 0.1), (0.1, 2.0)])
def test_law_is_vollebregts_as_written_to_his_input(kind, mu_k, vel):
    """The parameters that make_contact_vollebregt writes (FKIN, F1, SABSH1, F2, SABSH2), put into his
    formula, give our mu(s), his fstat our mu_static, at slip velocities up to 6 v (the linear kink at 2v)."""
    law = FrictionLaw(kind, 0.4, mu_k, velocity=vel)
    lines = MAKE._case(True, 3, fn=40e3, law=law, speed=13.9).splitlines()
    assert lines[2].split()[0][0] == str(MAKE.L_DIGIT[kind])  # the L-digit
    row = next(ln for ln in lines if ln.rstrip().endswith("SABSH2"))
    fkin, f1, sabsh1, f2, sabsh2 = (float(t) for t in row.split()[:5])
    assert (f2, next(ln for ln in lines if "MEMDST" in ln).split()[0]) == (0.0, "0.0")
    sabsh2 = max(1e-4, sabsh2)  # his fric_input for a second term below 1e-8 (m_friclaw.f90)
    s = np.concatenate([np.linspace(0.0, 6.0 * vel, 61), [2.0 * vel, 2.0 * vel * (1 + 1e-12)]])
    his = _vollebregt_mu(MAKE.L_DIGIT[kind], fkin, f1, sabsh1, f2, sabsh2, s * 1e3)
    np.testing.assert_allclose(law.mu(s), his, rtol=1e-14, atol=0.0)
    assert fkin + f1 + f2 == pytest.approx(law.mu_static, rel=1e-15)


def _estimate(law, ref, r, slope=None):
    """His outer iteration's error estimate for one step (module docstring): (force, of mu F3; slip
    velocity, m/s); ``slope``: the bound's sensitivity to the slip velocity (s/m), default max |mu'|
    (:func:`_max_slope`: |mu'(0)| for one term; with friction memory :func:`_memory_slope`)."""
    q = ref["dslip"] / ref["dslip_prev"] if ref["dslip_prev"] else 0.0
    assert q < 1.0, "his outer iteration did not contract at the end: no error estimate"
    ds = ref["dslip"] / (1.0 - q)
    p = r.p[r.contact]
    slope = _max_slope(law) if slope is None else slope
    return slope / law.mu_static * ds * np.sqrt(p.size * np.sum(p ** 2)) / p.sum(), ds


def _check(r, ref, law, eps, ds, speed):
    scale = law.mu_static * ref["F3"]
    assert r.F3 == pytest.approx(ref["F3"], rel=1e-6)
    assert abs(r.F1 - ref["F1"]) <= (F_TOL + eps) * scale
    assert abs(r.F2 - ref["F2"]) <= (F_TOL + eps) * scale
    assert abs(r.Mz - ref["Mz"]) <= (F_TOL * M_ARM + eps * R_MAX) * scale
    assert int(r.contact.sum()) == ref["stick"] + ref["slip"]
    ours_slow = np.hypot(r.sx, r.sy)[r.slip] * speed / D["dx"] < ds
    his_slow = np.array(ref["slowest_slip"]) < ds
    assert abs(int(r.stick.sum()) - ref["stick"]) <= 1 + int(ours_slow.sum()) + int(his_slow.sum())


def _solver(c, solver="krylov"):
    return TransientContact(D["A"], D["B"], D["G"], D["nu"], c["law"]["mu_static"], D["dx"], D["dx"],
                            tuple(D["window"]), solver=solver, friction=_law(c), speed=c["speed"])


#: one-term and two-term laws (``two_term_cases``, his second term; the tolerance uses the law's largest slope,
#: :func:`_max_slope`): the same checks
LAW_CASES = CASES | DATA["two_term_cases"]
STEADY = [k for k, c in LAW_CASES.items() if c["kind"] == "steady"]
TRANSIENT = [k for k, c in LAW_CASES.items() if c["kind"] == "transient"]


@pytest.mark.parametrize("name", STEADY)
def test_steady_rolling_with_falling_friction_matches_vollebregt(name):
    c = LAW_CASES[name]
    law, ref = _law(c), c["steps"][0]
    r = _solver(c).steady(load=c["load"], gx=c["gx"], gy=c["gy"], gw=c["gw"])
    eps, ds = _estimate(law, ref, r)
    _check(r, ref, law, eps, ds, c["speed"])


@pytest.mark.parametrize("solver", ["krylov", "newton"])
@pytest.mark.parametrize("name", TRANSIENT)
def test_transient_rolling_with_falling_friction_matches_vollebregt(name, solver):
    """Every step from rest; the tolerance sums the steps' estimates (the rolling memory carries them)."""
    c = LAW_CASES[name]
    law, s = _law(c), _solver(c, solver)
    eps_sum = ds_sum = 0.0
    for k, ref in enumerate(c["steps"]):
        r = s.step(load=c["load"], gx=c["gx"], gy=c["gy"][k], gw=c["gw"])
        eps, ds = _estimate(law, ref, r)
        eps_sum, ds_sum = eps_sum + eps, ds_sum + ds
        _check(r, ref, law, eps_sum, ds_sum, c["speed"])


def test_chatter_at_zero_memory_as_vollebregts():
    """The steep exponential law's transient from rest at eta = -0.01 alternates between full slip and
    stick-slip from the fifth step on, in his CONTACT and ours (module docstring): the same pattern."""
    c = CASES["exponential_v0.1_transient_eta-0.01_from_rest"]
    s = _solver(c)
    ours = [s.step(load=c["load"], gy=g) for g in c["gy"]]
    his_stick = [ref["stick"] for ref in c["steps"]]
    assert [his_stick[k] == 0 for k in range(4, 16)] == [k % 2 == 0 for k in range(4, 16)]
    assert [int(r.stick.sum()) == 0 for r in ours[4:]] == [k % 2 == 0 for k in range(4, 16)]
    fz = [r.F2 / r.F3 for r in ours]
    assert max(fz[6::2]) < 0.28 < 0.35 < min(fz[7::2])


# -- friction memory (``friction_memory_cases``) ----------------------------------------------------------

MEMORY = DATA["friction_memory_cases"]
MEMORY_STEADY = [k for k, c in MEMORY.items() if c["kind"] == "steady"]
MEMORY_TRANSIENT = [k for k, c in MEMORY.items() if c["kind"] == "transient"]


def _vollebregt_theta(memdst, dt, slpvel, mem_s0):
    """His memory weight (``m_stang.f90`` lines 319-323), transcribed: memdst mm, dt s, velocities mm/s."""
    return 0.0 if memdst <= 1e-9 else memdst / (memdst + dt * max(slpvel, mem_s0))


@pytest.mark.parametrize("kind", ["linear", "exponential"])
@pytest.mark.parametrize("d, s0", [(1e-5, 0.01), (1e-4, 0.05), (3e-6, 0.0)])
def test_memory_is_vollebregts_as_written_to_his_input(kind, d, s0):
    """The MEMDST, MEM_S0 that make_contact_vollebregt writes, put into his theta and his
    mu = theta muv + (1 - theta) mu_steady, give our FrictionLaw.relax, at slip velocities on both sides
    of s0 (dt = dx / V of the references)."""
    law = FrictionLaw(kind, 0.4, 0.25, velocity=0.1, memory_distance=d, memory_velocity=s0)
    lines = MAKE._case(True, 2, fn=40e3, law=law, speed=13.9).splitlines()
    memdst, mem_s0 = (float(t) for t in next(ln for ln in lines if "MEMDST" in ln).split()[:2])
    dq, veloc = (float(t) for t in next(ln for ln in lines if "VELOC" in ln).split()[1:3])
    dt = dq / veloc
    row = next(ln for ln in lines if ln.rstrip().endswith("SABSH2"))
    fkin, f1, sabsh1, f2, sabsh2 = (float(t) for t in row.split()[:5])
    for s in (0.0, 0.3 * s0, 0.004, 0.05, 0.139, 0.7):
        for muv in (0.4, 0.31, 0.25):
            theta = _vollebregt_theta(memdst, dt, s * 1e3, mem_s0)
            his = theta * muv + (1 - theta) * _vollebregt_mu(MAKE.L_DIGIT[kind], fkin, f1, sabsh1, f2,
                                                             max(1e-4, sabsh2), s * 1e3)
            assert law.relax(muv, s, D["dx"] / 13.9) == pytest.approx(his, rel=1e-13, abs=0.0)


def _memory_slope(law, r, mu, mu_v, speed):
    r"""Sensitivity of the memory's bound to the slip velocity (s/m), for :func:`_estimate`: element i's
    :math:`\mu_i = \theta_i\mu_{v,i} + (1-\theta_i)\mu(s_i)` has
    :math:`|d\mu_i/ds_i| \le (1-\theta_i)\,C_i`,
    :math:`C_i = |\mu'(0)| + \theta_i|\mu_{v,i} - \mu(s_i)|/s_i` (the second term only for
    :math:`s_i > s_0`, :math:`d\theta/ds = -\theta(1-\theta)/s`); in steady rolling :math:`\mu_{v,i}` is
    the upstream element's, so an error spreads downstream with weights
    :math:`\prod\theta\,(1-\theta_j)` that sum to at most 1: the bound's error is at most
    :math:`\max_i C_i` times the slip velocity's, in both kinds. Evaluated at our solution."""
    s = np.hypot(r.sx, r.sy) * speed / D["dx"]
    dt = D["dx"] / speed
    theta = law.memory_distance / (law.memory_distance + dt * np.maximum(s, law.memory_velocity))
    extra = np.where(s > law.memory_velocity, theta * np.abs(mu_v - law.mu(s)) / np.maximum(s, 1e-300), 0.0)
    return abs(law.dmu_ds(0.0)) + float(extra[r.contact].max())


def _ahead(mu, mu_s):
    """A field one element ahead (towards the leading edge), mu_s beyond it: the memory of each element."""
    out = np.full_like(mu, mu_s)
    out[:-1] = mu[1:]
    return out


@pytest.mark.parametrize("name", MEMORY_STEADY)
def test_steady_rolling_with_friction_memory_matches_vollebregt(name):
    """Steady rolling with his MEMDST > 0: forces within his outer iteration's estimate (module
    docstring) with the memory's sensitivity :func:`_memory_slope`."""
    c = MEMORY[name]
    law, ref, s = _law(c), c["steps"][0], _solver(c)
    r = s.steady(load=c["load"], gx=c["gx"], gy=c["gy"], gw=c["gw"])
    mu = s.mu_field
    eps, ds = _estimate(law, ref, r, _memory_slope(law, r, mu, _ahead(mu, law.mu_static), c["speed"]))
    _check(r, ref, law, eps, ds, c["speed"])


@pytest.mark.parametrize("solver", ["krylov", "newton"])
@pytest.mark.parametrize("name", MEMORY_TRANSIENT)
def test_transient_rolling_with_friction_memory_matches_vollebregt(name, solver):
    """Every step from rest with his MEMDST > 0; the tolerance sums the steps' estimates (the memories of
    the tractions and of mu carry them, the latter with weight theta < 1)."""
    c = MEMORY[name]
    law, s = _law(c), _solver(c, solver)
    eps_sum = ds_sum = 0.0
    for k, ref in enumerate(c["steps"]):
        prev = s.mu_field
        mu_v = _ahead(np.full((D["nx"], D["ny"]), law.mu_static) if prev is None else prev, law.mu_static)
        r = s.step(load=c["load"], gx=c["gx"], gy=c["gy"][k], gw=c["gw"])
        eps, ds = _estimate(law, ref, r, _memory_slope(law, r, s.mu_field, mu_v, c["speed"]))
        eps_sum, ds_sum = eps_sum + eps, ds_sum + ds
        _check(r, ref, law, eps_sum, ds_sum, c["speed"])


def _variation(f):
    """(largest step-to-step change, largest second difference) over the last 6 steps of a force history."""
    tail = np.asarray(f)[-6:]
    return float(np.abs(np.diff(tail)).max()), float(np.abs(np.diff(tail, 2)).max())


@pytest.mark.parametrize("kind", ["exponential", "linear"])
def test_friction_memory_removes_the_chatter_in_both_codes(kind):
    """The chatter run (v = 0.1 m/s, eta = -0.01 from rest, 16 steps), lateral force over the last 6
    steps in units of mu F3: at MEMDST 0 it alternates step to step by about a fifth (largest change 0.195
    exponential, 0.211 linear, his and ours); with a memory of 10 um at his default s0 = 10 mm/s (theta =
    0.67 in full slip, where the slip per step V dt s is 5 um) or 100 um at s0 = 50 mm/s it has settled:
    every change below 0.5 % and no alternation left (second difference below 0.2 %), in his CONTACT and
    ours alike. Measured (his / ours): largest change 3.7e-4 / 3.8e-4 (10 um) and 3.7e-3 / 3.7e-3 (100 um,
    its slower monotone approach to the steady state) exponential, 6.1e-4 / 5.9e-4 and 3.9e-3 / 3.9e-3
    linear; second differences at most 9.2e-4."""
    fz = {}
    for mem in ("", "_mem10um_s10mm", "_mem100um_s50mm"):
        name = f"{kind}_v0.1{mem}_transient_eta-0.01_from_rest"
        c = CASES[name] if not mem else MEMORY[name]
        s = _solver(c)
        ours = [s.step(load=c["load"], gy=g) for g in c["gy"]]
        fz[mem] = ([ref["F2"] / (0.4 * ref["F3"]) for ref in c["steps"]], [r.F2 / (0.4 * r.F3) for r in ours])
    for code in (0, 1):  # his, ours
        change, _ = _variation(fz[""][code])
        assert change > 0.15, (code, change)
        for mem in ("_mem10um_s10mm", "_mem100um_s50mm"):
            change, alternation = _variation(fz[mem][code])
            assert change < 0.005 and alternation < 0.002, (code, mem, change, alternation)


# -- two-term laws (``two_term_cases``) -------------------------------------------------------------------

TWO_TERM = DATA["two_term_cases"]


@pytest.mark.parametrize("kind", ["linear", "rational", "exponential"])
@pytest.mark.parametrize("mu_k, terms", [(mu_k, terms) for k, mu_k, terms in MAKE.TWO_TERM_LAWS if k == "linear"]
                         + [(0.1, ((0.3, 0.05), (0.2, 3.0)))])
def test_two_term_law_is_vollebregts_as_written_to_his_input(kind, mu_k, terms):
    """The FKIN, F1, SABSH1, F2, SABSH2 that make_contact_vollebregt writes for a two-term law, put into
    his formula (his rational second term 1/(1 + (s/sabsh2)^2)), give our mu(s), his fstat our mu_static,
    at slip velocities up to 6 times the larger velocity (both linear kinks on the grid)."""
    law = FrictionLaw(kind, mu_kinetic=mu_k, terms=terms)
    lines = MAKE._case(True, 3, fn=40e3, law=law, speed=13.9).splitlines()
    row = next(ln for ln in lines if ln.rstrip().endswith("SABSH2"))
    fkin, f1, sabsh1, f2, sabsh2 = (float(x) for x in row.split()[:5])
    assert (fkin, f1, sabsh1, f2, sabsh2) == (mu_k, terms[0][0], terms[0][1] * 1e3, terms[1][0], terms[1][1] * 1e3)
    vmax = max(v for _, v in terms)
    s = np.concatenate([np.linspace(0.0, 6.0 * vmax, 601), [2.0 * v for _, v in terms]])
    his = _vollebregt_mu(MAKE.L_DIGIT[kind], fkin, f1, sabsh1, f2, sabsh2, s * 1e3)
    np.testing.assert_allclose(law.mu(s), his, rtol=1e-14, atol=0.0)
    assert fkin + f1 + f2 == pytest.approx(law.mu_static, rel=1e-15)


def test_two_term_references_are_two_term():
    """Every two-term reference's law keeps both terms (none is the one-term law under another name), and
    his second term mattered: the forces of a case differ from those of the law without it."""
    assert len(TWO_TERM) == 60
    for c in TWO_TERM.values():
        assert len(_law(c).terms) == 2
    c = TWO_TERM["exponential_a0.05v2_a0.1v0.1_steady_eta-0.003"]
    one = FrictionLaw("exponential", mu_kinetic=c["law"]["mu_kinetic"], terms=(tuple(c["law"]["terms"][0]),))
    r = TransientContact(D["A"], D["B"], D["G"], D["nu"], one.mu_static, D["dx"], D["dx"], tuple(D["window"]),
                         friction=one, speed=c["speed"]).steady(load=c["load"], gy=c["gy"])
    assert abs(r.F2 - c["steps"][0]["F2"]) > 0.05 * 0.4 * c["load"]

