"""The store's schema: its variables, their attributes and encoding, the pending block of new cases, the
friction-curve variables, the provenance attributes.

Part of :mod:`services.store`; the layout is described there.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
from pathlib import Path

import numpy as np

#: case status codes (variable ``status``); every reader and writer of a store uses these names
PENDING, DONE, FAILED = 0, 1, 2
STATUS_NAMES = {PENDING: "pending", DONE: "done", FAILED: "failed"}
STATUS_ATTRS = {"units": "1", "long_name": "case status", "flag_values": [PENDING, DONE, FAILED],
                "flag_meanings": "pending done failed"}

#: the other per-case data variables besides the metrics
RESULT_ATTRS = {
    "reason": ("1", "why the case failed ('' when done)"),
    "runtime": ("s", "kernel wall time per case (batch time / cases in the batch)"),
    "written_at": ("s", "POSIX time the result of the case was written"),
    "friction_curve": ("1", "index of the SPOINT friction curve along 'curve' (-1: none)"),
}
TAILS = ("F2_tail", "F3_tail")
#: per-case arrays along the wheel's modes (dimension ``wheel_mode``, in the order of the shipped wheel modes)
MODE_ARRAYS = {"sound_power_mode": ("W", "sound power radiated by each wheel mode, window mean")}
#: per-case arrays along the envelope windows of the state monitor (dimension ``envelope_window``, windows of
#: kernels.squeal.state.envelope_steps steps from the start of the case, as many as the longest cap holds):
#: NaN after the case stopped, so a done case holds at least one value, not all
ENVELOPES = {"F2_envelope": ("dB re 1 N", "level of the lateral force change from the static state per envelope "
                                          "window, 20 log10(rms about the window mean / 1 N), the envelope the state "
                                          "is decided from (NaN after the case stopped)")}
#: the per-case arrays with a second dimension: NaN-filled until a case is computed, written whole per case
CASE_ARRAYS = TAILS + tuple(MODE_ARRAYS) + tuple(ENVELOPES)
FRICTION_VARS = ("friction_s", "friction_mu", "friction_coulomb_mu", "friction_source")
#: units of the fields of a stored calibration table (attribute ``calibrations``)
CALIBRATION_UNITS = {"xi": "1", "K": "m/N", "beta": "1", "key": "mu, A (1/m), B (1/m), N (N), G (Pa), nu, V (m/s), "
                     "dx (m)", "fit_error_db": "dB", "fit_error_deg": "deg"}


def _calibrations_attr(calibrations) -> str:
    return json.dumps({"units": CALIBRATION_UNITS, "tables": [c.to_dict() for c in calibrations]})


def _linear_metrics() -> dict:
    """The linear pre-screen's per-case results (:data:`kernels.stability.LINEAR_METRICS`)."""
    from kernels.stability.linear import LINEAR_METRICS  # noqa: PLC0415
    return LINEAR_METRICS


def _result_vars() -> tuple:
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    return tuple(METRICS) + tuple(_linear_metrics()) + ("status", "reason", "runtime", "written_at") + CASE_ARRAYS


def computes(name: str, analysis, n: int) -> np.ndarray:
    """Per case: whether its analysis computes result variable ``name``, so that a done case must hold it.

    ``analysis`` is the per-case ``analysis`` parameter of the ``n`` cases (``"time"`` or ``"linear"``; None: a
    store from before the pre-screen, every case ``"time"``). The time loop's metrics, tails and per-mode arrays
    belong to ``"time"`` cases, the :data:`kernels.stability.LINEAR_METRICS` to ``"linear"`` ones; the
    bookkeeping (status, reason, runtime, written_at) to both.
    """
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    linear = np.zeros(n, bool) if analysis is None else \
        np.array([str(a) == "linear" for a in np.asarray(analysis).ravel()], bool)  # any string dtype zarr gives
    if name in _linear_metrics():
        return linear
    if name in METRICS or name in CASE_ARRAYS:
        return ~linear
    return np.ones_like(linear)


def _for_store(name, v):
    if name == "reason":
        return np.array([str(x) for x in np.asarray(v, dtype=object).ravel()], dtype=object)
    if name == "status":
        return np.asarray(v, np.int8)
    return np.asarray(v, float)


