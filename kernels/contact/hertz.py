r"""Hertz normal contact of two quasi-identical elastic bodies with an elliptic contact area.

The undeformed gap is :math:`h(x, y) = A x^2 + B y^2` (half-curvatures :math:`A` along the rolling
direction x, :math:`B` laterally). With :math:`g` = (smaller semi-axis)/(larger semi-axis),
:math:`k^2 = 1 - g^2` and the complete elliptic integrals :math:`K(k), E(k)`, Hertz's solution
(Johnson 1985, *Contact Mechanics*, §4.2, eqs. 3.60-3.61 rewritten with Carlson's integrals) is

.. math::
    \frac{\min(A, B)}{\max(A, B)} = \frac{g^2 D}{K - D}, \qquad D = \frac{K - E}{k^2}
    = \tfrac13 R_D(0, g^2, 1),

    c = \sqrt{ab} = \left(\frac{3 N \rho E}{4 \pi E^* \sqrt{g}}\right)^{1/3}, \quad
    \rho = \frac{2}{A + B}, \quad
    \delta = \frac{2 (c\sqrt g)^2 K}{\rho E}, \quad p_0 = \frac{3N}{2\pi a b},

with :math:`E^* = G/(1-\nu)` for identical materials. The larger semi-axis :math:`c/\sqrt g` lies along
the smaller curvature. Since the shape does not depend on the load, :math:`N = C_H \delta^{3/2}` with a
constant :math:`C_H`; sphere limit (:math:`A = B = 1/(2R)`):
:math:`N = \tfrac43 E^* \sqrt R\, \delta^{3/2}`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import elliprd, elliprf

from .. import _validate as v


def _elliptic_kd(g: float) -> tuple[float, float]:
    """K(k) and D(k) = (K - E)/k^2 for k^2 = 1 - g^2, via Carlson's symmetric integrals.

    Carlson's forms avoid the cancellation in K - E as g -> 1 (circle).
    """
    m1 = g * g  # complementary parameter 1 - k^2
    K = float(elliprf(0.0, m1, 1.0))
    D = float(elliprd(0.0, m1, 1.0)) / 3.0
    return K, D


def axis_ratio(curvature_ratio: float) -> float:
    r"""Semi-axis ratio g (smaller/larger) of the Hertz ellipse for a curvature ratio r = min/max.

    Solves :math:`r = g^2 D(g) / (K(g) - D(g))` for :math:`g \in (0, 1]` with ``scipy.optimize.brentq``.

    Parameters
    ----------
    curvature_ratio : float
        min(A, B)/max(A, B), in (0, 1].

    Returns
    -------
    float
        g in (0, 1]; exactly 1 for r = 1.
    """
    r = v.real("curvature_ratio", curvature_ratio, lo=0.0, hi=1.0, lo_open=True)
    if r == 1.0:
        return 1.0

    def f(g):
        K, D = _elliptic_kd(g)
        return g * g * D / (K - D) - r

    # r(g) rises monotonically from 0 (g -> 0) to 1 (g = 1); r ~ g^2 ln(4/g) bounds the root from below
    lo = 1e-12
    return float(brentq(f, lo, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))


@dataclass(frozen=True)
class HertzContact:
    r"""Hertz solution for one elliptic contact (SI units).

    Parameters
    ----------
    A, B : float
        Half-curvatures of the gap along rolling x and lateral y, 1/m.
    N : float
        Normal load, N.
    G : float
        Shear modulus, Pa.
    nu : float
        Poisson's ratio, -.

    Attributes (properties)
    -----------------------
    a, b : semi-axes along x (rolling) and y (lateral), m.
    c : :math:`\sqrt{ab}`, m.
    g_ratio : smaller/larger semi-axis, -.
    delta : approach, m.
    p0 : peak pressure :math:`3N/(2\pi ab)`, Pa.
    C_H : Hertz constant in :math:`N = C_H\delta^{3/2}`, N/m^1.5.
    k3 : linearised normal stiffness :math:`dN/d\delta = 3N/(2\delta)`, N/m.
    E_star : contact modulus :math:`G/(1-\nu)`, Pa.
    """

    A: float
    B: float
    N: float
    G: float
    nu: float

    def __post_init__(self):
        v.positive("A", self.A)
        v.positive("B", self.B)
        v.positive("N", self.N)
        v.positive("G", self.G)
        v.real("nu", self.nu, lo=0.0, hi=0.5, hi_open=True)
        g = axis_ratio(min(self.A, self.B) / max(self.A, self.B))
        K, D = _elliptic_kd(g)
        E = K - (1.0 - g * g) * D
        rho = 2.0 / (self.A + self.B)
        c = (3.0 * self.N * rho * E / (4.0 * math.pi * self.E_star * math.sqrt(g))) ** (1.0 / 3.0)
        small, large = c * math.sqrt(g), c / math.sqrt(g)
        a, b = (large, small) if self.A <= self.B else (small, large)
        object.__setattr__(self, "_g", g)
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_b", b)
        object.__setattr__(self, "_delta", 2.0 * small * small * K / (rho * E))

    @property
    def E_star(self) -> float:
        """Contact modulus E* = G/(1 - nu) of two identical bodies, Pa."""
        return self.G / (1.0 - self.nu)

    @property
    def a(self) -> float:
        """Semi-axis along the rolling direction x, m."""
        return self._a

    @property
    def b(self) -> float:
        """Lateral semi-axis y, m."""
        return self._b

    @property
    def c(self) -> float:
        """Geometric mean semi-axis sqrt(a b), m."""
        return math.sqrt(self._a * self._b)

    @property
    def g_ratio(self) -> float:
        """Smaller over larger semi-axis, in (0, 1]."""
        return self._g

    @property
    def a_over_b(self) -> float:
        """a/b, the argument of :func:`kernels.contact.kalker.kalker_coefficients`."""
        return self._a / self._b

    @property
    def delta(self) -> float:
        """Approach of distant points of the two bodies, m."""
        return self._delta

    @property
    def p0(self) -> float:
        r"""Peak pressure :math:`p_0 = 3N/(2\pi ab)`, Pa."""
        return 3.0 * self.N / (2.0 * math.pi * self._a * self._b)

    @property
    def C_H(self) -> float:
        r"""Hertz constant :math:`C_H = N/\delta^{3/2}`, N/m^1.5 (independent of N)."""
        return self.N / self._delta ** 1.5

    @property
    def k3(self) -> float:
        r"""Linearised normal contact stiffness :math:`dN/d\delta = 3N/(2\delta)`, N/m."""
        return 1.5 * self.N / self._delta

    def load(self, delta):
        r"""Normal load :math:`N = C_H \langle\delta\rangle^{3/2}` for approach ``delta`` (m), vectorised.

        Returns 0 where ``delta <= 0`` (contact open). Returns a float for scalar input.
        """
        d = np.asarray(delta, dtype=float)
        out = self.C_H * np.maximum(d, 0.0) ** 1.5
        return float(out) if out.ndim == 0 else out

    def approach(self, N):
        r"""Approach :math:`\delta = (N/C_H)^{2/3}` for load ``N`` >= 0 (N), vectorised; m."""
        n = v.array("N", N, lo=0.0)
        out = (n / self.C_H) ** (2.0 / 3.0)
        return float(out) if out.ndim == 0 else out


def hertz(A: float, B: float, N: float, G: float, nu: float) -> HertzContact:
    """Hertz contact for half-curvatures A (rolling x), B (lateral y), load N, shear modulus G, Poisson nu.

    See :class:`HertzContact` and the module docstring for the equations (Johnson 1985, §4.2). Cached by
    value: the contact is immutable and a function of these five numbers only, so the cases of a batch that
    share a contact share one solve (issue 32: a solve per case was 0.075 s of 1000 SPOINT cases' packing).
    """
    try:
        return _hertz_cached(A, B, N, G, nu)
    except TypeError:  # unhashable input (an array): solved uncached, HertzContact validates it
        return HertzContact(A, B, N, G, nu)


@functools.lru_cache(maxsize=4096)
def _hertz_cached(A, B, N, G, nu) -> HertzContact:
    return HertzContact(A, B, N, G, nu)
