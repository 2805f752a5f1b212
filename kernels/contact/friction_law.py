r"""Local friction laws: the friction coefficient of one contact element against its slip velocity.

A :class:`FrictionLaw` is the traction bound :math:`|\tau| \le \mu(s)\,p` of an element of CONTACT or
FASTSIM, with :math:`s \ge 0` the magnitude of the element's slip velocity (m/s). Falling friction
(Vollebregt, CONTACT user guide, "Friction laws", "Falling friction"; its ``m_friclaw.f90``,
``fric_veldep_mu_steady``):

.. math::
    \mu(s) = \mu_k + (\mu_s - \mu_k)\, f(s/v),

.. math::
    f_\mathrm{linear}(r) = \max(0,\ 1 - r/2), \qquad
    f_\mathrm{rational}(r) = \frac{1}{1 + r}, \qquad
    f_\mathrm{exponential}(r) = e^{-r\ln 2},

so :math:`\mu(0) = \mu_s` (static), :math:`\mu(\infty) = \mu_k` (kinetic) and the falling part is halved at
:math:`s = v` for every kind (CONTACT's ``sabsh``, "absolute slip velocity at which the term is
halved"). The exponential kind uses CONTACT's :math:`e^{-\ln 2\, s/v}`, not :math:`e^{-s/v}`: one meaning
of ``velocity`` for all kinds, and CONTACT's parameters carry over unchanged. ``"coulomb"`` is the
constant :math:`\mu = \mu_s`. A rising law is :math:`\mu_k > \mu_s`.

This slice has one term (CONTACT allows two, :math:`\sum_j a_j f(s/v_j)`; its second rational term is
:math:`1/(1 + (s/v_2)^2)`).

Friction memory (CONTACT's ``memdst``, ``mem_s0``; its ``m_stang.f90``, "Falling friction: incorporate
friction memory", revision 2707 lines 311-333): over a time step :math:`\Delta t` the coefficient of an
element relaxes from the value :math:`\mu_v` it carried before the step towards the steady law,

.. math::
    \mu = \theta\,\mu_v + (1 - \theta)\,\mu(s), \qquad
    \theta = \frac{d_c}{d_c + \Delta t\,\max(s, s_0)},

(:meth:`FrictionLaw.relax`) with :math:`d_c` = ``memory_distance`` (m) and :math:`s_0` =
``memory_velocity`` (m/s), a background slip velocity below which the relaxation does not slow further
(so a stick element still relaxes over :math:`d_c / s_0` seconds; CONTACT's default 10 mm/s).
:math:`\mu_v` is, in transient rolling, the previous step's coefficient of the same material point (one
element ahead, :math:`\mu_s` entering at the leading edge; CONTACT's ``muv`` from ``gf3_dq_shift`` in
``m_sdis.f90``), and in steady rolling the coefficient of the element upstream in the same solution
(:math:`\mu_s` upstream of the leading element): both are
:class:`kernels.contact.contact.TransientContact`'s. :math:`d_c = 0` is no memory, :math:`\mu = \mu(s)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as v

KINDS = ("coulomb", "linear", "rational", "exponential")
_LN2 = math.log(2.0)


@dataclass(frozen=True)
class FrictionLaw:
    r"""Slip-velocity dependent friction coefficient :math:`\mu(s)` of one element (module docstring).

    Parameters
    ----------
    kind : str
        ``"coulomb"`` (constant), ``"linear"``, ``"rational"`` or ``"exponential"`` falling friction.
    mu_static : float
        :math:`\mu_s = \mu(0)`, -, > 0.
    mu_kinetic : float, optional
        :math:`\mu_k = \mu(\infty)`, -, > 0; default (None) ``mu_static``. ``"coulomb"`` needs it equal
        to ``mu_static``.
    velocity : float
        :math:`v`, the slip velocity at which the falling part is halved, m/s, > 0 (ignored by
        ``"coulomb"``).
    memory_distance : float
        Friction memory distance :math:`d_c`, m, >= 0 (module docstring); 0 (default): no memory.
    memory_velocity : float
        Background slip velocity :math:`s_0` of the memory, m/s, >= 0 (default 0.01, CONTACT's 10 mm/s);
        used only with ``memory_distance`` > 0.
    """

    kind: str = "coulomb"
    mu_static: float = 0.4
    mu_kinetic: float | None = None
    velocity: float = 1.0
    memory_distance: float = 0.0
    memory_velocity: float = 0.01

    def __post_init__(self):
        v.choice("FrictionLaw.kind", self.kind, KINDS)
        mus = v.real("FrictionLaw.mu_static", self.mu_static, lo=0.0, lo_open=True, hi=2.0)
        muk = mus if self.mu_kinetic is None else v.real("FrictionLaw.mu_kinetic", self.mu_kinetic, lo=0.0,
                                                          lo_open=True, hi=2.0)
        if self.kind == "coulomb" and muk != mus:
            raise ValueError(f"FrictionLaw.mu_kinetic = {self.mu_kinetic!r} is not allowed with kind = 'coulomb': "
                             f"must equal mu_static = {mus!r} (or be None); use a falling kind "
                             f"{KINDS[1:]} for mu_kinetic != mu_static")
        vel = v.positive("FrictionLaw.velocity", self.velocity)
        mem = v.real("FrictionLaw.memory_distance", self.memory_distance, lo=0.0)
        s0 = v.real("FrictionLaw.memory_velocity", self.memory_velocity, lo=0.0)
        object.__setattr__(self, "mu_static", mus)
        object.__setattr__(self, "mu_kinetic", muk)
        object.__setattr__(self, "velocity", vel)
        object.__setattr__(self, "memory_distance", mem)
        object.__setattr__(self, "memory_velocity", s0)

    @classmethod
    def coulomb(cls, mu: float) -> "FrictionLaw":
        """Constant friction coefficient ``mu``."""
        return cls("coulomb", mu)

    @property
    def is_constant(self) -> bool:
        """True when :math:`\\mu(s) = \\mu_s` for all s (Coulomb, or a falling kind with mu_k = mu_s)."""
        return self.kind == "coulomb" or self.mu_kinetic == self.mu_static

    @property
    def has_memory(self) -> bool:
        """True when the law is not constant and has a memory distance > 0 (:meth:`relax` is not mu(s))."""
        return not self.is_constant and self.memory_distance > 0.0

    @property
    def key(self) -> tuple:
        """(kind, mu_static, mu_kinetic, velocity, memory_distance), and ``memory_velocity`` appended with a
        memory, with the unused entries of a constant law normalised, so that equal laws (as functions)
        have equal keys (caches, stores); a law without memory keeps the key it had before memory."""
        if self.is_constant:
            return ("coulomb", self.mu_static, self.mu_static, 0.0, 0.0)
        key = (self.kind, self.mu_static, self.mu_kinetic, self.velocity, self.memory_distance)
        return key + (self.memory_velocity,) if self.has_memory else key

    def _shape(self, r):
        if self.kind == "linear":
            return np.maximum(0.0, 1.0 - 0.5 * r)
        if self.kind == "rational":
            return 1.0 / (1.0 + r)
        return np.exp(-_LN2 * r)

    def _shape_derivative(self, r):
        if self.kind == "linear":
            return np.where(r < 2.0, -0.5, 0.0)
        if self.kind == "rational":
            return -1.0 / (1.0 + r) ** 2
        return -_LN2 * np.exp(-_LN2 * r)

    def mu(self, s):
        r""":math:`\mu(s)` for slip velocities ``s >= 0`` (m/s), vectorised; float for scalar input."""
        s = np.asarray(s, float)
        if self.kind == "coulomb":
            out = np.full(s.shape, self.mu_static)
        else:
            out = self.mu_kinetic + (self.mu_static - self.mu_kinetic) * self._shape(s / self.velocity)
        return float(out) if out.ndim == 0 else out

    def dmu_ds(self, s):
        r""":math:`d\mu/ds` (1/(m/s)) for ``s >= 0``, vectorised; the linear kind's one-sided derivative
        at its kink :math:`s = 2v` is the right one (0)."""
        s = np.asarray(s, float)
        if self.kind == "coulomb":
            out = np.zeros(s.shape)
        else:
            out = (self.mu_static - self.mu_kinetic) / self.velocity * self._shape_derivative(s / self.velocity)
        return float(out) if out.ndim == 0 else out

    def relax(self, mu_prev, s, dt):
        r"""The coefficient after a step of :math:`\Delta t` = ``dt`` (s) at slip velocity ``s`` (m/s) from
        ``mu_prev`` (the memory :math:`\mu_v`, -), vectorised (module docstring):

        .. math::
            \mu = \theta\,\mu_v + (1 - \theta)\,\mu(s), \qquad
            \theta = \frac{d_c}{d_c + \Delta t\,\max(s, s_0)};

        without memory (:math:`d_c = 0`) :math:`\mu(s)` itself."""
        if self.memory_distance == 0.0:
            return self.mu(s)
        s = np.asarray(s, float)
        theta = self.memory_distance / (self.memory_distance + dt * np.maximum(s, self.memory_velocity))
        out = theta * np.asarray(mu_prev, float) + (1.0 - theta) * np.asarray(self.mu(s))
        return float(out) if out.ndim == 0 else out


def as_law(friction, mu: float) -> FrictionLaw | None:
    """The law of a solver's ``friction=`` argument checked against its ``mu``: None for Coulomb.

    ``friction`` None (Coulomb ``mu``) or a :class:`FrictionLaw` whose ``mu_static`` is ``mu``; a
    constant law is returned as None, so Coulomb runs take exactly the Coulomb code path.
    """
    if friction is None:
        return None
    if not isinstance(friction, FrictionLaw):
        raise ValueError(f"friction = {friction!r} is not allowed: must be a FrictionLaw or None")
    if friction.mu_static != float(mu):
        raise ValueError(f"friction.mu_static = {friction.mu_static!r} is not allowed: must equal mu = {mu!r} "
                         "(mu is the friction coefficient at zero slip)")
    return None if friction.is_constant else friction


__all__ = ["FrictionLaw", "KINDS", "as_law"]
