r"""Kalker's creepage coefficients and his linear rolling-contact theory.

Table: ``data/kalker_creep_coefficients.csv`` (Kalker 1990, *Three-dimensional elastic bodies in rolling
contact*, Table E.3), nodes g = 0.1 ... 1.0 and nu = 0, 1/4, 1/2, with g = a/b for a <= b and g = b/a for
a >= b (a along rolling x). Interpolation (DESIGN.md):

* linear in g between the table nodes, for each tabulated nu;
* quadratic in 1/C over nu (Lagrange through nu = 0, 1/4, 1/2):
  :math:`1/C(\nu) = 8(\nu-\tfrac14)(\nu-\tfrac12)/C(0) - 16\nu(\nu-\tfrac12)/C(\tfrac14)
  + 8\nu(\nu-\tfrac14)/C(\tfrac12)`;
* below g = 0.1 Kalker's asymptotes (Kalker 1990, App. E; Kalker 1967 thesis, §3), with
  :math:`\Lambda = \ln(16/g^2)`:

  a << b: :math:`C_{11} = \pi^2/(4(1-\nu))`, :math:`C_{22} = \pi^2/4`,
  :math:`C_{23} = \pi\sqrt g/(3(1-\nu))\,[1 + \nu(\ln(16/g) - 5)]`,
  :math:`C_{33} = \pi^2/(16(1-\nu) g)`;

  b << a: :math:`C_{11} = \frac{2\pi}{g(\Lambda-2\nu)}\left[1 + \frac{3-\ln 4}{\Lambda-2\nu}\right]`,
  :math:`C_{22} = \frac{2\pi}{g((1-\nu)\Lambda+2\nu)}\left[1 + \frac{(1-\nu)(3-\ln4)}{(1-\nu)\Lambda+2\nu}\right]`,
  :math:`C_{23} = \frac{2\pi}{3 g^{3/2}((1-\nu)\Lambda - 2 + 4\nu)}`; no asymptote is used for
  :math:`C_{33}` there: the (nearly linear) table is extended linearly from its first interval.

  The asymptotes differ from the table at g = 0.1 by up to 6 % (they are leading-order in g), so below
  g = 0.1 the asymptote is multiplied by :math:`1 + (g/0.1)(C_\text{tab}(0.1)/C_\text{asym}(0.1) - 1)`:
  continuous at g = 0.1 and exact asymptotically as g -> 0.

C33 is tabulated only at nu = 1/4; for other nu the nu = 1/4 values are used (assumption; C33 only
enters the spin moment of the linear theory, not FASTSIM's flexibilities). Below g = 0.1 (a << b) the
nu-dependent asymptote takes over through the blend above.
"""

from __future__ import annotations

import csv
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import _validate as v

_CSV = Path(__file__).parents[1] / "data" / "kalker_creep_coefficients.csv"
_NUS = (0.0, 0.25, 0.5)
_G0 = 0.1  # smallest tabulated g


@lru_cache(maxsize=1)
def kalker_table() -> tuple[np.ndarray, dict]:
    """Kalker's table as ``(g_nodes, {(case, nu, coeff): values})``; case is ``"a<=b"`` or ``"a>=b"``."""
    from ..shipped import checked  # a damaged shipped file fails here, named
    rows = [r for r in checked(_CSV).read_text().splitlines() if r and not r.startswith("#")]
    reader = csv.reader(rows)
    header = next(reader)
    g = np.array([float(h[1:]) for h in header[3:]])
    table = {}
    for r in reader:
        vals = [float(x) if x.strip() else math.nan for x in r[3:]]
        table[(r[0], float(r[1]), r[2])] = np.array(vals)
    return g, table


def _asymptote(case: str, coeff: str, g: float, nu: float) -> float:
    """Kalker's small-g asymptote (module docstring); NaN where none is used."""
    if case == "a<=b":
        return {
            "C11": math.pi ** 2 / (4 * (1 - nu)),
            "C22": math.pi ** 2 / 4,
            "C23": math.pi * math.sqrt(g) / (3 * (1 - nu)) * (1 + nu * (math.log(16 / g) - 5)),
            "C33": math.pi ** 2 / (16 * (1 - nu) * g),
        }[coeff]
    lam = math.log(16 / g ** 2)
    l4 = 3 - math.log(4)
    d1 = lam - 2 * nu
    d2 = (1 - nu) * lam + 2 * nu
    return {
        "C11": 2 * math.pi / (g * d1) * (1 + l4 / d1),
        "C22": 2 * math.pi / (g * d2) * (1 + (1 - nu) * l4 / d2),
        "C23": 2 * math.pi / (3 * g ** 1.5 * ((1 - nu) * lam - 2 + 4 * nu)),
        "C33": math.nan,
    }[coeff]


