r"""Linear stability of a case's squeal loop about steady rolling: :func:`linear_stability`.

The coupled wheel/rail/contact recursion that :func:`kernels.simulate` runs is linearised about the static
equilibrium it starts from (:mod:`kernels.stability.loop` for the map and its roots,
:mod:`kernels.stability.steps` for the contact steps). A root :math:`s = \ln\lambda/\Delta t` with
:math:`\mathrm{Re}\,s > 0` is an oscillation that grows from any small seed: the growth rate of the least
stable root is the rate at which the time loop's F2 envelope grows in its exponential phase, before the
contact nonlinearity (stick-slip, saturation) limits it; its frequency is the squeal's frequency in that
phase. The wheel mode of the root is the wheel term with the largest share of the root's displacement at
the contact (:func:`kernels.stability.loop.term_shares`).

This is the complex-eigenvalue analysis of the curve-squeal literature (e.g. Heckl & Abrahams, J. Sound
Vib. 229 (2000) 669; Chiello et al., J. Sound Vib. 294 (2006) 710; Pieringer, Baeza & Kropp, *Modelling of
railway curve squeal including effects of wheel rotation*, 2015), done on the discrete-time recursion itself,
so that it is exact for the time loop rather than for the continuous model it discretises.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..params import Case
from .loop import eigenvector, loop_jacobian, multipliers, realise, roots_of, term_shares
from .steps import STEP_JACOBIANS

#: contact models with a linearisation (CONTACT through its identified impulse response, steps.fir_jacobian)
LINEAR_MODELS = tuple(STEP_JACOBIANS)


@dataclass(frozen=True)
class WheelMode:
    """A wheel mode a root belongs to.

    Attributes
    ----------
    index : int
        The mode's index in the wheel's modal data (the order of its file), or the Green's function term
        for a wheel without modal data.
    frequency : float
        Undamped natural frequency, Hz.
    n : int or None
        Nodal diameters (default wheel's modes file), else None; ``kind`` ('axial', 'radial',
        'circumferential'), ``circles`` (nodal circles) and ``symmetry`` ('cos'/'sin') likewise.
    share : float
        Its share of the root's history displacement at the contact (0..1), -.
    """

    index: int
    frequency: float
    n: int | None = None
    kind: str | None = None
    circles: int | None = None
    symmetry: str | None = None
    share: float = float("nan")

    @property
    def label(self) -> str:
        """E.g. ``(2, 0) axial 445 Hz``."""
        if self.n is None:
            return f"mode {self.index} ({self.frequency:.0f} Hz)"
        return f"({self.n}, {self.circles}) {self.kind} {self.frequency:.0f} Hz"


@dataclass(frozen=True, eq=False)
class LinearStability:
    """Result of :func:`linear_stability`.

    Attributes
    ----------
    case : Case
    model : str
    growth_rate : float
        Real part of the least stable root, 1/s (> 0: unstable, squeal grows from any seed).
    frequency : float
        Its frequency, Hz (>= 0; the root's positive-frequency member).
    wheel_mode : WheelMode
        The wheel mode that root belongs to (largest wheel share of its contact displacement).
    wheel_share : float
        The wheel's share (all its modes) of that root's contact displacement; the rest is the rail's, -.
    roots : (n,) complex array
        All roots :math:`s = \\ln\\lambda/\\Delta t`, 1/s, sorted by real part, largest (least stable)
        first; a zero multiplier gives -inf.
    n_states : int
        Size of the linearised map (real states).
    """

    case: Case
    model: str
    growth_rate: float
    frequency: float
    wheel_mode: WheelMode
    wheel_share: float
    roots: np.ndarray
    n_states: int

    @property
    def stable(self) -> bool:
        """No root grows (growth rate < 0)."""
        return bool(self.growth_rate < 0.0)


@functools.lru_cache(maxsize=1)
def _default_labels():
    """(frequency_hz, n, kind, circles, symmetry) of the shipped default wheel's modes."""
    import json

    from ..dynamics.wheel_fe import DEFAULT_MODES_PATH

    with np.load(DEFAULT_MODES_PATH) as d:
        return (np.array(d["frequency_hz"]), json.loads(str(d["mode_n"])), json.loads(str(d["mode_kind"])),
                json.loads(str(d["mode_circles"])), json.loads(str(d["mode_symmetry"])))


def wheel_mode_of(wheel, term: int, share: float) -> WheelMode:
    """The :class:`WheelMode` of term ``term`` of the wheel's Green's function; labelled from the default
    wheel's modes file where the wheel is that one (same count and frequencies)."""
    mode = getattr(wheel, "mode", None)
    if mode is None:  # a plain ExponentialGreen: the term's own frequency
        f = abs(np.angle(wheel.z[term])) / (2 * np.pi * wheel.dt)
        return WheelMode(int(term), float(f), share=float(share))
    index = int(mode[term])
    f = float(abs(wheel.lam[term]) / (2 * np.pi))
    try:
        freqs, n, kind, circles, sym = _default_labels()
    except (OSError, KeyError, ValueError):
        freqs = None
    if freqs is not None and len(freqs) == wheel.n_modes and np.isclose(freqs[index], f, rtol=1e-9):
        return WheelMode(index, f, int(n[index]), str(kind[index]), int(circles[index]), str(sym[index]),
                         float(share))
    return WheelMode(index, f, share=float(share))


def linear_stability(case: Case, model: str | None = "spoint", *, dynamics=None, friction=None,
                     calibration=None, lag_dynamics: bool = False) -> LinearStability:
    r"""The coupled wheel/rail/contact loop of ``case`` linearised about its steady rolling state.

    Parameters
    ----------
    case : Case
    model : str, optional
        Contact model, one of :data:`LINEAR_MODELS`: ``"spoint"``, ``"spoint-t"``, ``"fastsim"`` (transient,
        dynamics one step late as in the time loop), ``"fastsim-steady"``, ``"fastsim-implicit"``,
        ``"contact"`` (lagged), ``"contact-implicit"`` (the CONTACT models through their identified
        small-signal impulse response, :func:`kernels.stability.steps.fir_jacobian`: seconds per case);
        None: ``case.model``.
    dynamics : Dynamics, optional
        Wheel and rail Green's functions; default :func:`kernels.dynamics.case.case_dynamics`.
    friction : FrictionCurve, optional
        SPOINT's and SPOINT-T's global friction curve; default :func:`friction_curve_for`.
    calibration : SpointTCalibration, optional
        SPOINT-T's tables; default derived from CONTACT and cached.
    lag_dynamics : bool
        As :func:`kernels.simulate`'s switch: the implicit point models (SPOINT, SPOINT-T) stepped without
        the dynamics' instantaneous term g(0), so the dynamics lag one step as the paper couples CONTACT and
        FASTSIM (which always lag).

    Returns
    -------
    LinearStability
        Growth rate (1/s) and frequency (Hz) of the least stable root,
        :math:`\mathrm{Re}\,s = \ln|\lambda|/\Delta t`, :math:`f = |\arg\lambda|/(2\pi\Delta t)`, its wheel mode,
        all roots.

    Raises
    ------
    ValueError
        Before any work: an unknown model, dynamics for another time step, a friction curve for another mu.
    """
    from ..contact.global_friction import check_friction, friction_curve_for
    from ..dynamics.case import case_dynamics
    from ..registry import CONTACT_MODELS, load

    if not isinstance(case, Case):
        raise ValueError(f"linear_stability: case = {case!r} is not allowed: must be a Case")
    model = case.model if model is None else model
    if model not in LINEAR_MODELS:
        raise ValueError(f"linear_stability: model = {model!r} is not allowed: must be one of "
                         f"{list(LINEAR_MODELS)}")
    case = case.replace(model=model)
    dyn = case_dynamics(case) if dynamics is None else dynamics
    dyn.check_case(case)
    entry = CONTACT_MODELS[model]
    if entry.friction_curve:
        friction = friction_curve_for(case) if friction is None else friction
        check_friction(case, friction)
    else:
        friction = None
    kw = {"calibration": calibration} if entry.calibration and calibration is not None else {}
    if lag_dynamics and not entry.lagged:
        kw["lag"] = True
    stepper = load(entry.stepper)(case, dyn, friction, **kw)
    step = STEP_JACOBIANS[model](stepper, case)

    green = dyn.total
    real = realise(green)
    J = loop_jacobian(real, step)
    lam = multipliers(J)
    roots = roots_of(lam, case.dt)
    order = np.argsort(-roots.real, kind="stable")
    roots, lam = roots[order], lam[order]
    # the least stable root; of a conjugate pair the positive-frequency member
    top = np.flatnonzero(np.abs(roots.real - roots.real[0]) <= 1e-9 * max(1.0, abs(roots.real[0])))
    i = int(top[np.argmax(roots.imag[top])])
    shares = term_shares(real, eigenvector(J, lam[i]), green.n_terms)
    nw = dyn.wheel.n_terms
    p = int(np.argmax(shares[:nw])) if nw else 0
    mode = wheel_mode_of(dyn.wheel, p, shares[p]) if nw else WheelMode(-1, float("nan"))
    roots.setflags(write=False)
    return LinearStability(case, model, float(roots[i].real), float(abs(roots[i].imag) / (2 * np.pi)), mode,
                           float(shares[:nw].sum()), roots, int(len(lam)))


__all__ = ["LinearStability", "WheelMode", "linear_stability", "wheel_mode_of", "LINEAR_MODELS"]
