r"""The rail's velocity at the contact over a window, from the window's contact forces and the rail's
discrete Green's function (loop-free: its transfer function at the window's FFT bins and Parseval).

Used by :func:`kernels.sound.rail.rail_sound`; model and measured leakage: ``docs/sound_model.md``.
"""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ..dynamics.greens import ExponentialGreen


def transfer_function(green: ExponentialGreen, n: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Discrete transfer function of an :class:`~kernels.dynamics.greens.ExponentialGreen` at the
    ``n``-point rFFT bins, :math:`\omega_j = 2\pi j/(n\Delta t)`, shape (n//2 + 1, ni, nj), m/N:

    .. math::
        H(\omega) = \sum_{m\ge 0} g[m]\,e^{-i\omega m\Delta t}
                  = D + \sum_p\Big[\frac{R_p}{2(1 - z_p e^{-i\omega\Delta t})}
                  + \frac{\bar R_p}{2(1 - \bar z_p e^{-i\omega\Delta t})}\Big]

    (the z-transform of :math:`g[m] = \mathrm{Re}\sum_p R_p z_p^m + D\delta_{m0}`, geometric series,
    :math:`|z_p| < 1`). Returns ``(f, H)``, f in Hz.
    """
    n = v.integer("n", n, lo=2)
    f = np.fft.rfftfreq(n, green.dt)
    e = np.exp(-2j * np.pi * f * green.dt)[:, None]  # e^{-i w dt}
    z = green.z[None, :]
    H = (np.einsum("wp,pij->wij", 0.5 / (1 - z * e), green.R)
         + np.einsum("wp,pij->wij", 0.5 / (1 - np.conj(z) * e), np.conj(green.R)) + green.D)
    return f, H


def rail_velocity_spectrum(rail_green: ExponentialGreen, F_window, dt: float):
    r"""Mean-square rail velocity at the contact per rFFT bin of the window, (..., n//2 + 1, 2), m^2/s^2.

    The window (n samples) is taken as one period of a periodic force (circular convolution); the
    displacement per bin is :math:`X = H F` (:func:`transfer_function`), the velocity the backward
    difference of the sampled displacement, :math:`V = (1 - e^{-i\omega\Delta t}) X/\Delta t`, and by
    Parseval :math:`\frac1n\sum_k v_k^2 = \sum_j c_j |V_j|^2/n^2` (``c_j`` = 2 for the bins that stand
    for a ± pair, 1 for DC and an even n's Nyquist bin). The DC bin carries nothing (backward difference):
    the static deflection does not radiate and the force's mean drops out. Leakage: the true response in
    the window also holds the transient of the forces before it and lacks the wrap-around of its end;
    that error grows with the rail's memory (its Green's function's decay times) over the window length.
    Measured for the default WFE rail and the 1000-sample window (36 ms): 0.05-0.6 % in the mean square
    (< 0.03 dB), ``tests/test_sound_rail.py``, ``docs/sound_model.md``.

    Parameters
    ----------
    rail_green : ExponentialGreen
        The rail's discrete Green's function of the time loop (``Dynamics.rail``), directions (2, 3).
    F_window : array (..., n, 2)
        Contact forces over the window, N, directions (2, 3) (on the wheel or on the rail: the sign
        does not enter a mean square).
    dt : float
        Time step, s; must equal ``rail_green.dt``.

    Returns
    -------
    f : (n//2 + 1,) Hz; ms : (..., n//2 + 1, 2) m^2/s^2, summing over bins to :func:`rail_velocity_ms`.
    """
    if not isinstance(rail_green, ExponentialGreen):
        raise ValueError(f"rail_green = {rail_green!r} is not allowed: must be an ExponentialGreen")
    if rail_green.directions != (2, 3):
        raise ValueError(f"rail_green.directions = {rail_green.directions} is not allowed: must be (2, 3)")
    dt = v.positive("dt", dt)
    if not np.isclose(dt, rail_green.dt, rtol=1e-12, atol=0.0):
        raise ValueError(f"dt = {dt!r} is not allowed: must equal the Green's function's dt {rail_green.dt}")
    F = np.asarray(F_window, dtype=float)
    if F.ndim < 2 or F.shape[-1] != 2 or F.shape[-2] < 2:
        raise ValueError(f"F_window has shape {F.shape}, not allowed: must be (..., n >= 2, 2) (directions 2, 3)")
    F = v.array("F_window", F)
    n = F.shape[-2]
    f, H = transfer_function(rail_green, n)
    # mean removed first (it drops out of the velocity anyway): keeps the static preload's rounding out. On a
    # copy with the window's axis last (contiguous rows for the sums, the FFT and _apply's planes): the mean
    # summed left to right, as F.mean(axis=-2) sums it, so bitwise as before, in half the time on a batch's
    # strided force records (issue 32)
    X = np.ascontiguousarray(np.moveaxis(F, -2, -1))  # (..., 2, n)
    X = X - np.cumsum(X, axis=-1)[..., -1:] / n
    Fw = np.moveaxis(np.fft.rfft(X, axis=-1), -1, -2)  # (..., n_bins, 2)
    D = (1 - np.exp(-2j * np.pi * f * dt)) / dt
    V = D[:, None] * _apply(H, Fw)
    c = np.full(len(f), 2.0)
    c[0] = 1.0
    if n % 2 == 0:
        c[-1] = 1.0
    return f, c[:, None] * np.abs(V) ** 2 / n ** 2


def _apply(H, Fw) -> np.ndarray:
    r""":math:`X_i = \sum_j H_{ij} F_j` per bin, ``H`` (n_bins, 2, 2), ``Fw`` (..., n_bins, 2) complex: the
    products and sums of ``np.einsum("wij,...wj->...wi", H, Fw)`` in the same order, in real arithmetic
    on contiguous planes (bitwise equal to it, 5-7x faster: the einsum's broadcast loop over the leading
    axes was half of the rail sound's time in a batch, issue 32)."""
    Fr = [np.ascontiguousarray(Fw[..., j].real) for j in range(2)]
    Fi = [np.ascontiguousarray(Fw[..., j].imag) for j in range(2)]
    out = np.empty(Fw.shape, complex)
    for i in range(2):
        Hr, Hi = H[:, i].real.copy(), H[:, i].imag.copy()
        out[..., i].real = (Hr[:, 0] * Fr[0] - Hi[:, 0] * Fi[0]) + (Hr[:, 1] * Fr[1] - Hi[:, 1] * Fi[1])
        out[..., i].imag = (Hr[:, 0] * Fi[0] + Hi[:, 0] * Fr[0]) + (Hr[:, 1] * Fi[1] + Hi[:, 1] * Fr[1])
    return out


def rail_velocity_ms(rail_green: ExponentialGreen, F_window, dt: float) -> np.ndarray:
    """Window mean-square rail velocity at the contact, (..., 2) for directions (2, 3), m^2/s^2
    (:func:`rail_velocity_spectrum` summed over the bins)."""
    return rail_velocity_spectrum(rail_green, F_window, dt)[1].sum(axis=-2)
