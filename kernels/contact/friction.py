r"""Friction curves: one tabulated type for every friction law of the project.

A :class:`FrictionCurve` is the traction coefficient :math:`\mu(s) = |F_t|/F_3` against the slip-velocity
magnitude :math:`s \ge 0` (m/s), given at nodes :math:`0 = s_0 < s_1 < \dots < s_n` and interpolated by
the monotone piecewise-cubic Hermite interpolant (PCHIP, Fritsch & Carlson 1980;
``scipy.interpolate.PchipInterpolator``), constant beyond the last node. On interval
:math:`[s_k, s_{k+1}]`, :math:`h = s_{k+1} - s_k`, :math:`t = (s - s_k)/h`:

.. math::
    \mu(s) = h_{00}(t)\mu_k + h h_{10}(t) d_k + h_{01}(t)\mu_{k+1} + h h_{11}(t) d_{k+1},

with :math:`h_{00} = 2t^3 - 3t^2 + 1`, :math:`h_{10} = t^3 - 2t^2 + t`, :math:`h_{01} = -2t^3 + 3t^2`,
:math:`h_{11} = t^3 - t^2` and PCHIP's node slopes :math:`d_k` (:meth:`FrictionCurve.pchip_table`), so a
compiled kernel can evaluate it exactly without scipy (:func:`hermite_eval`). The signed law is the odd
extension :math:`\mu(-s) = -\mu(s)`; the force on the wheel is :math:`F_t = -\mu(s) F_3\, s_t/s` with
:math:`s_t` the slip velocity of the wheel relative to the rail (:class:`kernels.params.Case`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator

from .. import _validate as v

#: ``"contact-law"``: derived from CONTACT with a local friction law (issue 28); ``"measured"``: a measured
#: traction curve given as SPOINT's global curve (``Case.traction_curve``); the sources whose curve may fall
#: (a falling law, or a measurement, falls past its peak)
SOURCES = ("coulomb", "kalker-simplified", "contact", "table", "contact-law", "measured")
#: the sources whose curve may fall
FALLING_SOURCES = ("contact-law", "measured")


def hermite_eval(s_nodes, mu_nodes, d_nodes, s):
    r"""Evaluate a cubic Hermite table and its derivative at ``s >= 0`` (numpy, loop-free).

    The reference for compiled kernels: find k with :math:`s_k \le s < s_{k+1}` (``searchsorted``),
    apply the Hermite basis of the module docstring; for :math:`s \ge s_n` return :math:`\mu_n` and 0.

    Returns
    -------
    (value, derivative) : arrays shaped like ``s`` (1/(m/s) for the derivative)
    """
    sn = np.asarray(s_nodes, float)
    mn = np.asarray(mu_nodes, float)
    dn = np.asarray(d_nodes, float)
    s = np.asarray(s, float)
    k = np.clip(np.searchsorted(sn, s, side="right") - 1, 0, len(sn) - 2)
    h = sn[k + 1] - sn[k]
    t = (s - sn[k]) / h
    t2, t3 = t * t, t * t * t
    val = ((2 * t3 - 3 * t2 + 1) * mn[k] + h * (t3 - 2 * t2 + t) * dn[k]
           + (-2 * t3 + 3 * t2) * mn[k + 1] + h * (t3 - t2) * dn[k + 1])
    der = ((6 * t2 - 6 * t) * (mn[k] - mn[k + 1]) / h + (3 * t2 - 4 * t + 1) * dn[k]
           + (3 * t2 - 2 * t) * dn[k + 1])
    beyond = s >= sn[-1]
    return np.where(beyond, mn[-1], val), np.where(beyond, 0.0, der)


def simplified_theory_ratio(u):
    r"""Kalker's simplified-theory saturation law for pure creepage, parabolic traction bound.

    .. math:: F/(\mu N) = u - u^2/3 + u^3/27 \;(u < 3), \quad 1 \;(u \ge 3),
              \qquad u = \frac{G c^2 C |\gamma|}{\mu N}

    (Kalker 1982, "A fast algorithm for the simplified theory of rolling contact"; DESIGN.md).
    """
    u = np.minimum(np.abs(np.asarray(u, float)), 3.0)
    return u - u * u / 3.0 + u ** 3 / 27.0


@dataclass(frozen=True, eq=False)
class FrictionCurve:
    """Tabulated friction curve mu(s) of slip-velocity magnitude (see module docstring), monotone
    except for ``source="contact-law"`` and ``"measured"``.

    Parameters
    ----------
    s : array (n,)
        Slip-velocity nodes, m/s; strictly increasing, ``s[0] = 0``, n >= 2.
    mu : array (n,)
        Traction coefficient at the nodes, -; finite, >= 0, ``mu[0] = 0``, non-decreasing unless
        ``source="contact-law"`` (a falling local law) or ``"measured"`` (a measured traction curve).
    coulomb_mu : float
        The Coulomb friction coefficient the curve represents (its saturation level), -.
    source : str
        ``"coulomb" | "kalker-simplified" | "contact" | "table" | "contact-law" | "measured"``.
    law : tuple
        ``"contact-law"``: the :attr:`kernels.contact.friction_law.FrictionLaw.key` of the local law the
        curve was derived with; empty otherwise.
    """

    s: np.ndarray
    mu: np.ndarray
    coulomb_mu: float
    source: str = "table"
    law: tuple = ()
    _pchip: PchipInterpolator = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        s = v.array("FrictionCurve.s", self.s, shape=(None,))
        mu = v.array("FrictionCurve.mu", self.mu, shape=(len(s),), lo=0.0)
        if len(s) < 2:
            raise ValueError(f"FrictionCurve.s has {len(s)} nodes; at least 2 are needed")
        if s[0] != 0.0:
            raise ValueError(f"FrictionCurve.s[0] = {s[0]!r} is not allowed: must be 0 (curve starts at s = 0)")
        if mu[0] != 0.0:
            raise ValueError(f"FrictionCurve.mu[0] = {mu[0]!r} is not allowed: must be 0 (curve through the "
                             "origin)")
        ds = np.diff(s)
        if np.any(ds <= 0):
            i = int(np.argmax(ds <= 0))
            raise ValueError(f"FrictionCurve.s = {s[i + 1]!r} at index {i + 1} is not allowed: must be strictly "
                             f"increasing (previous {s[i]!r})")
        v.choice("FrictionCurve.source", self.source, SOURCES)
        if (self.source == "contact-law") != bool(self.law):
            raise ValueError(f"FrictionCurve.law = {self.law!r} is not allowed with source = {self.source!r}: "
                             "a FrictionLaw.key with source 'contact-law', empty otherwise")
        dm = np.diff(mu)
        if self.source not in FALLING_SOURCES and np.any(dm < 0):
            i = int(np.argmax(dm < 0))
            raise ValueError(f"FrictionCurve.mu = {mu[i + 1]!r} at index {i + 1} is not allowed: must be "
                             f"non-decreasing (previous {mu[i]!r})")
        cmu = v.real("FrictionCurve.coulomb_mu", self.coulomb_mu, lo=0.0)
        object.__setattr__(self, "law", tuple(self.law))
        s.flags.writeable = False
        mu.flags.writeable = False
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "coulomb_mu", cmu)
        object.__setattr__(self, "_pchip", PchipInterpolator(s, mu, extrapolate=False))

    # -- evaluation -------------------------------------------------------------------------------
    def value(self, s):
        """mu(s) for s >= 0 (m/s); constant ``mu[-1]`` beyond the last node. Float for scalar input."""
        s = np.asarray(s, float)
        out = np.where(s >= self.s[-1], self.mu[-1], self._pchip(np.clip(s, 0.0, self.s[-1])))
        return float(out) if out.ndim == 0 else out

    def derivative(self, s):
        """d mu / d s for s >= 0, 1/(m/s); 0 beyond the last node."""
        s = np.asarray(s, float)
        out = np.where(s >= self.s[-1], 0.0, self._pchip(np.clip(s, 0.0, self.s[-1]), 1))
        return float(out) if out.ndim == 0 else out

    def __call__(self, s):
        """Odd extension: mu(s) for any real s, mu(-s) = -mu(s)."""
        s = np.asarray(s, float)
        out = np.sign(s) * self.value(np.abs(s))
        return float(out) if np.ndim(out) == 0 else out

    @property
    def mu_max(self) -> float:
        """The plateau value: the traction coefficient of the last node (the largest one of a monotone
        curve; of a falling ``"contact-law"`` curve its full-slip tail). The point models' full-slip flags
        compare mu(s) with it, so on a falling curve they flag every s past the rising branch's crossing
        of 0.999 of the tail, which is before the peak (issue 28: not yet the saturation point)."""
        return float(self.mu[-1])

    def pchip_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node data ``(s, mu, d)`` of the PCHIP: node slopes d (1/(m/s)) for :func:`hermite_eval`."""
        return np.array(self.s), np.array(self.mu), np.asarray(self._pchip(self.s, 1), float)

    # -- storage ----------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain-Python form (lists, floats, str) for storing with results."""
        out = {"s": [float(x) for x in self.s], "mu": [float(x) for x in self.mu],
               "coulomb_mu": float(self.coulomb_mu), "source": str(self.source)}
        if self.law:
            out["law"] = list(self.law)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "FrictionCurve":
        """Inverse of :meth:`to_dict` (validated again)."""
        for key in ("s", "mu", "coulomb_mu", "source"):
            if key not in d:
                raise ValueError(f"FrictionCurve.{key} is missing from the dictionary")
        return cls(np.asarray(d["s"], float), np.asarray(d["mu"], float), d["coulomb_mu"], d["source"],
                   tuple(d.get("law", ())))

    def __eq__(self, other):
        if not isinstance(other, FrictionCurve):
            return NotImplemented
        return (np.array_equal(self.s, other.s) and np.array_equal(self.mu, other.mu)
                and self.coulomb_mu == other.coulomb_mu and self.source == other.source
                and self.law == other.law)

    __hash__ = None

    # -- constructors -----------------------------------------------------------------------------
    @classmethod
    def from_table(cls, s, mu, *, coulomb_mu: float, source: str = "table", law: tuple = ()) -> "FrictionCurve":
        """Curve through the given nodes (validated: finite, starts at (0, 0), monotone unless a law's)."""
        return cls(np.asarray(s, float), np.asarray(mu, float), coulomb_mu, source, law)

    @classmethod
    def coulomb(cls, mu: float, s_reg: float = 1e-3, n: int = 9) -> "FrictionCurve":
        r"""Regularised Coulomb law.

        Coulomb friction is set-valued at s = 0 (stick: any :math:`|F_t| \le \mu F_3`), so it is not a curve
        through the origin. Here it is regularised over :math:`0 \le s \le s_{reg}` by
        :math:`\mu(s) = \mu\,(2t - t^2)`, :math:`t = s/s_{reg}` (slope :math:`2\mu/s_{reg}` at 0, zero slope at
        :math:`s_{reg}`), and is exactly :math:`\mu` beyond. A plateau node at :math:`2 s_{reg}` makes PCHIP's
        slope 0 at :math:`s_{reg}`, so the derivative is continuous. The default 1 mm/s is a creepage of
        7e-5 at 50 km/h, far below the creepages studied (1e-3 ... 5e-2).

        Parameters
        ----------
        mu : float
            Coulomb coefficient, >= 0.
        s_reg : float
            Regularisation slip velocity, m/s, > 0.
        n : int
            Nodes on the ramp, >= 2.
        """
        mu = v.real("mu", mu, lo=0.0)
        s_reg = v.positive("s_reg", s_reg)
        n = v.integer("n", n, lo=2)
        t = np.linspace(0.0, 1.0, n)
        s = np.append(t * s_reg, 2.0 * s_reg)
        m = np.append(mu * (2 * t - t * t), mu)
        return cls(s, m, mu, "coulomb")

    @classmethod
    def kalker_simplified(cls, hertz_contact, V: float, mu: float, nu: float | None = None,
                          n: int = 129) -> "FrictionCurve":
        r"""Global curve :math:`F_2/F_3` against :math:`s = |\gamma_2| V` of Kalker's simplified theory.

        Pure lateral creepage on the Hertz ellipse, parabolic traction bound (Kalker 1982):
        :math:`\mu(s) = \mu f(u)`, :math:`f(u) = u - u^2/3 + u^3/27` for :math:`u < 3`, 1 beyond, with
        :math:`u = G c^2 C_{22} s / (V \mu N)`; saturation at :math:`s_{sat} = 3 \mu N V/(G c^2 C_{22})`.
        Nodes are uniform in s on :math:`[0, s_{sat}]` plus a plateau node at :math:`2 s_{sat}` (PCHIP
        error :math:`O(h^2)`, below 1e-4 mu for the default n).

        Parameters
        ----------
        hertz_contact : kernels.contact.hertz.HertzContact
            Contact (a, b, N, G; and nu unless given).
        V : float
            Rolling speed, m/s.
        mu : float
            Coulomb coefficient, > 0.
        nu : float, optional
            Poisson's ratio for the Kalker coefficient; default ``hertz_contact.nu``.
        n : int
            Number of nodes on the rising part, >= 3.
        """
        from .kalker import kalker_coefficient  # local: friction stays importable on its own

        V = v.positive("V", V)
        mu = v.positive("mu", mu)
        n = v.integer("n", n, lo=3)
        nu = hertz_contact.nu if nu is None else v.real("nu", nu, lo=0.0, hi=0.5)
        a, b, N, G = hertz_contact.a, hertz_contact.b, hertz_contact.N, hertz_contact.G
        C22 = kalker_coefficient("C22", a / b, nu)
        s_sat = 3.0 * mu * N * V / (G * a * b * C22)
        s = np.linspace(0.0, s_sat, n)
        m = mu * simplified_theory_ratio(3.0 * s / s_sat)
        # plateau node: PCHIP slope is then 0 at s_sat, as f'(3) = 0, so the derivative is continuous
        s, m = np.append(s, 2.0 * s_sat), np.append(m, mu)
        return cls(s, m, mu, "kalker-simplified")


__all__ = ["FrictionCurve", "SOURCES", "FALLING_SOURCES", "hermite_eval", "simplified_theory_ratio"]
