r"""CONTACT: Kalker's non-Hertzian, transient rolling contact on the elastic half-space (NORM + TANG).

Conventions (those of :class:`kernels.params.Case`): x (index 1) is the rolling direction, the
contact moves towards +x over the bodies, so material enters at the leading edge (largest x) and
leaves at the trailing edge; tractions ``px, py`` and forces ``F1, F2`` act **on the wheel** (body 1);
``F3 >= 0`` is the compressive normal force; creepages ``gx, gy`` (-) and spin ``gw`` (1/m) are the
rigid slip velocity of the wheel relative to the rail over V, so at full slip
:math:`F = -\mu N\,\mathrm{sign}(\gamma)`; :math:`M_z = \sum (x\,p_y - y\,p_x)\,\Delta x\Delta y` about the
grid origin (the Hertz centre).

One time step of length :math:`\Delta x` (the element length, :math:`\Delta t = \Delta x/V`) gives each
element i the slip of the wheel relative to the rail (Kalker 1990, §5.3; paper eq. 3.1)

.. math::
    S_i = W_i + u_i(t) - u_i'(t - \Delta t), \qquad
    W_{i1} = (\gamma_1 - y_i\phi)\Delta x + \Delta_1, \quad
    W_{i2} = \big(\gamma_2 + (x_i + \Delta x/6)\,\phi\big)\Delta x + \Delta_2,

where :math:`u = C\tau` is the combined tangential displacement and :math:`u'` the previous step's
displacement at the material point that was one element ahead, i.e. :math:`C\,\Sigma\tau'` with
:math:`\Sigma` the shift of the traction field by one element towards the trailing edge
(:math:`\Delta_{1,2}` = extra rigid shifts, the squeal model's dynamics
:math:`\Delta\chi_2^R - \Delta\chi_2^W`). Steady rolling is :math:`\tau' = \tau`; the shift problem
(Cattaneo-Mindlin) is one step from rest without rolling, :math:`u' = 0`.

The spin lever arm of the lateral rigid slip is taken :math:`\Delta x/6` ahead of the element centre,
towards the leading edge, as in Vollebregt's CONTACT (user guide, rigid shift in rolling: the term
:math:`\cos\chi\,\delta q/6` that "compensates for the rolling distance traversed in a time step";
``facphi = 1/6`` in its sources). With the lever arm at the centre (the code before issue 16) the spin
cases were up to 5.7 % off CONTACT in the lateral force; with it, steady and transient rolling agree
with CONTACT to CONTACT's output accuracy, about 1e-6 of :math:`\mu N`
(``tests/test_contact_vollebregt.py``). Without spin nothing changes. It is CONTACT's convention, an
O(dx) choice, not a more accurate discretisation: both placements converge to the same limit, at first
order (default contact, eta = -0.002, steady Fy/(mu N) at dx = 0.5 / 0.25 mm: phi = +0.5 1/m centre
0.2815 / 0.2719, offset 0.2704 / 0.2663, both extrapolating to 0.2623; phi = -0.5 1/m centre 0.8576 /
0.8569, offset 0.8636 / 0.8599, both to 0.8562), so the offset is kept to make the project's referee
agree with Vollebregt's.

Solvers (``solver=``): ``"krylov"`` (default) solves NORM by the per-contact-set affine solution of
:class:`kernels.contact.norm.NormalSolver` (``method="pcg"``) and the transient TANG matrix-free by
:func:`kernels.contact.tang_krylov.solve_tang_krylov` (Newton with preconditioned CG, FFT products);
``"newton"`` is the previous solver (dense Cholesky NORM on every solve, dense float32 Newton TANG,
:func:`kernels.contact.tang.solve_tang`), kept as the cross-check. Steady rolling (a non-symmetric
problem, solved once per case) uses ``solve_tang`` in both. BLAS runs on one thread inside the solver.

Tolerance policy (issue 26), in force terms. TANG stops when the largest slip residual (stick:
:math:`|S_i|`; slip: the slip component across the traction) is below ``tang_tol`` times the slip
scale of the step (the largest rigid slip or start slip). Measured on the default contact, 24 x 22,
approach changing every step, 200 steps against ``tang_tol = 1e-13``: the tangential force error is
at most about half of ``tang_tol`` in units of :math:`\mu F_3`,

=========== ========================= ============================
tang_tol    full slip (eta = -0.01)   partial slip (eta = -0.002)
=========== ========================= ============================
1e-10       3.0e-12 mu F3             5.8e-11 mu F3
1e-8        4.9e-9                    4.4e-9
1e-6        1.1e-7                    8.1e-8
=========== ========================= ============================

so the default (:data:`TANG_TOL` = 1e-10) holds the forces to about 1e-10 of :math:`\mu F_3`, four
orders below what Vollebregt's CONTACT reaches at its EPS = 1e-6 (about 1e-6 of :math:`\mu F_3`, the
accuracy of ``tests/test_contact_vollebregt.py``); ``tang_tol = 1e-6`` is the like-for-like setting
for timing against it (``benchmarks/bench_contact.py``), still ten times more accurate.

A rolling step's memory :math:`C\Sigma\tau'` is the previous displacement :math:`C\tau'` one element
ahead (the kernels are translation invariant; exact while no traction sits in the grid's trailing row):
on the previous set the previous solve's last residual product, ahead of it
:meth:`kernels.contact.restricted.RestrictedTangential.displacement_ahead`; the whole-grid FFT product
only where the set grew by more than an element, on FFT sets, or when that product's certified error
(:mod:`kernels.contact.tang_krylov`) is not below 1/15 of the tolerance, and that error is counted in
the next solve's convergence test (issue 26).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from ..errors import TangentialSolveError
from .norm import DENSE_MAX, Grid, NormalSolver
from .tang import solve_tang
from .tang_krylov import solve_tang_krylov
from .halfspace import HalfSpace
from .restricted import RestrictedTangential
from .hertz import hertz
from .friction_law import FrictionLaw, as_law

#: default window around the Hertz ellipse: semi-axes times this factor
MARGIN = 1.15
#: solvers of TransientContact: matrix-free (default) and the previous dense Newton (cross-check)
SOLVERS = ("krylov", "newton")
#: spin lever-arm offset towards the leading edge, in elements (CONTACT's facphi)
SPIN_OFFSET = 1.0 / 6.0
#: contact sets whose restricted FFT operators are kept (the set changes back and forth in stick-slip)
_SETS_KEPT = 8
#: TANG's stopping tolerance: largest slip residual over the slip scale of the step (module docstring)
TANG_TOL = 1e-10
#: most outer (slip-velocity) iterations of a falling friction law per TANG solve
MAX_FRICTION_ITERATIONS = 200
#: bounds of the outer iteration's Aitken relaxation factor (:meth:`TransientContact._friction_iteration`)
FRICTION_OMEGA = (0.2, 4.0)

#: identities of solver states (unique over all solvers of a process): a trial repeated from a restored
#: state is recognised by it
_state_ids = itertools.count()


class _one_blas_thread:
    """Context that runs BLAS on one thread (two CONTACT processes on two cores oversubscribe otherwise).

    Reads and sets the thread counts of the BLAS libraries found at the first use directly (a few
    microseconds): threadpoolctl's ``limit()`` context costs about 50 us per entry in its bookkeeping,
    twice per CONTACT step."""

    libs = None

    def __enter__(self):
        if _one_blas_thread.libs is None:
            from threadpoolctl import ThreadpoolController
            _one_blas_thread.libs = ThreadpoolController().select(user_api="blas").lib_controllers
        self.old = [(lib, n) for lib in _one_blas_thread.libs if (n := lib.get_num_threads()) != 1]
        for lib, _ in self.old:
            lib.set_num_threads(1)
        return self

    def __exit__(self, *exc):
        for lib, n in self.old:
            lib.set_num_threads(n)
        return False


@dataclass(frozen=True, eq=False)
class ContactResult:
    """Solution of one contact problem (one time step or one steady state).

    Attributes
    ----------
    F1, F2 : float
        Tangential forces on the wheel, N.
    F3 : float
        Normal force, N (>= 0).
    Mz : float
        Spin moment on the wheel about the grid origin, N m.
    p : ndarray (nx, ny)
        Pressure, Pa.
    px, py : ndarray (nx, ny)
        Tangential tractions on the wheel, Pa.
    sx, sy : ndarray (nx, ny)
        Slip of the wheel relative to the rail during the step, m (slip velocity times dt; divide by dx
        for the local creepage); zero in stick and outside contact.
    contact, stick : ndarray of bool (nx, ny)
        Elements in contact; elements in stick (a subset of ``contact``).
    x, y : ndarray (nx,), (ny,)
        Element-centre coordinates, m.
    approach : float
        Approach of the bodies, m.
    iterations : int
        Newton iterations of TANG.
    """

    F1: float
    F2: float
    F3: float
    Mz: float
    p: np.ndarray
    px: np.ndarray
    py: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    contact: np.ndarray
    stick: np.ndarray
    x: np.ndarray
    y: np.ndarray
    approach: float
    iterations: int

    @property
    def slip(self) -> np.ndarray:
        """Elements in contact that slip (nx, ny)."""
        return self.contact & ~self.stick

    @property
    def dissipation(self) -> np.ndarray:
        """Frictional work per element and step, :math:`\\tau\\cdot S\\,\\Delta x\\Delta y` (J, <= 0)."""
        area = (self.x[1] - self.x[0] if self.x.size > 1 else 1.0) * (self.y[1] - self.y[0] if self.y.size > 1 else 1.0)
        return (self.px * self.sx + self.py * self.sy) * area


def hertz_window(A: float, B: float, N: float, G: float, nu: float, margin: float = MARGIN):
    """Window ``(xmin, xmax, ymin, ymax)`` (m) over the Hertz ellipse, semi-axes times ``margin``."""
    margin = v.real("margin", margin, lo=1.0)
    h = hertz(A, B, N, G, nu)
    return (-margin * h.a, margin * h.a, -margin * h.b, margin * h.b)


class _Tangential:
    """Tangential influence on a grid, restricted to a contact set; dense or FFT products."""

    def __init__(self, hs: HalfSpace, dense: bool):
        self.hs = hs
        self.dense = dense
        self.n = hs.nx * hs.ny
        self._key = None
        self._restricted = OrderedDict()

    def _block(self, ix, iy, shift):
        """Dense (2m, 2m) matrix C(x_a - x_b + shift dx); zero columns whose source leaves the grid."""
        hs = self.hs
        oi = ix[:, None] - ix[None, :] + shift + hs.nx - 1
        oj = iy[:, None] - iy[None, :] + hs.ny - 1
        ok = (oi >= 0) & (oi <= 2 * hs.nx - 2)
        oi = np.clip(oi, 0, 2 * hs.nx - 2)
        blocks = [np.where(ok, k.K[oi, oj], 0.0) for k in (hs.xx, hs.xy, hs.yy)]
        return np.block([[blocks[0], blocks[1]], [blocks[1], blocks[2]]])

    def matrix(self, idx: np.ndarray, steady: bool):
        """Slip per traction on contact elements ``idx`` (flat): C (transient) or C(I - Sigma) (steady)."""
        key = (idx.tobytes(), steady)
        if key == self._key:
            return self._M
        ny = self.hs.ny
        ix, iy = idx // ny, idx % ny
        if self.dense:
            M = self._block(ix, iy, 0)
            if steady:
                M = M - self._block(ix, iy, 1)
        else:
            M = self._operator(idx, steady)
        self._key, self._M = key, M
        return M

    def restricted(self, idx: np.ndarray):
        """The transient C and its FFT preconditioner on contact elements ``idx`` (flat), kept per set:
        a :class:`kernels.contact.restricted.RestrictedTangential`."""
        key = idx.tobytes()
        hit = self._restricted.get(key)
        if hit is None:
            hit = RestrictedTangential(self.hs, idx)
            self._restricted[key] = hit
            if len(self._restricted) > _SETS_KEPT:
                self._restricted.popitem(last=False)
        else:
            self._restricted.move_to_end(key)
        return hit

    def _operator(self, idx, steady):
        n, shape = self.n, (2, self.hs.nx, self.hs.ny)

        def mv(t):
            full = np.zeros((2, n))
            full[:, idx] = t.reshape(2, -1)
            full = full.reshape(shape)
            if steady:
                full = full - shift_back(full)
            return self.hs.apply_tangential(full).reshape(2, n)[:, idx].ravel()

        return mv


def shift_back(tau: np.ndarray) -> np.ndarray:
    r"""The previous traction field moved one element towards the trailing edge, :math:`\Sigma\tau'`.

    ``out[..., i, :] = tau[..., i + 1, :]``, zero in the leading row (material not yet loaded).
    """
    out = np.zeros_like(tau)
    out[..., :-1, :] = tau[..., 1:, :]
    return out


def _result(grid, p, tau, S, contact, stick, approach, it) -> ContactResult:
    X, Y = grid.XY
    area = grid.area
    return ContactResult(
        F1=float(tau[0].sum() * area), F2=float(tau[1].sum() * area), F3=float(p.sum() * area),
        Mz=float(((X * tau[1] - Y * tau[0]).sum()) * area),
        p=p, px=tau[0], py=tau[1], sx=S[0], sy=S[1], contact=contact, stick=stick,
        x=grid.x, y=grid.y, approach=float(approach), iterations=int(it))


class TransientContact:
    r"""Stateful transient CONTACT for the squeal time-stepping loop (NORM + TANG each step).

    The grid element length in x equals the rolling step, so one :meth:`step` moves the contact one
    element; the state is the previous step's tractions. The influence kernels and their FFTs, the
    element coordinates and (``solver="krylov"``) NORM's solution per contact set are built once and
    reused; a repeated approach or load skips NORM.

    Parameters
    ----------
    A, B : float
        Half-curvatures of the gap along x and y, 1/m (gap :math:`h = Ax^2 + By^2`), unless ``gap``.
    G : float
        Shear modulus, Pa.
    nu : float
        Poisson's ratio, -.
    mu : float
        Coulomb friction coefficient, -.
    dx, dy : float
        Element sides, m; ``dx`` = rolling distance per step (V dt).
    window : tuple
        ``(xmin, xmax, ymin, ymax)`` of the potential contact area, m (see :func:`hertz_window`).
    gap : ndarray (nx, ny), optional
        Any undeformed gap at the element centres, m, instead of the quadratic one.
    dense : bool, optional
        Steady rolling and ``solver="newton"``: dense matrices (True) or FFT products (False); default
        dense up to ``DENSE_MAX`` elements.
    solver : str
        ``"krylov"`` (matrix-free, default) or ``"newton"`` (the previous dense solver); module docstring.
    tang_tol : float
        TANG's stopping tolerance, relative slip residual in (0, 1e-3]; the force error it allows is
        at most about half of it times :math:`\mu F_3` (module docstring, tolerance policy).
    friction : kernels.contact.friction_law.FrictionLaw, optional
        Local friction law :math:`\mu(s)` per element, ``mu_static`` equal to ``mu``; None (default) or
        a constant law is Coulomb ``mu`` (the same code path, bitwise the same results). A falling law
        bounds each element by :math:`\mu(s_i) p_i` at its slip velocity
        :math:`s_i = V |S_i| / \Delta x` (:meth:`_friction_iteration`); rolling steps only. With its
        ``memory_distance`` > 0 the bound relaxes towards :math:`\mu(s_i)` over the rolled distance
        (:meth:`kernels.contact.friction_law.FrictionLaw.relax`, :meth:`_memory_target`): the memory is
        part of the state (:meth:`snapshot`, :attr:`mu_field`).
    speed : float, optional
        Rolling speed V, m/s; required with a falling law (it turns the slip per step into a velocity).
    """

    def __init__(self, A, B, G, nu, mu, dx, dy, window, *, gap=None, dense=None, solver="krylov",
                 tang_tol=TANG_TOL, friction: FrictionLaw | None = None, speed=None):
        self.A, self.B = v.positive("A", A), v.positive("B", B)
        self.G, self.nu = v.positive("G", G), v.real("nu", nu, lo=0.0, hi=0.5, hi_open=True)
        self.mu = v.real("mu", mu, lo=0.0)
        self.solver = v.choice("solver", solver, SOLVERS)
        self.tang_tol = v.real("tang_tol", tang_tol, lo=0.0, hi=1e-3, lo_open=True)
        self.law = as_law(friction, self.mu)
        self.speed = None if speed is None else v.positive("speed", speed)
        if self.law is not None and self.speed is None:
            raise ValueError(f"speed = None is not allowed with friction kind {self.law.kind!r}: must be the "
                             "rolling speed V > 0 (m/s; slip velocity = V |S| / dx)")
        self.grid = Grid.from_window(window, dx, dy)
        g = self.grid
        self.hs = HalfSpace(self.G, self.nu, g.dx, g.dy, g.nx, g.ny)
        h = g.hertz_gap(self.A, self.B) if gap is None else v.array("gap", gap, shape=(g.nx, g.ny))
        self.dense = (g.nx * g.ny <= DENSE_MAX) if dense is None else bool(dense)
        self.norm = NormalSolver(self.hs, h, dense=self.dense,
                                 method="pcg" if self.solver == "krylov" else "direct")
        self.tang = _Tangential(self.hs, self.dense)
        X, Y = g.XY
        # spin lever arms of the rigid slip (module docstring): x a sixth of an element ahead when rolling
        self._arm_roll = (-Y, X + SPIN_OFFSET * g.dx)
        self._arm_shift = (-Y, X)
        self.reset()

    def reset(self):
        """Back to rest: no tractions, no memory."""
        g = self.grid
        self.p = np.zeros((g.nx, g.ny))
        self.tau = np.zeros((2, g.nx, g.ny))
        self.stick = np.zeros((g.nx, g.ny), bool)
        self.approach = 0.0
        self._normal_key = None
        self._mu_field = None  # a falling law's converged mu per element: the next solve's start
        # with friction memory, the state's mu per element (None: mu_s everywhere, as from rest)
        self._mu_state = None
        # state -> (displacement of its tractions where known, its error bound): the next step's memory,
        # kept for the state stepped from too (the implicit coupling's trials repeat a step from it)
        self._ahead = {}
        self._new_state()

    def _new_state(self):
        self._state = next(_state_ids)
        self._trial = None

    def snapshot(self) -> dict:
        """Copy of the state (tractions, pressure, stick mask, approach, friction memory) for :meth:`restore`."""
        return {"p": self.p.copy(), "tau": self.tau.copy(), "stick": self.stick.copy(),
                "approach": self.approach, "normal_key": self._normal_key, "state": self._state,
                "mu": self._mu_state}

    def restore(self, state: dict):
        """Return to a state taken by :meth:`snapshot`.

        A step repeated from the same state (the trials of the implicit coupling, which restore the
        previous step's state for each) starts TANG from the tractions of the last trial from it, closer
        to the new solution than the state's own; the solution is the same to the tolerance."""
        self.p, self.tau, self.stick = state["p"].copy(), state["tau"].copy(), state["stick"].copy()
        self.approach, self._normal_key = state["approach"], state["normal_key"]
        self._mu_state = state.get("mu")  # never written in place: shared, not copied
        sid = state.get("state")
        if sid is None or sid != self._state:
            trial = self._trial if sid is not None and self._trial is not None and self._trial[0] == sid else None
            self._state = next(_state_ids) if sid is None else sid
            self._trial = trial

    def copy(self) -> "TransientContact":
        """Independent solver with the same state (shares the immutable kernels)."""
        new = copy.copy(self)
        new.restore(self.snapshot())
        return new

    def solve_normal(self, approach=None, load=None):
        """NORM with a prescribed approach (m) or load (N), skipped when both are unchanged."""
        key = (approach, load)
        if key != self._normal_key:
            with _one_blas_thread():
                sol = self.norm.solve(approach=approach, load=load, p_start=self.p if self.p.any() else None)
            self.p, self.approach, self._normal_key = sol.p, sol.approach, key
        return self.p

    def _rigid(self, gx, gy, gw, shift1, shift2, rolling=True):
        d = self.grid.dx if rolling else 0.0
        a1, a2 = self._arm_roll if rolling else self._arm_shift
        W = np.empty((2,) + a1.shape)
        for Wk, a, gk, sk in ((W[0], a1, gx, shift1), (W[1], a2, gy, shift2)):
            # (g + a gw) d + shift, in place
            np.multiply(a, gw, out=Wk)
            Wk += gk
            Wk *= d
            Wk += sk
        return W

    def _tangential(self, W, prev, steady, start=None, ahead=None, mu_prev=None):
        """TANG on the current contact set; ``prev`` = previous tractions whose displacement is memory;
        ``mu_prev``: a transient step's friction memory mu_v per element (nx ny), see
        :meth:`_friction_iteration`;
        ``start`` = (tractions, stick mask) to start from, default the state's; ``ahead``: the displacement
        (2, nx ny) of the state's tractions where known (NaN elsewhere), read one element ahead for the
        memory of a rolling step (see :meth:`step`). Returns tau, S, stick, iterations and the next step's
        ``ahead`` (None where the solver cannot give it)."""
        g = self.grid
        idx = np.flatnonzero(self.p.ravel() > 0)
        b = W.reshape(2, -1)[:, idx]
        b_err = 0.0
        if prev is not None:
            mem = None
            if ahead is not None and idx.size and idx[-1] < (g.nx - 1) * g.ny:
                mem = ahead[0][:, idx + g.ny]
                b_err = ahead[1]
                # the set grew by more than an element, or the memory's certified error is not far inside
                # the tolerance (tang_tol of the slip scale, which is at least max |b|): the product afresh
                if not np.isfinite(mem).all() or 15.0 * b_err > self.tang_tol * np.abs(b - mem).max():
                    mem, b_err = None, 0.0
            if mem is None:
                mem = self.hs.apply_tangential(prev).reshape(2, -1)[:, idx]
            b = b - mem
        tau_s, stick_s = (self.tau, self.stick) if start is None else start
        tau0 = tau_s.reshape(2, -1)[:, idx]
        stick0 = stick_s.ravel()[idx]
        with _one_blas_thread():
            if self.law is None:
                sol = self._solve_tang(idx, b, self.mu * self.p.ravel()[idx], tau0, stick0, steady, b_err)
            else:
                sol = self._friction_iteration(idx, b, tau0, stick0, steady, b_err, mu_prev)
        tau = np.zeros((2, g.nx * g.ny))
        S = np.zeros_like(tau)
        stick = np.zeros(g.nx * g.ny, bool)
        tau[:, idx], S[:, idx], stick[idx] = sol.tau, sol.S, sol.stick
        nxt = None
        op = self.tang.restricted(idx) if sol.u is not None and not steady and idx.size else None
        if op is not None and op.ahead is not None:
            nxt = np.full((2, g.nx * g.ny), np.nan)
            nxt[:, idx] = sol.u
            nxt[:, op.ahead] = op.displacement_ahead(sol.tau)
            nxt = (nxt, sol.u_err)
        return (tau.reshape(2, g.nx, g.ny), S.reshape(2, g.nx, g.ny), stick.reshape(g.nx, g.ny), sol.iterations,
                nxt)

    def _memory_target(self, idx, mu_prev, steady):
        r"""The map from the contact elements' slip velocities s (m/s) to the coefficients they imply with
        the law's friction memory (:meth:`kernels.contact.friction_law.FrictionLaw.relax`, over
        :math:`\Delta t = \Delta x / V`), as Vollebregt's CONTACT (``m_stang.f90``, lines 311-333): on the
        whole grid, s = 0 outside the contact. Transient: :math:`\mu_i = \mathrm{relax}(\mu_{v,i}, s_i)`
        with ``mu_prev`` the previous step's field one element ahead; steady: integrated from the leading
        edge (:math:`\mu_s` upstream of it) towards the trailing edge, :math:`\mu_v` of a row is the row
        ahead of it in the same solution. Returns f(s) -> (mu on idx, mu on the grid (nx, ny))."""
        law, g = self.law, self.grid
        dt = g.dx / self.speed

        def target(s):
            s_all = np.zeros(g.nx * g.ny)
            s_all[idx] = s
            s_all = s_all.reshape(g.nx, g.ny)
            if steady:
                mu = np.empty_like(s_all)
                up = np.full(g.ny, law.mu_static)
                for i in range(g.nx - 1, -1, -1):  # leading edge (largest x) first
                    up = mu[i] = law.relax(up, s_all[i], dt)
            else:
                mu = law.relax(mu_prev, s_all, dt)
            return mu.ravel()[idx], mu

        return target

    def _friction_iteration(self, idx, b, tau0, stick0, steady, b_err=0.0, mu_prev=None):
        r"""TANG with a falling friction law: the outer fixed-point iteration over the slip velocity.

        As Vollebregt's CONTACT does it (``m_stang.f90``, "outer loop for velocity-dependent friction"):
        start from the previous solve's :math:`\mu_i` (the first from :math:`s = 0`, :math:`\mu = \mu_s`,
        the Coulomb solution; CONTACT's ``inislp = 0`` likewise starts from the previous case), solve TANG
        with the fixed bound :math:`g_i = \mu_i p_i`, take the new slip velocities
        :math:`s_i = V|S_i|/\Delta x`, and update

        .. math::
            \mu^{k+1} = \mu^k + \omega_k r^k, \qquad r^k = \mu(s(\mu^k)) - \mu^k, \qquad
            \omega_k = -\omega_{k-1}\,\frac{r^{k-1}\cdot(r^k - r^{k-1})}{|r^k - r^{k-1}|^2}

        (Aitken's dynamic relaxation, Irons & Tuck 1969; :math:`\omega_0 = 1`, clipped to
        :data:`FRICTION_OMEGA`) until :math:`\max_i |r^k_i| \le` ``tang_tol`` :math:`\mu_s` (so the bound is
        consistent with the slip to the force tolerance of the module docstring). Each TANG solve starts
        from the previous one. The secant factor is the exact :math:`1/(1 - G')` of a linear map
        :math:`\mu \mapsto G(\mu)`, so it also speeds up the slow monotone convergence of a steep law in
        full slip (:math:`G'` near 1), where the plain iteration creeps. Vollebregt's CONTACT relaxes the
        slip velocity by a fixed ``omgslp`` and stops at an RMS change of 1e-3 of the slip velocity;
        the previous rule here (:math:`\omega = 1`, halved whenever the change grew) stalled after 200
        passes at a change of 4e-6 on steps where CONTACT converged (default contact, 24 x 22, exponential
        and linear laws 0.4 -> 0.25 at v = 0.1 m/s, transient from rest at eta = -0.01, the fifth step; issue 28,
        ``tests/test_contact_vollebregt_friction.py``). The lower bound keeps the iteration moving where
        the secant turns negative (active-set changes, or a repelling full-slip solution next to a
        stick-slip one). The map contracts when
        :math:`|d\mu/ds|\,V\,|\partial S_i/\partial\mu_i|/\Delta x < 1`; a steeper law can have several
        solutions (stick-slip chatter), then the iteration may stop without converging
        (:class:`kernels.errors.TangentialSolveError`), or steady rolling and the transient from rest
        reach different ones. Measured on the default contact, 16 x 16, gy = -0.01 (full slip),
        exponential law 0.4 -> 0.25: v = 1 m/s, steady and transient (64 steps) agree to 1e-12
        (Fy/Fz 0.3867); v = 0.1 m/s (slope up to 1.04 s/m) steady 0.3103, transient 0.2806, two
        stationary solutions (``tests/test_contact_friction_law.py`` uses the unique regime).

        With friction memory (``law.has_memory``) the target :math:`\mu(s)` is the relaxed coefficient of
        :meth:`_memory_target` (transient: from ``mu_prev``, the memory of each element, (nx, ny)); the
        iteration is the same, and its converged field on the whole grid is the next step's memory.
        """
        law, p = self.law, self.p.ravel()[idx]
        target = self._memory_target(idx, mu_prev, steady) if law.has_memory else None
        rate = self.speed / self.grid.dx  # slip per step (m) -> slip velocity (m/s)
        mu_e = np.full(idx.size, law.mu_static) if self._mu_field is None else self._mu_field[idx]
        omega, r_prev, change, its = 1.0, None, np.inf, 0
        for _ in range(MAX_FRICTION_ITERATIONS):
            sol = self._solve_tang(idx, b, mu_e * p, tau0, stick0, steady, b_err)
            its += sol.iterations
            if target is None:
                mu_new = law.mu(rate * np.hypot(*sol.S))
            else:
                mu_new, mu_all = target(rate * np.hypot(*sol.S))
            r = mu_new - mu_e
            change = float(np.max(np.abs(r), initial=0.0))
            if change <= self.tang_tol * law.mu_static:
                if target is None:
                    field = np.full(self.grid.nx * self.grid.ny, law.mu_static)
                    field[idx] = mu_new
                else:
                    field = mu_all.ravel()
                self._mu_field = field
                return dataclasses.replace(sol, iterations=its)
            if r_prev is not None:
                dr = r - r_prev
                den = float(dr @ dr)
                if den > 0.0:
                    omega = float(np.clip(-omega * float(r_prev @ dr) / den, *FRICTION_OMEGA))
            r_prev = r
            mu_e = mu_e + omega * r
            tau0, stick0 = sol.tau, sol.stick
        raise TangentialSolveError(f"falling friction ({law.kind}, mu_s = {law.mu_static:g}, mu_k = "
                                   f"{law.mu_kinetic:g}, v = {law.velocity:g} m/s): the slip-velocity iteration "
                                   f"did not converge in {MAX_FRICTION_ITERATIONS} passes (last change of mu "
                                   f"{change:.3g}); the law may be too steep for a unique solution")

    def _solve_tang(self, idx, b, bound, tau0, stick0, steady, b_err=0.0):
        """One TANG solve with the fixed traction bound ``bound`` (Pa) on the contact elements ``idx``;
        ``b_err``: a bound on the error of b (m, a memory from a certified float32 product)."""
        sol = None
        if self.solver == "krylov" and not steady:
            op = self.tang.restricted(idx)
            try:
                sol = solve_tang_krylov(op.apply, b, bound, apply_fast=op.apply_fast, apply_columns=op.apply_columns,
                                        precondition=op.precondition, diag=op.diag, tau0=tau0, stick0=stick0,
                                        tol=self.tang_tol, row_abs=op.row_abs, b_err=b_err)
            except TangentialSolveError:
                sol = None  # the dense Newton below is the fallback
        if sol is None:
            M = self.tang.matrix(idx, steady)
            try:
                sol = solve_tang(M, b, bound, tau0=tau0, stick0=stick0, tol=self.tang_tol)
            except TangentialSolveError:
                # the warm-started active set can cycle in fast stick-slip transitions: a cold start in
                # double precision is slower but converges where the warm start did not
                sol = solve_tang(M, b, bound, max_newton=1000, single=False, tol=self.tang_tol)
        return sol

    @property
    def mu_field(self) -> np.ndarray | None:
        """With friction memory (``friction.has_memory``), the state's friction coefficient per element
        (nx, ny), -: the relaxed coefficient of the last step or steady state, whose values one element
        ahead are the next step's memory; None otherwise (or from rest: mu_s everywhere)."""
        return None if self._mu_state is None else self._mu_state.reshape(self.grid.nx, self.grid.ny).copy()

    def _keep_memory(self):
        """With friction memory, the solve's converged mu field becomes the state's memory."""
        if self.law is not None and self.law.has_memory:
            self._mu_state = self._mu_field

    def step(self, approach=None, *, load=None, gx=0.0, gy=0.0, gw=0.0, shift1=0.0, shift2=0.0,
             rolling=True) -> ContactResult:
        """Advance one step: NORM (approach m or load N), then transient TANG.

        Parameters
        ----------
        approach, load : float
            Exactly one: prescribed approach (m) or total normal load (N).
        gx, gy : float
            Longitudinal and lateral creepage, -.
        gw : float
            Spin creepage, 1/m.
        shift1, shift2 : float
            Extra uniform rigid shift of the wheel relative to the rail during this step, m (the
            dynamics term :math:`\\Delta\\chi_2^R - \\Delta\\chi_2^W` of paper eq. 3.1 goes in ``shift2``).
        rolling : bool
            False: the bodies do not roll during the step (shift problem; no creepage term, no memory
            shift, the previous displacement stays where it is).
        """
        for name, val in (("gx", gx), ("gy", gy), ("gw", gw), ("shift1", shift1), ("shift2", shift2)):
            v.real(name, val)
        if self.law is not None and not rolling:
            raise ValueError(f"rolling = False is not allowed with friction kind {self.law.kind!r}: a shift "
                             "without rolling has no time step, so no slip velocity (use Coulomb)")
        prev_tau = self.tau
        self.solve_normal(approach, load)
        W = self._rigid(gx, gy, gw, shift1, shift2, rolling)
        memory = shift_back(prev_tau) if rolling else prev_tau
        # the memory C Sigma tau' is the previous displacement C tau' one element ahead (the kernels are
        # translation invariant), exact where the previous solve gave it and no traction left the grid
        # at its trailing row: then no product of the whole grid
        old = self._state
        ahead = self._ahead.get(old) if rolling and not prev_tau[:, 0].any() else None
        # tractions of elements that lost their pressure are released
        start = self._trial[1:] if self._trial is not None and self._trial[0] == self._state else None
        mu_prev = None
        if self.law is not None and self.law.has_memory:
            # the friction memory moves with the material like the tractions, mu_s entering at the leading edge
            mu_prev = np.full((self.grid.nx, self.grid.ny), self.law.mu_static)
            if self._mu_state is not None:
                mu_prev[:-1] = self._mu_state.reshape(mu_prev.shape)[1:]
        tau, S, stick, it, nxt = self._tangential(W, memory, steady=False, start=start, ahead=ahead, mu_prev=mu_prev)
        trial = (self._state, tau, stick)
        self.tau, self.stick = tau, stick
        self._keep_memory()
        self._new_state()
        self._trial = trial
        self._ahead = {old: self._ahead[old]} if old in self._ahead else {}
        if nxt is not None:
            self._ahead[self._state] = nxt
        return _result(self.grid, self.p, tau, S, self.p > 0, stick, self.approach, it)

    def steady(self, approach=None, *, load=None, gx=0.0, gy=0.0, gw=0.0) -> ContactResult:
        """Steady rolling (:math:`\\tau' = \\tau`) at the given creepages; becomes the state."""
        for name, val in (("gx", gx), ("gy", gy), ("gw", gw)):
            v.real(name, val)
        self.solve_normal(approach, load)
        W = self._rigid(gx, gy, gw, 0.0, 0.0)
        tau, S, stick, it, _ = self._tangential(W, None, steady=True)
        self.tau, self.stick = tau, stick
        self._keep_memory()
        self._new_state()
        return _result(self.grid, self.p, tau, S, self.p > 0, stick, self.approach, it)


def _solver(A, B, N, G, nu, mu, nx, ny, window, dense, solver, friction=None, speed=None):
    if window is None:
        window = hertz_window(A, B, N, G, nu)
    nx = v.integer("nx", nx, lo=1, hi=4096)
    ny = v.integer("ny", ny, lo=1, hi=4096)
    xmin, xmax, ymin, ymax = window
    return TransientContact(A, B, G, nu, mu, (xmax - xmin) / nx, (ymax - ymin) / ny, window, dense=dense,
                            solver=solver, friction=friction, speed=speed)


def contact_rolling(A, B, N, G, nu, mu, gx=0.0, gy=0.0, gw=0.0, nx=40, ny=40, steady=True, window=None,
                    *, n_steps=None, dense=None, solver="krylov", friction=None, speed=None) -> ContactResult:
    """Rolling contact at load N with creepages: steady state, or transient from rest.

    Parameters
    ----------
    A, B : float
        Half-curvatures along x (rolling) and y, 1/m.
    N : float
        Normal load, N.
    G, nu : float
        Shear modulus (Pa) and Poisson's ratio of both bodies.
    mu : float
        Coulomb friction coefficient, -.
    gx, gy : float
        Creepages, - (wheel relative to rail, over V).
    gw : float
        Spin, 1/m.
    nx, ny : int
        Elements over ``window``.
    steady : bool
        True: steady rolling solved directly; False: ``n_steps`` transient steps from rest
        (default ``2 nx``, two window lengths) with constant creepage; the last step is returned.
    window : tuple, optional
        ``(xmin, xmax, ymin, ymax)``, m; default the Hertz ellipse times ``MARGIN``.
    dense, solver
        As :class:`TransientContact`.
    friction, speed
        Local friction law (``mu_static`` = ``mu``) and the rolling speed V (m/s) it needs, as
        :class:`TransientContact`; default Coulomb ``mu``.
    """
    N = v.positive("N", N)
    s = _solver(A, B, N, G, nu, mu, nx, ny, window, dense, solver, friction, speed)
    if steady:
        return s.steady(load=N, gx=gx, gy=gy, gw=gw)
    n_steps = 2 * s.grid.nx if n_steps is None else v.integer("n_steps", n_steps, lo=1)
    for _ in range(n_steps):
        r = s.step(load=N, gx=gx, gy=gy, gw=gw)
    return r


def contact_shift(A, B, N, G, nu, mu, shift1=0.0, shift2=0.0, nx=40, ny=40, window=None, *,
                  dense=None, solver="krylov") -> ContactResult:
    """Cattaneo-Mindlin shift: load N, then a rigid tangential shift (shift1, shift2) of the wheel, m.

    One transient step from rest without rolling; returns the tractions, stick area and forces.
    """
    N = v.positive("N", N)
    s = _solver(A, B, N, G, nu, mu, nx, ny, window, dense, solver)
    return s.step(load=N, shift1=shift1, shift2=shift2, rolling=False)
