r"""FASTSIM: Kalker's simplified theory of rolling contact on a Hertz ellipse, steady and transient.

Simplified theory (Kalker 1982, "A fast algorithm for the simplified theory of rolling contact",
Vehicle System Dynamics 11): the elastic displacement is proportional to the local traction,
:math:`u_i = L_i p_i`, and in steady rolling the slip of the wheel relative to the rail per unit rolling
distance is :math:`s = w - \partial u/\partial x` with the rigid slip
:math:`w = (\gamma_1 - \varphi y,\ \gamma_2 + \varphi x)`. Tractions p act **on the wheel**, creepages are
the rigid slip of the wheel relative to the rail over V (:class:`kernels.params.Case`), so in adhesion
:math:`p = -w\,(a(y) - x)/L` and at full slip :math:`F = -\mu N\,\mathrm{sign}(\gamma)`. The bound is
parabolic, :math:`|p| \le \mu p_n`, :math:`p_n = \frac{2N}{\pi ab}(1 - x^2/a^2 - y^2/b^2)`.

Flexibilities (Kalker 1982):

* ``"three"`` (default): :math:`L_1 = 8a/(3C_{11}G)`, :math:`L_2 = 8a/(3C_{22}G)`,
  :math:`L_3 = \pi a\sqrt{a/b}/(4C_{23}G)`; the spin part of the rigid slip uses :math:`L_3`. It reproduces
  the linear theory exactly for each of :math:`\gamma_1, \gamma_2, \varphi` (in F1, F2; the spin moment Mz
  is not matched, a known limit of the simplified theory), and it does not depend on the current
  creepage, so in the time-stepping loop the flexibility does not jump when the dynamics change gy.
* ``"weighted"``: one :math:`L = (|\gamma_1|L_1 + |\gamma_2|L_2 + c|\varphi|L_3)/
  \sqrt{\gamma_1^2 + \gamma_2^2 + c^2\varphi^2}` (:math:`(L_1 + L_2 + L_3)/3` at zero creepage).

Grid and march (loop for loop what a compiled port must do). Strips :math:`j = 0 .. n_y-1`, centres
:math:`y_j = -b + (j + \frac12)\Delta y`, :math:`\Delta y = 2b/n_y`, half-length
:math:`a_j = a\sqrt{1 - y_j^2/b^2}`. Elements :math:`i = 0 .. n_x-1` counted from the leading edge,
centres :math:`x_{ij}`, length :math:`\Delta x_j`:

* ``grid="strip"`` (Kalker's): :math:`\Delta x_j = 2a_j/n_x`, :math:`x_{ij} = a_j - (i+\frac12)\Delta x_j`;
* ``grid="uniform"`` (given element size dx, needed by the transient): :math:`\Delta x_j = dx`,
  :math:`x_i = x_{max} - (i + \frac12)dx`, :math:`n_x = \lceil 2x_{max}/dx \rceil`.

Per element the rolling distance travelled inside the contact during one step is
:math:`\ell_{ij} = \mathrm{clip}(a_j - x_{ij}, 0, \Delta x_j)` (a half element at the leading edge of the
strip grid), the rigid shift over it is evaluated at the segment midpoint
:math:`\bar x = x_{ij} + \ell_{ij}/2`, and with :math:`\hat w_1 = \gamma_1 - \varphi y_j L_1/L_3`,
:math:`\hat w_2 = \gamma_2 + \varphi \bar x L_2/L_3` (``"weighted"``: :math:`L_1 = L_2 = L_3 = L`):

1. trial displacement :math:`u^*_{ij} = u^{up}_{ij} - \ell_{ij}\hat w`, trial traction
   :math:`p^* = u^*/L` (componentwise);
2. projection: :math:`p = p^*\min(1, \mu p_{n,ij}/|p^*|)` (radial return onto the bound; slip where
   :math:`|p^*| > \mu p_n`), :math:`u = L p`;
3. slip displacement :math:`S = u - u^*` (zero in adhesion and outside the ellipse), local slip per unit
   rolling distance :math:`s = S/\ell`; :math:`p\cdot S = (k-1)k\sum_c L_c {p^*_c}^2 \le 0` (friction
   dissipates).

Steady (:func:`fastsim`): :math:`u^{up}_{ij} = u_{i-1,j}` of the same call, :math:`u^{up}_{0j} = 0`, so
the strips are marched in order i = 0, 1, ... (vectorised over j). Transient
(:func:`fastsim_transient`): :math:`u^{up}_{ij} = u^{prev}_{i-1,j}`, the previous step's field shifted by
one element (the contact moves dx per step), :math:`u^{up}_{0j} = 0`; no order dependence, so it is one
vectorised update.

Falling friction (``friction=`` a :class:`kernels.contact.friction_law.FrictionLaw`, issue 28): the bound
of an element is :math:`\mu(s)\,p_n` at its slip velocity :math:`s = V|S|/\ell`. An element slides when
its trial traction exceeds the static bound, :math:`|p^*| > \mu_s p_n`; then :math:`p = k p^*` with
:math:`S = (k - 1)(L_1 p^*_1, L_2 p^*_2)`, so :math:`k \in (0, 1)` solves the scalar equation

.. math:: k\,|p^*| = p_n\,\mu\big(V (1 - k)\,|(L_1 p^*_1, L_2 p^*_2)| / \ell\big),

bracketed by k = 0 (< 0) and k = 1 (> 0), solved per element by Chandrupatla's method
(``scipy.optimize.elementwise.find_root``). Its root is unique when
:math:`p_n |d\mu/ds| V |L p^*| / \ell < |p^*|`, i.e. roughly :math:`|d\mu/ds| < \ell/(V L p_n)`; a
steeper law has several and the solver returns one of them. Coulomb (``friction=None`` or a constant
law) takes the code path above unchanged. The pressure is normalised so that :math:`\sum p_n \Delta A = N` exactly; forces are
:math:`F = \sum p\,\Delta x_j\Delta y`, :math:`M_z = \sum (x p_2 - y p_1)\Delta x_j \Delta y`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from .friction_law import as_law
from .kalker import kalker_coefficient

FLEXIBILITIES = ("three", "weighted")
GRIDS = ("strip", "uniform")


@dataclass(frozen=True, eq=False)
class FastsimResult:
    """FASTSIM solution on an nx x ny grid (arrays indexed ``[i, j]``, i from the leading edge).

    Attributes
    ----------
    F1, F2 : float
        Tangential forces on the wheel, N.
    Mz : float
        Spin moment on the wheel about the contact centre, N m.
    px, py : ndarray (nx, ny)
        Tangential tractions on the wheel, Pa.
    pn : ndarray (nx, ny)
        Normal pressure (parabolic, normalised to N), Pa.
    ux, uy : ndarray (nx, ny)
        Elastic displacement ``L p`` (the transient state), m.
    sx, sy : ndarray (nx, ny)
        Local slip of the wheel relative to the rail per unit rolling distance, -; slip velocity = V s.
    slip : ndarray of bool (nx, ny)
        True where the element slides (traction on the bound).
    inside : ndarray of bool (nx, ny)
        True for elements inside the contact ellipse.
    x : ndarray (nx, ny)
        Element centres along rolling, m.
    y : ndarray (ny,)
        Strip centres, m.
    dx : ndarray (ny,)
        Element length per strip, m.
    dy : float
        Strip width, m.
    L : tuple of float
        Flexibilities (L1, L2, L3) used, m/Pa.
    flexibility, grid : str
    """

    F1: float
    F2: float
    Mz: float
    px: np.ndarray
    py: np.ndarray
    pn: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    slip: np.ndarray
    inside: np.ndarray
    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: float
    L: tuple
    flexibility: str
    grid: str

    @property
    def u(self) -> np.ndarray:
        """Displacement state ``(2, nx, ny)`` for :func:`fastsim_transient`, m."""
        return np.stack((self.ux, self.uy))

    @property
    def adhesion(self) -> np.ndarray:
        """Elements in adhesion (inside the ellipse and not sliding)."""
        return self.inside & ~self.slip

    @property
    def slip_fraction(self) -> float:
        """Sliding fraction of the contact area."""
        dA = self.dx[None, :] * self.dy * np.ones_like(self.x)
        return float(np.sum(dA[self.slip]) / np.sum(dA[self.inside]))


def flexibilities(a: float, b: float, G: float, nu: float,
                  coeffs: tuple | None = None) -> tuple[float, float, float]:
    r"""Kalker's three flexibilities :math:`L_1 = 8a/(3C_{11}G)`, :math:`L_2 = 8a/(3C_{22}G)`,
    :math:`L_3 = \pi a\sqrt{a/b}/(4C_{23}G)`, m/Pa (Kalker 1982).

    ``coeffs = (C11, C22, C23)`` skips the table look-up.
    """
    if coeffs is None:
        coeffs = tuple(kalker_coefficient(c, a / b, nu) for c in ("C11", "C22", "C23"))
    C11, C22, C23 = coeffs
    return (8 * a / (3 * C11 * G), 8 * a / (3 * C22 * G), math.pi * a * math.sqrt(a / b) / (4 * C23 * G))


def _check_common(a, b, N, G, nu, mu, gx, gy, gw, flexibility):
    return (v.positive("a", a), v.positive("b", b), v.positive("N", N), v.positive("G", G),
            v.real("nu", nu, lo=0.0, hi=0.5), v.real("mu", mu, lo=0.0), v.real("gx", gx),
            v.real("gy", gy), v.real("gw", gw), v.choice("flexibility", flexibility, FLEXIBILITIES))


def _law(friction, mu, speed):
    """(law or None for Coulomb, speed) of the ``friction=``/``speed=`` arguments, validated."""
    law = as_law(friction, mu)
    speed = None if speed is None else v.positive("speed", speed)
    if law is not None and speed is None:
        raise ValueError(f"speed = None is not allowed with friction kind {law.kind!r}: must be the rolling "
                         "speed V > 0 (m/s; slip velocity = V |S| / dx)")
    if law is not None and law.has_memory:
        raise ValueError(f"friction.memory_distance = {law.memory_distance!r} is not allowed in FASTSIM: must be 0 "
                         "(friction memory is built for CONTACT only, kernels.contact.contact)")
    return law, speed


def _grid(a, b, nx, ny, grid, dx, xmax, ymax):
    """Element centres x (nx, ny), strip centres y (ny,), lengths dxj (ny,), strip half-lengths aj."""
    dy = 2.0 * ymax / ny
    y = -ymax + (np.arange(ny) + 0.5) * dy
    aj = a * np.sqrt(np.clip(1.0 - (y / b) ** 2, 0.0, None))
    i = np.arange(nx)[:, None] + 0.5
    if grid == "strip":
        dxj = 2.0 * aj / nx
        x = aj[None, :] - i * dxj[None, :]
    else:
        dxj = np.full(ny, dx)
        x = np.broadcast_to(xmax - i * dx, (nx, ny)).copy()
    return x, y, dxj, dy, aj


def _setup(a, b, N, G, nu, mu, gx, gy, gw, flexibility, x, y, dxj, dy, aj, coeffs):
    """Everything but the recursion: bound, travel, scaled rigid slip, flexibilities."""
    L1, L2, L3 = flexibilities(a, b, G, nu, coeffs)
    if flexibility == "weighted":
        c = math.sqrt(a * b)
        norm = math.sqrt(gx * gx + gy * gy + (c * gw) ** 2)
        L = ((abs(gx) * L1 + abs(gy) * L2 + c * abs(gw) * L3) / norm if norm > 0
             else (L1 + L2 + L3) / 3.0)
        L1 = L2 = L3 = L
    shape = np.clip(1.0 - (x / a) ** 2 - (y[None, :] / b) ** 2, 0.0, None)
    inside = shape > 0.0
    dA = dxj[None, :] * dy
    total = float(np.sum(shape * dA))
    if total <= 0.0:
        raise ValueError(f"grid with {x.shape} elements has no element inside the contact ellipse "
                         f"(a = {a!r}, b = {b!r}); refine the grid")
    pn = shape * (N / total)
    ell = np.where(inside, np.clip(aj[None, :] - x, 0.0, dxj[None, :]), 0.0)
    xm = x + 0.5 * ell
    w1 = np.broadcast_to(gx - gw * y[None, :] * (L1 / L3), x.shape)
    w2 = gy + gw * xm * (L2 / L3)
    return (L1, L2, L3), pn, inside, ell, ell * w1, ell * w2, dA


def _project(ut1, ut2, L1, L2, bound):
    """Radial return of the trial traction u*/L onto |p| <= bound; returns p1, p2, slip mask."""
    pt1, pt2 = ut1 / L1, ut2 / L2
    mag = np.hypot(pt1, pt2)
    slip = mag > bound
    k = np.where(slip, bound / np.where(slip, mag, 1.0), 1.0)
    return k * pt1, k * pt2, slip


def _slide(t1, t2, L1, L2, pn, ell, law, speed):
    r"""Traction factor k (k p* is the traction) under the falling law (module docstring), elementwise.

    ``t1, t2`` trial tractions (Pa), ``pn`` pressure (Pa), ``ell`` rolled distance in the step (m); k = 1
    where :math:`|p^*| \le \mu_s p_n` (adhesion), else the root of
    :math:`k|p^*| - p_n\mu(V(1-k)|Lp^*|/\ell)`.
    """
    from scipy.optimize import elementwise  # noqa: PLC0415  (scipy >= 1.15)

    mag = np.hypot(t1, t2)
    k = np.ones_like(mag)
    slide = mag > law.mu_static * pn
    k[slide & (pn <= 0.0)] = 0.0  # outside the ellipse: no traction (the Coulomb path's bound 0)
    slide &= pn > 0.0
    if not slide.any():
        return k
    m, p, c = mag[slide], pn[slide], speed * np.hypot(L1 * t1[slide], L2 * t2[slide]) / ell[slide]
    res = elementwise.find_root(lambda x, m, p, c: x * m - p * law.mu(c * (1.0 - x)), (0.0, 1.0), args=(m, p, c),
                                tolerances=dict(xatol=0.0, xrtol=4 * np.finfo(float).eps))
    k[slide] = res.x
    return k


def _result(L, flexibility, grid, p1, p2, u1, u2, ut1, ut2, slip, inside, pn, ell, x, y, dxj, dy, dA):
    slip = slip & inside
    S1 = np.where(slip, u1 - ut1, 0.0)  # exactly 0 in adhesion (not round-off) and outside the ellipse
    S2 = np.where(slip, u2 - ut2, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        s1 = np.where(ell > 0, S1 / np.where(ell > 0, ell, 1.0), 0.0)
        s2 = np.where(ell > 0, S2 / np.where(ell > 0, ell, 1.0), 0.0)
    F1 = float(np.sum(p1 * dA))
    F2 = float(np.sum(p2 * dA))
    Mz = float(np.sum((x * p2 - y[None, :] * p1) * dA))
    return FastsimResult(F1, F2, Mz, p1, p2, pn, u1, u2, s1, s2, slip, inside, x, y, dxj, dy,
                         tuple(float(l) for l in L), flexibility, grid)


def fastsim(a: float, b: float, N: float, G: float, nu: float, mu: float, gx: float = 0.0,
            gy: float = 0.0, gw: float = 0.0, nx: int = 20, ny: int = 20, flexibility: str = "three", *,
            dx: float | None = None, coeffs: tuple | None = None, friction=None,
            speed: float | None = None) -> FastsimResult:
    r"""Steady-state FASTSIM for one Hertz contact (algorithm and conventions: module docstring).

    Parameters
    ----------
    a, b : float
        Semi-axes along rolling x and lateral y, m.
    N : float
        Normal load, N (> 0).
    G : float
        Shear modulus, Pa.
    nu : float
        Poisson's ratio, in [0, 0.5].
    mu : float
        Coulomb friction coefficient, >= 0.
    gx, gy : float
        Longitudinal and lateral creepage (wheel relative to rail), -.
    gw : float
        Spin creepage, 1/m.
    nx, ny : int
        Elements per strip and number of strips, >= 2 (``nx`` ignored when ``dx`` is given).
    flexibility : {"three", "weighted"}
        Three flexibilities (default: exact linear theory per creepage, creepage-independent) or one
        weighted flexibility.
    dx : float, optional
        Element size along rolling, m: uses the uniform grid of :func:`fastsim_transient`,
        ``nx = ceil(2a/dx)``, instead of Kalker's strip grid.
    coeffs : (C11, C22, C23), optional
        Precomputed Kalker coefficients (skips the table look-up; per-call overhead).
    friction : kernels.contact.friction_law.FrictionLaw, optional
        Local friction law (``mu_static`` = ``mu``, no memory: ``memory_distance`` > 0 is refused);
        default Coulomb ``mu`` (module docstring).
    speed : float, optional
        Rolling speed V, m/s; required with a falling law.

    Returns
    -------
    FastsimResult
    """
    a, b, N, G, nu, mu, gx, gy, gw, flexibility = _check_common(a, b, N, G, nu, mu, gx, gy, gw, flexibility)
    law, speed = _law(friction, mu, speed)
    ny = v.integer("ny", ny, lo=2)
    if dx is None:
        nx = v.integer("nx", nx, lo=2)
        grid = "strip"
    else:
        dx = v.positive("dx", dx)
        nx = max(2, math.ceil(2.0 * a / dx - 1e-9))
        grid = "uniform"
    x, y, dxj, dy, aj = _grid(a, b, nx, ny, grid, dx, a, b)
    L, pn, inside, ell, dw1, dw2, dA = _setup(a, b, N, G, nu, mu, gx, gy, gw, flexibility, x, y, dxj, dy, aj,
                                              coeffs)
    L1, L2 = L[0], L[1]
    bound = mu * pn
    dp1, dp2 = dw1 / L1, dw2 / L2  # u = L p with one L per component: march in traction units
    p1, p2 = np.empty_like(x), np.empty_like(x)
    q1, q2 = np.zeros(ny), np.zeros(ny)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(nx):  # sequential march from the leading edge; vectorised over the strips
            t1 = q1 - dp1[i]
            t2 = q2 - dp2[i]
            if law is None:
                k = np.fmin(1.0, bound[i] / np.hypot(t1, t2))  # fmin drops the NaN of 0/0: k = 1
            else:
                k = _slide(t1, t2, L1, L2, pn[i], ell[i], law, speed)
            q1 = p1[i] = k * t1
            q2 = p2[i] = k * t2
    # trial tractions and slip mask again, vectorised (the same numbers as inside the loop)
    pt1, pt2 = -dp1, -dp2
    pt1[1:] += p1[:-1]
    pt2[1:] += p2[:-1]
    slip = np.hypot(pt1, pt2) > (bound if law is None else law.mu_static * pn)
    u1, u2, ut1, ut2 = L1 * p1, L2 * p2, L1 * pt1, L2 * pt2
    return _result(L, flexibility, grid, p1, p2, u1, u2, ut1, ut2, slip, inside, pn, ell, x, y, dxj, dy, dA)


def transient_grid_shape(dx: float, xmax: float, ny: int) -> tuple[int, int, int]:
    """Shape ``(2, nx, ny)`` of the transient state for element size dx and grid half-length xmax."""
    return 2, max(2, math.ceil(2.0 * xmax / dx - 1e-9)), ny


def fastsim_transient(a: float, b: float, N: float, G: float, nu: float, mu: float, gx: float, gy: float,
                      gw: float, dx: float, u_prev=None, *, ny: int = 20, flexibility: str = "three",
                      xmax: float | None = None, ymax: float | None = None,
                      coeffs: tuple | None = None, friction=None, speed: float | None = None) -> FastsimResult:
    r"""One rolling step dx of transient FASTSIM; the previous step's displacement field is the memory.

    Element (i, j) starts from the previous step's displacement of element (i - 1, j), where its material
    was one step earlier (the contact moves dx per step), and adds the rigid shift :math:`\ell\hat w` of
    this step (module docstring); :math:`u^{up}_{0j} = 0` (fresh material). With constant creepage the
    result equals the steady :func:`fastsim` on the same uniform grid after nx steps.

    Parameters
    ----------
    a, b, N, G, nu, mu, gx, gy, gw :
        As :func:`fastsim`; in the squeal model gy includes the dynamics (paper eq. 3.2).
    dx : float
        Rolling step = element length, m.
    u_prev : ndarray (2, nx, ny), optional
        Previous step's ``result.u``; None (default) for an unstrained contact.
    ny : int
        Number of strips, >= 2.
    xmax, ymax : float, optional
        Grid half-extents, m (default a, b). Keep them fixed over a simulation with a varying load
        (choose them >= the largest a, b); nx = ceil(2 xmax / dx).
    coeffs : (C11, C22, C23), optional
        Precomputed Kalker coefficients.
    friction, speed :
        Local friction law and rolling speed, as :func:`fastsim`.

    Returns
    -------
    FastsimResult
        ``.u`` is the state for the next step.
    """
    a, b, N, G, nu, mu, gx, gy, gw, flexibility = _check_common(a, b, N, G, nu, mu, gx, gy, gw, flexibility)
    law, speed = _law(friction, mu, speed)
    dx = v.positive("dx", dx)
    ny = v.integer("ny", ny, lo=2)
    xmax = a if xmax is None else v.positive("xmax", xmax)
    ymax = b if ymax is None else v.positive("ymax", ymax)
    if ymax < b * (1 - 1e-12):
        raise ValueError(f"ymax = {ymax!r} is not allowed: must be >= b = {b!r} (grid must cover the contact)")
    if xmax < a * (1 - 1e-12):
        raise ValueError(f"xmax = {xmax!r} is not allowed: must be >= a = {a!r} (grid must cover the contact)")
    shape = transient_grid_shape(dx, xmax, ny)
    nx = shape[1]
    if u_prev is None:
        u_prev = np.zeros(shape)
    else:
        u_prev = v.array("u_prev", u_prev, shape=shape)
    x, y, dxj, dy, aj = _grid(a, b, nx, ny, "uniform", dx, xmax, ymax)
    L, pn, inside, ell, dw1, dw2, dA = _setup(a, b, N, G, nu, mu, gx, gy, gw, flexibility, x, y, dxj, dy, aj,
                                              coeffs)
    L1, L2 = L[0], L[1]
    up = np.zeros_like(u_prev)
    up[:, 1:] = u_prev[:, :-1]  # shift by one element: the material has moved dx towards the trailing edge
    ut1 = up[0] - dw1
    ut2 = up[1] - dw2
    if law is None:
        p1, p2, slip = _project(ut1, ut2, L1, L2, mu * pn)
    else:
        pt1, pt2 = ut1 / L1, ut2 / L2
        with np.errstate(divide="ignore", invalid="ignore"):
            k = _slide(pt1, pt2, L1, L2, pn, ell, law, speed)
        p1, p2, slip = k * pt1, k * pt2, np.hypot(pt1, pt2) > law.mu_static * pn
    return _result(L, flexibility, "uniform", p1, p2, L1 * p1, L2 * p2, ut1, ut2, slip, inside, pn, ell, x, y,
                   dxj, dy, dA)
