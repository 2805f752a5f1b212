r"""Moving Green's functions of a rail from its wave expansion.

A rail model (Timoshenko beams in :mod:`kernels.dynamics.rail_beam`, or a waveguide FE model) gives the transfer
receptance as a sum of waves, time convention :math:`e^{i\omega t}`,

.. math::
    Y_{ij}(x, \omega) = \sum_r A_{r,ij}(\omega)\, e^{-i k_r(\omega) |x|}, \qquad \mathrm{Im}\,k_r < 0,

and the contact point moves with speed V, so the moving impulse response is :math:`h(Vs, s)` with
:math:`h(x, t) = \frac{1}{\pi}\mathrm{Re}\int_0^\infty Y(x, \omega) e^{i\omega t}\,\mathrm{d}\omega`.
In the sampling convention of :mod:`kernels.dynamics.greens` (force constant over a step)

.. math::
    g[m] = \int_{m\Delta t}^{(m+1)\Delta t} h(Vs, s)\,\mathrm{d}s
         = \frac{1}{\pi}\mathrm{Re}\int_0^\infty \sum_r A_r(\omega)\,
           \frac{e^{i\alpha_r (m+1)\Delta t} - e^{i\alpha_r m\Delta t}}{i\alpha_r}\,\mathrm{d}\omega,
    \qquad \alpha_r = \omega - k_r V,

where the s-integral is closed form (Pieringer's moving Green's function, paper ref. [3]).

Quadrature of the :math:`\omega`-integral (Filon type). On every interval of the frequency nodes the
smooth amplitude and the phase :math:`\alpha_r t` are interpolated linearly and the product
``(linear) * exp(linear)`` is integrated exactly, so the oscillation :math:`e^{i\omega t}` is integrated
exactly for every ``t``: the error is that of the linear interpolation of the amplitude, second order in
the node spacing h relative to the width of spectral features, and growing like :math:`(h t)^2` at late
times. Below :math:`\omega\Delta t = 1` the amplitude is
:math:`B_r = A_r (e^{i\alpha_r\Delta t} - 1)/(i\alpha_r)` (finite at :math:`\omega \to 0`, also for
``V = 0``), above it the two exponentials are integrated separately with amplitude
:math:`A_r/(i\alpha_r)`. Beyond the last node :math:`\omega_N` the amplitude is extrapolated as a power
law (its non-oscillating part, the only one that is not :math:`O(1/(\omega_N^2 t))`, in closed form, the
oscillating part to first order in :math:`1/(\omega_N t)`).

Measured errors (``tests/test_moving_green.py``): exact single-mode cases 2e-5 of max |g| on a fine grid;
the default :class:`kernels.dynamics.rail_beam.BeamRail` on :func:`frequency_grid` (1056 nodes at the default dt)
agrees with adaptive QUADPACK (QAWO) to 2e-5 of max |g| at early samples, and its relative L2 error over
2250 samples is 3e-4 (against a 4x finer grid); the error falls as h^2.

``V = 0`` needs no special case: it is the stationary point Green's function.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate as v


@dataclass(frozen=True, eq=False)
class WaveExpansion:
    r"""Transfer receptance as a sum of waves, :math:`Y_{ij}(x,\omega) = \sum_r A_{r,ij} e^{-i k_r |x|}`.

    Parameters
    ----------
    omega : array (n_w,)
        Angular frequencies, rad/s, > 0 and strictly increasing.
    k : complex array (n_w, n_r)
        Wavenumbers, 1/m, chosen so that :math:`e^{-ikx}` decays for x > 0 (``Im k <= 0``).
    A : complex array (n_w, n_r, n, n)
        Wave amplitudes of the receptance, m/N (time convention :math:`e^{i\omega t}`).
    directions : tuple of int
        Physical directions of the rows/columns (2 = lateral, 3 = vertical).
    """

    omega: np.ndarray
    k: np.ndarray
    A: np.ndarray
    directions: tuple = (2, 3)

    def __post_init__(self):
        d = tuple(self.directions)
        for j in d:
            v.choice("WaveExpansion.directions", j, (1, 2, 3))
        w = v.array("WaveExpansion.omega", self.omega, shape=(None,), lo=0.0, lo_open=True)
        if len(w) < 1 or np.any(np.diff(w) <= 0):
            raise ValueError(f"WaveExpansion.omega = {w[:4]!r}... is not allowed: must hold strictly "
                             "increasing frequencies")
        k = v.array("WaveExpansion.k", self.k, shape=(len(w), None), dtype=complex)
        A = v.array("WaveExpansion.A", self.A, shape=(len(w), k.shape[1], len(d), len(d)), dtype=complex)
        worst = k.imag.max() if k.size else 0.0
        if worst > 1e-12 * max(1.0, np.abs(k).max()):
            raise ValueError(f"WaveExpansion.k has Im k = {worst:.3g} > 0: waves must decay away from the "
                             "load (Im k <= 0)")
        for name, a in (("omega", w), ("k", k), ("A", A)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "directions", d)

    @property
    def n_waves(self) -> int:
        return self.k.shape[1]

    def receptance(self, x=0.0) -> np.ndarray:
        """Transfer receptance Y_ij(x, omega) at distance ``x`` (m), shape (n_w, n, n), m/N."""
        x = abs(v.real("x", x))
        return np.einsum("wr,wrij->wij", np.exp(-1j * self.k * x), self.A)


def frequency_grid(dt: float, *, f_fine: float = 1.0, rel: float = 1e-2, omega_max_dt: float = 300.0):
    """Frequency nodes for :func:`moving_green`, rad/s.

    Uniform spacing ``2 pi f_fine`` up to where the relative spacing reaches ``rel``, then geometric with
    ratio ``1 + rel`` up to ``omega_max_dt / dt``; the first node is tiny (1e-3 rad/s), because the
    interval below it is integrated with a constant amplitude.

    Parameters
    ----------
    dt : float
        Time step, s.
    f_fine : float
        Absolute node spacing at low frequency, Hz (resolves resonances of width >> f_fine).
    rel : float
        Relative node spacing at high frequency.
    omega_max_dt : float
        Highest node times dt.
    """
    dt = v.positive("dt", dt)
    h = 2 * np.pi * v.positive("f_fine", f_fine)
    rel = v.real("rel", rel, lo=0.0, hi=0.5, lo_open=True)
    w_top = v.positive("omega_max_dt", omega_max_dt) / dt
    w_switch = h / rel
    low = np.arange(h, min(w_switch, w_top), h)
    start = low[-1] if len(low) else h
    n_geo = max(int(np.ceil(np.log(w_top / start) / np.log1p(rel))), 1)
    high = start * (1 + rel) ** np.arange(1, n_geo + 1)
    return np.concatenate([[1e-3], low, high])


def _phi1(z):
    r""":math:`(e^z - 1)/z`, stable at small z."""
    z = np.asarray(z, dtype=complex)
    small = np.abs(z) < 1e-3
    zz = np.where(small, 1.0, z)
    return np.where(small, 1 + z / 2 + z * z / 6, np.expm1(zz) / zz)


def _filon(omega, P, alpha, times, lead=True):
    r""":math:`\int_0^{\omega_N} \sum_r P_r(\omega) e^{i\alpha_r(\omega) t}\,d\omega` for every t.

    ``P`` (n_w, n_r, n, n) and ``alpha`` (n_w, n_r) are interpolated linearly between nodes, the
    exponential of the linear phase is integrated exactly,
    :math:`\int_0^1 (P_a + (P_b - P_a)u) e^{\Phi_a + \Delta u} du` with :math:`\Delta = \Phi_b - \Phi_a`;
    with ``lead`` the interval below the first node is added with P and alpha constant.
    Returns (n_t, n, n) complex.
    """
    h = np.diff(omega)[:, None]
    live = np.any(P != 0, axis=(0, 2, 3))          # skip waves that carry nothing (e.g. other direction)
    P, alpha = P[:, live], alpha[:, live]
    dalpha = np.diff(alpha, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_da = np.where(dalpha != 0, 1.0 / (1j * np.where(dalpha != 0, dalpha, 1.0)), 0.0)
    out = np.empty((len(times), P.shape[2], P.shape[3]), dtype=complex)
    Pm = P.reshape(P.shape[0] * P.shape[1], -1)
    chunk = max(1, int(1e6 // max(1, P.shape[0] * P.shape[1])))
    times = np.asarray(times, dtype=float)
    step = times[1] - times[0] if len(times) > 1 else 0.0
    uniform = len(times) > 1 and np.allclose(np.diff(times), step, rtol=1e-12, atol=0.0)
    if uniform:  # e^{i a (t0 + j dt)} = e^{i a t0} e^{i a j dt}: one exp table instead of one per chunk
        Zp = np.exp(1j * alpha[None] * (np.arange(min(chunk, len(times))) * step)[:, None, None])
    for c0 in range(0, len(times), chunk):
        t = times[c0:c0 + chunk][:, None, None]
        if uniform:
            E = np.exp(1j * alpha * times[c0])[None] * Zp[:len(t)]
        else:
            E = np.exp(1j * alpha[None] * t)          # (n_t, n_w, n_r)
        Ea, Eb = E[:, :-1], E[:, 1:]
        D = 1j * dalpha[None] * t
        small = D.real ** 2 + D.imag ** 2 < 0.0025
        with np.errstate(divide="ignore"):
            invD = inv_da[None] * np.where(t > 0, 1.0 / np.where(t > 0, t, 1.0), 0.0)
        # closed forms of E_a phi_2 and E_a (phi_1 - phi_2), with E_a e^Delta = E_b (no extra exp)
        wb = (Eb * (D - 1.0) + Ea) * invD * invD
        wa = (Eb - Ea) * invD - wb
        if small.any():
            d = D[small]
            s2 = 0.5 + d / 3 + d ** 2 / 8 + d ** 3 / 30 + d ** 4 / 144 + d ** 5 / 840
            s1 = 1 + d / 2 + d ** 2 / 6 + d ** 3 / 24 + d ** 4 / 120 + d ** 5 / 720
            ea = Ea[small]
            wb[small] = ea * s2
            wa[small] = ea * (s1 - s2)
        W = np.zeros_like(E)
        W[:, :-1] += h * wa
        W[:, 1:] += h * wb
        if lead:
            W[:, 0] += omega[0] * E[:, 0]
        out[c0:c0 + chunk] = (W.reshape(len(t), -1) @ Pm).reshape(len(t), *P.shape[2:])
    return out


def _tail(omega, F, alpha, times):
    r"""Integral beyond the last node of :math:`\sum_r F_r e^{i\alpha_r t}` for power-law amplitudes.

    :math:`F \approx F_N (\omega_N/\omega)^p` with p from the last two nodes (clamped to [1.5, 4]);
    t = 0: :math:`F_N\omega_N/(p-1)`; t > 0: first term of integration by parts,
    :math:`i F_N e^{i\alpha_N t}/(\alpha'_N t)`.
    """
    wN, w1 = omega[-1], omega[-2]
    out = np.zeros((len(times), F.shape[2], F.shape[3]), dtype=complex)
    FN, F1 = F[-1].sum(axis=0), F[-2].sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(np.abs(F1) / np.abs(FN)) / np.log(wN / w1)
    p = np.clip(np.nan_to_num(p, nan=2.0, posinf=4.0, neginf=1.5), 1.5, 4.0)
    dalpha = (alpha[-1] - alpha[-2]) / (wN - w1)      # (n_r,)
    for it, t in enumerate(times):
        if t == 0:
            out[it] = FN * wN / (p - 1.0)
        else:
            out[it] = np.einsum("r,rij->ij", 1j * np.exp(1j * alpha[-1] * t) / (dalpha * t), F[-1])
    return out


def moving_green(waves: WaveExpansion, V: float, dt: float, n: int) -> np.ndarray:
    r"""Moving Green's function :math:`g_{ij}[m]`, m = 0..n-1, of a rail, m/N.

    .. math::
        g[m] = \int_{m\Delta t}^{(m+1)\Delta t} h(x = Vs, s)\,\mathrm{d}s, \qquad
        h(x, t) = \frac{1}{\pi}\mathrm{Re}\int_0^\infty Y(x, \omega) e^{i\omega t}\,\mathrm{d}\omega,

    the response at the contact point, which has moved ``V s`` in time ``s``, to a unit force held over
    one step where the contact was at the start of that step (Pieringer 2014; paper eq. 2.1). Quadrature
    and its error: see the module docstring; accuracy depends on ``waves.omega`` (use
    :func:`frequency_grid`, whose top node is 300/dt).

    Parameters
    ----------
    waves : WaveExpansion
        Wave expansion of the rail's transfer receptance on a frequency grid.
    V : float
        Speed of the contact point along the rail, m/s (>= 0; 0 gives the stationary point response).
    dt : float
        Time step, s.
    n : int
        Number of samples.

    Returns
    -------
    ndarray (n, ni, nj)
        Discrete moving Green's function, m/N, in the convention of :mod:`kernels.dynamics.greens`.
    """
    if not isinstance(waves, WaveExpansion):
        raise ValueError(f"waves = {type(waves).__name__} is not allowed: must be a WaveExpansion")
    V = v.real("V", V, lo=0.0)
    dt = v.positive("dt", dt)
    n = v.integer("n", n, lo=1)
    w, k, A = waves.omega, waves.k, waves.A
    alpha = w[:, None] - k * V
    t = np.arange(n + 1) * dt
    nl = int(np.count_nonzero(w * dt <= 1.0))
    if nl < 2 or w[-1] * dt < 10.0:
        raise ValueError(f"waves.omega = [{w[0]:.4g} .. {w[-1]:.4g}] rad/s is not allowed: needs >= 2 nodes "
                         f"below 1/dt = {1 / dt:.4g} rad/s and must reach >= 10/dt (frequency_grid: 300/dt)")
    # low band, w dt <= 1: amplitude B = A (e^{i a dt} - 1)/(i a), finite as a -> 0
    B = A[:nl] * (dt * _phi1(1j * alpha[:nl] * dt))[:, :, None, None]
    g = _filon(w[:nl], B, alpha[:nl], t[:-1]).real / np.pi
    # high band: G(t) = int A/(i a) e^{i a t} dw, g[m] = G(t_{m+1}) - G(t_m)
    wh, ah = w[nl - 1:], alpha[nl - 1:]
    F = A[nl - 1:] / (1j * ah)[:, :, None, None]
    G = _filon(wh, F, ah, t, lead=False) + _tail(wh, F, ah, t)
    g += np.diff(G.real, axis=0) / np.pi
    return g