def _case_block(cases, spec, start: int):
    """A Dataset of pending entries for ``cases``, numbered from ``start``."""
    import dask.array as da  # noqa: PLC0415
    import xarray as xr  # noqa: PLC0415
    from kernels.squeal.metrics import METRIC_ATTRS, METRICS  # noqa: PLC0415
    from kernels.params import case_key, case_record, parameter_attrs  # noqa: PLC0415
    n = len(cases)
    attrs = parameter_attrs()
    recs = [case_record(c) for c in cases]
    coords = {"case": ("case", np.arange(start, start + n), {"units": "1", "long_name": "case index"}),
              "case_key": ("case", np.array([case_key(c) for c in cases], dtype=object),
                           {"units": "1", "long_name": "hash of all parameters of the case"})}
    for name in recs[0]:
        vals = [r[name] for r in recs]
        arr = np.array(vals, dtype=object) if isinstance(vals[0], str) else np.array(vals, float)
        units, long_name = attrs[name]
        coords[name] = ("case", arr, {"units": units, "long_name": long_name})
    data = {name: ("case", np.full(n, np.nan), {"units": u, "long_name": ln, **METRIC_ATTRS.get(name, {})})
            for name, (u, ln) in (METRICS | _linear_metrics()).items()}
    data["status"] = ("case", np.zeros(n, np.int8), dict(STATUS_ATTRS))
    data["reason"] = ("case", np.array([""] * n, dtype=object), _attrs("reason"))
    data["runtime"] = ("case", np.full(n, np.nan), _attrs("runtime"))
    data["written_at"] = ("case", np.full(n, np.nan), _attrs("written_at"))
    data["friction_curve"] = ("case", np.full(n, -1, np.int32), _attrs("friction_curve"))
    if spec.tail:
        steps = np.arange(-spec.tail + 1, 1)
        dt = np.array([c.dt for c in cases])
        coords["tail_step"] = ("tail_step", steps, {"units": "1",
                                                    "long_name": "time step relative to the last"})
        coords["tail_time"] = (("case", "tail_step"), dt[:, None] * steps[None, :],
                               {"units": "s", "long_name": "time relative to the end of the case"})
        for name, ln in (("F2_tail", "lateral contact force on the wheel, end of the run"),
                         ("F3_tail", "normal contact force, end of the run")):
            # lazy: never computed, so the pending tails cost no writes (zarr's fill value is NaN)
            data[name] = (("case", "tail_step"), da.full((n, spec.tail), np.nan,
                                                         chunks=(spec.chunk, spec.tail)),
                          {"units": "N", "long_name": ln})
    coords, data = _envelope_block(cases, spec, coords, data)
    modes = _wheel_modes()
    coords.update(modes)
    for name, (units, ln) in MODE_ARRAYS.items():
        data[name] = (("case", "wheel_mode"), da.full((n, modes["wheel_mode"][1].size), np.nan,
                                                      chunks=(spec.chunk, modes["wheel_mode"][1].size)),
                      {"units": units, "long_name": ln})
    return xr.Dataset(data, coords=coords)


def envelope_width(cases) -> int:
    """Length of the ``envelope_window`` dimension for ``cases``: the most complete envelope windows a time-loop
    case's cap holds (:func:`kernels.squeal.state.envelope_windows`; 250 for the default 3 s), 0 when none
    runs the time loop (the linear pre-screen)."""
    from kernels.squeal.state import envelope_windows  # noqa: PLC0415
    return max([envelope_windows(c.n_steps, c.dt) for c in cases if c.analysis != "linear"], default=0)


def holds_envelope(duration, dx, speed) -> np.ndarray:
    """Per case (arrays of its ``duration`` s, ``dx`` m, ``speed`` m/s): whether its cap holds a complete
    envelope window, so that a done case has at least one envelope value (a run stops no earlier than its first
    window, :mod:`kernels.squeal.state`)."""
    from kernels.squeal.state import envelope_windows  # noqa: PLC0415
    dt = np.asarray(dx, float) / np.asarray(speed, float)
    return np.array([envelope_windows(int(round(T / d)), d) >= 1 if np.isfinite(T / d) and d > 0 else False
                     for T, d in zip(np.asarray(duration, float), dt)], bool)


def _envelope_block(cases, spec, coords: dict, data: dict):
    """Add the envelope variables of ``cases`` (:data:`ENVELOPES`, float32: a level to 1e-5 dB) and their
    coordinates ``envelope_window`` (index) and ``envelope_time`` (case, envelope_window), the centre of each
    window from the start of the case, s (window j covers steps j M .. (j + 1) M - 1, M = round(12 ms / dt)),
    with the window length on the variable (``window_length``, s, nominal); none when no case runs the time
    loop."""
    import dask.array as da  # noqa: PLC0415
    from kernels.squeal.state import ENVELOPE_WINDOW, envelope_steps  # noqa: PLC0415
    width = envelope_width(cases)
    if not width:
        return coords, data
    j = np.arange(width)
    T = np.array([envelope_steps(c.dt) * c.dt for c in cases])
    coords["envelope_window"] = ("envelope_window", j, {"units": "1", "long_name": "envelope window index"})
    coords["envelope_time"] = (("case", "envelope_window"), T[:, None] * (j[None, :] + 0.5),
                               {"units": "s", "long_name": "centre of the envelope window, from the start of the case"})
    for name, (units, ln) in ENVELOPES.items():
        # lazy, like the tails: pending entries cost no writes (the fill value is NaN)
        data[name] = (("case", "envelope_window"), da.full((len(cases), width), np.nan, dtype=np.float32,
                                                           chunks=(spec.chunk, width)),
                      {"units": units, "long_name": ln, "window_length": ENVELOPE_WINDOW,
                       "comment": "window j covers steps j M .. (j + 1) M - 1 of the case, M = round(window_length "
                                  "/ dt), window_length in s; envelope_time is its centre"})
    return coords, data


