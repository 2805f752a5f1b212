r"""The contact models' steps inside the squeal loop of :func:`kernels.squeal.simulate.simulate`.

A stepper is one contact model applied to one case (registered in :data:`kernels.registry.CONTACT_MODELS`):
:meth:`start` returns its static state :math:`F^s = (F_1, F_2, F_3)` at the preload and the rigid
creepages, then :meth:`step` is called once per time step with the history part
:math:`h_k = \sum_{j<k} g[k-j]\,\Delta F_j` of the relative displacement of wheel and rail
(directions 2, 3; wheel + rail) and returns the contact forces on the wheel, the slip velocity of the
wheel relative to the rail and whether the contact is in full slip.

* SPOINT (paper §3.3) is implicit: its step includes the instantaneous term :math:`g(0)` of the
  Green's functions (:func:`kernels.contact.spoint.spoint_step`).
* FASTSIM and CONTACT (paper §3.1-§3.2) neglect :math:`g(0)`, as the paper does, so the dynamics lag one
  step: :math:`x_k = h_k` enters the normal problem through the approach :math:`\delta_k = \delta_0 - x_{3,k}`
  (Hertz for FASTSIM, NORM with a prescribed approach for CONTACT) and the tangential problem through
  the rigid slip, eq. (3.1) for CONTACT (a uniform lateral rigid shift :math:`x_{2,k} - x_{2,k-1}` per
  step) and eq. (3.2) for FASTSIM (the same shift per rolled distance,
  :math:`\gamma_2 + (x_{2,k} - x_{2,k-1})/\Delta x`).

* ``"contact-implicit"`` and ``"fastsim-implicit"`` are CONTACT and transient FASTSIM with g(0) in every
  step (:mod:`kernels.squeal.implicit`: Newton on the step's displacement, each trial from the previous
  step's contact state), SPOINT's time integration with the multi-point contacts.

``"fastsim"`` is the transient variant (the previous step's displacement field, shifted by one element,
is the memory); ``"fastsim-steady"`` is Kalker's steady FASTSIM called every step, which the paper
found non-physical with the dynamics in its rigid slip: the steady solution responds to the
instantaneous slip without the contact's memory, so the creep force has no phase lag to the lateral
velocity and there is no contact relaxation; see the docs for what we measure.

Each model starts from its own steady state at the preload, so there is no start-up shock.
"""

from __future__ import annotations

import numpy as np

from ..contact import spoint as sp
from ..contact.spoint import FULL_SLIP_FRACTION
from ..errors import ContactSolveError
from ..params import Case

#: FASTSIM strips across the contact in the squeal loop
FASTSIM_NY = 20
#: grid half-extents relative to the static Hertz semi-axes (room for the load to rise by ~70 %)
GRID_MARGIN = 1.2
#: CONTACT element width across the rolling direction, relative to dx
CONTACT_DY_FACTOR = 1.0


def full_slip_flag(friction, s) -> np.ndarray:
    """SPOINT 'full slip': the slip speed has reached the plateau of the friction curve (within 0.1 %)."""
    return np.asarray(friction.value(np.asarray(s)) >= FULL_SLIP_FRACTION * friction.mu_max)


class SpointStepper:
    """SPOINT: F1, F2, F3 solved together by Newton with the dynamics' instantaneous term (implicit).

    ``lag=True`` drops that term, so the dynamics lag one step as in the paper's coupling of CONTACT and
    FASTSIM: a research switch that compares the two time integrations with the same contact.

    With friction memory (the case's law ``has_memory``) each step solves with the global curve's level
    relaxed from the previous step's (:class:`kernels.contact.spoint.MemoryCurve`), starting from the
    steady level at the rigid slip.
    """

    def __init__(self, case: Case, dynamics, friction, *, lag: bool = False):
        self.friction = friction
        self.c = sp.spoint_constants(case, np.zeros((2, 2)) if lag else dynamics.total.g0, friction)
        self.F_prev, self.x_prev = self.c.F_static.copy(), np.zeros(2)
        law = case.local_friction
        self.law = law if law.has_memory else None
        # the memory's level starts steady: the law at the rigid slip (no start-up shock)
        self.level = float(law.mu(float(np.hypot(*(case.speed * self.c.gamma))))) if self.law else None

    def start(self) -> np.ndarray:
        return self.c.F_static.copy()

    def step(self, h):
        if self.law is None:
            F, x, s, _ = sp.spoint_step(self.c, self.friction, self.F_prev, self.x_prev, h)
        else:
            curve = sp.MemoryCurve(self.friction, self.law, self.level, self.c.dt)
            F, x, s, _ = sp.spoint_step(self.c, curve, self.F_prev, self.x_prev, h)
            self.level = curve.relaxed(float(np.hypot(*s)))
        self.F_prev, self.x_prev = F, x
        return F, s, bool(full_slip_flag(self.friction, np.hypot(*s)))

    def extra(self) -> dict:
        return {}


