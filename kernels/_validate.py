"""Input checks shared by the parameter classes and the solvers.

Every check raises ``ValueError`` naming the field, the offending value and what is allowed, so a bad
sweep or a bad call fails before any work starts.
"""

from __future__ import annotations

import math

import numpy as np


def _fail(name: str, value, allowed: str):
    raise ValueError(f"{name} = {value!r} is not allowed: {allowed}")


def real(name: str, value, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` after checking it is a finite real number inside ``[lo, hi]``.

    ``lo_open``/``hi_open`` make the corresponding bound strict.
    """
    if isinstance(value, (str, bytes)):
        _fail(name, value, "must be a real number, not a string")
    if isinstance(value, (bool, np.bool_)):
        _fail(name, value, "must be a real number, not a bool")
    try:
        x = float(value)
    except (TypeError, ValueError):
        _fail(name, value, "must be a real number")
    if not math.isfinite(x):
        _fail(name, value, "must be a finite real number")
    if (lo is not None and (x < lo or (lo_open and x == lo))) or (hi is not None and (x > hi or (hi_open and x == hi))):
        lo_txt = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
        hi_txt = "" if hi is None else (f"< {hi:g}" if hi_open else f"<= {hi:g}")
        _fail(name, value, "must be " + " and ".join(t for t in (lo_txt, hi_txt) if t))
    return x


def positive(name: str, value) -> float:
    """A finite real number > 0."""
    return real(name, value, lo=0.0, lo_open=True)


def integer(name: str, value, *, lo: int | None = None, hi: int | None = None) -> int:
    """An integer (bool excluded) inside ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        _fail(name, value, "must be an integer")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
        _fail(name, value, f"must be an integer in {rng}")
    return v


def choice(name: str, value, allowed) -> str:
    """One of a fixed set of strings."""
    if value not in allowed:
        _fail(name, value, f"must be one of {sorted(allowed)}")
    return value


def array(name: str, value, *, shape: tuple | None = None, dtype=float, finite: bool = True,
          lo: float | None = None, hi: float | None = None, hi_open: bool = False,
          lo_open: bool = False) -> np.ndarray:
    """Return ``np.asarray(value, dtype)`` after checking shape (``None`` entries are free) and values."""
    a = np.asarray(value, dtype=dtype)
    if shape is not None:
        ok = a.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, a.shape))
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} has shape {a.shape}, expected {want}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values; all entries must be finite")
    if lo is not None:
        bad = (a <= lo) if lo_open else (a < lo)
        if np.any(bad):
            raise ValueError(f"{name} has entries {a[bad][:3]!r} {'<=' if lo_open else '<'} {lo:g}; "
                             f"all must be {'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        bad = (a >= hi) if hi_open else (a > hi)
        if np.any(bad):
            raise ValueError(f"{name} has entries {a[bad][:3]!r} {'>=' if hi_open else '>'} {hi:g}; "
                             f"all must be {'<' if hi_open else '<='} {hi:g}")
    return a


class ExpensiveRunWarning(UserWarning):
    """A call that will run for minutes or more (its message gives the estimate)."""


def warn_expensive(cases, model: str, threshold_s: float = 60.0) -> float | None:
    r"""Warn (:class:`ExpensiveRunWarning`) before a case-by-case numpy model runs for long.

    The estimate is :math:`t \approx t_\mathrm{step} \sum_k n_k` with :math:`n_k` the time steps of
    case k and :math:`t_\mathrm{step}` the model's ``step_seconds`` (:data:`kernels.registry.CONTACT_MODELS`).

    Parameters
    ----------
    cases : sequence of kernels.Case
    model : str
        The model they run with; the Taichi batch models are never warned about.
    threshold_s : float
        Warn when the estimate exceeds this, s.

    Returns
    -------
    float or None
        The estimate, s (None for a model without one).
    """
    from .registry import CONTACT_MODELS  # noqa: PLC0415

    m = CONTACT_MODELS.get(model)
    if m is None or m.batch is not None:
        return None
    per = m.step_seconds
    steps = sum(int(c.n_steps) for c in cases)
    est = per * steps
    if est > threshold_s:
        import warnings  # noqa: PLC0415
        warnings.warn(f"model {model!r}: {len(cases)} cases, {steps} time steps run one by one in numpy, "
                      f"about {est / 60:.0f} min on one core (~{per * 1e3:g} ms per step); a sweep "
                      "(`squeal sweep`) spreads them over dask workers, and the batch models (spoint, "
                      "fastsim) run thousands of cases in seconds", ExpensiveRunWarning, stacklevel=3)
    return est
