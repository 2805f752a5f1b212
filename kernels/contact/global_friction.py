r"""SPOINT's global friction curve, derived from CONTACT (paper §3.3.1): one key, one cache.

No dynamics, the default contact rolling at speed V, the lateral creepage ramped slowly,
:math:`\gamma_2 = \gamma_{lim}\,t/t_{end}` (:math:`\gamma_{lim} = -0.05`, :math:`t_{end} = 2` s); the
curve is :math:`\mu(s) = |F_2|/F_3` at :math:`s = |\gamma_2| V`, one per Coulomb coefficient. A curve is
identified by :attr:`kernels.params.Case.friction_key` (mu, A, B, preload, G, nu, speed, dx, and the
local law's key when it is not Coulomb), held in memory per process and on disk (:mod:`kernels.cache`),
so a sweep derives each curve once and hands it on to the kernels (``simulate_batch(..., friction=...)``).

With a local falling law (issue 28) CONTACT solves each steady state with the law per element
(:class:`kernels.contact.contact.TransientContact`, ``friction=``); the curve then rises, peaks and falls
towards the law's kinetic level (``source="contact-law"``, not made monotone). The paper's ramp ends at
:math:`|\gamma_{lim}| V` (0.69 m/s at the default case), often before the law has fallen, so the curve
gets tail nodes at twice, four times ... that slip velocity up to :math:`10 v` (the law's velocity,
the largest of a two-term law's) or :math:`|\gamma_2| = 1`; SPOINT holds the last node's value beyond.

A measured traction curve instead (issue 28, ``Case.traction_curve``, a CSV of
:func:`kernels.contact.friction_fit.read_traction_curve`): its points are the curve's nodes as they are
(a creepage :math:`\gamma` at :math:`s = \gamma V`), the origin prepended when the file starts above zero
slip, interpolated by the same PCHIP (``source="measured"``, :func:`friction_curve_from_traction`); no
CONTACT is run. A curve written from a derived curve's nodes (slip velocity, ``repr`` digits) is that
curve again, bit for bit.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .. import _validate as v
from .contact import TransientContact, hertz_window
from .friction import FrictionCurve
from .friction_fit import read_traction_curve
from .friction_law import FrictionLaw, as_law


def _tail(law, V, gy_lim):
    """Extra creepages beyond ``gy_lim`` for a falling law: doubling up to s = 10 v (the largest term
    velocity of a two-term law) or |gy| = 1."""
    out = []
    gy = gy_lim
    v_max = max(law.velocities)
    while abs(gy) * V < 10.0 * v_max and abs(2 * gy) <= 1.0:
        gy *= 2.0
        out.append(gy)
    return out


def _curve_points(mu, A, B, N, G, nu, V, gy_lim, dx, n_points, law=None):
    s = TransientContact(A, B, G, nu, mu, dx, dx, hertz_window(A, B, N, G, nu), friction=law,
                         speed=None if law is None else V)
    # quadratic spacing: dense where the curve bends (|gy| up to ~3 mu N/(G c^2 C22)), sparse in full slip
    q = np.linspace(0.0, 1.0, n_points) ** 2
    gys = gy_lim * q
    if law is not None:
        gys = np.append(gys, _tail(law, V, gy_lim))
        n_points = gys.size
    mus = np.zeros(n_points)
    for k, gy in enumerate(gys[1:], start=1):
        r = s.steady(load=N, gy=gy)
        mus[k] = abs(r.F2) / r.F3
    return np.abs(gys) * V, mus


def friction_curve_from_contact(mu, A, B, N, G, nu, V, *, gy_lim=-0.05, t_end=2.0, dx=0.5e-3,
                                n_points=48, friction: FrictionLaw | None = None) -> FrictionCurve:
    r"""Global friction curve :math:`\mu(s) = |F_2|/F_3` at :math:`s = |\gamma_2| V` from CONTACT.

    The paper's procedure (§3.3): no dynamics, :math:`\gamma_2 = \gamma_{lim} t / t_{end}` ramped over
    ``t_end`` of rolling at speed V on a grid of ``dx x dx`` elements over the Hertz ellipse. The ramp
    is so slow (:math:`|\gamma_{lim}| \Delta x / (V t_{end})` per step) that every step is steady
    rolling (``tests/test_contact.py`` checks this against the transient ramp), so the curve is
    evaluated as steady rolling at ``n_points`` creepages between 0 and ``gy_lim``.
    Cached in memory and on disk (``$CURVE_SQUEAL_CACHE`` or ``~/.cache/curve-squeal``).

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient, -.
    A, B, N, G, nu : float
        Half-curvatures (1/m), load (N), shear modulus (Pa), Poisson's ratio.
    V : float
        Rolling speed, m/s.
    gy_lim : float
        Final lateral creepage of the ramp, -, nonzero.
    t_end : float
        Ramp duration, s (only defines the ramp rate; the curve is its steady limit).
    dx : float
        Element size, m.
    n_points : int
        Number of curve nodes (>= 3) up to ``gy_lim`` (a falling law adds its tail nodes, module docstring).
    friction : kernels.contact.friction_law.FrictionLaw, optional
        Local friction law of CONTACT's elements (``mu_static`` = ``mu``); default Coulomb ``mu``.

    Returns
    -------
    FrictionCurve
        ``source="contact"`` (Coulomb) or ``"contact-law"`` (with ``law`` = the law's key), ``coulomb_mu=mu``
        (the friction coefficient at zero slip).
    """
    args = (v.positive("mu", mu), v.positive("A", A), v.positive("B", B), v.positive("N", N),
            v.positive("G", G), v.real("nu", nu, lo=0.0, hi=0.5, hi_open=True), v.positive("V", V),
            v.real("gy_lim", gy_lim, lo=-1.0, hi=1.0), v.positive("t_end", t_end), v.positive("dx", dx),
            v.integer("n_points", n_points, lo=3, hi=1000))
    if gy_lim == 0.0:
        raise ValueError("gy_lim = 0.0 is not allowed: must be nonzero")
    law = as_law(friction, mu)
    if law is None:
        return _cached(*args)
    return _cached_law(*args, law)


@lru_cache(maxsize=64)
def _cached(mu, A, B, N, G, nu, V, gy_lim, t_end, dx, n_points):
    from ..cache import npz_cached

    data = npz_cached("friction_curve", (mu, A, B, N, G, nu, V, gy_lim, t_end, dx, n_points),
                      lambda: dict(zip(("s", "mu"), _curve_points(mu, A, B, N, G, nu, V, gy_lim, dx, n_points))),
                      _curve_points)
    s, m = data["s"], data["mu"]
    # round-off wiggles (~1e-12) of a flat plateau must not break the type's monotonicity check
    return FrictionCurve.from_table(s, np.maximum.accumulate(m), coulomb_mu=mu, source="contact")


@lru_cache(maxsize=64)
def _cached_law(mu, A, B, N, G, nu, V, gy_lim, t_end, dx, n_points, law):
    from ..cache import npz_cached

    data = npz_cached("friction_curve_law", (mu, A, B, N, G, nu, V, gy_lim, t_end, dx, n_points, law.key),
                      lambda: dict(zip(("s", "mu"), _curve_points(mu, A, B, N, G, nu, V, gy_lim, dx, n_points,
                                                                  law))),
                      _curve_points)
    # not made monotone: a falling law's curve falls past its peak
    return FrictionCurve.from_table(data["s"], data["mu"], coulomb_mu=mu, source="contact-law", law=law.key)


def friction_curve_from_traction(path, V: float) -> FrictionCurve:
    r"""SPOINT's global curve from a measured traction curve (module docstring), cached per file content.

    Parameters
    ----------
    path : str or os.PathLike
        A traction-curve CSV (:func:`kernels.contact.friction_fit.read_traction_curve`: header
        ``slip_velocity,traction`` or ``creepage,traction``, units optional in brackets).
    V : float
        Rolling speed, m/s: a creepage :math:`\gamma` is the slip velocity :math:`s = \gamma V`.

    Returns
    -------
    FrictionCurve
        Nodes :math:`(0, 0)` (prepended when the file starts above zero slip) and the file's points,
        ``source="measured"``, ``coulomb_mu`` = the largest traction coefficient (the case's ``mu``).
        Read each call, not cached: a file of some dozen points reads in well under a millisecond, and
        the curve is then always the file's as it is now.
    """
    curve = read_traction_curve(path)
    s, t = curve.slip_velocity(v.positive("V", V)), np.asarray(curve.traction, float)
    if s[0] > 0.0:
        s, t = np.concatenate([[0.0], s]), np.concatenate([[0.0], t])
    elif t[0] != 0.0:
        raise ValueError(f"traction curve {path}: traction = {float(t[0])!r} at {curve.quantity} = 0 is not allowed: "
                         "must be 0 (no slip, no creep force), or leave the point out (the origin is added)")
    return FrictionCurve.from_table(s, t, coulomb_mu=float(t.max()), source="measured")


def friction_curve_for(case) -> FrictionCurve:
    """The global friction curve SPOINT uses for ``case`` (a :class:`kernels.params.Case`), cached: its
    measured traction curve (``Case.traction_curve``), else derived from CONTACT with the case's law
    without its memory (:attr:`kernels.params.Case.curve_friction`)."""
    if case.uses_traction_curve:
        curve = friction_curve_from_traction(case.traction_curve, case.speed)
        if not np.isclose(curve.coulomb_mu, case.mu, rtol=1e-9, atol=1e-12):
            raise ValueError(f"Case.mu = {case.mu!r} is not allowed with traction_curve = {case.traction_curve!r}: "
                             f"must be the curve's largest traction coefficient {curve.coulomb_mu!r}")
        return curve
    mu, A, B, N, G, nu, V, dx = case.friction_key[:8]
    return friction_curve_from_contact(mu, A, B, N, G, nu, V, dx=dx, friction=case.curve_friction)


def check_friction(case, friction: FrictionCurve):
    """Refuse a friction curve derived for another Coulomb coefficient or local law than the case's, or
    another curve than the case's measured one (compared node by node with its file's)."""
    if not np.isclose(friction.coulomb_mu, case.mu, rtol=1e-9, atol=1e-12):
        raise ValueError(f"friction curve is for Coulomb mu = {friction.coulomb_mu:g} but Case.mu = "
                         f"{case.mu:g}: derive the curve for the case's mu (friction_curve_for(case))")
    if case.uses_traction_curve:
        if friction != friction_curve_for(case):
            raise ValueError(f"friction curve ({friction.source}, {len(friction.s)} nodes) is not the case's "
                             f"measured traction curve Case.traction_curve = {case.traction_curve!r}: use "
                             "friction_curve_for(case)")
        return
    if friction.source == "measured":
        raise ValueError(f"friction curve is a measured traction curve but the case has none (Case.traction_curve "
                         f"= {case.traction_curve!r}): derive the curve for the case (friction_curve_for(case))")
    law = case.curve_friction  # the curve is derived without the memory (SPOINT relaxes it itself)
    want = () if law.is_constant else law.key
    if tuple(friction.law) != want:
        raise ValueError(f"friction curve is for the local law {friction.law or 'coulomb'} but the case's is "
                         f"{want or 'coulomb'}: derive the curve for the case (friction_curve_for(case))")


__all__ = ["friction_curve_from_contact", "friction_curve_from_traction", "friction_curve_for", "check_friction"]
