"""Sweep specifications: TOML files naming a grid of :class:`kernels.Case` parameters.

A spec is parsed with :mod:`tomllib` and checked completely -- keys, types, ranges, the size of the
grid (before it is expanded) and every expanded case through :class:`kernels.Case` itself -- before any
work starts, so a typo fails in a second, not after an hour of simulation. Every error is a
``ValueError`` that names the file, the key and the value; a value that is allowed but implausible
(a speed above 200 km/h ...) gives an :class:`ImplausibleValueWarning`.

Units: SI everywhere, as in :class:`kernels.Case`, but a speed is always written with its unit, so that
``speed = 50`` (meant km/h, 180 km/h as m/s) cannot run: ``speed_kmh = 50`` (km/h), ``speed = "50 km/h"``
or ``speed = "13.9 m/s"`` (a string with its unit), or ``speed_ms = 13.9`` (m/s, explicit), in
``[axes]``, ``[fixed]`` and ``[[reference]]`` selections; a bare number for ``speed`` is refused with
these choices (:func:`speed_from_text`). km/h are converted with ``kernels.params.KMH``, so 50 km/h
is bit for bit the default case's speed. A speed outside 5..120 km/h is warned about (curve squeal is a
problem of tight curves, run slowly).

Layout (all sections but ``[sweep]`` and ``[axes]`` optional)::

    [sweep]
    name = "demo"                          # store attribute spec_name
    description = "..."

    [axes]                                 # the grid: product of all axes, in this order
    mu = [0.3, 0.4, 0.5]                   # a list ...
    gy = {start = 0.0, stop = -0.03, num = 4}     # ... or an inclusive linspace ...
    speed_kmh = {start = 30.0, stop = 70.0, step = 20.0}  # ... or an inclusive arange
                                           # (speed_kmh: km/h, stored as speed in m/s; also
                                           # speed = ["30 km/h", "50 km/h"] or speed_ms = [8.3])

    [fixed]                                # Case fields held constant (defaults: kernels.default_case)
    model = "spoint"
    preload = 50e3
    geometry = {wheel_radius = 0.39}       # sub-tables for Case.geometry / Case.material

    [[reference]]                          # a subset that also runs with another model (CONTACT)
    model = "contact"                      # default "contact"
    mu = [0.4]                             # sub-grid: values of the axes (others: all values)
    cases = [{mu = 0.3, gy = -0.01}]       # and/or explicit grid points
    duration = 0.2                         # optional, else [run] duration

    [[measure]]                            # a mitigation: the whole grid again with other values
    name = "wheel damper 0.002"            # unique; the report compares each measure with the grid
    wheel_damper_zeta = 0.002              # Case fields it changes (not axes, model or duration)

    [prescreen]                            # the linear pre-screen: its own (finer) grid, every case of it
    mu = {start = 0.25, stop = 0.6, num = 15}     # analysed by kernels.linear_stability (Case.analysis =
    gy = {start = 0.0, stop = -0.03, num = 61}    # "linear"): growth rate, frequency, wheel mode; no time loop
    model = "spoint"                       # the contact model linearised (default: the spec's model; one of
                                           # kernels.stability.LINEAR_MODELS); only axes of [axes] may be
                                           # given (the others take their [axes] values, [fixed] applies);
                                           # its cases count against max_cases and share the store

    [run]
    duration = 3.0                         # cap of every case's simulated time, s (it stops once decided)
    tail = 0                               # F2/F3 samples kept at the end of every case
    chunk = 64                             # cases per store chunk (and per Taichi batch)
    max_cases = 100000                     # refuse larger sweeps (raise it to run one on purpose)
    max_steps = 1000000                    # refuse cases of more time steps (likewise)

    [metrics]                              # analysis window and squeal thresholds (kernels defaults)
    window = 1000
    squeal_level_db = 40.0
    squeal_tonality_db = 20.0
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import warnings

import numpy as np

from kernels.params import KMH, case_key


class ImplausibleValueWarning(UserWarning):
    """A spec value that Case allows but that is unlikely to be meant (a unit slip?)."""


def _case_fields() -> tuple[tuple, tuple, tuple]:
    """(numeric, string, table) fields of :class:`kernels.Case`, read from its defaults.

    Read from the dataclass rather than listed here, so a field added to Case is sweepable at once.
    ``duration`` is set in ``[run]``, ``analysis`` by ``[prescreen]`` (its cases are the linear ones).
    """
    from kernels.params import Case  # noqa: PLC0415
    num, txt, tab = [], [], []
    for f in dataclasses.fields(Case):
        d = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if f.name in ("duration", "analysis"):  # set by [run] and by [prescreen]
            continue
        if dataclasses.is_dataclass(d):
            tab.append(f.name)
        elif isinstance(d, str):
            txt.append(f.name)
        elif isinstance(d, (int, float)) and not isinstance(d, bool):
            num.append(f.name)
    return tuple(num), tuple(txt), tuple(tab)


#: Case fields that take a number / a string (what axes and [fixed] may set), and sub-dataclasses
#: ([fixed] may set them as tables of numbers)
NUMERIC_FIELDS, STRING_FIELDS, TABLE_FIELDS = _case_fields()
SECTIONS = ("sweep", "axes", "fixed", "reference", "measure", "prescreen", "run", "metrics")
RUN_KEYS = ("duration", "tail", "chunk", "max_cases", "max_steps")
METRIC_KEYS = ("window", "squeal_level_db", "squeal_tonality_db")
#: Case fields that name an input file, with the value that names none (kernels.params: DEFAULT_WHEEL,
#: DERIVED_CURVE): relative paths are taken from the spec's folder
INPUT_FILES = {"wheel": "c20", "traction_curve": "contact"}
REFERENCE_KEYS = ("model", "duration", "cases")
DEFAULT_CHUNK = 64
#: spec keys in other units: key -> (Case field, factor to SI)
UNIT_KEYS = {"speed_kmh": ("speed", KMH), "speed_ms": ("speed", 1.0)}
#: Case fields that a spec must give with their unit: field -> {unit text: factor to SI}; the field's
#: own key then takes strings such as ``"50 km/h"`` (:func:`speed_from_text`), never a bare number
TEXT_UNITS = {"speed": {"km/h": KMH, "m/s": 1.0}}
#: the unit a field is shown in when the spec wrote it as text: field -> (unit, factor to SI)
TEXT_SHOWN = {"speed": ("km/h", KMH)}
#: default caps on the sweep size ([run] max_cases, max_steps): 100 000 SPOINT cases of 0.5 s are
#: about 7 min of kernels on 2 cores, one CONTACT case of 10^6 steps about 3 h
MAX_CASES = 100_000
MAX_STEPS = 1_000_000
#: (field, lo, hi, why): values outside are allowed but warned about (ImplausibleValueWarning)
PLAUSIBLE = (
    ("speed", 5.0 * KMH, 120.0 * KMH, "curve squeal is a problem of tight curves, run at 5..120 km/h"),
    ("mu", 0.0, 1.0, "dry wheel/rail friction is 0.2..0.7"),
    ("gy", -0.1, 0.1, "lateral creepage in curves is a few percent"),
    ("gx", -0.1, 0.1, "longitudinal creepage in curves is a few percent"),
    ("preload", 1e3, 250e3, "wheel loads are 20..200 kN"),
)


@dataclass(frozen=True)
class Reference:
    """A subset of the grid that runs again with ``model`` (a ``[[reference]]``) or with the Case fields
    ``fixed`` changed (a ``[[measure]]`` called ``name``, over the whole grid).

    ``select`` maps axis names to the allowed values (a sub-grid); ``points`` are explicit grid points
    (each a mapping axis -> value). A grid case is selected when it lies in the sub-grid, or -- when
    points are given -- matches one of the points.
    """

    model: str
    select: dict
    points: tuple
    duration: float | None
    fixed: dict = dataclasses.field(default_factory=dict)
    name: str = ""


@dataclass(frozen=True)
class Prescreen:
    """The linear pre-screen of a sweep (``[prescreen]``): its own grid, every case of it analysed with
    :func:`kernels.linear_stability` (``Case.analysis = "linear"``) instead of the time loop.

    ``axes`` holds every axis of ``[axes]`` in grid order, with the values ``[prescreen]`` gives (finer, as a
    rule) or else those of ``[axes]``; ``model`` is the contact model linearised (None: the grid's own, a
    ``model`` axis).
    """

    axes: dict
    model: str | None


@dataclass(frozen=True)
class Spec:
    """A parsed, validated sweep specification.

    Attributes
    ----------
    name, description : str
        From ``[sweep]``.
    source : str
        The file it was read from (``"<string>"`` for :func:`parse_spec` text).
    text : str
        The TOML text, stored verbatim in the store's ``spec_text`` attribute.
    axes : dict[str, tuple]
        Axis name -> values, in grid order.
    fixed : dict[str, Any]
        Fixed Case fields (sub-tables as dicts).
    references : tuple[Reference, ...]
    duration : float
        Simulated time per case, s.
    tail : int
        Retained F2/F3 samples per case.
    chunk : int
        Cases per store chunk.
    window : int
        Analysis window of the metrics, samples (kernels default: 1000, the paper's n).
    squeal_level_db, squeal_tonality_db : float
        Squeal verdict thresholds.
    max_cases, max_steps : int
        Caps on the number of cases and on the time steps of one case ([run], checked before the grid
        is expanded).
    prescreen : Prescreen or None
        The linear pre-screen (``[prescreen]``), None without one.
    """

    name: str
    description: str
    source: str
    text: str
    axes: dict
    fixed: dict
    references: tuple
    duration: float
    tail: int
    chunk: int
    window: int
    squeal_level_db: float
    squeal_tonality_db: float
    max_cases: int = MAX_CASES
    max_steps: int = MAX_STEPS
    prescreen: Prescreen | None = None

    @property
    def hash(self) -> str:
        """SHA-256 of the parsed content (comments and layout do not change it)."""
        return _digest(self.content())

    def content(self) -> dict:
        """The parsed spec as plain JSON-able data (what :attr:`hash` covers)."""
        return json.loads(json.dumps(tomllib.loads(self.text), default=str))

    def settings(self) -> dict:
        """Settings that every case of one store must share: tail, window and squeal thresholds."""
        return {"tail": self.tail, "window": self.window, "squeal_level_db": self.squeal_level_db,
                "squeal_tonality_db": self.squeal_tonality_db}

    def cases(self) -> list:
        """Expand the grid and the reference subsets into validated :class:`kernels.Case` objects.

        Order: the grid (last axis fastest), then each reference subset in grid order, then the
        ``[prescreen]`` grid (its cases with ``analysis = "linear"``); a case that occurs twice (same
        parameters) is kept once.
        """
        return _expand(self)

    def measure_pairs(self) -> list[tuple[str, str, str]]:
        """``(measure name, case_key of the grid case, case_key of the same grid point with the measure)``
        for every ``[[measure]]`` and grid point: what the report compares, point by point."""
        points = list(_grid(self))
        base = [case_key(_build(self, p)[0]) for p in points]  # once, not once per measure
        return [(ref.name, b, case_key(_build(self, p, ref)[0]))
                for ref in self.references if ref.name for p, b in zip(points, base)]


def shipped_specs() -> list[str]:
    """Names of the specs shipped in :mod:`sweeps` (``demo``, ``paper``, ``nightly`` ...)."""
    return sorted(p.name[:-5] for p in resources.files("sweeps").iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str | Path) -> Spec:
    """Read and validate a spec: a shipped name (``"demo"``) or a path to a TOML file.

    Raises
    ------
    ValueError
        The file does not exist, is not valid TOML, or any key/value is not allowed; the message names
        the file, the key and the value.
    """
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        shipped = resources.files("sweeps") / f"{name_or_path}.toml"
        if not shipped.is_file():
            raise ValueError(f"sweep spec {str(name_or_path)!r} is neither a file nor a shipped spec; "
                             f"shipped specs: {shipped_specs()}")
        return parse_spec(shipped.read_text(), source=str(shipped))
    if not p.is_file():
        raise ValueError(f"sweep spec file {str(p)!r} does not exist")
    return parse_spec(p.read_text(), source=str(p))


def parse_spec(text: str, source: str = "<string>") -> Spec:
    """Parse and validate spec ``text``; ``source`` names it in error messages.

    Every expanded case is built once here, so :meth:`Spec.cases` cannot fail later.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{source}: not valid TOML: {e}") from None
    err = _Errors(source)
    err.unknown("", doc, SECTIONS)
    sweep = _table(err, doc, "sweep", required=True)
    err.unknown("sweep", sweep, ("name", "description"))
    name = _string(err, "sweep", "name", sweep.get("name"), required=True)
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        err.fail("sweep", "name", name, "use letters, digits, '_', '-', '.' only")
    description = _string(err, "sweep", "description", sweep.get("description", ""))

    # [run] first: its caps bound the work of expanding the axes
    run = _table(err, doc, "run")
    err.unknown("run", run, RUN_KEYS)
    duration = _number(err, "run", "duration", run.get("duration", _case_default("duration")), lo=0.0,
                       lo_open=True)
    tail = _integer(err, "run", "tail", run.get("tail", 0), lo=0)
    chunk = _integer(err, "run", "chunk", run.get("chunk", DEFAULT_CHUNK), lo=1)
    max_cases = _integer(err, "run", "max_cases", run.get("max_cases", MAX_CASES), lo=1)
    max_steps = _integer(err, "run", "max_steps", run.get("max_steps", MAX_STEPS), lo=2)

    axes_doc = _table(err, doc, "axes", required=True)
    if not axes_doc:
        err.fail("", "axes", axes_doc, "give at least one axis, e.g. mu = [0.3, 0.4]")
    err.unknown("axes", axes_doc, NUMERIC_FIELDS + STRING_FIELDS + tuple(UNIT_KEYS))
    axes, written = {}, {}
    for k, v in axes_doc.items():
        name_, factor = UNIT_KEYS.get(k, (k, 1.0))
        if name_ in axes:
            err.fail("axes", k, v, f"{name_} is already an axis (as {written[name_]}); give it once")
        given = _with_unit(err, "axes", k, v) if k in TEXT_UNITS else v
        axes[name_], written[name_] = _axis(err, k, given, max_cases, factor), k
        if name_ in INPUT_FILES:
            axes[name_] = tuple(_input_path(err, name_, w) for w in axes[name_])
    size = math.prod(len(a) for a in axes.values())
    if size > max_cases:
        shape = " x ".join(f"{written[k]} {len(a)}" for k, a in axes.items())
        err.fail("", "axes", {written[k]: len(a) for k, a in axes.items()},
                 f"the grid ({shape}) has {size} cases, more than [run] max_cases = {max_cases}; shrink "
                 "the axes, or raise [run] max_cases to run a sweep that large on purpose")

    fixed_doc = _table(err, doc, "fixed")
    err.unknown("fixed", fixed_doc, NUMERIC_FIELDS + STRING_FIELDS + TABLE_FIELDS + tuple(UNIT_KEYS))
    fixed = {}
    for k, v in fixed_doc.items():
        name_, factor = UNIT_KEYS.get(k, (k, 1.0))
        if name_ in axes:
            err.fail("fixed", k, v, f"{name_} is also an axis; set it in [axes] or [fixed], not both")
        if name_ in fixed:
            err.fail("fixed", k, v, f"{name_} is already set (as {written[name_]}); give it once")
        given = _with_unit(err, "fixed", k, v) if k in TEXT_UNITS else v
        fixed[name_], written[name_] = _fixed_value(err, k, given, factor), k

    metrics = _table(err, doc, "metrics")
    err.unknown("metrics", metrics, METRIC_KEYS)
    from kernels.squeal import metrics as km  # noqa: PLC0415  (kernels import is slow: keep --help fast)
    window = _integer(err, "metrics", "window", metrics.get("window", km.N_WINDOW), lo=2)
    level = _number(err, "metrics", "squeal_level_db", metrics.get("squeal_level_db", km.SQUEAL_LEVEL_DB))
    tonal = _number(err, "metrics", "squeal_tonality_db",
                    metrics.get("squeal_tonality_db", km.SQUEAL_TONALITY_DB))

    ref_doc = doc.get("reference", [])
    if isinstance(ref_doc, dict):
        ref_doc = [ref_doc]
    if not isinstance(ref_doc, list) or not all(isinstance(r, dict) for r in ref_doc):
        err.fail("", "reference", ref_doc, "must be a table [reference] or tables [[reference]]")
    references = tuple(_reference(err, i, r, axes, max_cases) for i, r in enumerate(ref_doc))
    measure_doc = doc.get("measure", [])
    if not isinstance(measure_doc, list) or not all(isinstance(r, dict) for r in measure_doc):
        err.fail("", "measure", measure_doc, "must be tables [[measure]], each with a name and the Case fields "
                 "it changes")
    base_model = fixed.get("model", _case_default("model"))
    measures = tuple(_measure(err, i, r, axes, base_model) for i, r in enumerate(measure_doc))
    names = [m.name for m in measures]
    if len(set(names)) < len(names):
        err.fail("measure", "name", names, "every measure needs its own name")
    references += measures
    prescreen = _prescreen(err, doc, axes, written, base_model, max_cases) if "prescreen" in doc else None

    spec = Spec(name=name, description=description, source=source, text=text, axes=axes, fixed=fixed,
                references=references, duration=duration, tail=tail, chunk=chunk, window=window,
                squeal_level_db=level, squeal_tonality_db=tonal, max_cases=max_cases, max_steps=max_steps,
                prescreen=prescreen)
    _validate_cases(spec, err, written)
    return spec


# --------------------------------------------------------------------------------------------------
# internals

class _Errors:
    """Builds the messages: ``<file>: [section] key = value is not allowed: why``."""

    def __init__(self, source):
        self.source = source

    def fail(self, section, key, value, why):
        where = f"[{section}] {key}" if section else key
        raise ValueError(f"{self.source}: {where} = {value!r} is not allowed: {why}")

    def unknown(self, section, table, allowed):
        for k in table:
            if k not in allowed:
                close = difflib.get_close_matches(k, allowed, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                where = f"[{section}]" if section else "top level"
                raise ValueError(f"{self.source}: unknown key {k!r} in {where}; {hint}"
                                 f"allowed keys: {', '.join(allowed)}")


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()


def _case_default(name):
    from kernels.params import Case  # noqa: PLC0415
    return next(f.default for f in dataclasses.fields(Case) if f.name == name)


def _table(err, doc, key, required=False):
    if key not in doc:
        if required:
            err.fail("", key, None, f"the spec needs a [{key}] table")
        return {}
    if not isinstance(doc[key], dict):
        err.fail("", key, doc[key], f"must be a table [{key}]")
    return doc[key]


def _string(err, section, key, value, required=False):
    if value is None and required:
        err.fail(section, key, value, "required")
    if not isinstance(value, str):
        err.fail(section, key, value, "must be a string")
    return value


def _input_path(err, key: str, value: str) -> str:
    """A Case field that names an input file (:data:`INPUT_FILES`: ``wheel``, ``traction_curve``): its built-in
    value as it is, or the file's path made absolute, a relative one taken from the spec file's folder (so a
    spec and its files travel together, and the store records where each file was); other fields as given."""
    if key not in INPUT_FILES or value == INPUT_FILES[key]:
        return value
    path = Path(value).expanduser()
    if not path.is_absolute():
        spec_file = Path(err.source)
        path = (spec_file.parent if spec_file.is_file() else Path.cwd()) / path
    return str(path.resolve())


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _number(err, section, key, value, lo=None, lo_open=False):
    if not _is_number(value) or not math.isfinite(value):
        err.fail(section, key, value, "must be a finite number")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        err.fail(section, key, value, f"must be {'>' if lo_open else '>='} {lo:g}")
    return float(value)


def _integer(err, section, key, value, lo=None):
    if not isinstance(value, int) or isinstance(value, bool):
        err.fail(section, key, value, "must be an integer")
    if lo is not None and value < lo:
        err.fail(section, key, value, f"must be >= {lo}")
    return value


def _clean(x: float) -> float:
    """Round range values to 12 significant digits: 0.30000000000000004 -> 0.3 (stable case keys)."""
    return float(f"{x:.12g}")


def _axis(err, key, value, max_n: int, factor: float = 1.0, section: str = "axes") -> tuple:
    """One axis: a list, or a range table {start, stop, num} / {start, stop, step} (stop included).

    At most ``max_n`` values (checked before they are made); numbers are multiplied by ``factor``
    (a unit key such as ``speed_kmh``) after the range is cleaned in the spec's own unit; errors name
    ``section`` (``[axes]``, or ``[prescreen]`` for its finer axes).
    """
    too_many = (f"more than [run] max_cases = {max_n} values; shrink the axis, or raise [run] "
                "max_cases to run a sweep that large on purpose")
    if isinstance(value, dict):
        if key in STRING_FIELDS:
            err.fail(section, key, value, "a string axis must be a list of strings")
        err.unknown(f"{section}.{key}", value, ("start", "stop", "num", "step"))
        if "start" not in value or "stop" not in value or ("num" in value) == ("step" in value):
            err.fail(section, key, value, "a range needs start, stop and exactly one of num or step")
        start = _number(err, section, f"{key}.start", value["start"])
        stop = _number(err, section, f"{key}.stop", value["stop"])
        if "num" in value:
            num = _integer(err, section, f"{key}.num", value["num"], lo=1)
            if num > max_n:
                err.fail(section, f"{key}.num", num, too_many)
            vals = np.linspace(start, stop, num)
        else:
            step = _number(err, section, f"{key}.step", value["step"])
            if step == 0 or (stop - start) * step < 0:
                err.fail(section, f"{key}.step", step, f"must be non-zero and go from {start:g} to {stop:g}")
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n > max_n:
                err.fail(section, f"{key}.step", step, f"gives {n} values from {start:g} to {stop:g}, {too_many}")
            vals = start + step * np.arange(n)
        values = tuple(_clean(x) * factor if factor != 1.0 else _clean(x) for x in vals)
    elif isinstance(value, list):
        if not value:
            err.fail(section, key, value, "an axis needs at least one value")
        if len(value) > max_n:
            err.fail(section, key, f"[{len(value)} values]", too_many)
        for x in value:
            if key in STRING_FIELDS and not isinstance(x, str):
                err.fail(section, key, value, f"every value must be a string (got {x!r})")
            if (key in NUMERIC_FIELDS or key in UNIT_KEYS) and (not _is_number(x) or not math.isfinite(x)):
                err.fail(section, key, value, f"every value must be a finite number (got {x!r})")
        values = tuple(value) if key in STRING_FIELDS else tuple(float(x) * factor for x in value)
    else:
        err.fail(section, key, value, "must be a list or a range table {start, stop, num|step}")
    if len(set(values)) != len(values):
        err.fail(section, key, value, "values must be distinct")
    return values


def _fixed_value(err, key, value, factor: float = 1.0):
    if key in TABLE_FIELDS:
        from kernels.params import ContactGeometry, Material  # noqa: PLC0415
        cls = Material if key == "material" else ContactGeometry
        if not isinstance(value, dict):
            err.fail("fixed", key, value, f"must be a table of {cls.__name__} fields")
        names = tuple(f.name for f in dataclasses.fields(cls))
        err.unknown(f"fixed.{key}", value, names)
        out = {}
        for k, x in value.items():
            out[k] = _number(err, "fixed", f"{key}.{k}", x)
        try:
            cls(**out)
        except ValueError as e:
            err.fail("fixed", key, value, str(e))
        return out
    if key in STRING_FIELDS:
        return _input_path(err, key, _string(err, "fixed", key, value))
    if not _is_number(value) or not math.isfinite(value):
        err.fail("fixed", key, value, "must be a finite number")
    return float(value) * factor


def _reference(err, i, doc, axes, max_n) -> Reference:
    sec = f"reference {i}" if i else "reference"
    aliases = {k: f for k, (f, _) in UNIT_KEYS.items() if f in axes}
    err.unknown(sec, doc, REFERENCE_KEYS + tuple(axes) + tuple(aliases))
    model = _string(err, sec, "model", doc.get("model", "contact"))
    dur = doc.get("duration")
    dur = None if dur is None else _number(err, sec, "duration", dur, lo=0.0, lo_open=True)

    def on_grid(key, x):
        """The axis value that ``x`` (written as spec key ``key``) names."""
        field_, factor = UNIT_KEYS.get(key, (key, 1.0))
        ax = axes[field_]
        shown = [_clean(a / factor) for a in ax] if factor != 1.0 else list(ax)
        written_x = x
        if key in TEXT_UNITS:
            unit, to_si = TEXT_SHOWN[key]
            shown = [f"{_clean(a / to_si):g} {unit}" for a in ax]
            x = _with_unit(err, sec, key, x)
        if field_ in STRING_FIELDS:
            if x not in ax:
                err.fail(sec, key, x, f"not a value of the axis ({shown})")
            return x
        if not _is_number(x):
            err.fail(sec, key, x, "must be a number")
        hit = [a for a in ax if math.isclose(a, x * factor, rel_tol=1e-9, abs_tol=1e-12)]
        if not hit:
            err.fail(sec, key, written_x, f"not a value of the axis ({shown})")
        return hit[0]

    select = {}
    for k, v in doc.items():
        if k in axes or k in aliases:
            if k in TEXT_UNITS and isinstance(v, dict):
                _with_unit(err, sec, k, v)  # refused with the choices
            vals = _axis(err, k, v, max_n) if isinstance(v, dict) else (v if isinstance(v, list) else [v])
            if not vals:
                err.fail(sec, k, v, "select at least one value")
            select[aliases.get(k, k)] = tuple(on_grid(k, x) for x in vals)
    points = []
    raw = doc.get("cases", [])
    if not isinstance(raw, list) or not all(isinstance(p, dict) for p in raw):
        err.fail(sec, "cases", raw, "must be a list of tables like {mu = 0.4, gy = -0.01}")
    for p in raw:
        err.unknown(f"{sec}.cases", p, tuple(axes) + tuple(aliases))
        if not p:
            err.fail(sec, "cases", raw, "an empty point {} would select the whole grid")
        points.append({aliases.get(k, k): on_grid(k, x) for k, x in p.items()})
    return Reference(model=model, select=select, points=tuple(points), duration=dur)


def _measure(err, i, doc, axes, model) -> Reference:
    sec = f"measure {i}" if i else "measure"
    err.unknown(sec, doc, ("name",) + NUMERIC_FIELDS + STRING_FIELDS)
    name = _string(err, sec, "name", doc.get("name"), required=True)
    changes = {}
    for k, v in doc.items():
        if k == "name":
            continue
        if k in axes or k in ("model", "run_until"):
            err.fail(sec, k, v, "a measure changes a case's physics, not " + (
                "an axis of the grid" if k in axes else "how it is run"))
        changes[k] = _fixed_value(err, k, v)
    if not changes:
        err.fail(sec, "name", name, "a measure must change at least one Case field (e.g. wheel_damper_zeta)")
    return Reference(model=model, select={}, points=(), duration=None, fixed=changes, name=name)


def _prescreen(err, doc, axes, written, base_model, max_cases) -> Prescreen:
    """``[prescreen]``: finer values of axes of ``[axes]`` (the others as there) and ``model``, the contact model
    linearised (default the spec's model; :data:`kernels.stability.LINEAR_MODELS`)."""
    from kernels.stability.linear import LINEAR_MODELS  # noqa: PLC0415
    sec = "prescreen"
    ps = _table(err, doc, sec)
    aliases = {k: f for k, (f, _) in UNIT_KEYS.items() if f in axes}
    err.unknown(sec, ps, ("model",) + tuple(k for k in axes if k != "model") + tuple(aliases))
    model = ps.get("model", None if "model" in axes else base_model)  # None: each case's model of the axis
    for m in [model] if model is not None else axes["model"]:
        if _string(err, sec, "model", m) not in LINEAR_MODELS:
            err.fail(sec, "model", m, f"must be one of {list(LINEAR_MODELS)} (the contact models with a "
                     "linearisation, kernels.linear_stability)")
    given = {}
    for k, v in ps.items():
        if k == "model":
            continue
        name_, factor = UNIT_KEYS.get(k, (k, 1.0))
        if name_ in given:
            err.fail(sec, k, v, f"{name_} is already given; give it once")
        v = _with_unit(err, sec, k, v) if k in TEXT_UNITS else v
        given[name_] = _axis(err, k, v, max_cases, factor, section=sec)
    grid = {k: given.get(k, vals) for k, vals in axes.items()}
    size = math.prod(len(a) for a in grid.values())
    if size > max_cases:
        err.fail(sec, "axes", {written[k]: len(a) for k, a in grid.items()},
                 f"the pre-screen grid has {size} cases, more than [run] max_cases = {max_cases}; shrink its "
                 "axes, or raise [run] max_cases to run a pre-screen that large on purpose")
    return Prescreen(axes=grid, model=model)


def _grid(spec, axes=None):
    axes = spec.axes if axes is None else axes
    names = list(axes)
    for values in itertools.product(*(axes[k] for k in names)):
        yield dict(zip(names, values))


#: the marker of the pre-screen among the case groups of :func:`_groups` (a Reference is a grid subset)
PRESCREEN = "prescreen"


def _groups(spec):
    """(group, grid point) of every case the spec names, in order: the grid (group None), each reference's
    subset (the Reference), the pre-screen's grid (group :data:`PRESCREEN`)."""
    for ref in (None,) + spec.references:
        for point in _grid(spec):
            if ref is None or _selected(ref, point):
                yield ref, point
    if spec.prescreen is not None:
        for point in _grid(spec, spec.prescreen.axes):
            yield PRESCREEN, point


def _selected(ref: Reference, point: dict) -> bool:
    if not all(point[k] in vals for k, vals in ref.select.items()):
        return False
    return not ref.points or any(all(point[k] == v for k, v in p.items()) for p in ref.points)


def _build(spec, point, ref=None):
    """(Case, {field: section}) for one grid point; raises kernels' ValueError unchanged."""
    from kernels.params import Case, ContactGeometry, Material  # noqa: PLC0415
    kw = {"duration": spec.duration}
    where = {"duration": "run"}
    for k, v in spec.fixed.items():
        if k == "material":
            v = Material(**v)
        elif k == "geometry":
            v = ContactGeometry(**v)
        kw[k] = v
        where[k] = "fixed"
    kw.update(point)
    where.update({k: "axes" for k in point})
    if ref == PRESCREEN:
        kw["analysis"] = "linear"
        if spec.prescreen.model is not None:
            kw["model"] = spec.prescreen.model
        where["model"] = where["analysis"] = "prescreen"
        where.update({k: "prescreen" for k in point if k in spec.prescreen.axes})
        return Case(**kw), where, kw
    if ref is not None:
        kw["model"] = ref.model
        where["model"] = "reference"
        kw.update(ref.fixed)
        where.update({k: "measure" for k in ref.fixed})
        if ref.duration is not None:
            kw["duration"] = ref.duration
            where["duration"] = "reference"
    return Case(**kw), where, kw


def _expand(spec):
    cases, seen = [], set()
    for ref, point in _groups(spec):
        case = _build(spec, point, ref)[0]
        key = case_key(case)
        if key not in seen:
            seen.add(key)
            cases.append(case)
    return cases


def _check_wheel(case, checked: set) -> None:
    """A case's own wheel: its section file read and its contact point on the file's tread, once per
    (file, contact offset) -- before the store, as every other field."""
    from kernels.params import DEFAULT_WHEEL  # noqa: PLC0415
    if case.wheel == DEFAULT_WHEEL or (case.wheel, case.contact_offset) in checked:
        return
    from kernels.dynamics.wheel_section import read_section  # noqa: PLC0415
    try:
        read_section(case.wheel).profile.contact_point(case.contact_offset)
    except ValueError as e:
        raise ValueError(f"Case.wheel = {case.wheel!r}: {e}") from None
    checked.add((case.wheel, case.contact_offset))


def _validate_cases(spec, err, written):
    """Build every case once; name the section/key of a value Case refuses (as the spec wrote it:
    ``written`` maps a Case field to its spec key, e.g. speed -> speed_kmh); cap the step count and
    the number of cases; warn once per field about implausible values."""
    n_total, seen, wheels = 0, {name: set() for name, *_ in PLAUSIBLE}, set()
    extra = (PRESCREEN,) if spec.prescreen is not None else ()
    for ref_i, ref in enumerate((None,) + spec.references + extra):
        n_sel = 0
        linear = ref == PRESCREEN
        for point in _grid(spec, spec.prescreen.axes if linear else None):
            if ref is not None and not linear and not _selected(ref, point):
                continue
            n_sel += 1
            try:
                case = _build(spec, point, ref)[0]
                _check_wheel(case, wheels)
            except ValueError as e:
                m = re.search(r"Case\.(\w+)", str(e))
                field = m.group(1) if m else None
                _refuse_unwritten(spec, written, field, point, ref, ref_i, e)
                sec = _where_of(spec, field, ref, ref_i)
                at = ", ".join(_shown(written, k, v) for k, v in point.items())
                shown = _shown(written, field, _value_of(spec, field, point, ref)).replace("=", " = ", 1)
                raise ValueError(f"{spec.source}: [{sec}] {shown} is not allowed (case {at}): {e}") from None
            if linear:  # no time loop: no step count, window or tail to check
                _check_derived_sizes(spec, written, case, point, ref, ref_i)
                for name in seen:
                    seen[name].add(getattr(case, name))
                continue
            if case.n_steps < spec.window:
                sec = "reference" if ref is not None and ref.duration is not None else "run"
                err.fail(sec, "duration", case.duration,
                         f"{case.n_steps} time steps at speed {case.speed:g} m/s, fewer than the "
                         f"{spec.window}-sample analysis window ([metrics] window); simulate at least "
                         f"{spec.window * case.dt:.4g} s")
            if case.n_steps > spec.max_steps:
                sec = "reference" if ref is not None and ref.duration is not None else "run"
                err.fail(sec, "duration", case.duration,
                         f"{case.n_steps} time steps (duration / (dx / speed), dx = {case.dx:g} m, speed = "
                         f"{case.speed:g} m/s), more than [run] max_steps = {spec.max_steps}; shorten it, or "
                         "raise [run] max_steps to run cases that long on purpose")
            if spec.tail > case.n_steps:
                err.fail("run", "tail", spec.tail, f"longer than the {case.n_steps} time steps of a case")
            _check_derived_sizes(spec, written, case, point, ref, ref_i)
            for name in seen:
                seen[name].add(getattr(case, name))
        if ref is not None and not linear and n_sel == 0:
            err.fail(_where_of(spec, None, ref, ref_i), "cases", ref.points, "selects no grid point")
        n_total += n_sel
    if n_total > spec.max_cases:
        err.fail("run", "max_cases", spec.max_cases,
                 f"the grid, its [[reference]] subsets and its [prescreen] have {n_total} cases; shrink them, "
                 "or raise [run] max_cases to run a sweep that large on purpose")
    for name, lo, hi, why in PLAUSIBLE:
        key, factor = _written(written, name)
        odd = sorted(_clean(x / factor) for x in seen[name] if not lo <= x <= hi)
        if odd:
            lo_w, hi_w = _clean(lo / factor), _clean(hi / factor)
            unit = f" {_unit_of(key)}" if _unit_of(key) else {"preload": " N"}.get(name, "")
            hint = ("; a speed in m/s is written speed_ms or \"... m/s\", one in km/h speed_kmh or \"... km/h\""
                    if name == "speed" else "")
            warnings.warn(f"{spec.source}: {key} = {odd[:5]} is outside {lo_w:g}..{hi_w:g}{unit}, which is "
                          f"implausible: {why}{hint}", ImplausibleValueWarning, stacklevel=3)


#: Case fields whose allowed range depends on other fields: when the spec leaves such a field at its
#: default, a refusal names the fields the spec did write (preload = 1e-3 N refuses the default seed
#: impulse of 3.6e-3 N s, a 100 N force for one step: the message names preload, not "seed_impulse = None")
DEPENDS_ON = {"seed_impulse": ("preload", "dx", "speed"), "duration": ("dx", "speed")}


def _refuse_unwritten(spec, written, field, point, ref, ref_i, e) -> None:
    """Refuse a case whose ``field`` the spec does not set (its default applies) by the keys it did set."""
    if field is None or _value_of(spec, field, point, ref) is not None:
        return
    default = _case_default(field)
    blamed = [k for k in DEPENDS_ON.get(field, ()) if _value_of(spec, k, point, ref) is not None]
    at = ", ".join(_shown(written, k, v) for k, v in point.items())
    if blamed:
        k = blamed[0]
        shown = _shown(written, k, _value_of(spec, k, point, ref)).replace("=", " = ", 1)
        raise ValueError(f"{spec.source}: [{_where_of(spec, k, ref, ref_i)}] {shown} is not allowed (case "
                         f"{at}): with it the default {field} = {default!r} (not set in the spec) is refused: "
                         f"{e}; change {_written(written, k)[0]}, or set [fixed] {field}") from None
    raise ValueError(f"{spec.source}: the default {field} = {default!r} (not set in the spec) is not allowed "
                     f"(case {at}): {e}; set [fixed] {field}") from None


def _check_derived_sizes(spec, written, case, point, ref, ref_i) -> None:
    """Refuse a case whose derived sizes (its CONTACT grid and that grid's memory,
    :func:`kernels.sizes.check_case`) are too large, naming the spec key of ``dx``."""
    from kernels.sizes import check_case  # noqa: PLC0415
    try:
        check_case(case)
    except ValueError as e:
        at = ", ".join(_shown(written, k, v) for k, v in point.items())
        shown = _shown(written, "dx", case.dx).replace("=", " = ", 1)
        raise ValueError(f"{spec.source}: [{_where_of(spec, 'dx', ref, ref_i)}] {shown} is not allowed (case "
                         f"{at}): {e}") from None


def _written(written, field):
    """(spec key, factor to SI) of Case field ``field`` as the spec wrote it (a unit key's factor, or
    the unit a text value is shown in: ``speed = "50 km/h"`` is shown in km/h)."""
    key = written.get(field, field)
    if key in TEXT_UNITS:
        return key, TEXT_SHOWN[key][1]
    return key, UNIT_KEYS.get(key, (field, 1.0))[1]


def _unit_of(key) -> str:
    """The unit a spec key's numbers are in ('' for SI fields without one)."""
    if key in TEXT_UNITS:
        return TEXT_SHOWN[key][0]
    return {"speed_kmh": "km/h", "speed_ms": "m/s"}.get(key, "")


def _shown(written, field, value) -> str:
    """``key=value`` of a Case field in the spec's own key and unit (speed_kmh=50.0, not speed=13.9;
    speed='50 km/h' where the spec wrote the unit in the value)."""
    key, factor = _written(written, field)
    if factor != 1.0 and _is_number(value):
        value = _clean(value / factor)
    if key in TEXT_UNITS and _is_number(value):
        return f"{key}={f'{value:g} {_unit_of(key)}'!r}"
    return f"{key}={value!r}"


#: a number followed by its unit, e.g. ``50 km/h``, ``13.9 m/s``, ``1e1km/h``
_WITH_UNIT = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S+)\s*")


def speed_from_text(text: str) -> float:
    """A speed written with its unit, in m/s: ``"50 km/h"`` -> 13.888..., ``"13.9 m/s"`` -> 13.9.

    km/h are converted with ``kernels.params.KMH`` (``float("50") * KMH``, bit for bit what
    ``speed_kmh = 50`` gives).

    Raises
    ------
    ValueError
        Not a number followed by ``km/h`` or ``m/s``.
    """
    return _text_to_si("speed", text)


def _text_to_si(field_: str, text) -> float:
    units = TEXT_UNITS[field_]
    m = _WITH_UNIT.fullmatch(text) if isinstance(text, str) else None
    if m is None or m.group(2) not in units:
        raise ValueError(f"{text!r} is not a {field_} with its unit: write a number and one of "
                         f"{', '.join(units)}, e.g. \"50 km/h\"")
    value = float(m.group(1))
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite {field_}")
    return value * units[m.group(2)]


def _with_unit(err, section, key, value):
    """A spec value of a field that needs its unit (``speed``): text such as ``"50 km/h"`` (or a list of
    such texts) to SI numbers; a bare number or a range table is refused with the ways to write it."""
    if isinstance(value, dict):
        err.fail(section, key, value, f"a range of {key}s needs its unit in the key: {key}_kmh = {{start = ..., "
                 f"stop = ..., step = ...}} (km/h) or {key}_ms = {{...}} (m/s)")
    items = value if isinstance(value, list) else [value]
    bare = next((x for x in items if _is_number(x)), None)
    if bare is not None:
        err.fail(section, key, value, f"a {key} needs its unit: write {key}_kmh = {bare:g} (km/h), {key} = "
                 f"\"{bare:g} km/h\", or {key}_ms = {bare:g} (m/s)")
    try:
        si = [_text_to_si(key, x) for x in items]
    except ValueError as e:
        err.fail(section, key, value, str(e))
    return si if isinstance(value, list) else si[0]


def _where_of(spec, field, ref, ref_i):
    """The spec section a Case field of an expanded case came from."""
    if ref == PRESCREEN:
        given = _prescreen_given(spec)
        if field in ("model", "analysis") or field in given:
            return "prescreen"
        ref = None  # the rest as the grid's
    ref_sec = f"reference {ref_i - 1}" if ref_i > 1 else "reference"
    if ref is not None and ref.name:
        k = [r for r in spec.references if r.name].index(ref)
        if field in ref.fixed or field not in spec.axes and field not in spec.fixed:
            return f"measure {k}" if k else "measure"
    if ref is not None and (field == "model" or (field == "duration" and ref.duration is not None)):
        return ref_sec
    if field in spec.axes:
        return "axes"
    if field in spec.fixed:
        return "fixed"
    if field == "duration":
        return "run"
    return ref_sec if ref is not None else "fixed"


def _prescreen_given(spec) -> set:
    """The axes whose values ``[prescreen]`` gives itself (the others are those of ``[axes]``)."""
    return {k for k, v in spec.prescreen.axes.items() if v != spec.axes[k]}


def _value_of(spec, field, point, ref):
    if ref == PRESCREEN:
        if field == "model" and spec.prescreen.model is not None:
            return spec.prescreen.model
        ref = None
    if ref is not None and field in ref.fixed:
        return ref.fixed[field]
    if ref is not None and field == "model":
        return ref.model
    if ref is not None and field == "duration" and ref.duration is not None:
        return ref.duration
    if field in point:
        return point[field]
    if field in spec.fixed:
        return spec.fixed[field]
    if field == "duration":
        return spec.duration
    return None
