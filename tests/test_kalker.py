"""Kalker coefficients: table nodes, nu interpolation, asymptotes and continuity; linear theory."""

import math

import numpy as np
import pytest
from scipy.interpolate import lagrange

from kernels.contact.kalker import _asymptote, kalker_coefficient, kalker_coefficients, kalker_table, linear_creep_forces

COEFFS = ("C11", "C22", "C23", "C33")


def _nodes():
    g, table = kalker_table()
    for (case, nu, coeff), vals in table.items():
        for gi, val in zip(g, vals):
            if not math.isnan(val):
                yield case, nu, coeff, float(gi), float(val)


NODES = list(_nodes())


def _a_over_b(case, g):
    return g if case == "a<=b" else 1.0 / g


def test_table_complete():
    assert len(NODES) == 2 * (3 * 3 + 1) * 10


@pytest.mark.parametrize("case, nu, coeff, g, val", NODES)
def test_table_nodes_reproduced(case, nu, coeff, g, val):
    """Every node, at each of the three tabulated nu (so the nu interpolation passes through them)."""
    assert kalker_coefficient(coeff, _a_over_b(case, g), nu) == pytest.approx(val, rel=1e-12)


@pytest.mark.parametrize("case", ["a<=b", "a>=b"])
@pytest.mark.parametrize("coeff", ["C11", "C22", "C23"])
@pytest.mark.parametrize("g, nu", [(0.35, 0.3), (0.72, 0.1), (0.1, 0.45)])
def test_nu_interpolation_quadratic_in_inverse(case, coeff, g, nu):
    """Independent: scipy Lagrange polynomial through 1/C at nu = 0, 1/4, 1/2 (C linear in g first)."""
    gn, table = kalker_table()
    inv = [1.0 / np.interp(g, gn, table[(case, n, coeff)]) for n in (0.0, 0.25, 0.5)]
    ref = 1.0 / lagrange([0.0, 0.25, 0.5], inv)(nu)
    assert kalker_coefficient(coeff, _a_over_b(case, g), nu) == pytest.approx(ref, rel=1e-12)


def _half_unit(x):
    """Half a unit in the last of the table's three significant digits."""
    return 0.5 * 10 ** (math.floor(math.log10(abs(x))) - 2)


@pytest.mark.parametrize("case", ["a<=b", "a>=b"])
@pytest.mark.parametrize("coeff", COEFFS)
@pytest.mark.parametrize("nu", [0.0, 0.25, 0.3, 0.5])
def test_continuous_at_g_0p1(case, coeff, nu):
    at = kalker_coefficient(coeff, _a_over_b(case, 0.1), nu)
    below = kalker_coefficient(coeff, _a_over_b(case, 0.1 * (1 - 1e-6)), nu)
    assert abs(below - at) <= _half_unit(at)


@pytest.mark.parametrize("case", ["a<=b", "a>=b"])
@pytest.mark.parametrize("coeff", ["C11", "C22", "C23"])
@pytest.mark.parametrize("nu", [0.0, 0.25, 0.5])
def test_asymptotes_close_to_table_at_g_0p1(case, coeff, nu):
    """Kalker's leading-order asymptotes against his table at its smallest g (measured: <= 6 %)."""
    gn, table = kalker_table()
    assert _asymptote(case, coeff, 0.1, nu) == pytest.approx(table[(case, nu, coeff)][0], rel=0.07)


@pytest.mark.parametrize("case", ["a<=b", "a>=b"])
@pytest.mark.parametrize("coeff", ["C11", "C22", "C23"])
def test_blend_tends_to_asymptote(case, coeff):
    g, nu = 1e-4, 0.3
    assert kalker_coefficient(coeff, _a_over_b(case, g), nu) == pytest.approx(
        _asymptote(case, coeff, g, nu), rel=1e-4)


@pytest.mark.parametrize("coeff", COEFFS)
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.5])
def test_both_cases_agree_at_circle(coeff, nu):
    lo = kalker_coefficient(coeff, 1 - 1e-9, nu)
    hi = kalker_coefficient(coeff, 1 + 1e-9, nu)
    assert lo == pytest.approx(hi, rel=1e-6)


def test_circle_c11_c22_equal_at_nu_zero():
    """For nu = 0 the longitudinal and lateral problems are the same (Kalker): C11 = C22 for any g."""
    for r in (0.05, 0.3, 1.0, 2.5, 20.0):
        C11, C22, _, _ = kalker_coefficients(r, 0.0)
        assert C11 == pytest.approx(C22, rel=1e-12)


def test_linear_theory_signs_and_reciprocity():
    a, b, G, nu = 6e-3, 4e-3, 8e10, 0.3
    c = math.sqrt(a * b)
    C11, C22, C23, C33 = kalker_coefficients(a / b, nu)
    F1, F2, Mz = linear_creep_forces(a, b, G, nu, 1e-3, 0.0, 0.0)
    assert F1 == pytest.approx(-G * c * c * C11 * 1e-3, rel=1e-14) and F2 == 0 and Mz == 0
    # forces oppose the creepage
    assert linear_creep_forces(a, b, G, nu, 0.0, 1e-3, 0.0)[1] < 0
    # reciprocity of the coupling terms: dF2/dphi = -dMz/dgamma2 = -G c^3 C23
    dF2_dphi = linear_creep_forces(a, b, G, nu, 0.0, 0.0, 1.0)[1]
    dMz_dg2 = linear_creep_forces(a, b, G, nu, 0.0, 1.0, 0.0)[2]
    assert dF2_dphi == pytest.approx(-dMz_dg2, rel=1e-14)
    assert dMz_dg2 == pytest.approx(G * c ** 3 * C23, rel=1e-14)
    # odd in the creepages
    f = np.array(linear_creep_forces(a, b, G, nu, 1e-3, -2e-3, 0.3))
    g = np.array(linear_creep_forces(a, b, G, nu, -1e-3, 2e-3, -0.3))
    assert np.allclose(f, -g, rtol=1e-14, atol=0)


@pytest.mark.parametrize("field, call", [
    ("a_over_b", lambda: kalker_coefficients(0.0, 0.3)),
    ("a_over_b", lambda: kalker_coefficients(-1.0, 0.3)),
    ("nu", lambda: kalker_coefficients(1.0, -0.1)),
    ("nu", lambda: kalker_coefficients(1.0, 0.6)),
    ("coeff", lambda: kalker_coefficient("C12", 1.0, 0.3)),
    ("a", lambda: linear_creep_forces(0.0, 1e-3, 8e10, 0.3, 0, 0, 0)),
    ("G", lambda: linear_creep_forces(1e-3, 1e-3, 0.0, 0.3, 0, 0, 0)),
    ("gy", lambda: linear_creep_forces(1e-3, 1e-3, 8e10, 0.3, 0, math.inf, 0)),
])
def test_bad_input(field, call):
    with pytest.raises(ValueError, match=rf"^{field} = "):
        call()