class SpointTStepper:
    """SPOINT-T (:mod:`kernels.contact.spoint_t`): SPOINT with tangential dynamics calibrated from CONTACT.

    ``calibration`` defaults to the case's own (derived from CONTACT and cached); ``lag`` as for
    :class:`SpointStepper`. Full slip: the traction utilisation |F_t| / (mu_max F3) within 0.1 % of 1.
    """

    def __init__(self, case: Case, dynamics, friction, *, calibration=None, lag: bool = False):
        from ..contact import spoint_t as spt
        from ..contact.spoint_t_calibration import calibration_for

        self.spt = spt
        cal = calibration_for(case) if calibration is None else calibration
        self.c = spt.constants(case, cal, np.zeros((2, 2)) if lag else dynamics.total.g0, friction)
        self.F_prev, self.x_prev = self.c.F_static.copy(), np.zeros(2)
        self.K = []

    def start(self) -> np.ndarray:
        return self.c.F_static.copy()

    def step(self, h):
        self.K.append(self.spt.step_coefficients(self.c, self.F_prev)[0] * self.c.dt)
        F, x, s, _ = self.spt.step(self.c, self.F_prev, self.x_prev, h)
        self.F_prev, self.x_prev = F, x
        util = np.hypot(F[0], F[1]) / max(F[2], 1e-300)
        return F, s, bool(F[2] > 0.0 and util >= FULL_SLIP_FRACTION * self.c.mu_max)

    def extra(self) -> dict:
        """``K``: the tangential compliance used at each step, m/N."""
        return {"K": np.array(self.K)}


class _LaggedStepper:
    """The multi-point models: the dynamics lag one step (g(0) neglected); per-element friction power kept."""

    def __init__(self, case: Case):
        self.case = case
        self.x_prev = np.zeros(2)
        self.power_max = []

    def step(self, h):
        c = self.case
        dx2 = h[0] - self.x_prev[0]
        self.x_prev = h
        F, full_slip, pmax = self._step(h[1], dx2)
        self.power_max.append(pmax)
        return F, c.speed * np.array([c.gx, c.gy + dx2 / c.dx]), full_slip

    def extra(self) -> dict:
        """``element_power_max``: largest friction power of one element per step, W (<= 0 dissipates)."""
        return {"element_power_max": np.array(self.power_max)}


def fastsim_grid(case: Case):
    """(Hertz contact at the preload, (C11, C22, C23), xmax, ymax, nx) of the case's fixed FASTSIM grid."""
    from ..contact.fastsim import transient_grid_shape
    from ..contact.kalker import kalker_coefficients

    hz = case.hertz
    # the ellipse shape (a/b) does not change with the load: one set of Kalker coefficients
    coeffs = kalker_coefficients(hz.a / hz.b, case.material.nu)[:3]
    xmax, ymax = GRID_MARGIN * hz.a, GRID_MARGIN * hz.b
    return hz, coeffs, xmax, ymax, transient_grid_shape(case.dx, xmax, FASTSIM_NY)[1]


class FastsimStepper(_LaggedStepper):
    """FASTSIM per step (transient with memory for ``"fastsim"``, steady for ``"fastsim-steady"``) on a
    Hertz ellipse that follows the normal load."""

    def __init__(self, case: Case, dynamics=None, friction=None):
        super().__init__(case)
        self.transient = case.model == "fastsim"
        self.hz, self.coeffs, self.xmax, self.ymax, self.nx = fastsim_grid(case)
        self.delta0 = self.hz.delta
        self.u = None

    def _solve(self, N, gx, gy, gw):
        from ..contact.fastsim import fastsim, fastsim_transient

        c, m = self.case, self.case.material
        scale = (N / c.preload) ** (1.0 / 3.0)
        a, b = self.hz.a * scale, self.hz.b * scale
        if a > self.xmax or b > self.ymax:
            raise ContactSolveError(f"FASTSIM: normal load {N:.6g} N grew the contact beyond its grid "
                                    f"({GRID_MARGIN:g} x the static semi-axes)")
        if self.transient:
            r = fastsim_transient(a, b, N, m.G, m.nu, c.mu, gx, gy, gw, c.dx, self.u, ny=FASTSIM_NY,
                                  xmax=self.xmax, ymax=self.ymax, coeffs=self.coeffs)
            self.u = r.u
        else:
            r = fastsim(a, b, N, m.G, m.nu, c.mu, gx, gy, gw, ny=FASTSIM_NY, dx=c.dx, coeffs=self.coeffs)
        return r

    def start(self) -> np.ndarray:
        """Steady state at the preload (transient: reached by rolling over the grid once)."""
        c = self.case
        for _ in range(self.nx + 1 if self.transient else 1):
            r = self._solve(c.preload, c.gx, c.gy, c.gw)
        return np.array([r.F1, r.F2, c.preload])

    def _step(self, x3, dx2):
        c = self.case
        delta = self.delta0 - x3
        N = float(self.hz.load(delta)) if delta > 0 else 0.0
        gy = c.gy + dx2 / c.dx
        if N <= 0.0:
            self.u = None if self.u is None else np.zeros_like(self.u)
            return np.zeros(3), False, 0.0
        r = self._solve(N, c.gx, gy, c.gw)
        dA = r.dx[None, :] * r.dy
        power = (r.px * r.sx + r.py * r.sy) * dA * c.speed  # W per element
        return np.array([r.F1, r.F2, N]), not np.any(r.adhesion), float(power.max())


