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

Two terms (CONTACT's second term, ``flin2``, ``frat2``, ``fexp2`` at ``sabsh2``; its
``fric_veldep_mu_steady`` in ``m_friclaw.f90``, revision 2707 lines 397-450): ``terms=((a_1, v_1), (a_2, v_2))``
with

.. math::
    \mu(s) = \mu_k + a_1 f(s/v_1) + a_2 f_2(s/v_2), \qquad \mu_s = \mu(0) = \mu_k + a_1 + a_2,

:math:`f_2 = f` for the linear and exponential kinds, and for the rational kind his second term's
:math:`f_2(r) = 1/(1 + r^2)` (a squared ratio: flat at zero slip, halved at :math:`s = v_2` too). A one-term
law is ``terms`` of one entry, or the fields ``mu_static``, ``mu_kinetic``, ``velocity`` as before
(:math:`a_1 = \mu_s - \mu_k`, :math:`v_1 = v`; it keeps its fields and :attr:`FrictionLaw.key`). His input
takes amplitudes >= 0 (falling terms) only; ours may be negative (a rising term, as a one-term rising law)
as long as :math:`\mu(s) > 0` for every s.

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
#: the most terms of a law: CONTACT's two (his rational kind's second term has its own shape)
MAX_TERMS = 2
_LN2 = math.log(2.0)
_DEFAULT_MU, _DEFAULT_VELOCITY = 0.4, 1.0


