r"""Contact transfer functions: how a contact model alone answers a harmonic oscillation.

No wheel or rail dynamics. The contact of a :class:`kernels.params.Case` (its geometry, material, preload,
friction, speed and element length; CONTACT on the squeal loop's ``dx x dx`` grid over
:func:`kernels.contact.contact.hertz_window`) starts in steady rolling at the mean lateral creepage
:math:`\gamma_0` and the preload, and is then driven, step :math:`k` at :math:`t_k = k\,\Delta t`, by

.. math::
    \gamma_2(t_k) = \gamma_0 + \Delta\gamma\,\sin\omega t_k, \qquad
    \delta(t_k) = \delta_0 + \Delta\delta\,\sin(\omega t_k + \varphi),

the creepage entering each model as the squeal loop's dynamics do (CONTACT: a rigid shift
:math:`\Delta x\,\Delta\gamma\sin\omega t_k` per step, paper eq. 3.1; SPOINT: a relative lateral
displacement whose change per step is that shift, so :math:`s_2 = V\gamma_2 + K\dot F_2`; FASTSIM: the creepage
itself, eq. 3.2), the approach as the normal dynamics do (:math:`\delta_0` is each model's own static
approach at the preload).

Leakage: the analysed window holds exactly ``m`` periods of ``n`` steps, :math:`f = m/(n\Delta t)`
(the requested frequency is moved to the nearest such one, relative change below :math:`1/(2n)`), so the
projections below are exact for a periodic answer. The window follows ``settle`` steps that let the
start-up transient die out; a second window before it measures how periodic the answer is
(:attr:`ContactResponse.periodicity`). First harmonic of a signal :math:`y`:

.. math::
    Y_1 = \frac{2}{n}\sum_{k} y_k\, e^{-i\omega t_k},

so the input :math:`\Delta\gamma\sin\omega t` has :math:`\Gamma_1 = -i\Delta\gamma` and the dynamic creep
coefficient is :math:`H_{22}(\omega) = F_{2,1}/\Gamma_1` (N; its low-frequency, small-signal limit is
the slope :math:`dF_2/d\gamma_2` of the steady creep curve, negative). Energy fed into the lateral
oscillation per cycle, by the force on the wheel and the oscillating part of the slip velocity of the
wheel relative to the rail:

.. math::
    W = \oint F_2\, V\Delta\gamma\sin\omega t\, dt = \frac{\Delta t}{m}\sum_k F_{2,k}\,V\Delta\gamma\sin\omega t_k
      = \tfrac{1}{2} T\, V\,\Delta\gamma^2\, \mathrm{Re}\,H_{22},

**negative when the contact damps the oscillation**, positive when it feeds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as v
from ..errors import ContactSolveError

#: models :func:`contact_response` drives
RESPONSE_MODELS = ("contact", "spoint", "fastsim", "spoint-t")
#: shortest analysis window, steps (resolution of the higher harmonics)
MIN_WINDOW = 64
#: start-up transient: contact lengths 2a rolled before the analysis (CONTACT: 0.7 % after two)
SETTLE_LENGTHS = 4
#: harmonics reported (first one included)
N_HARMONICS = 5


@dataclass(frozen=True, eq=False)
class ContactResponse:
    """Answer of one contact model to one harmonic drive (see the module docstring).

    Attributes
    ----------
    model : str
    frequency : float
        Drive frequency actually used, Hz (a whole number of periods in the window).
    gamma0, dgamma : float
        Mean and amplitude of the lateral creepage, -.
    ddelta : float
        Amplitude of the approach oscillation, m.
    phase : float
        Phase of the approach oscillation ahead of the creepage, rad.
    periods, window : int
        Periods and steps in the analysis window.
    F2_mean, F3_mean : float
        Means over the window, N.
    F2_1, F3_1 : complex
        First harmonics, N.
    F2_harmonics, F3_harmonics : ndarray (N_HARMONICS,)
        Amplitudes of harmonics 1..N_HARMONICS, N.
    F2_residual : float
        RMS of F2 at frequencies that are not harmonics of the drive (sub-harmonics, aperiodic), N.
    energy : float
        W, energy the contact feeds into the lateral oscillation per cycle, J (negative: damping).
    periodicity : float
        max |F2(window) - F2(window before)| / max(|F2_1|, 1e-12 N0): 0 for a settled periodic answer.
    stick_fraction : float
        Fraction of window steps with adhesion somewhere in the contact (SPOINT-like models: slip speed
        below the friction curve's plateau).
    t, gy, delta, F2, F3 : ndarray
        Time (s) and histories over the window (inputs gy, -, delta, m; forces, N), when kept.
    """

    model: str
    frequency: float
    gamma0: float
    dgamma: float
    ddelta: float
    phase: float
    periods: int
    window: int
    F2_mean: float
    F3_mean: float
    F2_1: complex
    F3_1: complex
    F2_harmonics: np.ndarray
    F3_harmonics: np.ndarray
    F2_residual: float
    energy: float
    periodicity: float
    stick_fraction: float
    history: dict = field(default_factory=dict, repr=False)

    @property
    def H22(self) -> complex:
        r""":math:`F_{2,1}/\Gamma_1`, N per unit creepage (needs ``dgamma != 0``)."""
        return self.F2_1 / (-1j * self.dgamma)

    @property
    def H23(self) -> complex:
        r""":math:`F_{2,1}/\Delta_1` with :math:`\Delta_1 = -i\Delta\delta e^{i\varphi}`, N/m (pure approach drive)."""
        return self.F2_1 / (-1j * self.ddelta * np.exp(1j * self.phase))

    @property
    def H33(self) -> complex:
        r""":math:`F_{3,1}/\Delta_1`, N/m (pure approach drive): the dynamic normal contact stiffness."""
        return self.F3_1 / (-1j * self.ddelta * np.exp(1j * self.phase))

    @property
    def thd(self) -> float:
        """Harmonic distortion of F2: rms of harmonics 2.. over the first, -."""
        h = self.F2_harmonics
        return float(np.sqrt(np.sum(h[1:] ** 2)) / h[0]) if h[0] > 0 else 0.0

    def to_row(self) -> dict:
        """Flat dictionary (floats) for a CSV row."""
        row = {k: getattr(self, k) for k in ("model", "frequency", "gamma0", "dgamma", "ddelta", "phase",
                                             "periods", "window", "F2_mean", "F3_mean", "F2_residual",
                                             "energy", "periodicity", "stick_fraction")}
        row.update(F2_1_re=self.F2_1.real, F2_1_im=self.F2_1.imag, F3_1_re=self.F3_1.real,
                   F3_1_im=self.F3_1.imag, thd=self.thd)
        return row


def analysis_grid(frequency: float, dt: float, min_window: int = MIN_WINDOW) -> tuple[int, int, float]:
    """(periods m, window n, frequency m/(n dt)) of the leakage-free window nearest ``frequency``.

    ``m = max(1, round(f min_window dt))``, the whole number of periods nearest ``min_window`` steps;
    ``n = round(m/(f dt))``, so ``|f_used/f - 1| <= 1/(2n)``.
    """
    f = v.positive("frequency", frequency)
    if f * dt >= 0.5:
        raise ValueError(f"frequency = {f!r} Hz is not allowed: must be below the Nyquist frequency "
                         f"1/(2 dt) = {0.5 / dt:.6g} Hz")
    m = max(1, int(round(f * min_window * dt)))
    n = int(round(m / (f * dt)))
    return m, n, m / (n * dt)


# -- the steppers: one model alone, (creepage, approach) in, (F1, F2, F3) out ----------------------------

class _ContactStepper:
    """Transient CONTACT on the squeal loop's grid (as :class:`kernels.squeal.steppers.ContactStepper`)."""

    def __init__(self, case, gamma0):
        from .contact import TransientContact, hertz_window

        g, m = case.geometry, case.material
        win = hertz_window(g.A, g.B, case.preload, m.G, m.nu)
        self.case, self.gamma0 = case, gamma0
        self.solver = TransientContact(g.A, g.B, m.G, m.nu, case.mu, case.dx, case.dx, win,
                                       friction=case.local_friction, speed=case.speed)
        r = self.solver.steady(load=case.preload, gx=case.gx, gy=gamma0, gw=case.gw)
        self.delta0 = r.approach
        self.F0 = np.array([r.F1, r.F2, r.F3])

    def step(self, dgy, delta):
        c = self.case
        r = self.solver.step(approach=delta, gx=c.gx, gy=self.gamma0, gw=c.gw, shift2=dgy * c.dx)
        return np.array([r.F1, r.F2, r.F3]), bool(np.any(r.stick))


class _FastsimStepper:
    """Transient FASTSIM on a fixed grid, Hertz ellipse following the load (as the squeal loop)."""

    NY = 20
    MARGIN = 1.2

    def __init__(self, case, gamma0):
        from .fastsim import fastsim_transient, transient_grid_shape
        from .hertz import hertz
        from .kalker import kalker_coefficients

        g, m = case.geometry, case.material
        self.case, self.gamma0, self._fs = case, gamma0, fastsim_transient
        self.hz = hertz(g.A, g.B, case.preload, m.G, m.nu)
        self.coeffs = kalker_coefficients(self.hz.a / self.hz.b, m.nu)[:3]
        self.xmax, self.ymax = self.MARGIN * self.hz.a, self.MARGIN * self.hz.b
        self.u = None
        for _ in range(transient_grid_shape(case.dx, self.xmax, self.NY)[1] + 1):
            F, _ = self._solve(case.preload, gamma0)
        self.delta0, self.F0 = self.hz.delta, F

    def _solve(self, N, gy):
        c, m = self.case, self.case.material
        scale = (N / c.preload) ** (1.0 / 3.0)
        a, b = self.hz.a * scale, self.hz.b * scale
        if a > self.xmax or b > self.ymax:
            raise ContactSolveError(f"FASTSIM: load {N:.6g} N grew the contact beyond its grid")
        r = self._fs(a, b, N, m.G, m.nu, c.mu, c.gx, gy, c.gw, c.dx, self.u, ny=self.NY, xmax=self.xmax,
                     ymax=self.ymax, coeffs=self.coeffs)
        self.u = r.u
        return np.array([r.F1, r.F2, N]), bool(np.any(r.adhesion))

    def step(self, dgy, delta):
        return self._solve(float(self.hz.load(delta)), self.gamma0 + dgy)


class _PointStepper:
    """SPOINT-type step with zero dynamics: the input is a prescribed relative displacement history."""

    def __init__(self, case, gamma0, model, calibration=None, friction=None):
        from .global_friction import friction_curve_for

        self.case, self.model = case, model
        self.friction = friction_curve_for(case) if friction is None else friction
        c0 = case.replace(gy=gamma0)
        if model == "spoint":
            from . import spoint as sp

            self.c = sp.spoint_constants(c0, np.zeros((2, 2)), self.friction)  # zero dynamics: g0 = 0
            self._step = lambda F, xp, h: sp.spoint_step(self.c, self.friction, F, xp, h)[:3]
            self.F0 = self.c.F_static.copy()
            self.delta0 = self.c.delta0
        else:
            from . import spoint_t as spt

            if calibration is None:
                raise ValueError("calibration = None is not allowed for model 'spoint-t': pass its tables, "
                                 "kernels.contact.spoint_t_calibration.calibration_for(case)")
            cal = calibration
            self.c = spt.constants(c0, cal, np.zeros((2, 2)), friction=self.friction)
            self._step = lambda F, xp, h: spt.step(self.c, F, xp, h)[:3]
            self.F0 = self.c.F_static.copy()
            self.delta0 = self.c.delta0
        self.F, self.x2, self.x = self.F0.copy(), 0.0, np.zeros(2)

    def step(self, dgy, delta):
        self.x2 += dgy * self.case.dx
        h = np.array([self.x2, self.delta0 - delta])
        F, x, s = self._step(self.F, self.x, h)
        self.F, self.x = F, x
        slip = float(np.hypot(*s))
        return F, bool(self.friction.value(slip) < (1.0 - 1e-3) * self.friction.mu_max)


def make_stepper(case, model: str, gamma0: float, *, calibration=None, friction=None):
    """The stepper of ``model`` for the contact of ``case`` rolling steadily at creepage ``gamma0``.

    Its ``step(dgy, delta)`` advances one step with lateral creepage ``gamma0 + dgy`` and approach
    ``delta`` (m) and returns ((F1, F2, F3) in N, adhesion anywhere); ``delta0`` is its static approach,
    ``F0`` its steady forces.
    """
    v.choice("model", model, RESPONSE_MODELS)
    if model == "contact":
        return _ContactStepper(case, gamma0)
    if model == "fastsim":
        return _FastsimStepper(case, gamma0)
    return _PointStepper(case, gamma0, model, calibration, friction)


def _harmonics(y, m, n_harm):
    """Complex amplitudes (phase re the window start) of harmonics 1..n_harm of a window of m periods,
    and the rms of everything that is neither the mean nor a harmonic."""
    n = len(y)
    Y = np.fft.rfft(y) * (2.0 / n)
    idx = m * np.arange(1, n_harm + 1)
    amps = np.array([Y[i] if i < len(Y) else 0.0 for i in idx], complex)
    others = np.ones(len(Y), bool)
    others[::m] = False  # the mean and every harmonic below Nyquist
    return amps, float(np.sqrt(0.5 * np.sum(np.abs(Y[others]) ** 2)))


def contact_response(case, model: str, frequency: float, dgamma: float = 0.0, *, gamma0: float | None = None,
                     ddelta: float = 0.0, phase: float = 0.0, settle: int | None = None,
                     min_window: int = MIN_WINDOW, calibration=None, friction=None,
                     keep_history: bool = False) -> ContactResponse:
    r"""Drive one contact model alone harmonically about its steady rolling state (module docstring).

    Parameters
    ----------
    case : kernels.params.Case
        The contact (geometry, material, preload, mu, speed, dx); ``case.gy`` is the default ``gamma0``.
    model : str
        ``"contact"``, ``"spoint"``, ``"fastsim"`` (transient) or ``"spoint-t"``.
    frequency : float
        Drive frequency, Hz, below the Nyquist frequency ``1/(2 dt)``; moved to the nearest leakage-free
        one (:func:`analysis_grid`, returned as ``.frequency``).
    dgamma : float
        Amplitude of the lateral creepage oscillation, -.
    gamma0 : float, optional
        Mean lateral creepage, -; default ``case.gy``.
    ddelta : float
        Amplitude of the approach oscillation, m, ``0 <= ddelta < 0.9 delta0`` (the contact stays closed).
    phase : float
        Phase of the approach oscillation ahead of the creepage one, rad.
    settle : int, optional
        Steps before the analysis window; default one window plus ``SETTLE_LENGTHS`` contact lengths, so
        that the window before the analysed one (the periodicity check) is past the start-up too.
    min_window : int
        Shortest analysis window, steps.
    calibration : SpointTCalibration, optional
        Required for ``"spoint-t"``: :func:`kernels.contact.spoint_t_calibration.calibration_for`.
    friction : FrictionCurve, optional
        For the point models; default :func:`kernels.contact.global_friction.friction_curve_for`.
    keep_history : bool
        Keep the window's histories in ``.history``.

    Returns
    -------
    ContactResponse
    """
    from .hertz import hertz

    model = v.choice("model", model, RESPONSE_MODELS)
    dgamma = v.real("dgamma", dgamma, lo=0.0, hi=1.0)
    gamma0 = case.gy if gamma0 is None else v.real("gamma0", gamma0, lo=-1.0, hi=1.0)
    g, mat = case.geometry, case.material
    hz = hertz(g.A, g.B, case.preload, mat.G, mat.nu)
    ddelta = v.real("ddelta", ddelta, lo=0.0, hi=0.9 * hz.delta, hi_open=True)
    phase = v.real("phase", phase)
    if dgamma == 0.0 and ddelta == 0.0:
        raise ValueError("dgamma = 0 and ddelta = 0 is not allowed: drive the creepage, the approach or both")
    min_window = v.integer("min_window", min_window, lo=8)
    dt = case.dt
    m, n, f = analysis_grid(frequency, dt, min_window)
    n_len = int(math.ceil(2.0 * hz.a / case.dx))
    settle = n + SETTLE_LENGTHS * n_len if settle is None else v.integer("settle", settle, lo=0)
    stepper = make_stepper(case, model, gamma0, calibration=calibration, friction=friction)
    total = settle + n
    k = np.arange(1, total + 1)  # the steady state is step 0
    wt = 2.0 * np.pi * f * dt * k
    dgy = dgamma * np.sin(wt)
    delta = stepper.delta0 + ddelta * np.sin(wt + phase)
    F = np.empty((total, 3))
    adh = np.empty(total, bool)
    for j in range(total):
        F[j], adh[j] = stepper.step(dgy[j], delta[j])
    win = slice(total - n, total)
    F2, F3 = F[win, 1], F[win, 2]
    h2, res2 = _harmonics(F2, m, N_HARMONICS)
    h3, _ = _harmonics(F3, m, N_HARMONICS)
    # phase reference t = 0 (the window starts at step k0, not at a period boundary)
    rot = np.exp(-1j * 2.0 * np.pi * f * dt * k[win][0] * np.arange(1, N_HARMONICS + 1))
    h2, h3 = h2 * rot, h3 * rot
    energy = float(np.sum(F2 * case.speed * dgy[win]) * dt / m)
    if total >= 2 * n:
        prev = F[total - 2 * n: total - n, 1]
        periodicity = float(np.max(np.abs(F2 - prev)) / max(abs(h2[0]), 1e-12 * case.preload))
    else:
        periodicity = float("nan")
    hist = {}
    if keep_history:
        hist = {"t": k[win] * dt, "gy": gamma0 + dgy[win], "delta": delta[win], "F1": F[win, 0], "F2": F2,
                "F3": F3}
    return ContactResponse(model=model, frequency=f, gamma0=gamma0, dgamma=dgamma, ddelta=ddelta, phase=phase,
                           periods=m, window=n, F2_mean=float(F2.mean()), F3_mean=float(F3.mean()),
                           F2_1=complex(h2[0]), F3_1=complex(h3[0]), F2_harmonics=np.abs(h2),
                           F3_harmonics=np.abs(h3), F2_residual=res2, energy=energy, periodicity=periodicity,
                           stick_fraction=float(np.mean(adh[win])), history=hist)


def step_response(case, model: str, dgamma: float, *, gamma0: float | None = None, n_steps: int | None = None,
                  calibration=None, friction=None) -> np.ndarray:
    r"""Small-signal step response of F2 to the lateral creepage about steady rolling at ``gamma0``.

    The creepage steps by :math:`\pm\Delta\gamma` at step 1 and stays; the central difference
    :math:`S_k = (F_2^{+}(k) - F_2^{-}(k))/(2\Delta\gamma)`, k = 1..``n_steps``, cancels the even-order
    terms of the nonlinear answer (N per unit creepage; :math:`S_\infty` = slope of the steady creep
    curve). Default ``n_steps``: 8 contact lengths.
    """
    from .hertz import hertz

    dgamma = v.positive("dgamma", dgamma)
    gamma0 = case.gy if gamma0 is None else v.real("gamma0", gamma0, lo=-1.0, hi=1.0)
    g, mat = case.geometry, case.material
    hz = hertz(g.A, g.B, case.preload, mat.G, mat.nu)
    n_len = int(math.ceil(2.0 * hz.a / case.dx))
    n_steps = 2 * SETTLE_LENGTHS * n_len if n_steps is None else v.integer("n_steps", n_steps, lo=1)
    out = []
    for sign in (1.0, -1.0):
        st = make_stepper(case, model, gamma0, calibration=calibration, friction=friction)
        out.append(np.array([st.step(sign * dgamma, st.delta0)[0][1] for _ in range(n_steps)]))
    return (out[0] - out[1]) / (2.0 * dgamma)


def frequency_response_from_step(S, frequencies, dt: float) -> np.ndarray:
    r"""Discrete-time frequency response from a step response ``S`` (:func:`step_response`).

    Impulse response :math:`h_0 = S_1`, :math:`h_j = S_{j+1} - S_j`, taken as zero after the record
    (so ``S`` must have settled), and :math:`H(\omega) = \sum_j h_j e^{-i\omega j\Delta t}`: for a
    linear, time-invariant model this is :attr:`ContactResponse.H22` of the same drive convention.
    """
    S = np.asarray(S, float)
    h = np.diff(S, prepend=0.0)
    w = 2.0 * np.pi * np.asarray(frequencies, float) * dt
    return np.exp(-1j * np.outer(w, np.arange(len(h)))) @ h


__all__ = ["ContactResponse", "RESPONSE_MODELS", "analysis_grid", "contact_response", "make_stepper",
           "step_response", "frequency_response_from_step"]
