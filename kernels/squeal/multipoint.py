r"""FASTSIM and CONTACT inside the squeal model (paper §3.1-§3.2): the multi-point contact models.

As in the paper, the first values :math:`g(0)` of the Green's functions are neglected, so the dynamics
lag one step: at step :math:`k` the relative displacement of wheel and rail is the history
:math:`x_k = \sum_{j<k} g[k-j]\,\Delta F_j` (wheel + rail), and it enters

* the normal problem through the approach :math:`\delta_k = \delta_0 - x_{3,k}` (Hertz for FASTSIM,
  NORM with a prescribed approach for CONTACT);
* the tangential problem through the rigid slip, eq. (3.1) for CONTACT (a uniform lateral rigid shift
  :math:`x_{2,k} - x_{2,k-1}` per step) and eq. (3.2) for FASTSIM (the same shift per rolled
  distance, :math:`\gamma_2 + (x_{2,k} - x_{2,k-1})/\Delta x`).

``"fastsim"`` is the transient variant (the previous step's displacement field, shifted by one element,
is the memory); ``"fastsim-steady"`` is Kalker's steady FASTSIM called every step, which the paper
found non-physical with the dynamics in its rigid slip: the steady solution responds to the
instantaneous slip without the contact's memory, so the creep force has no phase lag
to the lateral velocity and there is no contact relaxation; see the docs for what we measure.

Each model starts from its own steady state at the preload, so there is no start-up shock.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.case import Dynamics
from ..dynamics.greens import RecursiveConvolution
from ..params import Case
from ..errors import ContactSolveError

#: FASTSIM strips across the contact in the squeal loop
FASTSIM_NY = 20
#: grid half-extents relative to the static Hertz semi-axes (room for the load to rise by ~70 %)
GRID_MARGIN = 1.2
#: CONTACT element width across the rolling direction, relative to dx
CONTACT_DY_FACTOR = 1.0


def fastsim_grid(case: Case):
    """(Hertz contact at the preload, (C11, C22, C23), xmax, ymax, nx) of the case's fixed FASTSIM grid."""
    from ..contact.fastsim import transient_grid_shape
    from ..contact.hertz import hertz
    from ..contact.kalker import kalker_coefficients

    g, m = case.geometry, case.material
    hz = hertz(g.A, g.B, case.preload, m.G, m.nu)
    # the ellipse shape (a/b) does not change with the load: one set of Kalker coefficients
    coeffs = kalker_coefficients(hz.a / hz.b, m.nu)[:3]
    xmax, ymax = GRID_MARGIN * hz.a, GRID_MARGIN * hz.b
    return hz, coeffs, xmax, ymax, transient_grid_shape(case.dx, xmax, FASTSIM_NY)[1]


class _Fastsim:
    """Per-step FASTSIM with a Hertz ellipse that follows the normal load."""

    def __init__(self, case: Case, transient: bool):
        self.case, self.transient = case, transient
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

    def start(self):
        """Steady state at the preload (transient: reached by rolling over the grid once)."""
        c = self.case
        if self.transient:
            for _ in range(self.nx + 1):
                r = self._solve(c.preload, c.gx, c.gy, c.gw)
        else:
            r = self._solve(c.preload, c.gx, c.gy, c.gw)
        return np.array([r.F1, r.F2, c.preload])

    def step(self, x3, dx2):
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


class _Contact:
    """Per-step transient CONTACT (NORM with prescribed approach + TANG) on a grid with dx = rolling step."""

    def __init__(self, case: Case):
        from ..contact.contact import TransientContact, hertz_window

        g, m = case.geometry, case.material
        self.case = case
        window = hertz_window(g.A, g.B, case.preload, m.G, m.nu)
        self.solver = TransientContact(g.A, g.B, m.G, m.nu, case.mu, case.dx, CONTACT_DY_FACTOR * case.dx, window)
        self.delta0 = None

    def start(self):
        c = self.case
        r = self.solver.steady(load=c.preload, gx=c.gx, gy=c.gy, gw=c.gw)
        self.delta0 = r.approach  # the discretised model's own static approach
        return np.array([r.F1, r.F2, r.F3])

    def step(self, x3, dx2):
        c = self.case
        delta = self.delta0 - x3
        if delta <= 0:
            self.solver.reset()
            return np.zeros(3), False, 0.0
        r = self.solver.step(approach=delta, gx=c.gx, gy=c.gy, gw=c.gw, shift2=dx2)
        power = r.dissipation / c.dt  # W per element
        return np.array([r.F1, r.F2, r.F3]), not np.any(r.stick), float(power.max()) if power.size else 0.0


def simulate_multipoint(case: Case, dyn: Dynamics):
    """Time history of ``case`` with ``case.model`` in ``("fastsim", "fastsim-steady", "contact")``."""
    from .simulate import TimeHistory

    if case.model == "contact":
        model = _Contact(case)
    else:
        model = _Fastsim(case, transient=case.model == "fastsim")
    F_static = model.start()
    n = case.n_steps
    conv_w, conv_r = RecursiveConvolution(dyn.wheel), RecursiveConvolution(dyn.rail)
    F = np.empty((n, 3))
    S = np.empty((n, 2))
    chi_w = np.empty((n, 2))
    chi_r = np.empty((n, 2))
    full_slip = np.empty(n, bool)
    pmax = np.empty(n)
    x_prev = np.zeros(2)
    for k in range(n):
        x = conv_w.history() + conv_r.history()  # g(0) neglected: the dynamics lag one step
        dx2 = x[0] - x_prev[0]
        try:
            Fk, full_slip[k], pmax[k] = model.step(x[1], dx2)
        # a non-finite input refused by the contact solver means the dynamics diverged: a failed case
        except (ContactSolveError, ValueError) as exc:
            raise ContactSolveError(f"{case.model} step {k} (t = {k * case.dt:.6g} s): {exc}") from exc
        dF = Fk[1:] - F_static[1:]
        if k == 0:
            dF = dF + np.array([case.seed_force, 0.0])
        chi_w[k] = conv_w.step(dF)
        chi_r[k] = conv_r.step(dF)
        F[k] = Fk
        S[k] = case.speed * np.array([case.gx, case.gy + dx2 / case.dx])
        x_prev = x
    return TimeHistory(case, case.model, np.arange(n) * case.dt, F[:, 0], F[:, 1], F[:, 2], S[:, 0], S[:, 1],
                       chi_w, chi_r, full_slip, F[:, 2] <= 0.0, None, {"element_power_max": pmax})
