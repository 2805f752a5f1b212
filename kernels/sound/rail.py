r"""The rail as a line source: sound power from its velocity at the contact and the decay of its waves.

A wave excited at the contact decays along the rail as :math:`e^{-\beta|x|}` (amplitude decay rate
:math:`\beta` in Np/m; the track decay rate in dB/m is :math:`\Delta = 20\log_{10}(e)\,\beta = 8.686\beta`).
With the radiation efficiency :math:`\sigma` of the rail section per unit radiating perimeter :math:`P`
(the rail surface in air: the outline less the foot underside on the pad), the power radiated by both
sides of the contact is (Thompson, *Railway Noise and Vibration*, Elsevier 2009, Ch. 6, the TWINS rail
model, there with one wave per direction):

.. math::
    W = \rho_0 c_0\,\sigma P\,\langle v_0^2\rangle\int_{-\infty}^{\infty} e^{-2\beta|x|}\,dx
      = \frac{\rho_0 c_0\,\sigma P\,\langle v_0^2\rangle}{\beta},

:math:`\langle v_0^2\rangle` the time mean-square velocity of the rail at the contact (m^2/s^2). (Written
with one side only, :math:`\int_0^\infty`, it is :math:`\rho_0 c_0\sigma P\langle v_0^2\rangle/(2\beta)`:
3 dB less.) Decision and numbers for the default case: ``docs/sound_model.md``.

Per case (:func:`rail_sound`): the rail velocity at the contact comes from the window's contact forces
through the rail's discrete Green's function (:mod:`kernels.sound.rail_velocity`, periodic window), and the
power is summed over the window's FFT bins, each bin with the decay rate at its own frequency
(:func:`decay_rates`; interpolated on the waveguide's own wave-solution grid, closed form for the beam),
with :math:`\sigma = 1`: an upper bound.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .. import _validate as v
from ..dynamics.greens import ExponentialGreen
from .rail_velocity import rail_velocity_spectrum
from .power import W_REF, a_weighting, level
from .radiation import C_AIR, RHO_AIR

#: scalar rail sound metrics, {name: (units, long name)}, in the style of kernels.squeal.metrics.METRICS
RAIL_SOUND_METRICS = {
    "L_W_rail_max": ("dB re 1e-12 W", "rail sound power level, upper bound (radiation efficiency 1), "
                                      "both sides of the contact"),
    "L_WA_rail_max": ("dB(A) re 1e-12 W", "A-weighted rail sound power level, upper bound (radiation "
                                          "efficiency 1, IEC 61672-1 per FFT bin)"),
    "W_rail_max": ("W", "rail sound power, upper bound (radiation efficiency 1)"),
    "rail_v2_lateral": ("m^2/s^2", "mean-square lateral rail velocity at the contact over the window"),
    "rail_v2_vertical": ("m^2/s^2", "mean-square vertical rail velocity at the contact over the window"),
    "rail_sound_frequency": ("Hz", "frequency of the FFT bin of largest A-weighted rail sound power "
                                   "(0.0 without power)"),
}


def rail_sound_power(v0_ms, decay_rate, perimeter: float, sigma=1.0, *, rho0: float = RHO_AIR,
                     c0: float = C_AIR) -> np.ndarray:
    r"""Sound power of the rail, W: :math:`\rho_0 c_0\sigma P\langle v_0^2\rangle/\beta` (module docstring).

    Parameters
    ----------
    v0_ms : array_like
        Time mean-square rail velocity at the contact, m^2/s^2 (>= 0).
    decay_rate : array_like
        Amplitude decay rate beta of the wave along the rail, Np/m (> 0).
    perimeter : float
        Radiating perimeter of the rail section, m.
    sigma : array_like
        Radiation efficiency of the rail section (0..1; 1 is the upper bound).
    """
    ms = v.array("v0_ms", v0_ms, lo=0.0)
    beta = v.array("decay_rate", decay_rate, lo=0.0, lo_open=True)
    P = v.positive("perimeter", perimeter)
    s = v.array("sigma", sigma, lo=0.0, hi=1.0)
    return rho0 * c0 * s * P * ms / beta


def radiating_perimeter(section) -> float:
    """Perimeter of the rail outline (``RailSection.outline``) less the foot underside on the pad, m."""
    p = np.asarray(section.outline())
    edges = np.roll(p, -1, axis=0) - p
    return float(np.linalg.norm(edges, axis=1).sum() - section.foot_width)


def effective_decay_rate(k, a) -> np.ndarray:
    r"""Decay rate (Np/m) of the single wave with the same :math:`\int|Y|^2dx` as a sum of waves.

    For the point-to-transfer receptance :math:`Y(x) = \sum_r a_r e^{-ik_r|x|}` (``Im k_r < 0``) the
    track decay rate of EN 15461 in continuous form,

    .. math::
        \beta = \frac{|Y(0)|^2}{2\int_0^\infty |Y(x)|^2\,dx},\qquad
        \int_0^\infty |Y|^2 dx = \sum_{r,s}\frac{a_r a_s^*}{i(k_r - k_s^*)},

    which makes :func:`rail_sound_power` exact for a rail whose vibration along its length follows the
    transfer receptance from the contact. ``k`` (..., r) 1/m, ``a`` (..., r) m/N (any common unit).
    """
    k = np.asarray(k, dtype=complex)
    a = np.asarray(a, dtype=complex)
    if k.shape != a.shape:
        raise ValueError(f"k has shape {k.shape} and a {a.shape}: they must match")
    if np.any(k.imag >= 0):
        raise ValueError("k has entries with Im k >= 0: every wave must decay (Im k < 0)")
    cross = a[..., :, None] * np.conj(a)[..., None, :] / (1j * (k[..., :, None] - np.conj(k)[..., None, :]))
    return np.abs(a.sum(axis=-1)) ** 2 / (2 * np.real(cross.sum(axis=(-2, -1))))


def rail_decay_rates(rail, f) -> np.ndarray:
    """Effective decay rates (Np/m), (n_f, 2) for directions (2, 3), of a waveguide rail
    (:class:`kernels.dynamics.rail_wfe.WFERail`) at frequencies ``f`` (Hz, > 0, increasing), from its
    wave expansion (:meth:`WFERail.waves`) and :func:`effective_decay_rate` of the point receptances."""
    f = v.array("f", np.atleast_1d(f), shape=(None,), lo=0.0, lo_open=True)
    w = rail.waves(2 * np.pi * f)
    return np.stack([effective_decay_rate(w.k, w.A[:, :, d, d]) for d in range(2)], axis=-1)


def decay_rates(rail, f) -> np.ndarray:
    r"""Effective decay rates (Np/m), (n_f, 2) for directions (2, 3), of either rail model at ``f`` (Hz).

    * :class:`~kernels.dynamics.rail_beam.BeamRail`: :func:`effective_decay_rate` of its closed-form waves,
      directly at ``f`` (microseconds per frequency).
    * :class:`~kernels.dynamics.rail_wfe.WFERail`: one eigenproblem per frequency costs 0.05-0.14 s, too
      much for every FFT bin of thousands of cases; instead :func:`effective_decay_rate` on the nodes of
      the rail's own wave solutions (:meth:`WFERail.wave_solutions`, refined where the receptance varies
      fast, cached on disk and needed by the rail's Green's function anyway), cached per rail in memory,
      and linearly interpolated in (log f, log beta) between them (error measured in the tests).

    ``f`` > 0 and within the rail's frequency range; returns an array even for scalar ``f``.
    """
    from ..dynamics.rail_beam import BeamRail
    from ..dynamics.rail_wfe import WFERail

    f = v.array("f", np.atleast_1d(f), lo=0.0, lo_open=True)
    if isinstance(rail, BeamRail):
        fu, back = np.unique(f.ravel(), return_inverse=True)  # waves() takes increasing frequencies
        w = rail.waves(2 * np.pi * fu)
        beta = np.stack([effective_decay_rate(w.k[:, 2 * d:2 * d + 2], w.A[:, 2 * d:2 * d + 2, d, d])
                         for d in range(2)], axis=-1)
        return beta[back].reshape(f.shape + (2,))
    if isinstance(rail, WFERail):
        fg, log_beta = _wfe_decay_table(rail)
        if f.max() > fg[-1]:
            raise ValueError(f"f = {f.max():g} Hz is not allowed: the rail's wave solutions end at {fg[-1]:g} Hz")
        lf = np.log(f.ravel())
        beta = np.stack([np.exp(np.interp(lf, np.log(fg), log_beta[:, d])) for d in range(2)], axis=-1)
        return beta.reshape(f.shape + (2,))
    raise ValueError(f"rail = {rail!r} is not allowed: must be a BeamRail or a WFERail")


#: the default waveguide rail's decay-rate table (contact on the crown), shipped: on a fresh machine its wave
#: solutions cost about 52 s of CPU, which the shipped Green's functions otherwise spare a sweep
DEFAULT_DECAY_PATH = Path(__file__).parents[1] / "data" / "wfe_rail_decay.npz"


@functools.lru_cache(maxsize=8)
def _wfe_decay_table(rail):
    """(f Hz, log beta (n_f, 2)) on the nodes of the waveguide's wave solutions (the default rail's shipped)."""
    from ..dynamics.rail_wfe import WFERail

    if rail == WFERail() and DEFAULT_DECAY_PATH.exists():
        from ..shipped import checked  # a damaged shipped file fails here, named
        with np.load(checked(DEFAULT_DECAY_PATH)) as d:
            return d["frequency_hz"], d["log_decay_rate"]
    return _computed_decay_table(rail)


def _computed_decay_table(rail):
    w = rail.wave_solutions()
    beta = np.empty((len(w.omega), 2))
    for d in range(2):
        a = w.A[:, :, d, d]
        keep = np.any(a != 0, axis=0)  # waves that never move this direction add nothing (r^2 cost)
        for i in range(0, len(w.omega), 128):  # chunks bound the (n_f, r, r) memory
            beta[i:i + 128, d] = effective_decay_rate(w.k[i:i + 128, keep], a[i:i + 128, keep])
    return w.omega / (2 * np.pi), np.log(beta)


def write_default_decay_table(path=None) -> Path:
    """Write the default waveguide rail's decay-rate table (:func:`decay_rates`' nodes) to ``path``
    (default :data:`DEFAULT_DECAY_PATH`)."""
    from ..dynamics.rail_wfe import WFERail

    path = Path(path or DEFAULT_DECAY_PATH)
    f, log_beta = _computed_decay_table(WFERail())
    np.savez(path, frequency_hz=f, log_decay_rate=log_beta,
             description="effective decay rates of the default waveguide rail (contact on the crown) on the nodes "
                         "of its wave solutions, directions (2, 3), natural log of Np/m (curve-squeal)",
             generator="kernels.sound.rail.write_default_decay_table")
    from ..shipped import record  # the manifest follows a regenerated shipped file
    record(path, "kernels.sound.rail.write_default_decay_table()")
    return path


def rail_perimeter(rail) -> float:
    """Radiating perimeter of the rail model's section, m: the waveguide's own section; the beam has no
    outline, so the default :class:`~kernels.dynamics.rail_section.RailSection` (same 50 kg/m class)."""
    from ..dynamics.rail_section import RailSection

    section = getattr(rail, "section", None)
    return radiating_perimeter(section if section is not None else RailSection())


def rail_sound(rail, rail_green: ExponentialGreen, F_window, dt: float, *, sigma: float = 1.0) -> dict:
    r"""Rail sound power of one or many cases as a line source, summed over the window's FFT bins.

    .. math::
        W = \rho_0 c_0\,\sigma P\sum_j\sum_{d=2,3}\frac{\langle v^2\rangle_{j,d}}{\beta_d(f_j)}, \qquad
        W_A = \rho_0 c_0\,\sigma P\sum_j 10^{A(f_j)/10}\sum_d\frac{\langle v^2\rangle_{j,d}}{\beta_d(f_j)},

    :math:`\langle v^2\rangle_{j,d}` from :func:`~kernels.sound.rail_velocity.rail_velocity_spectrum`,
    :math:`\beta_d` from :func:`decay_rates`, :math:`P` from :func:`rail_perimeter`, lateral and vertical
    motion radiating with the same perimeter and efficiency. Per bin rather than at the dominant frequency of F2: the
    rail velocity need not peak there (case 5, SPOINT: F2 peaks at 889 Hz, the rail velocity at 445 Hz),
    and the decay rate and the A-weighting vary across the bins that carry the power.

    Parameters
    ----------
    rail : BeamRail or WFERail
        The case's rail model (``kernels.dynamics.rails.rail_for(case)``).
    rail_green : ExponentialGreen
        Its discrete Green's function on the case's time grid (``Dynamics.rail``).
    F_window : array (..., n, 2)
        Contact forces over the metric window, N, directions (2, 3).
    dt : float
        Time step, s.
    sigma : float
        Radiation efficiency of the rail section (default 1: the upper bound the metric names say).

    Returns
    -------
    dict of the :data:`RAIL_SOUND_METRICS` over the leading axes of ``F_window``: levels are -inf and
    ``rail_sound_frequency`` 0.0 Hz for zero velocity (never NaN).
    """
    s = v.real("sigma", sigma, lo=0.0, hi=1.0)
    f, ms = rail_velocity_spectrum(rail_green, F_window, dt)
    beta = decay_rates(rail, np.maximum(f, f[1]))  # DC bin: ms is exactly 0 there
    coef = RHO_AIR * C_AIR * s * rail_perimeter(rail)
    Wj = coef * (ms / beta).sum(axis=-1)  # (..., n_bins)
    with np.errstate(divide="ignore"):
        aw = 10 ** (a_weighting(f) / 10)
    WAj = Wj * aw
    W = Wj.sum(axis=-1)
    WA = WAj.sum(axis=-1)
    return {
        "L_W_rail_max": level(W, W_REF),
        "L_WA_rail_max": level(WA, W_REF),
        "W_rail_max": W,
        "rail_v2_lateral": ms[..., 0].sum(axis=-1),
        "rail_v2_vertical": ms[..., 1].sum(axis=-1),
        "rail_sound_frequency": np.where(WA > 0, f[np.argmax(WAj, axis=-1)], 0.0),
    }
