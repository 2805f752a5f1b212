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

#: the per-case results of the linear analysis (a sweep's ``[prescreen]`` cases, ``Case.analysis = "linear"``):
#: name -> (units, long_name), in the style of :data:`kernels.squeal.metrics.METRICS`; :func:`linear_metrics`
LINEAR_METRICS = {
    "linear_growth_rate": ("1/s", "growth rate of the least stable root of the squeal loop linearised about "
                                  "steady rolling (positive: unstable)"),
    "linear_frequency": ("Hz", "frequency of the least stable root of the linearised squeal loop"),
    "linear_unstable": ("1", "linear pre-screen flag: the least stable root grows (1) or decays (0); not a "
                             "time-domain squeal verdict"),
    "linear_wheel_mode": ("1", "wheel mode of the least stable root, index along wheel_mode (-1: none)"),
    "linear_wheel_mode_frequency": ("Hz", "natural frequency of the wheel mode of the least stable root (0: none)"),
    "linear_wheel_share": ("1", "wheel's share of the least stable root's displacement at the contact"),
}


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
        Before any work: an unknown model, dynamics for another time step, a friction curve for another mu,
        a case with friction memory (not linearised).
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
    if case.local_friction.has_memory:
        # the memory is a lag on mu: one more state per contact that the step Jacobians do not carry yet
        raise ValueError(f"linear_stability: Case.friction_memory = {case.friction_memory!r} is not allowed: "
                         "the linearisation has no friction memory state (issue 28); must be 0 (or run the "
                         "case in the time domain)")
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


def linear_metrics(result: LinearStability) -> dict:
    """The :data:`LINEAR_METRICS` of one :func:`linear_stability` result, as Python floats: its growth rate
    (1/s), frequency (Hz), flag ``growth_rate > 0``, wheel mode (index, natural frequency in Hz; -1 and 0 for
    a wheel without terms) and the wheel's share of the root (-)."""
    mode = result.wheel_mode
    none = mode.index < 0
    return {"linear_growth_rate": result.growth_rate, "linear_frequency": result.frequency,
            "linear_unstable": float(result.growth_rate > 0.0), "linear_wheel_mode": float(mode.index),
            "linear_wheel_mode_frequency": 0.0 if none else float(mode.frequency),
            "linear_wheel_share": float(result.wheel_share)}


def linear_batch(cases, *, friction=None, calibration=None) -> dict:
    """:func:`linear_stability` of many cases (each with its own ``model``), as arrays: a sweep's pre-screen.

    The cases of one :attr:`kernels.params.Case.dynamics_key` share one :class:`~kernels.dynamics.case.Dynamics`
    (and through it the realisation of its Green's functions, :func:`kernels.stability.loop.realise`); per
    case only the contact step's linearisation, the loop Jacobian and its eigenvalues are computed.

    Parameters
    ----------
    cases : sequence of Case
    friction, calibration : callable, optional
        ``case -> FrictionCurve`` / ``case -> calibration``: what a sweep derived once per friction key
        (default: derived or read from the cache by :func:`linear_stability`).

    Returns
    -------
    dict
        Arrays over cases: every entry of :data:`LINEAR_METRICS` (NaN where failed), ``status`` (int8: 1 done,
        2 failed), ``reason`` (str, '' when done), ``seconds`` (float, wall time of each case's analysis, s).
        A case whose analysis fails as a case may -- a :class:`kernels.errors.SolveError` (its friction curve
        or calibration), a LAPACK failure (:class:`numpy.linalg.LinAlgError`) or a non-finite linearisation
        (the ``ValueError`` of :class:`~kernels.stability.loop.StepJacobian`) -- is failed with that reason.
    """
    import time

    from ..dynamics.case import case_dynamics
    from ..errors import SolveError
    from ..registry import CONTACT_MODELS

    cases = list(cases)
    n = len(cases)
    out = {name: np.full(n, np.nan) for name in LINEAR_METRICS}
    status, reason, seconds = np.full(n, 2, np.int8), np.full(n, "", dtype=object), np.zeros(n)
    dyns = {}
    for i, c in enumerate(cases):
        t = time.perf_counter()
        try:
            dyn = dyns.get(c.dynamics_key)
            if dyn is None:  # once per dynamics key (case_dynamics caches it in memory too)
                dyn = dyns[c.dynamics_key] = case_dynamics(c)
            kw = {}
            if friction is not None and CONTACT_MODELS[c.model].friction_curve:
                kw["friction"] = friction(c)
            if calibration is not None and CONTACT_MODELS[c.model].calibration:
                kw["calibration"] = calibration(c)
            res = linear_stability(c, None, dynamics=dyn, **kw)
        except (SolveError, np.linalg.LinAlgError, ValueError) as e:
            reason[i] = f"{type(e).__name__}: {e}"
        else:
            for name, x in linear_metrics(res).items():
                out[name][i] = x
            status[i] = 1
        seconds[i] = time.perf_counter() - t
    out.update(status=status, reason=reason, seconds=seconds)
    return out


__all__ = ["LinearStability", "WheelMode", "linear_stability", "wheel_mode_of", "LINEAR_MODELS", "LINEAR_METRICS",
           "linear_metrics", "linear_batch"]