def n_wheel_modes() -> int:
    """Length of the ``wheel_mode`` dimension of a store made now."""
    return int(_wheel_modes()["wheel_mode"][1].size)


def _wheel_modes() -> dict:
    """Coordinates of the ``wheel_mode`` dimension: index, natural frequency, nodal diameters (the default
    wheel's modes, :func:`kernels.sound.radiation.default_radiation`)."""
    from kernels.sound.radiation import default_radiation  # noqa: PLC0415
    rad = default_radiation()
    return {"wheel_mode": ("wheel_mode", np.arange(len(rad.frequency_hz)),
                           {"units": "1", "long_name": "wheel mode (order of the shipped wheel modes)"}),
            "wheel_mode_frequency": ("wheel_mode", np.asarray(rad.frequency_hz, float),
                                     {"units": "Hz", "long_name": "natural frequency of the wheel mode"}),
            "wheel_mode_nodal_diameters": ("wheel_mode", np.asarray(rad.n, int),
                                           {"units": "1", "long_name": "nodal diameters of the wheel mode"})}


def _friction_dataset(curves, width: int = 0):
    """The friction curves as variables along (curve, curve_point), NaN-padded to the longest (or to
    ``width`` points)."""
    import xarray as xr  # noqa: PLC0415
    m = max([len(c.s) for c in curves] + [width])
    s = np.full((len(curves), m), np.nan)
    mu = np.full((len(curves), m), np.nan)
    for i, c in enumerate(curves):
        s[i, :len(c.s)], mu[i, :len(c.mu)] = c.s, c.mu
    two = ("curve", "curve_point")
    return xr.Dataset(
        {"friction_s": (two, s, {"units": "m/s", "long_name": "slip velocity of the friction curve nodes"}),
         "friction_mu": (two, mu, {"units": "1", "long_name": "traction coefficient F2/F3 at friction_s"}),
         "friction_coulomb_mu": ("curve", np.array([c.coulomb_mu for c in curves], float),
                                 {"units": "1", "long_name": "Coulomb friction coefficient of the curve"}),
         "friction_source": ("curve", np.array([str(c.source) for c in curves], dtype=object),
                             {"units": "1", "long_name": "how the friction curve was derived"})},
        coords={"curve": ("curve", np.arange(len(curves)), {"units": "1", "long_name": "friction curve"}),
                "curve_point": ("curve_point", np.arange(m), {"units": "1",
                                                              "long_name": "friction curve node"})})


def _attrs(name):
    u, ln = RESULT_ATTRS[name]
    return {"units": u, "long_name": ln}


def _codecs() -> tuple:
    """The compressors of every array: zstd, then a CRC-32C checksum of the compressed chunk (zarr's
    ``crc32c`` codec, verified on every read: a damaged chunk fails loudly instead of decoding wrong)."""
    from zarr.codecs import Crc32cCodec, ZstdCodec  # noqa: PLC0415
    return (ZstdCodec(), Crc32cCodec())


def _encoding(ds, chunk):
    enc = {}
    for name, var in ds.variables.items():
        enc[name] = {"compressors": _codecs()}
        if "case" in var.dims and name in ds.data_vars:
            enc[name]["chunks"] = tuple(chunk if d == "case" else var.sizes[d] for d in var.dims)
    for name in CASE_ARRAYS:
        if name in ds:
            enc[name]["fill_value"] = np.nan
    return enc


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _code_version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415
    try:
        v = version("curve-squeal")
    except PackageNotFoundError:
        v = "unknown"
    root = Path(__file__).resolve().parents[2]  # the repository (services/store/schema.py)
    try:
        rev = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"], text=True,
                             capture_output=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{v}+{rev}" if rev else v


def _provenance(spec) -> dict:
    return {
        "title": f"curve-squeal sweep {spec.name}",
        "Conventions": "CF-1.10",
        "spec_name": spec.name,
        "spec_description": spec.description,
        "spec_text": spec.text,
        # where the spec was read: relative paths in it (a wheel section file) are resolved from there
        "spec_source": str(spec.source),
        "spec_hash": spec.hash,
        "spec_history": "[]",
        "axes": json.dumps(list(spec.axes)),
        "settings": json.dumps(spec.settings()),
        "code_version": _code_version(),
        "created": _now(),
        "machine": f"{platform.node()} ({platform.platform()}, {os.cpu_count()} CPUs, "
                   f"Python {platform.python_version()})",
    }