@dataclass(frozen=True)
class FrictionLaw:
    r"""Slip-velocity dependent friction coefficient :math:`\mu(s)` of one element (module docstring).

    Parameters
    ----------
    kind : str
        ``"coulomb"`` (constant), ``"linear"``, ``"rational"`` or ``"exponential"`` falling friction.
    mu_static : float, optional
        :math:`\mu_s = \mu(0)`, -, > 0; default 0.4, with ``terms`` :math:`\mu_k + \sum_j a_j` (given with
        ``terms``, it must equal that to round-off, 1e-12 relative).
    mu_kinetic : float, optional
        :math:`\mu_k = \mu(\infty)`, -, > 0; default (None) ``mu_static``. ``"coulomb"`` needs it equal
        to ``mu_static``; ``terms`` need it given.
    velocity : float, optional
        :math:`v`, the slip velocity at which the falling part is halved, m/s, > 0 (ignored by
        ``"coulomb"``); default 1.0, with ``terms`` the first term's velocity (given, it must be that).
    memory_distance : float
        Friction memory distance :math:`d_c`, m, >= 0 (module docstring); 0 (default): no memory.
    memory_velocity : float
        Background slip velocity :math:`s_0` of the memory, m/s, >= 0 (default 0.01, CONTACT's 10 mm/s);
        used only with ``memory_distance`` > 0.
    terms : tuple of (float, float), optional
        ``((a_1, v_1), ...)``, at most :data:`MAX_TERMS`: amplitudes :math:`a_j` (-, finite) and halving
        velocities :math:`v_j` (m/s, > 0) of :math:`\mu(s) = \mu_k + \sum_j a_j f_j(s/v_j)` (module
        docstring); a falling kind only. Normalised: a term of zero amplitude is dropped (the rational kind's
        first term is kept when a second follows: the two have different shapes), and a law left with one
        term is stored as the one-term law (``terms = ()``, ``mu_static = mu_kinetic + a_1``,
        ``velocity = v_1``), so one law has one form and one key. Default ``()``: the one-term law of
        ``mu_static``, ``mu_kinetic``, ``velocity``.
    """

    kind: str = "coulomb"
    mu_static: float | None = None
    mu_kinetic: float | None = None
    velocity: float | None = None
    memory_distance: float = 0.0
    memory_velocity: float = 0.01
    terms: tuple = ()

    def __post_init__(self):
        v.choice("FrictionLaw.kind", self.kind, KINDS)
        terms = self._checked_terms()
        mus_given, vel_given = self.mu_static, self.velocity
        if terms:  # the one-term fields follow from the terms
            if self.mu_kinetic is None:
                raise ValueError("FrictionLaw.mu_kinetic = None is not allowed with terms: must be given (mu(s) = "
                                 "mu_kinetic + sum of a_j f(s/v_j))")
            muk0 = v.real("FrictionLaw.mu_kinetic", self.mu_kinetic, lo=0.0, lo_open=True, hi=2.0)
            total = muk0
            for a, _ in terms:  # left to right, as his fstat = fkin + flin1 + flin2 and mu(0): mu(0) = mu_static
                total += a
            if mus_given is not None:
                mus0 = v.real("FrictionLaw.mu_static", mus_given, lo=0.0, lo_open=True, hi=2.0)
                if not math.isclose(mus0, total, rel_tol=1e-12, abs_tol=0.0):
                    raise ValueError(f"FrictionLaw.mu_static = {mus_given!r} is not allowed with terms = {terms!r}: "
                                     f"must be mu_kinetic + the amplitudes = {total!r} (or None)")
            else:
                mus_given = total
            if vel_given is not None and v.positive("FrictionLaw.velocity", vel_given) != terms[0][1]:
                raise ValueError(f"FrictionLaw.velocity = {vel_given!r} is not allowed with terms = {terms!r}: "
                                 f"must be the first term's velocity {terms[0][1]!r} (or None)")
            vel_given = terms[0][1]
            if len(terms) == 1:
                terms = ()
        mus = v.real("FrictionLaw.mu_static", _DEFAULT_MU if mus_given is None else mus_given, lo=0.0,
                     lo_open=True, hi=2.0)
        muk = mus if self.mu_kinetic is None else v.real("FrictionLaw.mu_kinetic", self.mu_kinetic, lo=0.0,
                                                          lo_open=True, hi=2.0)
        if self.kind == "coulomb" and muk != mus:
            raise ValueError(f"FrictionLaw.mu_kinetic = {self.mu_kinetic!r} is not allowed with kind = 'coulomb': "
                             f"must equal mu_static = {mus!r} (or be None); use a falling kind "
                             f"{KINDS[1:]} for mu_kinetic != mu_static")
        vel = v.positive("FrictionLaw.velocity", _DEFAULT_VELOCITY if vel_given is None else vel_given)
        mem = v.real("FrictionLaw.memory_distance", self.memory_distance, lo=0.0)
        s0 = v.real("FrictionLaw.memory_velocity", self.memory_velocity, lo=0.0)
        if terms:
            # f_j in [0, 1]: the lowest mu(s) can reach is mu_k plus the negative amplitudes
            floor = muk + sum(min(a, 0.0) for a, _ in terms)
            if not floor > 0.0:
                raise ValueError(f"FrictionLaw.terms = {terms!r} is not allowed with mu_kinetic = {muk!r}: "
                                 f"mu(s) would reach {floor!r}; mu_kinetic plus the negative amplitudes must "
                                 "be > 0")
        object.__setattr__(self, "mu_static", mus)
        object.__setattr__(self, "mu_kinetic", muk)
        object.__setattr__(self, "velocity", vel)
        object.__setattr__(self, "memory_distance", mem)
        object.__setattr__(self, "memory_velocity", s0)
        object.__setattr__(self, "terms", terms)

    def _checked_terms(self) -> tuple:
        """``terms`` validated and normalised (class docstring): a tuple of (amplitude, velocity) floats."""
        if self.terms is None or (isinstance(self.terms, (tuple, list)) and len(self.terms) == 0):
            return ()
        if self.kind == "coulomb":
            raise ValueError(f"FrictionLaw.terms = {self.terms!r} is not allowed with kind = 'coulomb': must be "
                             f"empty; use a falling kind {KINDS[1:]}")
        try:
            raw = [tuple(t) for t in self.terms]
        except TypeError:
            raise ValueError(f"FrictionLaw.terms = {self.terms!r} is not allowed: must be ((amplitude, velocity), "
                             "...)") from None
        if len(raw) > MAX_TERMS or any(len(t) != 2 for t in raw):
            raise ValueError(f"FrictionLaw.terms = {self.terms!r} is not allowed: must be at most {MAX_TERMS} "
                             "pairs (amplitude, velocity m/s), CONTACT's two terms")
        terms = tuple((v.real(f"FrictionLaw.terms[{j}] amplitude", a, lo=-2.0, hi=2.0),
                       v.positive(f"FrictionLaw.terms[{j}] velocity", vel)) for j, (a, vel) in enumerate(raw))
        # the rational kind's second term has its own shape: a zero first term keeps the second in its place
        keep = [j for j, (a, _) in enumerate(terms)
                if a != 0.0 or (self.kind == "rational" and j == 0 and len(terms) > 1 and terms[1][0] != 0.0)]
        # all amplitudes zero: the constant law, kept as one term (its velocity unused)
        return tuple(terms[j] for j in keep) or terms[:1]

    @classmethod
    def coulomb(cls, mu: float) -> "FrictionLaw":
        """Constant friction coefficient ``mu``."""
        return cls("coulomb", mu)

    @property
    def all_terms(self) -> tuple:
        """The law's terms ``((a_1, v_1), ...)`` (module docstring): ``terms``, or for a one-term law
        ``((mu_static - mu_kinetic, velocity),)``; ``()`` for Coulomb."""
        if self.kind == "coulomb":
            return ()
        return self.terms or ((self.mu_static - self.mu_kinetic, self.velocity),)

    @property
    def velocities(self) -> tuple:
        """The halving velocities of the terms, m/s (``(velocity,)`` for a one-term law)."""
        return tuple(vel for _, vel in self.all_terms) or (self.velocity,)

    @property
    def is_constant(self) -> bool:
        r"""True when :math:`\mu(s) = \mu_s` for all s (Coulomb, or a falling kind without a falling part)."""
        if self.terms:
            return False  # normalised: a multi-term law has a nonzero amplitude
        return self.kind == "coulomb" or self.mu_kinetic == self.mu_static

    @property
    def has_memory(self) -> bool:
        """True when the law is not constant and has a memory distance > 0 (:meth:`relax` is not mu(s))."""
        return not self.is_constant and self.memory_distance > 0.0

    @property
    def key(self) -> tuple:
        """(kind, mu_static, mu_kinetic, velocity, memory_distance), ``memory_velocity`` appended with a
        memory, and for a law of two terms ``"terms", a_1, v_1, a_2, v_2`` (flat, so a key survives JSON),
        with the unused entries of a constant law normalised, so that equal laws (as functions) have equal
        keys (caches, stores); a one-term law without memory keeps the key it had before memory and terms."""
        if self.is_constant:
            return ("coulomb", self.mu_static, self.mu_static, 0.0, 0.0)
        key = (self.kind, self.mu_static, self.mu_kinetic, self.velocity, self.memory_distance)
        key = key + (self.memory_velocity,) if self.has_memory else key
        return key + ("terms",) + tuple(x for t in self.terms for x in t) if self.terms else key

    def _shape(self, r, j=0):
        if self.kind == "linear":
            return np.maximum(0.0, 1.0 - 0.5 * r)
        if self.kind == "rational":
            return 1.0 / (1.0 + r) if j == 0 else 1.0 / (1.0 + r ** 2)
        return np.exp(-_LN2 * r)

    def _shape_derivative(self, r, j=0):
        if self.kind == "linear":
            return np.where(r < 2.0, -0.5, 0.0)
        if self.kind == "rational":
            return -1.0 / (1.0 + r) ** 2 if j == 0 else -2.0 * r / (1.0 + r ** 2) ** 2
        return -_LN2 * np.exp(-_LN2 * r)

    def mu(self, s):
        r""":math:`\mu(s)` for slip velocities ``s >= 0`` (m/s), vectorised; float for scalar input.
        Terms are summed in CONTACT's order, :math:`(\mu_k + a_1 f_1) + a_2 f_2`."""
        s = np.asarray(s, float)
        if self.kind == "coulomb":
            out = np.full(s.shape, self.mu_static)
        elif not self.terms:
            out = self.mu_kinetic + (self.mu_static - self.mu_kinetic) * self._shape(s / self.velocity)
        else:
            out = np.full(s.shape, self.mu_kinetic)
            for j, (a, vel) in enumerate(self.terms):
                out = out + a * self._shape(s / vel, j)
        return float(out) if out.ndim == 0 else out

    def dmu_ds(self, s):
        r""":math:`d\mu/ds` (1/(m/s)) for ``s >= 0``, vectorised; the linear kind's one-sided derivative
        at its kink :math:`s = 2v` is the right one (0)."""
        s = np.asarray(s, float)
        if self.kind == "coulomb":
            out = np.zeros(s.shape)
        elif not self.terms:
            out = (self.mu_static - self.mu_kinetic) / self.velocity * self._shape_derivative(s / self.velocity)
        else:
            out = np.zeros(s.shape)
            for j, (a, vel) in enumerate(self.terms):
                out = out + a / vel * self._shape_derivative(s / vel, j)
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


__all__ = ["FrictionLaw", "KINDS", "MAX_TERMS", "as_law"]
