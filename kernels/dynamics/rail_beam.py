r"""Continuously supported rail as Timoshenko beams on a rail-pad layer, vertical and lateral.

Per direction (lateral 2, vertical 3, uncoupled: lateral/torsion coupling through the head offset is
**not** modelled, so :math:`Y_{23} = 0`), displacement w and cross-section rotation :math:`\psi` obey,
time convention :math:`e^{i\omega t}` (Timoshenko beam on a Winkler layer; Thompson, *Railway Noise and
Vibration*, 2009, sec. 3.3)

.. math::
    \kappa G A (w'' - \psi') + \rho A \omega^2 w - s(\omega) w = -F\delta(x), \qquad
    E I \psi'' + \kappa G A (w' - \psi) + \rho I \omega^2 \psi = 0,

with :math:`s(\omega)` the pad stiffness per length (complex, damped). Waves :math:`e^{-ikx}` satisfy

.. math::
    k^4 - \Big(\frac{\rho I\omega^2}{EI} + \frac{q}{\kappa GA}\Big) k^2 - \frac{q\,r}{\kappa GA\,EI} = 0,
    \quad q = \rho A\omega^2 - s, \quad r = \kappa GA - \rho I\omega^2,

two roots :math:`k_1^2, k_2^2`; each ``k`` is taken with ``Im k < 0`` (decay for x > 0). Closing the
inverse wavenumber transform of :math:`\hat w = -F P_2(k)/\det(k)`, :math:`P_2 = -EIk^2 - r`, in the lower
half plane gives the transfer receptance

.. math::
    Y(x,\omega) = \sum_{r=1}^{2} A_r e^{-ik_r|x|}, \qquad
    A_r = \frac{i P_2(k_r)}{2\,\kappa GA\,EI\,k_r\,(k_r^2 - k_s^2)}, \ s \ne r.

Euler-Bernoulli limit (:math:`\kappa GA\to\infty`, :math:`\rho I\to 0`): :math:`k^4 = q/EI`,
:math:`A_r = -i/(2EIk_r(k_r^2 - k_s^2))`, static point receptance :math:`1/(8EI\beta^3)`,
:math:`\beta^4 = s/(4EI)`.

Default section: a 50 kg/m BV50-like rail (assumption: values of the UIC 50 / 49-50 kg/m class, EN 13674-1
tables; shear coefficients as Thompson 2009 uses for flat-bottom rails: 0.4 vertical, 0.5 lateral).
Support: the pad on a rigid base (no sleeper/ballast layer: a documented choice, as the seed's
continuously supported rail); the pad mass (0.014 kg/m) is neglected.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as v
from .expfit import fit_exponentials
from .greens import ExponentialGreen
from .moving_green import WaveExpansion, frequency_grid, moving_green
from ..params import SEED_PAD_LOSS_FACTOR, SEED_PAD_MODULUS, Material

THEORIES = ("timoshenko", "euler-bernoulli")
DAMPING = ("viscous", "hysteretic")


@dataclass(frozen=True)
class RailPad:
    r"""A continuous rail-pad layer under the rail foot, as a distributed spring-damper.

    Stiffness per length of rail from a layer of width b and thickness t (assumptions: pad as wide as the
    foot, b = 0.14 m; t = 10 mm):

    * vertical: the pad is continuous along the rail (no strain there) and free to bulge laterally, so
      plane-strain compression, :math:`s_3 = \frac{E}{1-\nu^2}\frac{b}{t}`;
    * lateral: shear of the layer, :math:`s_2 = G\frac{b}{t}`, :math:`G = E/(2(1+\nu))`.

    Damping (loss factor :math:`\eta`, assumption 0.25): ``"viscous"`` (default, causal),
    :math:`s(\omega) = s(1 + i\eta\,\omega/\omega_{ref})`, or ``"hysteretic"``, :math:`s(1 + i\eta)`
    (constant loss factor, slightly non-causal impulse response). By default the loss factor is
    :math:`\eta` at the rail-on-pad resonance of each direction, :math:`\omega_{ref} = \sqrt{s/m'}`
    (m' the rail mass per length, given by the caller).

    Parameters
    ----------
    E, nu, rho : float
        Pad Young's modulus (Pa), Poisson's ratio, density (kg/m^3); seed: 4.8 MPa, 0.45, 10 kg/m^3.
    width, thickness : float
        Layer width and thickness, m (assumptions).
    loss_factor : float
        :math:`\eta`, in [0, 2].
    damping : str
        ``"viscous"`` or ``"hysteretic"``.
    reference_frequency : float or None
        Frequency at which a viscous pad has the loss factor ``loss_factor``, Hz; ``None`` (default): the
        rail-on-pad resonance of each direction.
    """

    E: float = SEED_PAD_MODULUS
    nu: float = 0.45
    rho: float = 10.0
    width: float = 0.14
    thickness: float = 0.01
    loss_factor: float = SEED_PAD_LOSS_FACTOR
    damping: str = "viscous"
    reference_frequency: float | None = None

    def __post_init__(self):
        v.positive("RailPad.E", self.E)
        v.real("RailPad.nu", self.nu, lo=0.0, hi=0.5, hi_open=True)
        v.positive("RailPad.rho", self.rho)
        v.positive("RailPad.width", self.width)
        v.positive("RailPad.thickness", self.thickness)
        v.real("RailPad.loss_factor", self.loss_factor, lo=0.0, hi=2.0)
        v.choice("RailPad.damping", self.damping, DAMPING)
        if self.reference_frequency is not None:
            v.positive("RailPad.reference_frequency", self.reference_frequency)

    def stiffness(self, direction: int) -> float:
        """Static stiffness per length of rail, N/m^2, for direction 2 (lateral, shear) or 3 (vertical)."""
        v.choice("direction", direction, (2, 3))
        modulus = self.E / (1 - self.nu ** 2) if direction == 3 else self.E / (2 * (1 + self.nu))
        return modulus * self.width / self.thickness

    def reference_omega(self, direction: int, rail_mass: float | None = None) -> float:
        """Angular frequency at which the loss factor is ``loss_factor``, rad/s (viscous pad)."""
        if self.reference_frequency is not None:
            return 2 * np.pi * self.reference_frequency
        if rail_mass is None:
            raise ValueError("rail_mass = None is not allowed when RailPad.reference_frequency is None: "
                             "the loss factor refers to the rail-on-pad resonance sqrt(s/m')")
        return float(np.sqrt(self.stiffness(direction) / v.positive("rail_mass", rail_mass)))

    def complex_stiffness(self, omega, direction: int, rail_mass: float | None = None) -> np.ndarray:
        """Dynamic stiffness per length s(omega), N/m^2, at angular frequencies ``omega`` (rad/s).

        ``rail_mass`` (kg/m) sets the reference frequency of a viscous pad when ``reference_frequency``
        is None.
        """
        w = np.asarray(omega, dtype=float)
        s = self.stiffness(direction)
        if self.damping == "viscous":
            return s * (1 + 1j * self.loss_factor * w / self.reference_omega(direction, rail_mass))
        return s * (1 + 1j * self.loss_factor) * np.ones_like(w)

    @property
    def mass_per_length(self) -> float:
        """Pad mass per length of rail, kg/m (neglected by :class:`BeamRail`)."""
        return self.rho * self.width * self.thickness


def _pick_decaying(k2):
    """The root k of k^2 with Im k < 0; on the real axis (no damping) the outgoing one, Re k > 0."""
    k = np.sqrt(k2.astype(complex))
    k = np.where(k.imag > 0, -k, k)
    return np.where((k.imag == 0) & (k.real < 0), -k, k)


def timoshenko_waves(omega, EI, kGA, rhoA, rhoI, s):
    r"""Wavenumbers and receptance amplitudes of a Timoshenko beam on a Winkler layer (module eq.).

    Parameters
    ----------
    omega : array (n_w,)
        Angular frequency, rad/s.
    EI, kGA, rhoA, rhoI : float
        Bending stiffness (N m^2), shear stiffness (N), mass per length (kg/m), rotary inertia (kg m).
    s : complex array (n_w,)
        Support stiffness per length, N/m^2.

    Returns
    -------
    k : complex (n_w, 2), 1/m, Im k < 0
    A : complex (n_w, 2), m/N, :math:`Y(x) = \sum_r A_r e^{-ik_r|x|}`
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    q = rhoA * w2 - s
    r = kGA - rhoI * w2
    b = rhoI * w2 / EI + q / kGA
    c = q * r / (kGA * EI)
    # stable quadratic: larger root first, the other from the product -c
    root = np.sqrt(b * b + 4 * c + 0j)
    root = np.where((np.conj(b) * root).real < 0, -root, root)
    k2a = (b + root) / 2
    k2b = -c / k2a
    k2 = np.stack([k2a, k2b], axis=1)
    k = _pick_decaying(k2)
    P2 = -EI * k2 - r[:, None]
    dk2 = k2 - k2[:, ::-1]
    A = 1j * P2 / (2 * kGA * EI * k * dk2)
    return k, A


def euler_bernoulli_waves(omega, EI, rhoA, s):
    r"""Wavenumbers and amplitudes of an Euler-Bernoulli beam on a Winkler layer.

    :math:`EIk^4 = \rho A\omega^2 - s`, roots :math:`k^2 = \pm\sqrt{q/EI}`,
    :math:`A_r = -i/(2EIk_r(k_r^2 - k_s^2))`. Returns ``k, A`` as :func:`timoshenko_waves`.
    """
    q = rhoA * np.asarray(omega, dtype=float) ** 2 - s
    k2a = np.sqrt(q / EI + 0j)
    k2 = np.stack([k2a, -k2a], axis=1)
    k = _pick_decaying(k2)
    A = -1j / (2 * EI * k * (k2 - k2[:, ::-1]))
    return k, A


def winkler_static_receptance(EI: float, s: float) -> float:
    r"""Static point receptance of an Euler-Bernoulli beam on a Winkler foundation, m/N.

    :math:`Y_0 = 1/(8EI\beta^3)`, :math:`\beta = (s/(4EI))^{1/4}` (Hetenyi 1946).
    """
    beta = (v.positive("s", s) / (4 * v.positive("EI", EI))) ** 0.25
    return 1.0 / (8 * EI * beta ** 3)


@dataclass(frozen=True)
class BeamRail:
    r"""Continuously supported rail: vertical and lateral beams on a :class:`RailPad` (module docstring).

    Sign convention: the receptance is the rail displacement at the contact point in the direction of a
    unit force applied to the rail there (positive static point receptance), directions (2, 3) =
    (lateral, vertical), time convention :math:`e^{i\omega t}`, so a passive point receptance has
    :math:`\mathrm{Im}\,Y < 0` for :math:`\omega > 0`.

    Parameters
    ----------
    material : Material
        Rail steel (seed: as the wheel, E = 207 GPa, nu = 0.3, rho = 7860 kg/m^3).
    area : float
        Cross-section area, m^2 (assumption: 6.34e-3, 49.8 kg/m).
    I_vertical : float
        Second moment of area for vertical bending (about the horizontal axis), m^4 (assumption 1.94e-5).
    I_lateral : float
        Second moment of area for lateral bending (about the vertical axis), m^4 (assumption 3.2e-6).
    kappa_vertical, kappa_lateral : float
        Timoshenko shear coefficients (assumption: 0.4, 0.5).
    pad : RailPad
        Support layer.
    theory : str
        ``"timoshenko"`` (shear + rotary inertia) or ``"euler-bernoulli"`` (slender limit).
    """

    material: Material = field(default_factory=Material)
    area: float = 6.34e-3
    I_vertical: float = 1.94e-5
    I_lateral: float = 3.2e-6
    kappa_vertical: float = 0.4
    kappa_lateral: float = 0.5
    pad: RailPad = field(default_factory=RailPad)
    theory: str = "timoshenko"

    directions = (2, 3)

    def __post_init__(self):
        if not isinstance(self.material, Material):
            raise ValueError(f"BeamRail.material = {self.material!r} is not allowed: must be a Material")
        if not isinstance(self.pad, RailPad):
            raise ValueError(f"BeamRail.pad = {self.pad!r} is not allowed: must be a RailPad")
        v.positive("BeamRail.area", self.area)
        v.positive("BeamRail.I_vertical", self.I_vertical)
        v.positive("BeamRail.I_lateral", self.I_lateral)
        v.real("BeamRail.kappa_vertical", self.kappa_vertical, lo=0.0, hi=1.0, lo_open=True)
        v.real("BeamRail.kappa_lateral", self.kappa_lateral, lo=0.0, hi=1.0, lo_open=True)
        v.choice("BeamRail.theory", self.theory, THEORIES)

    @property
    def mass_per_length(self) -> float:
        """Rail mass per length rho A, kg/m."""
        return self.material.rho * self.area

    def _section(self, direction):
        I, kap = (self.I_lateral, self.kappa_lateral) if direction == 2 else (self.I_vertical,
                                                                              self.kappa_vertical)
        m = self.material
        return m.E * I, kap * m.G * self.area, m.rho * self.area, m.rho * I

    def static_receptance_euler_bernoulli(self, direction: int = 3) -> float:
        """Closed-form static point receptance 1/(8 EI beta^3) of the Euler-Bernoulli beam, m/N."""
        EI = self._section(v.choice("direction", direction, (2, 3)))[0]
        return winkler_static_receptance(EI, self.pad.stiffness(direction))

    def _wave_arrays(self, w):
        k = np.zeros((len(w), 4), complex)
        A = np.zeros((len(w), 4, 2, 2), complex)
        for i, d in enumerate(self.directions):
            EI, kGA, rhoA, rhoI = self._section(d)
            s = self.pad.complex_stiffness(w, d, self.mass_per_length)
            if self.theory == "timoshenko":
                kd, Ad = timoshenko_waves(w, EI, kGA, rhoA, rhoI, s)
            else:
                kd, Ad = euler_bernoulli_waves(w, EI, rhoA, s)
            k[:, 2 * i:2 * i + 2] = kd
            A[:, 2 * i:2 * i + 2, i, i] = Ad
        return k, A

    def waves(self, omega) -> WaveExpansion:
        """Wave expansion at angular frequencies ``omega`` (rad/s, > 0, increasing): 4 waves, two per direction.

        Waves 0, 1 are lateral (only ``A[:, r, 0, 0]`` non-zero), waves 2, 3 vertical (``A[:, r, 1, 1]``).
        """
        w = v.array("omega", omega, shape=(None,), lo=0.0, lo_open=True)
        return WaveExpansion(w, *self._wave_arrays(w), self.directions)

    def receptance(self, f, x: float = 0.0) -> np.ndarray:
        """Transfer receptance Y_ij(x, f), shape (n_f, 2, 2), m/N, at frequencies ``f`` (Hz, >= 0), distance x (m).

        At f = 0 the static receptance is returned (the roots are regular there).
        """
        f = v.array("f", np.atleast_1d(f), shape=(None,), lo=0.0)
        x = abs(v.real("x", x))
        k, A = self._wave_arrays(np.maximum(2 * np.pi * f, 1e-12))
        return np.einsum("wr,wrij->wij", np.exp(-1j * k * x), A)

    def moving_green(self, V: float, dt: float, n: int, omega=None) -> np.ndarray:
        """Moving Green's function g[m] (n, 2, 2), m/N, via :func:`kernels.dynamics.moving_green.moving_green`.

        ``omega`` (rad/s) defaults to :func:`kernels.dynamics.moving_green.frequency_grid` (dt).
        """
        w = frequency_grid(dt) if omega is None else omega
        return moving_green(self.waves(w), V, dt, n)

    def decay_steps(self, dt: float, tol: float) -> int:
        r"""Number of steps after which the moving Green's function has decayed below ``tol`` of its start.

        Uses the slowest pad decay rate of the rail-on-pad system, :math:`\sigma = \eta s/(2\rho A\omega_{ref})`
        (viscous) or :math:`\eta\omega_0/2` (hysteretic): :math:`n = \ln(1/tol)/(\sigma\Delta t)`.
        """
        m = self.mass_per_length
        pad = self.pad
        rates = []
        for d in self.directions:
            s = pad.stiffness(d)
            if pad.damping == "viscous":
                rates.append(pad.loss_factor * s / pad.reference_omega(d, m) / (2 * m))
            else:
                rates.append(pad.loss_factor * np.sqrt(s / m) / 2)
        sigma = max(min(rates), 1.0)
        return int(np.ceil(np.log(1.0 / tol) / (sigma * dt)))

    @classmethod
    def for_case(cls, case) -> "BeamRail":
        """The default beam rail on the case's pad (it has no torsion: the case's rail contact position does
        not enter)."""
        return cls(pad=RailPad(E=case.pad_modulus, loss_factor=case.pad_loss_factor))

    def prepare(self) -> None:
        """Nothing to do: the beam's waves are closed-form."""

    def is_ready(self, V: float, dt: float, tol: float = 1e-3) -> bool:
        """Whether :meth:`moving_exponential` (V, dt, tol) is served from the disk cache."""
        from ..cache import is_cached

        return is_cached("beam_moving_green", (self, float(V), float(dt), float(tol)), _moving_exponential)

    def moving_exponential(self, V: float, dt: float, tol: float = 1e-3) -> ExponentialGreen:
        """The moving Green's function fitted by damped exponentials to ``tol`` (cached by its arguments).

        See :func:`kernels.dynamics.expfit.fit_exponentials` for the error measure.
        """
        return _moving_exponential(self, float(V), float(dt), float(tol))


@functools.lru_cache(maxsize=32)
def _moving_exponential(rail: BeamRail, V: float, dt: float, tol: float) -> ExponentialGreen:
    from ..cache import npz_cached

    def build():
        n = rail.decay_steps(dt, tol)
        green = fit_exponentials(rail.moving_green(V, dt, n), dt, tol=tol, directions=rail.directions)
        return dict(z=green.z, R=green.R, D=green.D)

    d = npz_cached("beam_moving_green", (rail, V, dt, tol), build, _moving_exponential)
    return ExponentialGreen(d["z"], d["R"], d["D"], dt, rail.directions)


def propagating_decay_rate(rail: BeamRail, f) -> np.ndarray:
    r"""Decay rate of the propagating bending wave of a :class:`BeamRail`, Np/m, shape (n_f, 2) for
    directions (2, 3), at frequencies ``f`` (Hz, > 0).

    Of the two waves per direction (module docstring) the propagating one is the one with the smaller
    :math:`|\mathrm{Im}\,k|` (above the rail-on-pad resonance :math:`k` is nearly real for it and nearly
    imaginary for the near field); its amplitude decays as :math:`e^{-\beta|x|}`, :math:`\beta = -\mathrm{Im}\,k`.
    Euler-Bernoulli limit, loss factor :math:`\eta` of the pad at :math:`\omega`, :math:`m'\omega^2 > s`:

    .. math::
        k^4 = \frac{m'\omega^2 - s(1 + i\eta)}{EI}, \qquad
        \beta \approx \frac{\eta\, s}{4(m'\omega^2 - s)}\,k_0, \quad k_0 = \Big(\frac{m'\omega^2 - s}{EI}\Big)^{1/4},

    to first order in :math:`\eta s/(m'\omega^2 - s)` (Thompson, *Railway Noise and Vibration*, 2009, ch. 3).
    """
    f = v.array("f", np.atleast_1d(f), shape=(None,), lo=0.0, lo_open=True)
    k, _ = rail._wave_arrays(2 * np.pi * f)
    beta = -k.imag.reshape(len(f), 2, 2)  # (n_f, direction, wave)
    return beta.min(axis=-1)
