r"""Radiation efficiencies of wheel modes and the default wheel's radiation data (shipped ``.npz``).

Radiation efficiency of a mode with :math:`n` nodal diameters, axial (faces normal to z) or radial
(tread/rim surfaces normal to r) motion, wheel radius :math:`a`, :math:`k = 2\pi f/c_0`:

.. math::
    \sigma(f) = \frac{x^{p}}{1 + x^{p}},\qquad x = \frac{ka}{\kappa_n},\qquad
    p = \begin{cases} 2n + 4 & \text{axial}\\ 2n + 2 & \text{radial}\end{cases},\qquad
    \kappa_n = n + \kappa_0 .

This is the form of the simplified wheel radiation efficiencies of Thompson & Jones (D. J. Thompson,
C. J. C. Jones, "Sound radiation from a vibrating railway wheel", J. Sound Vib. 253(2), 401-419, 2002;
used in TWINS, D. J. Thompson, *Railway Noise and Vibration*, Elsevier 2009, Ch. 5): a multipole
low-frequency asymptote whose order grows with :math:`n` (axial n = 0: dipole, :math:`\sigma \propto
(ka)^4`; each nodal diameter adds :math:`(ka)^2`; radial n = 0: monopole, :math:`(ka)^2`) and
:math:`\sigma \to 1` above the corner :math:`ka = \kappa_n`. The paper's fitted corner frequencies
could not be read here (only its abstract was reachable); the corners are instead set from exact
limits (``docs/sound_model.md``):

* axial, :math:`\kappa_0 = (27\pi^2/8)^{1/4} = 2.40`: the low-frequency limit of a rigid disc
  oscillating broadside in free space, :math:`\sigma = 8(ka)^4/(27\pi^2)` (added mass
  :math:`8\rho a^3/3`; both faces radiating);
* radial, :math:`\kappa_0 = 1`: n = 0 is then exactly the pulsating sphere of radius :math:`a`,
  :math:`\sigma = (ka)^2/(1 + (ka)^2)`;
* each nodal diameter moves the corner by one, :math:`\kappa_n = n + \kappa_0`: a circumferential
  wave of :math:`n` wavelengths along the rim radiates efficiently once it is supersonic,
  :math:`ka > n`.

Validity: modes below about 6 kHz of a solid wheel (:math:`ka` up to ~45); uncertainty about +-3 dB
where :math:`x > 1.5` (:math:`\sigma > 0.9` for the squeal modes at 1-6 kHz: the corner hardly matters),
up to +-10 dB near and below the corner, where the level follows :math:`p\,\log x`.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _validate as v

#: air at 20 degC, 101.325 kPa: density kg/m^3 and speed of sound m/s
RHO_AIR = 1.204
C_AIR = 343.2

#: corner wavenumber offsets kappa_0 (see the module docstring)
KAPPA0 = {"axial": (27 * math.pi ** 2 / 8) ** 0.25, "radial": 1.0}

#: the shipped radiation data of the default wheel, written by :func:`write_default_radiation`
DEFAULT_RADIATION_PATH = Path(__file__).parents[1] / "data" / "wheel_c20_radiation.npz"

_FIELDS = ("frequency_hz", "n", "area_axial", "area_radial", "ms_axial", "ms_radial")


def low_frequency_order(n, direction: str) -> np.ndarray:
    """Exponent p of the low-frequency asymptote sigma ~ (ka/kappa_n)^p: 2n + 4 axial, 2n + 2 radial."""
    v.choice("direction", direction, KAPPA0)
    return 2 * np.asarray(n) + (4 if direction == "axial" else 2)


def radiation_efficiency(f, n, direction: str, radius: float, *, c0: float = C_AIR) -> np.ndarray:
    r"""Radiation efficiency :math:`\sigma = x^p/(1 + x^p)`, :math:`x = ka/(n + \kappa_0)` (module docstring).

    Parameters
    ----------
    f : array_like
        Frequency, Hz (>= 0).
    n : int or int array_like (broadcasting with f)
        Nodal diameters (>= 0).
    direction : {'axial', 'radial'}
        Motion normal to the wheel faces (z) or to the tread/rim surfaces (r).
    radius : float
        Wheel radius a, m.
    c0 : float
        Speed of sound, m/s.

    Returns
    -------
    array, 1 (0 at f = 0).
    """
    p = low_frequency_order(n, direction)
    f = v.array("f", f, lo=0.0)
    n = v.array("n", n, lo=0.0)
    a = v.positive("radius", radius)
    c0 = v.positive("c0", c0)
    x = 2 * math.pi * f * a / c0 / (n + KAPPA0[direction])
    with np.errstate(over="ignore", divide="ignore"):
        return 1.0 / (1.0 + x ** -p.astype(float))  # this form rounds monotonically; 0 at f = 0


@dataclass(frozen=True, eq=False)
class WheelRadiation:
    """Radiation data of a wheel's modes, in the order of its modal data.

    Attributes
    ----------
    frequency_hz : array (m,)
        Natural frequencies, Hz.
    n : int array (m,)
        Nodal diameters.
    area_axial, area_radial : array (m,)
        Radiating areas of the faces normal to z and of the tread/rim surfaces normal to r, m^2.
    ms_axial, ms_radial : array (m,)
        Surface- and circumference-averaged mean-square normal velocity per unit squared modal velocity
        over each part, 1/kg.
    radius : float
        Wheel radius for :func:`radiation_efficiency`, m.
    attrs : dict
        Descriptive strings (generator, source, ...).
    """

    frequency_hz: np.ndarray
    n: np.ndarray
    area_axial: np.ndarray
    area_radial: np.ndarray
    ms_axial: np.ndarray
    ms_radial: np.ndarray
    radius: float
    attrs: dict

    def __post_init__(self):
        f = v.array("WheelRadiation.frequency_hz", self.frequency_hz, shape=(None,), lo=0.0)
        m = len(f)
        arrays = {"frequency_hz": f, "n": v.array("WheelRadiation.n", self.n, shape=(m,), dtype=int, lo=0)}
        for name in _FIELDS[2:]:
            arrays[name] = v.array(f"WheelRadiation.{name}", getattr(self, name), shape=(m,), lo=0.0)
        for name, a in arrays.items():
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "radius", v.positive("WheelRadiation.radius", self.radius))

    @property
    def n_modes(self) -> int:
        return len(self.frequency_hz)

    def efficiencies(self, c0: float = C_AIR) -> tuple[np.ndarray, np.ndarray]:
        """(sigma_axial, sigma_radial) of every mode at its natural frequency."""
        return (radiation_efficiency(self.frequency_hz, self.n, "axial", self.radius, c0=c0),
                radiation_efficiency(self.frequency_hz, self.n, "radial", self.radius, c0=c0))

    @classmethod
    def from_file(cls, path) -> "WheelRadiation":
        path = Path(path)
        with np.load(path) as d:
            missing = set(_FIELDS + ("radius",)) - set(d.files)
            if missing:
                raise ValueError(f"{path}: missing arrays {sorted(missing)}")
            attrs = {k: str(d[k]) for k in d.files if d[k].dtype.kind == "U"}
            return cls(*(d[k] for k in _FIELDS), float(d["radius"]), attrs)

    def save(self, path, **attrs):
        np.savez(path, **{k: getattr(self, k) for k in _FIELDS}, radius=np.asarray(self.radius),
                 **{k: np.asarray(str(val)) for k, val in {**self.attrs, **attrs}.items()})


def wheel_radiation(fe=None) -> WheelRadiation:
    """Radiation data of an FE wheel (default: the default wheel), from
    :func:`kernels.dynamics.wheel_fe.mode_surface_averages`; radius = the rolling radius."""
    from ..dynamics.wheel_fe import KINDS, mode_surface_averages, wheel_fe

    fe = wheel_fe() if fe is None else fe
    d = mode_surface_averages(fe)
    attrs = {
        "mode_symmetry": json.dumps(d["symmetry"].tolist()),
        "mode_kind": json.dumps([KINDS[k] for k in d["kind"]]),
        "mode_circles": json.dumps(d["circles"].tolist()),
    }
    return WheelRadiation(*(d[k] for k in _FIELDS), fe.profile.rolling_radius, attrs)


def write_default_radiation(path=None) -> Path:
    """Compute the default wheel's radiation data (one FE solve, ~3 s) and write it (default
    :data:`DEFAULT_RADIATION_PATH`)."""
    from ..dynamics.wheel_fe import DEFAULT_ELEMENT_SIZE

    path = DEFAULT_RADIATION_PATH if path is None else Path(path)
    rad = wheel_radiation()
    path.parent.mkdir(parents=True, exist_ok=True)
    rad.save(path, description="780 mm C20 metro wheel: radiating areas and mean-square normal velocity "
                               "per unit modal velocity of its FE modes, order of wheel_c20_modes.npz (curve-squeal)",
             generator="kernels.sound.radiation.write_default_radiation",
             surfaces="web faces, rim faces, tread and flange; hub (bore, hub faces, hub outer surface) excluded",
             parts="axial: faces with normal mostly along z; radial: surfaces with normal mostly along r",
             circumferential_mean="mean of cos^2(n theta) = 1 for n = 0, 1/2 for n >= 1 (in ms_*)",
             units="frequency_hz Hz, area_* m^2, ms_* 1/kg (per unit squared modal velocity), radius m",
             element_size_m=str(DEFAULT_ELEMENT_SIZE))
    from ..shipped import record  # the manifest follows a regenerated shipped file
    record(path, "kernels.sound.radiation.write_default_radiation()")
    return path


@functools.lru_cache(maxsize=1)
def default_radiation() -> WheelRadiation:
    """The shipped radiation data of the default wheel (computed if the file is missing)."""
    if DEFAULT_RADIATION_PATH.exists():
        from ..shipped import checked  # a damaged shipped file fails here, named
        return WheelRadiation.from_file(checked(DEFAULT_RADIATION_PATH))
    return wheel_radiation()