def _table_value(case: str, coeff: str, g: float, nu: float) -> float:
    """Table value: linear in g (linear extension below 0.1), quadratic in 1/C over nu."""
    gn, table = kalker_table()
    if coeff == "C33":
        vals = table[(case, 0.25, "C33")]
        i = min(max(np.searchsorted(gn, g) - 1, 0), len(gn) - 2)
        t = (g - gn[i]) / (gn[i + 1] - gn[i])
        return float(vals[i] + t * (vals[i + 1] - vals[i]))
    c = [float(np.interp(g, gn, table[(case, n, coeff)])) for n in _NUS]
    inv = (8 * (nu - 0.25) * (nu - 0.5) / c[0] - 16 * nu * (nu - 0.5) / c[1]
           + 8 * nu * (nu - 0.25) / c[2])
    return 1.0 / inv


def kalker_coefficient(coeff: str, a_over_b: float, nu: float) -> float:
    """One of Kalker's coefficients ``"C11" | "C22" | "C23" | "C33"`` (see :func:`kalker_coefficients`)."""
    coeff = v.choice("coeff", coeff, ("C11", "C22", "C23", "C33"))
    return _coefficient(coeff, v.positive("a_over_b", a_over_b), v.real("nu", nu, lo=0.0, hi=0.5))


@lru_cache(maxsize=4096)  # a/b does not change with the load, so the time stepping always hits the cache
def _coefficient(coeff: str, r: float, nu: float) -> float:
    case, g = ("a<=b", r) if r <= 1.0 else ("a>=b", 1.0 / r)
    if g >= _G0:
        return _table_value(case, coeff, g, nu)
    asym = _asymptote(case, coeff, g, nu)
    if math.isnan(asym):
        return _table_value(case, coeff, g, nu)
    ratio = _table_value(case, coeff, _G0, nu) / _asymptote(case, coeff, _G0, nu)
    return asym * (1.0 + (g / _G0) * (ratio - 1.0))


def kalker_coefficients(a_over_b: float, nu: float) -> tuple[float, float, float, float]:
    """Kalker's creepage coefficients (C11, C22, C23, C33) for semi-axis ratio a/b and Poisson's ratio nu.

    Parameters
    ----------
    a_over_b : float
        a/b > 0, a the semi-axis along rolling x, b lateral.
    nu : float
        Poisson's ratio in [0, 0.5].

    Returns
    -------
    tuple of float
        Dimensionless (C11, C22, C23, C33); interpolation and asymptotes in the module docstring.
    """
    return tuple(kalker_coefficient(c, a_over_b, nu) for c in ("C11", "C22", "C23", "C33"))


def linear_creep_forces(a: float, b: float, G: float, nu: float, gx: float, gy: float,
                        gw: float) -> tuple[float, float, float]:
    r"""Kalker's linear theory (vanishing creepage): forces and spin moment on the wheel.

    .. math::
        F_1 = -G c^2 C_{11}\gamma_1,\quad F_2 = -G c^2 (C_{22}\gamma_2 + c\,C_{23}\varphi),\quad
        M_z = -G c^3 (-C_{23}\gamma_2 + c\,C_{33}\varphi),\qquad c^2 = ab

    (Kalker 1990, §1.4; DESIGN.md). Creepages are the rigid slip of the wheel relative to the rail over
    the rolling speed, so the forces oppose them (:class:`kernels.params.Case`).

    Parameters
    ----------
    a, b : float
        Semi-axes along rolling x and lateral y, m.
    G : float
        Shear modulus, Pa.
    nu : float
        Poisson's ratio.
    gx, gy : float
        Longitudinal and lateral creepage, -.
    gw : float
        Spin creepage, 1/m.

    Returns
    -------
    (F1, F2, Mz) : N, N, N m
    """
    a = v.positive("a", a)
    b = v.positive("b", b)
    G = v.positive("G", G)
    gx = v.real("gx", gx)
    gy = v.real("gy", gy)
    gw = v.real("gw", gw)
    C11, C22, C23, C33 = kalker_coefficients(a / b, nu)
    c = math.sqrt(a * b)
    F1 = -G * c * c * C11 * gx
    F2 = -G * c * c * (C22 * gy + c * C23 * gw)
    Mz = -G * c ** 3 * (-C23 * gy + c * C33 * gw)
    return F1, F2, Mz
