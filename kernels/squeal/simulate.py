r"""The time-domain squeal model for one case (paper §2-§4): the numpy reference simulator.

Per step :math:`k` the contact forces and the wheel/rail responses are found together; the history of
earlier forces enters through the Green's functions (paper eq. 2.1), evaluated by exact recursion.

Conventions (one place for all models):

* forces ``F1, F2, F3`` act on the wheel, ``F3 >= 0`` compressive;
* wheel displacement :math:`\chi^W` is taken in the direction of the force on the wheel, rail displacement
  :math:`\chi^R` in the direction of the force on the rail (``-F``), so both Green's functions are
  ordinary receptances and the relative displacement of the wheel w.r.t. the rail is
  :math:`x = \chi^W + \chi^R`; it reduces the approach, :math:`\delta = \delta_0 - x_3`, and adds to the
  lateral slip, :math:`\dot x_2`;
* dynamics are driven by the force change from the static state (preload ``N0`` and the steady creep
  force at the rigid slip), so a case starts in equilibrium with no start-up shock;
* slip velocity ``s`` is that of the wheel relative to the rail; friction power ``F1 s1 + F2 s2 <= 0``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..dynamics.case import Dynamics, case_dynamics
from ..dynamics.greens import RecursiveConvolution
from .metrics import (N_WINDOW, RAIL_SOUND_METRICS, case_radiation, count_openings, rail_metrics, sound_metrics,
                      state_metrics, window_metrics)
from .state import UNDECIDED, StateMonitor
from .wheel_power import WheelTerms, WindowPower, check_window, no_wheel_modes
from ..contact.global_friction import check_friction, friction_curve_for
from ..errors import ContactSolveError
from ..params import KMH, MODELS, Case
from ..registry import CONTACT_MODELS, load

log = logging.getLogger(__name__)
#: fraction of a case's steps between two progress records
LOG_EVERY = 0.1


@dataclass(frozen=True, eq=False, kw_only=True)
class TimeHistory:
    """Result of :func:`simulate`: per-step histories (SI) of one case.

    Attributes
    ----------
    t : (n,) s; ``F1, F2, F3`` : (n,) N, forces on the wheel; ``s1, s2`` : (n,) m/s, slip velocity of
    the wheel relative to the rail; ``chi_wheel, chi_rail`` : (n, 2) m, dynamic displacements at the
    contact point (directions 2, 3, each body in the direction of the force acting on it);
    ``full_slip``, ``contact_open`` : (n,) bool; ``power`` : (n,) W, friction power ``F . s`` (<= 0);
    ``friction`` : the friction curve used (SPOINT), else None; ``extra`` : the stepper's own per-step
    records (:mod:`kernels.squeal.steppers`); over the last ``n_window`` samples
    (:mod:`kernels.squeal.wheel_power`): ``modal_velocity_ms`` : (n_modes,) kg m^2/s^2, mean square
    modal velocity of each wheel mode (empty for a wheel without modal data), ``P_wheel`` : W, mean power
    the contact feeds into the wheel, ``P_wheel_damping`` : W, mean power of the wheel's modal damping
    (NaN without modal data); ``rail_green`` : the rail's Green's function of the run (its sound metrics,
    :func:`kernels.squeal.metrics.rail_metrics`); the run's state (:mod:`kernels.squeal.state`): ``state``
    (code), ``k_decided`` (the step it was decided at, -1: never), ``envelope`` (n_windows,) ln(N) and
    ``envelope_frequency`` (n_windows,) rad/s per window of ``envelope_steps`` steps. The histories end
    where the run stopped: the analysis window after the decision, or the cap.
    """

    case: Case
    model: str
    t: np.ndarray
    F1: np.ndarray
    F2: np.ndarray
    F3: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    chi_wheel: np.ndarray
    chi_rail: np.ndarray
    full_slip: np.ndarray
    contact_open: np.ndarray
    friction: object = None
    extra: dict = field(default_factory=dict)
    n_window: int = N_WINDOW
    modal_velocity_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    P_wheel: float = np.nan
    P_wheel_damping: float = np.nan
    rail_green: object = None
    state: int = UNDECIDED
    k_decided: int = -1
    envelope: np.ndarray = field(default_factory=lambda: np.zeros(0))
    envelope_frequency: np.ndarray = field(default_factory=lambda: np.zeros(0))
    envelope_steps: int = 1

    @property
    def power(self) -> np.ndarray:
        """Friction power of the tangential forces on the wheel, :math:`F_1 s_1 + F_2 s_2`, W."""
        return self.F1 * self.s1 + self.F2 * self.s2

    def metrics(self, n: int = N_WINDOW, **thresholds) -> dict:
        """The metrics of :mod:`kernels.squeal.metrics` over the last ``n`` samples (``thresholds``: the
        squeal verdict's ``level_db`` and ``tonality_db``, default the module's). The wheel powers are
        those accumulated over the run's window, NaN for another ``n`` (they are not stored per step), and so
        the wheel's sound; the rail's sound is taken from the forces of any window."""
        out = window_metrics(self.F2, self.F3, self.case.dt, self.full_slip, self.contact_open,
                             count_openings(self.contact_open), n, state=self.state, **thresholds)
        out.update(state_metrics(self.state, self.k_decided, self.envelope, self.envelope_frequency,
                                 self.envelope_steps, self.case.dt, len(self.t), n))
        same = n == self.n_window
        out["P_wheel"] = self.P_wheel if same else np.nan
        out["P_wheel_damping"] = self.P_wheel_damping if same else np.nan
        out.update(sound_metrics(self.modal_velocity_ms if same else None, case_radiation(self.case)))
        if self.case.wheel_identity:  # the store's per-mode axis is the default wheel's modes
            out.pop("sound_power_mode", None)
        if self.rail_green is not None:
            out.update(rail_metrics(self.case, self.rail_green, self.F2, self.F3, n))
        else:
            out.update({k: np.nan for k in RAIL_SOUND_METRICS})
        return out


def _run(case: Case, stepper, dyn: Dynamics, friction, n_window: int | None = None) -> TimeHistory:
    """The squeal loop, one for every contact model: per step the stepper's forces from the history of
    the dynamics, then the force change from the static state committed to the recursions; the run's
    state decided from the envelope of F2 (:mod:`kernels.squeal.state`), after which the wheel's modal
    velocities and powers are accumulated over ``n_window`` steps and the run stops."""
    F_static = stepper.start()
    n = case.n_steps
    n_window = check_window(n_window, n)
    terms = WheelTerms.of(dyn.wheel)
    sound = WindowPower(terms, case.dt, n, n_window) if terms is not None else None
    monitor = StateMonitor(case.dt, n, n_window, decide=case.run_until == "decided")
    conv_w, conv_r = RecursiveConvolution(dyn.wheel), RecursiveConvolution(dyn.rail)
    F = np.empty((n, 3))
    S = np.empty((n, 2))
    chi_w = np.empty((n, 2))
    chi_r = np.empty((n, 2))
    full_slip = np.empty(n, bool)
    # case-by-case models (CONTACT: minutes per case) report at INFO, the rest at DEBUG
    level = logging.INFO if CONTACT_MODELS[case.model].batch is None else logging.DEBUG
    every, t0 = max(int(n * LOG_EVERY), 1), time.perf_counter()
    for k in range(n):
        if k == monitor.stop:
            break
        h = conv_w.history() + conv_r.history()
        try:
            F[k], S[k], full_slip[k] = stepper.step(h)
        except ContactSolveError as exc:
            raise ContactSolveError(f"{case.model} step {k} (t = {k * case.dt:.6g} s): {exc}") from exc
        dF = F[k, 1:] - F_static[1:]
        if k == 0:
            dF = dF + np.array([case.seed_force, 0.0])
        if monitor.step(k, dF[0]) and sound is not None:
            sound.start_at(k + 1)
        chi_w[k] = conv_w.step(dF)
        chi_r[k] = conv_r.step(dF)
        if sound is not None:
            sound.step(k, dF)
        if (k + 1) % every == 0 and log.isEnabledFor(level):
            el = time.perf_counter() - t0
            log.log(level, "%s mu = %g, gy = %g, %.4g km/h: step %d/%d (%.0f %%), %.1f s, about %.0f s left",
                    case.model, case.mu, case.gy, case.speed / KMH, k + 1, n, 100.0 * (k + 1) / n, el,
                    el * (n - k - 1) / (k + 1))
    m = monitor.stop
    F, S, chi_w, chi_r, full_slip = F[:m], S[:m], chi_w[:m], chi_r[:m], full_slip[:m]
    return TimeHistory(case=case, model=case.model, t=np.arange(m) * case.dt, F1=F[:, 0], F2=F[:, 1], F3=F[:, 2],
                       s1=S[:, 0], s2=S[:, 1], chi_wheel=chi_w, chi_rail=chi_r, full_slip=full_slip,
                       contact_open=F[:, 2] <= 0.0, friction=friction, extra=stepper.extra(), n_window=n_window,
                       **(sound.result() if sound is not None else no_wheel_modes()), rail_green=dyn.rail,
                       state=monitor.state, k_decided=monitor.k_decided, envelope=np.array(monitor.a),
                       envelope_frequency=np.array(monitor.w), envelope_steps=monitor.M)


def simulate(case: Case, model: str | None = None, *, dynamics: Dynamics | None = None,
             friction=None, calibration=None, lag_dynamics: bool = False,
             n_window: int | None = None) -> TimeHistory:
    """Simulate one case in the time domain.

    Parameters
    ----------
    case : Case
    model : str, optional
        Overrides ``case.model``: ``"spoint"``, ``"fastsim"`` (transient), ``"fastsim-steady"``,
        ``"contact"``.
    dynamics : Dynamics, optional
        Wheel and rail Green's functions on the case's time grid; default :func:`case_dynamics`.
    friction : FrictionCurve, optional
        The global friction curve of a model that uses one (SPOINT); default :func:`friction_curve_for`
        (derived from CONTACT); ignored by the others.
    calibration : optional
        The per-contact calibration of a model that needs one (SPOINT-T's tables,
        :class:`kernels.contact.spoint_t.SpointTCalibration`); default derived from CONTACT and cached.
    lag_dynamics : bool
        Step the implicit point models (SPOINT, SPOINT-T) without the dynamics' instantaneous term
        g(0), so that the dynamics lag one step as the paper couples CONTACT and FASTSIM (which always
        lag): a research switch comparing the two time integrations with the same contact.
    n_window : int, optional
        Metric window, samples: the wheel's modal velocities and powers are accumulated over the last
        ``n_window`` steps (2 .. n_steps); default :data:`kernels.squeal.metrics.N_WINDOW`, or all steps
        of a shorter run.

    Raises
    ------
    ValueError
        Bad input (before any step): unknown model, dynamics for another dt, friction for another mu,
        ``n_window`` outside 2 .. n_steps.
    ContactSolveError
        A step's contact equations could not be solved.
    """
    if model is not None:
        case = case.replace(model=model)
    dyn = case_dynamics(case) if dynamics is None else dynamics
    dyn.check_case(case)
    check_window(n_window, case.n_steps)
    entry = CONTACT_MODELS[case.model]
    if entry.friction_curve:
        friction = friction_curve_for(case) if friction is None else friction
        check_friction(case, friction)
    else:
        friction = None
    kw = {"lag": True} if lag_dynamics and not entry.lagged else {}
    if entry.calibration and calibration is not None:
        kw["calibration"] = calibration
    return _run(case, load(entry.stepper)(case, dyn, friction, **kw), dyn, friction, n_window)


__all__ = ["TimeHistory", "simulate", "MODELS"]
