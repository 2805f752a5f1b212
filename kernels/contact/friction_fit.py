r"""The inverse of SPOINT's global friction curve: from a measured traction curve to CONTACT's local law.

A traction curve (a twin-disc or tribometer measurement, a field curve) gives the traction coefficient
:math:`\mu_g = |F_2|/F_3` of the whole contact against the slip velocity :math:`s = |\gamma_2| V` (or the
creepage :math:`|\gamma_2|`). CONTACT's elements need the *local* law :math:`\mu(s)`
(:mod:`kernels.contact.friction_law`); the global curve of a law is the existing derivation
(:mod:`kernels.contact.global_friction`, paper §3.3.1: steady rolling of the case's contact at
creepage :math:`\gamma_2 = -s/V`). The inverse is the nonlinear least-squares problem

.. math::
    \min_{\mu_s,\ \mu_k,\ \ln v}\ \sum_i \bigl(\mu_g(s_i;\ \mu_s, \mu_k, v) - \mu_{g,i}\bigr)^2

over the law's parameters within bounds (``scipy.optimize.least_squares``, trust-region reflective),
for a kind chosen by the caller (Vollebregt, CONTACT user guide, "Friction laws"; the seed's §3.3.1
conclusion that a global curve is easier to measure than the local law). The velocity is fitted as
:math:`\ln v` (it spans decades). ``"coulomb"`` fits :math:`\mu_s` alone. The fit reports its rms and
largest error in traction coefficient and the residuals. A curve that carries no information on some
parameter (a flat curve fitted with a falling kind: :math:`v` is free once :math:`\mu_k = \mu_s`) still
fits; its :math:`v` is then arbitrary.

Grid: the fit is as good as CONTACT's grid (``Contact.dx``). Measured (2 shared cores, load ~6,
2026-12-22): a curve of the exponential law 0.4 -> 0.2, v = 1 m/s made at the default 0.5 mm grid (10 points,
0.01-8 m/s) is fitted back exactly at 0.5 mm (rms 4e-11, 39 s); at 1 mm mu_s = 0.3990, mu_k = 0.1999,
v = 1.005 m/s, rms 1.1e-3 (3 s); at 2 mm 0.394, 0.199, 1.05 m/s, rms 5.1e-3 (2 s).

CSV format of :func:`read_traction_curve`: a header ``slip_velocity,traction`` (m/s, -) or
``creepage,traction`` (-, -), each name optionally with its unit in brackets (``slip_velocity [m/s],traction
[1]``; :data:`UNITS` lists the spellings allowed, a wrong unit is refused), one point per row, ``#`` lines are
comments; the abscissa nonnegative and strictly increasing, the traction in [0, 2). The same file is SPOINT's
global curve when a case names it (``Case.traction_curve``,
:func:`kernels.contact.global_friction.friction_curve_from_traction`).
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from .. import _validate as v
from ..errors import TangentialSolveError
from .contact import TransientContact, hertz_window
from .friction_law import KINDS, FrictionLaw

#: abscissa columns of a traction-curve CSV and their units
QUANTITIES = {"slip_velocity": "m/s", "creepage": "1"}
#: the units a header may name in brackets after each column (``slip_velocity [m/s]``), per column
UNITS = {"slip_velocity": ("m/s",), "creepage": ("1", "-"), "traction": ("1", "-")}
_HEADER_CELL = re.compile(r"\s*([A-Za-z_]+)\s*(?:\[\s*([^\]]*?)\s*\])?\s*")
#: bounds of the fitted friction coefficients and of the law's velocity (m/s)
MU_BOUNDS = (1e-3, 1.999)
VELOCITY_BOUNDS = (0.02, 50.0)


@dataclass(frozen=True, eq=False)
class TractionCurve:
    """A measured traction curve: traction coefficient against slip velocity or creepage.

    Parameters
    ----------
    x : numpy.ndarray
        Slip velocity (m/s) or creepage (-), >= 0, strictly increasing.
    traction : numpy.ndarray
        Traction coefficient :math:`|F_2|/F_3`, -, in [0, 2).
    quantity : str
        ``"slip_velocity"`` or ``"creepage"``.
    source : str
        Where it came from (a path), for messages.
    """

    x: np.ndarray
    traction: np.ndarray
    quantity: str = "slip_velocity"
    source: str = "<array>"

    def slip_velocity(self, V: float) -> np.ndarray:
        r"""Slip velocities (m/s) at rolling speed ``V`` (m/s): :math:`s = |\gamma_2| V` for a creepage curve."""
        return self.x.copy() if self.quantity == "slip_velocity" else self.x * v.positive("V", V)


def _check_curve(x, t, where, quantity, row=None):
    """Refuse a curve whose abscissa is not >= 0 and strictly increasing or whose traction leaves [0, 2)."""
    row = row if row is not None else [f"point {i}" for i in range(len(x))]
    for i in range(len(x)):
        if not (math.isfinite(x[i]) and x[i] >= 0.0):
            raise ValueError(f"{where}: {quantity} = {x[i]!r} at {row[i]} is not allowed: must be a finite number "
                             ">= 0 (give magnitudes)")
        if quantity == "creepage" and x[i] > 1.0:
            raise ValueError(f"{where}: creepage = {x[i]!r} at {row[i]} is not allowed: must be <= 1")
        if not (math.isfinite(t[i]) and 0.0 <= t[i] < 2.0):
            raise ValueError(f"{where}: traction = {t[i]!r} at {row[i]} is not allowed: must be in [0, 2) "
                             "(the traction coefficient |F2|/F3)")
        if i and x[i] <= x[i - 1]:
            raise ValueError(f"{where}: {quantity} = {x[i]!r} at {row[i]} is not allowed: must be strictly "
                             f"increasing (previous {x[i - 1]!r})")
    if len(x) < 3:
        raise ValueError(f"{where}: {len(x)} points is not allowed: a traction curve needs at least 3")


def read_traction_curve(path) -> TractionCurve:
    """Read a traction-curve CSV (format in the module docstring); errors name the file, row and column."""
    path = Path(path)
    with open(path, newline="") as f:
        rows = [(n, r) for n, r in enumerate(csv.reader(f), start=1)
                if r and not r[0].lstrip().startswith("#") and any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"traction curve {path}: empty, needs a header slip_velocity,traction or creepage,traction")
    n0, head = rows[0]
    head = [c.strip() for c in head]
    cells = [_HEADER_CELL.fullmatch(c) for c in head]
    names = [m.group(1) if m else c for m, c in zip(cells, head)]
    if len(head) != 2 or names[0] not in QUANTITIES or names[1] != "traction":
        raise ValueError(f"traction curve {path}: header {','.join(head)!r} (line {n0}) is not allowed: must be "
                         "'slip_velocity,traction' or 'creepage,traction' (units optional in brackets: "
                         "'slip_velocity [m/s],traction [1]')")
    for name, m in zip(names, cells):
        if m.group(2) is not None and m.group(2) not in UNITS[name]:
            raise ValueError(f"traction curve {path}: column {name} [{m.group(2)}] (line {n0}) is not allowed: "
                             f"its unit must be {' or '.join(UNITS[name])}")
    quantity = names[0]
    x, t, where = [], [], []
    for n, r in rows[1:]:
        if len(r) != 2:
            raise ValueError(f"traction curve {path}: line {n} has {len(r)} columns, must have 2 ({quantity},traction)")
        for name, cell, out in ((quantity, r[0], x), ("traction", r[1], t)):
            try:
                out.append(float(cell))
            except ValueError:
                raise ValueError(f"traction curve {path}: {name} = {cell.strip()!r} at line {n} is not allowed: "
                                 "must be a number") from None
        where.append(f"line {n}")
    _check_curve(x, t, f"traction curve {path}", quantity, where)
    return TractionCurve(np.array(x), np.array(t), quantity, str(path))


@dataclass(frozen=True)
class Contact:
    """The contact a global curve belongs to: half-curvatures A, B (1/m), load N (N), shear modulus G (Pa),
    Poisson's ratio nu, rolling speed V (m/s) and CONTACT's element size dx (m)."""

    A: float
    B: float
    N: float
    G: float
    nu: float
    V: float
    dx: float = 0.5e-3

    def __post_init__(self):
        for name in ("A", "B", "N", "G", "V", "dx"):
            v.positive(f"Contact.{name}", getattr(self, name))
        v.real("Contact.nu", self.nu, lo=0.0, hi=0.5, hi_open=True)

    @classmethod
    def of_case(cls, case) -> "Contact":
        """The contact of a :class:`kernels.params.Case` (its geometry, preload, material, speed, dx)."""
        mu, A, B, N, G, nu, V, dx = case.friction_key[:8]
        return cls(A, B, N, G, nu, V, dx)


def global_traction(law: FrictionLaw, s, contact: Contact) -> np.ndarray:
    r"""The global curve :math:`|F_2|/F_3` of ``law`` at slip velocities ``s`` (m/s, increasing, >= 0).

    CONTACT steady rolling at :math:`\gamma_2 = -s/V` in increasing order on a fresh solver, as
    :func:`kernels.contact.global_friction.friction_curve_from_contact` derives it (so the same law gives
    the same curve, and the solve order, which a steep law's several solutions depend on, is fixed).
    """
    c = contact
    s = np.asarray(s, float)
    solver = TransientContact(c.A, c.B, c.G, c.nu, law.mu_static, c.dx, c.dx,
                              hertz_window(c.A, c.B, c.N, c.G, c.nu), friction=law, speed=c.V)
    out = np.zeros(s.shape)
    for i, si in enumerate(s):
        if si > 0.0:
            r = solver.steady(load=c.N, gy=-si / c.V)
            out[i] = abs(r.F2) / r.F3
    return out


@dataclass(frozen=True, eq=False)
class FrictionFit:
    """A local law fitted to a traction curve.

    Attributes
    ----------
    law : FrictionLaw
        The fitted law.
    rms, max_error : float
        Root-mean-square and largest absolute misfit, in traction coefficient (-).
    residuals : numpy.ndarray
        Model minus measurement at every point, -.
    s, traction, model : numpy.ndarray
        The slip velocities (m/s), the measured and the fitted global traction coefficients.
    nfev : int
        Global curves computed.
    message : str
        ``least_squares``' status message.
    """

    law: FrictionLaw
    rms: float
    max_error: float
    residuals: np.ndarray = field(repr=False)
    s: np.ndarray = field(repr=False)
    traction: np.ndarray = field(repr=False)
    model: np.ndarray = field(repr=False)
    nfev: int = 0
    message: str = ""


def _law(kind, p):
    if kind == "coulomb":
        return FrictionLaw("coulomb", float(p[0]))
    return FrictionLaw(kind, float(p[0]), float(p[1]), float(math.exp(p[2])))


def _start(kind, s, t, x0):
    """Initial parameters: ``x0`` (a law) or from the curve's shape (peak -> mu_s, end -> mu_k)."""
    if x0 is not None:
        if not isinstance(x0, FrictionLaw):
            raise ValueError(f"x0 = {x0!r} is not allowed: must be a FrictionLaw or None")
        p = [x0.mu_static, x0.mu_kinetic, math.log(x0.velocity)]
    else:
        k = int(np.argmax(t))
        mus, muk = float(t[k]), float(t[-1])
        if k == len(t) - 1:  # no peak inside: a flat or rising curve; start from a flat law at its end
            mus = muk
        # the falling part's scale: between the peak and the last point
        vel = math.sqrt(max(s[k], 1e-3) * max(s[-1], 1e-3))
        p = [mus, muk, math.log(vel)]
    p[0:2] = np.clip(p[0:2], *MU_BOUNDS)
    p[2] = float(np.clip(p[2], *np.log(VELOCITY_BOUNDS)))
    return np.array(p[:1] if kind == "coulomb" else p)


def fit_friction_law(curve, kind: str, contact: Contact, *, x0: FrictionLaw | None = None,
                     max_nfev: int = 60, xtol: float = 1e-8) -> FrictionFit:
    r"""The local law of ``kind`` whose CONTACT global curve at ``contact`` best reproduces ``curve``.

    Least squares on the traction coefficient (module docstring) with ``scipy.optimize.least_squares``
    (``method="trf"``, bounds :data:`MU_BOUNDS` on :math:`\mu_s, \mu_k` and :data:`VELOCITY_BOUNDS` on
    :math:`v`, finite-difference Jacobian).

    Parameters
    ----------
    curve : TractionCurve or tuple (s, traction)
        The measured curve; a tuple is slip velocity (m/s) and traction coefficient.
    kind : str
        One of :data:`kernels.contact.friction_law.KINDS`.
    contact : Contact
        The contact the curve is measured at (:meth:`Contact.of_case` for a case); its ``dx`` is
        CONTACT's grid (cost: one steady solve per point and parameter per iteration).
    x0 : FrictionLaw, optional
        Start; default from the curve's peak (:math:`\mu_s`), end (:math:`\mu_k`) and their slip velocities.
    max_nfev, xtol : int, float
        ``least_squares``' limits.

    Returns
    -------
    FrictionFit
    """
    v.choice("kind", kind, KINDS)
    if not isinstance(contact, Contact):
        raise ValueError(f"contact = {contact!r} is not allowed: must be a Contact (Contact.of_case(case))")
    if isinstance(curve, TractionCurve):
        s, t = curve.slip_velocity(contact.V), np.asarray(curve.traction, float)
    else:
        try:
            s, t = (np.asarray(a, float).ravel() for a in curve)
        except (TypeError, ValueError):
            raise ValueError(f"curve = {curve!r} is not allowed: must be a TractionCurve or (s, traction)") from None
        if s.shape != t.shape:
            raise ValueError(f"curve: {s.size} slip velocities and {t.size} tractions is not allowed: must match")
        _check_curve(s, t, "curve", "slip_velocity")
    v.integer("max_nfev", max_nfev, lo=1)
    lo = [MU_BOUNDS[0]] if kind == "coulomb" else [MU_BOUNDS[0], MU_BOUNDS[0], math.log(VELOCITY_BOUNDS[0])]
    hi = [MU_BOUNDS[1]] if kind == "coulomb" else [MU_BOUNDS[1], MU_BOUNDS[1], math.log(VELOCITY_BOUNDS[1])]

    def residual(p):
        law = _law(kind, p)
        try:
            return global_traction(law, s, contact) - t
        except TangentialSolveError as e:
            raise ValueError(f"fit_friction_law: the trial law {law} has no unique CONTACT solution ({e}); "
                             "start from another x0 or raise VELOCITY_BOUNDS[0]") from e

    res = least_squares(residual, _start(kind, s, t, x0), bounds=(lo, hi), method="trf", x_scale=[0.1, 0.1, 1.0][
        :len(lo)], diff_step=1e-5, xtol=xtol, max_nfev=max_nfev)
    law = _law(kind, res.x)
    r = res.fun
    return FrictionFit(law, float(np.sqrt(np.mean(r ** 2))), float(np.max(np.abs(r))), r.copy(), s, t, t + r,
                       int(res.nfev), str(res.message))


__all__ = ["TractionCurve", "Contact", "read_traction_curve", "global_traction", "fit_friction_law", "FrictionFit"]
