r"""The wheel's modal velocities and the power the contact feeds into it, over the metric window.

The wheel's Green's function is one damped-exponential term per mode (:meth:`ModalWheel.exponential
<kernels.dynamics.wheel_modal.ModalWheel.exponential>`, a :class:`~kernels.dynamics.wheel_modal.ModalGreen`).
Mode :math:`n` (mass-normalised, :math:`\ddot\eta + 2\zeta\omega_n\dot\eta + \omega_n^2\eta = f_n`) is
driven by the modal force :math:`f_n = \varphi_n\cdot F` of the force on the wheel in directions (2, 3);
its impulse response is :math:`h(t) = \mathrm{Im}(e^{\lambda t})/\omega_d`,
:math:`\lambda = -\zeta\omega_n + i\omega_d`. With the force piecewise constant, :math:`f_i` over
:math:`((i-1)\Delta t, i\Delta t]` (:mod:`kernels.dynamics.greens`), and the modal state
:math:`Q_k = \sum_{i\le k} z^{k-i} f_i = z Q_{k-1} + f_k`, :math:`z = e^{\lambda\Delta t}` (the
recursion's state projected on the mode, :math:`Q = \varphi\cdot q_p`), the exact modal coordinate and
velocity at :math:`t_k` are

.. math::
    \dot\eta(t_k) = \sum_{i\le k} f_i\,[h(t_k-t_{i-1}) - h(t_k-t_i)]
                  = \mathrm{Im}\!\left(\frac{z-1}{\omega_d}\,Q_k\right), \qquad
    \eta(t_k) = \sum_{i\le k} f_i \int_{t_{i-1}}^{t_i} h(t_k-s)\,\mathrm{d}s
              = \mathrm{Im}\!\left(\frac{z-1}{\lambda\,\omega_d}\,Q_k\right),

(units: :math:`\eta` in kg^1/2 m, :math:`\dot\eta` in kg^1/2 m/s). Over the window, the last :math:`N`
samples :math:`k = n-N \dots n-1`:

* ``modal_velocity_ms``: :math:`\langle\dot\eta_n^2\rangle = \frac1N\sum_k \dot\eta_n(t_k)^2`, kg m^2/s^2
  (twice the mode's mean kinetic energy); 0 for modes without a component in (2, 3) (never excited);
* ``P_wheel``: the mean power the contact feeds into the wheel, :math:`\frac1{N\Delta t}\int F\cdot\dot u
  \,\mathrm{d}t = \frac1{N\Delta t}\sum_k F_k\cdot(u_k - u_{k-1})`, W, exact for the piecewise-constant
  force, with :math:`F_k` the force on the wheel that drives the dynamics, the change from the static
  state (directions 2, 3; :mod:`kernels.squeal.simulate`), and :math:`u = \sum_n\varphi_n\eta_n` the
  wheel's modal displacement at the contact, in the direction of the force on the wheel. The static force
  does no work over a limit cycle; over a finite window its term :math:`F_s\cdot\Delta u/(N\Delta t)`
  (a preload of tens of kN times the drift of the mean displacement) would swamp the balance below. The
  residual flexibility (quasi-static, no dissipation; zero for the default wheel) is left out;
* ``P_wheel_damping``: the mean power dissipated by the modal damping,
  :math:`\sum_n 2\zeta_n\omega_n\langle\dot\eta_n^2\rangle`, W.

Energy balance, :math:`E = \sum_n \tfrac12(\dot\eta_n^2 + \omega_n^2\eta_n^2)`:
:math:`P_\mathrm{wheel} - P_\mathrm{damping} = \Delta E / (N\Delta t)` up to the sampling of the damping
integral, so in a limit cycle (bounded :math:`E`) the two balance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.wheel_modal import ModalGreen
from .metrics import N_WINDOW

#: the scalars this module accumulates, with the modal velocities (kernels.squeal.metrics.METRICS)
POWER_NAMES = ("P_wheel", "P_wheel_damping")


@dataclass(frozen=True, eq=False)
class WheelTerms:
    r"""Per term ``p`` of a :class:`ModalGreen`: ``mode`` (index of the wheel's mode), ``z`` (pole per
    step), ``phi`` (P, 2) kg^-1/2, ``a`` = :math:`(z-1)/\omega_d` (s; :math:`\dot\eta = \mathrm{Im}(aQ)`),
    ``b`` = :math:`a/\lambda` (s^2; :math:`\eta = \mathrm{Im}(bQ)`), ``damping`` = :math:`2\zeta\omega_n`
    (1/s); ``n_modes`` of the wheel."""

    mode: np.ndarray
    n_modes: int
    z: np.ndarray
    phi: np.ndarray
    a: np.ndarray
    b: np.ndarray
    damping: np.ndarray

    @classmethod
    def of(cls, green) -> "WheelTerms | None":
        """The terms of a wheel's Green's function, None if it does not know its modes (not a ModalGreen)."""
        if not isinstance(green, ModalGreen) or green.mode is None:
            return None
        a = (green.z - 1.0) / green.lam.imag
        return cls(green.mode, green.n_modes, green.z, green.phi, a, a / green.lam, -2.0 * green.lam.real)

    def modal_ms(self, per_term_ms: np.ndarray) -> np.ndarray:
        """Per-term mean squares (..., P) as per-mode (..., n_modes), zero for the modes not present."""
        out = np.zeros(per_term_ms.shape[:-1] + (self.n_modes,))
        out[..., self.mode] = per_term_ms
        return out


def check_window(n_window: int | None, n_steps: int) -> int:
    """The window length, checked: 2 <= n_window <= n_steps; None: the default
    :data:`kernels.squeal.metrics.N_WINDOW`, or all steps of a shorter run."""
    n = min(N_WINDOW, n_steps) if n_window is None else int(n_window)
    if not 2 <= n <= n_steps:
        raise ValueError(f"n_window = {n_window!r} is not allowed: must be in 2..{n_steps} (the case's steps)")
    return n


class WindowPower:
    """Accumulates the module's window quantities over a numpy time loop (no per-step storage).

    Per step ``k`` call :meth:`step` with the force that drives the recursion (the change from the static
    state, seed included; directions 2, 3), then :meth:`result`.
    """

    def __init__(self, terms: WheelTerms, dt: float, n_steps: int, n_window: int):
        self.terms, self.dt = terms, float(dt)
        self.n = check_window(n_window, n_steps)
        self.k0 = n_steps - self.n
        self._Q = np.zeros(len(terms.z), complex)
        self._u_prev = np.zeros(2)  # the wheel starts at rest in its static state
        self._ms = np.zeros(len(terms.z))
        self._work = 0.0

    def start_at(self, k0: int):
        """Begin the window at step ``k0`` instead (the step after the case's state was decided,
        :mod:`kernels.squeal.state`); call it before :meth:`step` of step ``k0 - 1``."""
        self.k0 = int(k0)

    def step(self, k: int, dF: np.ndarray):
        t = self.terms
        self._Q = t.z * self._Q + t.phi @ dF
        if k < self.k0 - 1:
            return
        u = t.phi.T @ (t.b * self._Q).imag
        if k >= self.k0:
            self._ms += (t.a * self._Q).imag ** 2
            self._work += float(dF @ (u - self._u_prev))
        self._u_prev = u

    def result(self) -> dict:
        """``modal_velocity_ms`` (n_modes,) kg m^2/s^2, ``P_wheel`` W, ``P_wheel_damping`` W."""
        ms = self._ms / self.n
        return {"modal_velocity_ms": self.terms.modal_ms(ms), "P_wheel": self._work / (self.n * self.dt),
                "P_wheel_damping": float(self.terms.damping @ ms)}


def no_wheel_modes() -> dict:
    """What a wheel without modal data (a plain ExponentialGreen: rigid, a test's fit) reports."""
    return {"modal_velocity_ms": np.zeros(0), "P_wheel": np.nan, "P_wheel_damping": np.nan}