class ContactStepper(_LaggedStepper):
    """Transient CONTACT per step (NORM with prescribed approach + TANG) on a grid with dx = rolling step."""

    def __init__(self, case: Case, dynamics=None, friction=None):
        from ..contact.contact import TransientContact, hertz_window

        super().__init__(case)
        g, m = case.geometry, case.material
        window = hertz_window(g.A, g.B, case.preload, m.G, m.nu)
        self.solver = TransientContact(g.A, g.B, m.G, m.nu, case.mu, case.dx, CONTACT_DY_FACTOR * case.dx, window,
                                       friction=case.local_friction, speed=case.speed)
        self.delta0 = None

    def start(self) -> np.ndarray:
        c = self.case
        r = self.solver.steady(load=c.preload, gx=c.gx, gy=c.gy, gw=c.gw)
        self.delta0 = r.approach  # the discretised model's own static approach
        return np.array([r.F1, r.F2, r.F3])

    def _step(self, x3, dx2):
        c = self.case
        delta = self.delta0 - x3
        if delta <= 0:
            self.solver.reset()
            return np.zeros(3), False, 0.0
        r = self.solver.step(approach=delta, gx=c.gx, gy=c.gy, gw=c.gw, shift2=dx2)
        power = r.dissipation / c.dt  # W per element
        return np.array([r.F1, r.F2, r.F3]), not np.any(r.stick), float(power.max()) if power.size else 0.0


class _ImplicitCoupling:
    r"""The multi-point models with the dynamics' instantaneous term g(0) in every step
    (:func:`kernels.squeal.implicit.coupled_step`): each trial solves the model from the previous step's
    state (``_save``/``_load``) at the approach :math:`\delta_0 - x_3` and the lateral shift
    :math:`x_2 - x_{2,k-1}`.

    The first trial takes the previous step's forces; as in SPOINT's step, the first step's seed force
    reaches the contact through the history from the second step on. ``lag=True`` drops g(0): the
    lagged model, bitwise. Per-step records: ``element_power_max`` (as the lagged models),
    ``implicit_evaluations`` (contact solves per step) and ``implicit_defect`` (N, the converged
    :math:`k_3 \max|R|`).
    """

    def _implicit_init(self, case: Case, dynamics, lag: bool):
        self.g0 = np.zeros((2, 2)) if lag else np.asarray(dynamics.total.g0, float)
        self.k3 = float(case.hertz.k3)
        self.J = None
        self.F_prev = None
        self.evaluations, self.defects = [], []

    def start(self) -> np.ndarray:
        self.F_static = super().start()
        self.F_prev = self.F_static.copy()
        return self.F_static.copy()

    def step(self, h):
        from .implicit import coupled_step

        c = self.case
        state, x_prev = self._save(), self.x_prev

        def evaluate(x):
            self._load(state)
            F, full_slip, pmax = self._step(x[1], x[0] - x_prev[0])
            return F, (full_slip, pmax)

        r = coupled_step(evaluate, h, self.g0, self.F_static, self.F_prev, self.J, self.k3, c.preload)
        self.J, self.F_prev, self.x_prev = r.J, r.F, r.x
        self.power_max.append(r.info[1])
        self.evaluations.append(r.evaluations)
        self.defects.append(r.defect)
        return r.F, c.speed * np.array([c.gx, c.gy + (r.x[0] - x_prev[0]) / c.dx]), r.info[0]

    def extra(self) -> dict:
        return {"element_power_max": np.array(self.power_max),
                "implicit_evaluations": np.array(self.evaluations, np.int32),
                "implicit_defect": np.array(self.defects)}


class ContactImplicitStepper(_ImplicitCoupling, ContactStepper):
    """Transient CONTACT with the dynamics' instantaneous term in every step (``"contact-implicit"``)."""

    def __init__(self, case: Case, dynamics, friction=None, *, lag: bool = False):
        super().__init__(case, dynamics, friction)
        self._implicit_init(case, dynamics, lag)

    def _save(self):
        return self.solver.snapshot()

    def _load(self, state):
        self.solver.restore(state)


class FastsimImplicitStepper(_ImplicitCoupling, FastsimStepper):
    """Transient FASTSIM with the dynamics' instantaneous term in every step (``"fastsim-implicit"``)."""

    def __init__(self, case: Case, dynamics, friction=None, *, lag: bool = False):
        super().__init__(case, dynamics, friction)
        self.transient = True
        self._implicit_init(case, dynamics, lag)

    def _save(self):
        return None if self.u is None else self.u.copy()

    def _load(self, state):
        self.u = None if state is None else state.copy()


__all__ = ["SpointStepper", "SpointTStepper", "FastsimStepper", "ContactStepper", "ContactImplicitStepper",
           "FastsimImplicitStepper", "full_slip_flag",
           "fastsim_grid", "FASTSIM_NY", "GRID_MARGIN", "CONTACT_DY_FACTOR"]
