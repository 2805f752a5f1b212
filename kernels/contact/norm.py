r"""Contact grid and Kalker's NORM: non-Hertzian frictionless normal contact on the half-space.

With the undeformed gap :math:`h_i` (e.g. :math:`A x_i^2 + B y_i^2`), the approach :math:`\delta` and the
normal influence matrix :math:`C` (:mod:`kernels.contact.halfspace`), the deformed gap of element i is
:math:`e_i = h_i - \delta + \sum_j C_{ij} p_j`, and NORM solves the linear complementarity problem
(Kalker 1990, §5.2)

.. math::
    p_i \ge 0, \qquad e_i \ge 0, \qquad p_i e_i = 0,

with either :math:`\delta` prescribed or the total load :math:`N = \Delta x\Delta y\sum_i p_i`
prescribed (then :math:`\delta` is an unknown). Solved by Kalker's active-set iteration: solve the
equalities :math:`e_I = 0` on the trial contact set I, drop elements with :math:`p < 0`, add elements
with :math:`e < 0`, repeat.

The equality solve (``method="pcg"``, the default) uses that on a fixed set I the solution is affine in
the approach,

.. math::
    p_I = \delta\,u - v, \qquad C_{II}u = 1, \quad C_{II}v = h_I, \qquad
    e = (h - C v) + \delta\,(C u - 1),

so u, v and the two gap fields are computed once per contact set (preconditioned conjugate gradients,
``scipy.sparse.linalg.cg``, FFT products, Strang-circulant FFT preconditioner as in Vollebregt, J.
Comput. Phys. 257, 2014) and kept for the next calls: a time step whose contact set does not change
costs a few vector operations, and a prescribed load gives
:math:`\delta = (N/\Delta x\Delta y + \sum v)/\sum u`. ``method="direct"`` is the previous solver,
kept as the cross-check: a dense Cholesky factorisation of :math:`C_{II}` on every solve for small grids,
CG with FFT products for large ones.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from .. import _validate as v
from ..errors import NormalSolveError
from .halfspace import HalfSpace

#: grids with more elements than this use FFT products and CG instead of dense matrices
DENSE_MAX = 3000


@dataclass(frozen=True)
class Grid:
    """Uniform rectangular grid of contact elements; arrays are indexed ``[ix, iy]``.

    Parameters
    ----------
    x0, y0 : float
        Centre of the first element, m.
    dx, dy : float
        Element sides, m (``dx`` along the rolling direction x).
    nx, ny : int
        Number of elements along x and y.
    """

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int

    def __post_init__(self):
        v.real("Grid.x0", self.x0)
        v.real("Grid.y0", self.y0)
        v.positive("Grid.dx", self.dx)
        v.positive("Grid.dy", self.dy)
        v.integer("Grid.nx", self.nx, lo=1, hi=4096)
        v.integer("Grid.ny", self.ny, lo=1, hi=4096)

    @classmethod
    def from_window(cls, window, dx: float, dy: float) -> "Grid":
        """Grid with elements of ``dx x dy`` covering ``window = (xmin, xmax, ymin, ymax)`` (m), centred."""
        if len(window) != 4:
            raise ValueError(f"window = {window!r} is not allowed: must be (xmin, xmax, ymin, ymax)")
        xmin, xmax, ymin, ymax = (v.real(f"window[{k}]", w) for k, w in enumerate(window))
        dx, dy = v.positive("dx", dx), v.positive("dy", dy)
        if xmax <= xmin or ymax <= ymin:
            raise ValueError(f"window = {window!r} is not allowed: must have xmax > xmin and ymax > ymin")
        nx = max(1, int(round((xmax - xmin) / dx)))
        ny = max(1, int(round((ymax - ymin) / dy)))
        xc, yc = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        return cls(xc - 0.5 * (nx - 1) * dx, yc - 0.5 * (ny - 1) * dy, dx, dy, nx, ny)

    @cached_property
    def x(self) -> np.ndarray:
        """Element-centre x coordinates (nx,), m (built once per grid, read-only: every result shares it)."""
        x = self.x0 + self.dx * np.arange(self.nx)
        x.flags.writeable = False
        return x

    @cached_property
    def y(self) -> np.ndarray:
        """Element-centre y coordinates (ny,), m (built once per grid, read-only)."""
        y = self.y0 + self.dy * np.arange(self.ny)
        y.flags.writeable = False
        return y

    @cached_property
    def XY(self) -> tuple[np.ndarray, np.ndarray]:
        """Element-centre coordinate fields (nx, ny), m (built once per grid, read-only)."""
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        X.flags.writeable = Y.flags.writeable = False
        return X, Y

    @property
    def area(self) -> float:
        """Element area dx dy, m^2."""
        return self.dx * self.dy

    def hertz_gap(self, A: float, B: float) -> np.ndarray:
        """Undeformed quadratic gap :math:`h = A x^2 + B y^2` at the element centres (nx, ny), m."""
        X, Y = self.XY
        return A * X * X + B * Y * Y


@dataclass(frozen=True)
class NormalSolution:
    """Solution of NORM.

    Attributes
    ----------
    p : ndarray (nx, ny)
        Pressure, Pa (>= 0).
    approach : float
        Approach delta, m.
    load : float
        Total normal force, N.
    contact : ndarray of bool (nx, ny)
        Elements in contact (p > 0).
    iterations : int
        Active-set iterations.
    """

    p: np.ndarray
    approach: float
    load: float
    contact: np.ndarray
    iterations: int


#: NORM methods: warm (affine per contact set, PCG) and the previous direct solve
NORM_METHODS = ("pcg", "direct")
#: contact sets whose affine solution (u, v, gap fields) is kept
_SETS_KEPT = 8
#: relative residual of the conjugate-gradient solves
CG_RTOL = 1e-12


class NormalSolver:
    """Kalker's NORM on a fixed grid; keeps the kernel FFTs and the solutions per contact set.

    Parameters
    ----------
    halfspace : HalfSpace
        Influence kernels on the grid.
    gap : ndarray (nx, ny)
        Undeformed gap h, m.
    dense : bool or None
        ``method="direct"`` only: dense matrices (True) or FFT/CG (False); None: dense up to
        ``DENSE_MAX`` elements.
    method : str
        ``"pcg"`` (affine solution per contact set by preconditioned CG, kept; the default) or
        ``"direct"`` (the previous solver: a fresh solve on every call).
    """

    def __init__(self, halfspace: HalfSpace, gap: np.ndarray, dense: bool | None = None, method: str = "pcg"):
        self.hs = halfspace
        n = halfspace.nx * halfspace.ny
        self.h = v.array("gap", gap, shape=(halfspace.nx, halfspace.ny)).ravel()
        self.dense = (n <= DENSE_MAX) if dense is None else bool(dense)
        self.method = v.choice("method", method, NORM_METHODS)
        self.area = halfspace.dx * halfspace.dy
        self._sets = OrderedDict()

    def _pcg(self, I, rhs):
        """Solve C_II x = rhs by CG with FFT products and the restricted circulant preconditioner."""
        shape, n = (self.hs.nx, self.hs.ny), self.h.size
        full = np.zeros(n)

        def restricted(f):
            def mv(x):
                full[I] = x
                out = f(full.reshape(shape)).ravel()[I]
                full[I] = 0.0
                return out
            return spla.LinearOperator((I.size, I.size), matvec=mv, dtype=float)

        x, info = spla.cg(restricted(self.hs.normal.apply), rhs, rtol=CG_RTOL, atol=0.0, maxiter=20 * I.size + 100,
                          M=restricted(self.hs.normal.precondition))
        if info != 0:
            raise NormalSolveError(f"NORM: conjugate gradients did not converge on {I.size} contact elements")
        return x

    def _affine(self, I):
        """(u, v, e_u, e_v) of contact set I: p_I = delta u - v, gap = e_v + delta e_u (module docstring)."""
        key = I.tobytes()
        hit = self._sets.get(key)
        if hit is not None:
            self._sets.move_to_end(key)
            return hit
        u = self._pcg(I, np.ones(I.size))
        w = self._pcg(I, self.h[I])
        U = np.zeros(self.h.size)
        Wf = np.zeros(self.h.size)
        U[I], Wf[I] = u, w
        e_u = self.displacement(U) - 1.0
        e_v = self.h - self.displacement(Wf)
        self._sets[key] = hit = (u, w, e_u, e_v)
        if len(self._sets) > _SETS_KEPT:
            self._sets.popitem(last=False)
        return hit

    @cached_property
    def C(self) -> np.ndarray:
        return self.hs.normal.dense()

    def displacement(self, p: np.ndarray) -> np.ndarray:
        """Normal displacement (flat, n) of pressures p (flat), m."""
        if self.dense and self.method == "direct":
            return self.C @ p
        shape = (self.hs.nx, self.hs.ny)
        return self.hs.normal.apply(p.reshape(shape)).ravel()

    def _solve_set(self, I, rhs, delta_free, load, p0):
        """Equalities on set I: C_II p_I (- delta) = rhs, (+ area sum p = load)."""
        if self.dense:
            CII = self.C[np.ix_(I, I)]
            if not delta_free:
                return sla.cho_solve(sla.cho_factor(CII, check_finite=False), rhs, check_finite=False), None
            # bordered system through the Cholesky factor: p = C^-1 (rhs + delta 1)
            f = sla.cho_factor(CII, check_finite=False)
            p_r = sla.cho_solve(f, rhs, check_finite=False)
            p_1 = sla.cho_solve(f, np.ones_like(rhs), check_finite=False)
            delta = (load / self.area - p_r.sum()) / p_1.sum()
            return p_r + delta * p_1, delta
        n = self.h.size

        def mv(x):
            full = np.zeros(n)
            full[I] = x
            return self.displacement(full)[I]

        op = spla.LinearOperator((I.size, I.size), matvec=mv, dtype=float)
        x0 = p0[I] if p0 is not None else None
        p_r, _ = spla.cg(op, rhs, x0=x0, rtol=1e-10, maxiter=2000)
        if not delta_free:
            return p_r, None
        p_1, _ = spla.cg(op, np.ones_like(rhs), rtol=1e-10, maxiter=2000)
        delta = (load / self.area - p_r.sum()) / p_1.sum()
        return p_r + delta * p_1, delta

    def solve(self, approach: float | None = None, load: float | None = None,
              p_start: np.ndarray | None = None, max_iter: int = 100) -> NormalSolution:
        """Solve NORM with a prescribed ``approach`` (m) or a prescribed total ``load`` (N).

        ``p_start`` (nx, ny): a previous solution whose contact set starts the iteration.
        """
        if (approach is None) == (load is None):
            raise ValueError("NORM: give exactly one of approach= (m) and load= (N)")
        delta_free = approach is None
        if delta_free:
            load = v.real("load", load, lo=0.0)
            if load == 0.0:
                z = np.zeros((self.hs.nx, self.hs.ny))
                return NormalSolution(z, float(-self.h.min()) if self.h.size else 0.0, 0.0, z > 0, 0)
            delta = None
        else:
            delta = v.real("approach", approach)
        p0 = None if p_start is None else np.asarray(p_start, float).ravel()
        if p0 is not None and (p0 > 0).any():
            inset = p0 > 0
        elif delta_free:
            # Hertz-like start: elements below the level that would enclose the right area roughly
            inset = self.h <= np.quantile(self.h, 0.25)
        else:
            inset = self.h < delta
        p = np.zeros_like(self.h)
        for it in range(1, max_iter + 1):
            I = np.flatnonzero(inset)
            if I.size == 0:
                p[:] = 0.0
                break
            if self.method == "pcg":
                u, w, e_u, e_v = self._affine(I)
                if delta_free:
                    delta = (load / self.area + w.sum()) / u.sum()
                pI = delta * u - w
            else:
                rhs = (-self.h[I]) if delta_free else (delta - self.h[I])
                pI, d = self._solve_set(I, rhs, delta_free, load, p0)
                if delta_free:
                    delta = d
            p[:] = 0.0
            p[I] = pI
            neg = pI < 0
            if neg.any():
                inset[I[neg]] = False
                continue
            e = (e_v + delta * e_u) if self.method == "pcg" else self.h - delta + self.displacement(p)
            # relative tolerance on the gap: round-off of C p near the contact edge
            pen = (~inset) & (e < -1e-10 * max(abs(delta), 1e-300))
            if not pen.any():
                break
            inset |= pen
        else:
            raise NormalSolveError(f"NORM did not converge in {max_iter} active-set iterations")
        p = np.maximum(p, 0.0).reshape(self.hs.nx, self.hs.ny)
        return NormalSolution(p, float(delta), float(p.sum() * self.area), p > 0, it)
