r"""Modal wheel model: receptance and Green's functions at the contact point by modal superposition.

With natural frequencies :math:`\omega_n`, modal damping ratios :math:`\zeta_n` and mass-normalised mode
shape components :math:`\phi_{n,i}` at the contact point (directions i = 1, 2, 3),

.. math::
    H_{ij}(\omega) = \sum_n \frac{\phi_{n,i}\phi_{n,j}}{\omega_n^2 - \omega^2 + 2 i \zeta_n\omega_n\omega},
    \qquad
    h_{ij}(t) = \sum_n \phi_{n,i}\phi_{n,j}\,\frac{e^{-\zeta_n\omega_n t}\sin\omega_{d,n} t}{\omega_{d,n}},

with time convention :math:`e^{i\omega t}` and :math:`\omega_d = \omega_n\sqrt{1-\zeta^2}`. The discrete
Green's function follows the convention of :mod:`kernels.dynamics.greens` (force piecewise constant over a step).

Modal data file format (what any FE tool can write):

* ``.npz`` with arrays ``frequency_hz`` (n,), ``damping_ratio`` (n,), ``shape`` (n, 3) in kg^-1/2
  (columns: longitudinal, lateral, vertical at the contact point), optional ``residual_flexibility``
  (3, 3) in m/N, optional ``mode_n`` and ``mode_kind`` (JSON lists: nodal diameters and
  ``"axial"``/``"radial"``/``"circumferential"`` per mode, what a wheel damper acts on);
* ``.csv`` with header ``frequency_hz,damping_ratio,phi_x,phi_y,phi_z`` (``#`` lines are comments).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _validate as v
from .greens import ExponentialGreen

CSV_COLUMNS = ("frequency_hz", "damping_ratio", "phi_x", "phi_y", "phi_z")
#: a mode's dominant motion (:data:`kernels.dynamics.wheel_fe.KINDS`): out of plane, or in plane
MODE_KINDS = ("axial", "radial", "circumferential")


@dataclass(frozen=True, eq=False)
class ModalWheel:
    """Wheel dynamics at the contact point from its modes.

    Parameters
    ----------
    frequency_hz : array (n,)
        Undamped natural frequencies, Hz (> 0: the hub is clamped, no rigid-body modes).
    damping_ratio : array (n,)
        Modal damping ratios, in [0, 1).
    shape : array (n, 3)
        Mass-normalised mode shape at the contact point, directions (1, 2, 3), kg^-1/2.
    residual_flexibility : array (3, 3)
        Quasi-static flexibility of the modes left out, added to the instantaneous term, m/N.
    mode_n : array (n,) of int, optional
        Nodal diameters of each mode (``None``: not known, e.g. modes measured or from a CSV file).
    mode_kind : tuple (n,) of str, optional
        Each mode's dominant motion, one of :data:`MODE_KINDS` (``None``: not known).
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    shape: np.ndarray
    residual_flexibility: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    mode_n: np.ndarray | None = None
    mode_kind: tuple | None = None

    def __post_init__(self):
        f = v.array("ModalWheel.frequency_hz", self.frequency_hz, shape=(None,), lo=0.0, lo_open=True)
        n = len(f)
        z = v.array("ModalWheel.damping_ratio", self.damping_ratio, shape=(n,), lo=0.0, hi=1.0, hi_open=True)
        phi = v.array("ModalWheel.shape", self.shape, shape=(n, 3))
        r = v.array("ModalWheel.residual_flexibility", self.residual_flexibility, shape=(3, 3))
        if not np.allclose(r, r.T):
            raise ValueError("ModalWheel.residual_flexibility must be symmetric (reciprocity)")
        for name, a in (("frequency_hz", f), ("damping_ratio", z), ("shape", phi), ("residual_flexibility", r)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.mode_n is not None:
            nd = v.array("ModalWheel.mode_n", self.mode_n, shape=(n,), lo=0.0)
            if np.any(nd != np.round(nd)):
                raise ValueError(f"ModalWheel.mode_n = {nd} is not allowed: nodal diameters are whole numbers")
            nd = nd.astype(np.int64)
            nd.setflags(write=False)
            object.__setattr__(self, "mode_n", nd)
        if self.mode_kind is not None:
            kinds = tuple(str(k) for k in self.mode_kind)
            if len(kinds) != n:
                raise ValueError(f"ModalWheel.mode_kind has {len(kinds)} entries for {n} modes")
            for k in kinds:
                v.choice("ModalWheel.mode_kind", k, MODE_KINDS)
            object.__setattr__(self, "mode_kind", kinds)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_file(cls, path) -> "ModalWheel":
        """Load modal data from ``.npz`` or ``.csv`` (format in the module docstring)."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path) as d:
                missing = {"frequency_hz", "damping_ratio", "shape"} - set(d.files)
                if missing:
                    raise ValueError(f"{path}: missing arrays {sorted(missing)}")
                res = d["residual_flexibility"] if "residual_flexibility" in d.files else np.zeros((3, 3))
                meta = {k: json.loads(str(d[k])) for k in ("mode_n", "mode_kind") if k in d.files}
                return cls(d["frequency_hz"], d["damping_ratio"], d["shape"], res, meta.get("mode_n"),
                           meta.get("mode_kind"))
        if path.suffix == ".csv":
            data = np.genfromtxt(path, delimiter=",", names=True, comments="#")
            names = data.dtype.names or ()
            if tuple(names) != CSV_COLUMNS:
                raise ValueError(f"{path}: columns {names} found, expected {CSV_COLUMNS}")
            data = np.atleast_1d(data)
            shape = np.column_stack([data["phi_x"], data["phi_y"], data["phi_z"]])
            return cls(data["frequency_hz"], data["damping_ratio"], shape)
        raise ValueError(f"modal data file {path}: suffix {path.suffix!r} not allowed, use .npz or .csv")

    def save(self, path, **attrs):
        """Write ``.npz`` (with optional extra string attributes) or ``.csv``."""
        path = Path(path)
        if path.suffix == ".npz":
            meta = {k: json.dumps(list(val) if k == "mode_kind" else val.tolist())
                    for k, val in (("mode_n", self.mode_n), ("mode_kind", self.mode_kind)) if val is not None}
            np.savez(path, frequency_hz=self.frequency_hz, damping_ratio=self.damping_ratio, shape=self.shape,
                     residual_flexibility=self.residual_flexibility,
                     **{k: np.asarray(str(val)) for k, val in {**meta, **attrs}.items()})
        elif path.suffix == ".csv":
            # genfromtxt(names=True) takes the first line as the column names: attributes go after it
            rows = np.column_stack([self.frequency_hz, self.damping_ratio, self.shape])
            lines = [",".join(CSV_COLUMNS)] + [f"# {k}: {val}" for k, val in attrs.items()]
            lines += [",".join(repr(float(x)) for x in row) for row in rows]
            path.write_text("\n".join(lines) + "\n")
        else:
            raise ValueError(f"modal data file {path}: suffix {path.suffix!r} not allowed, use .npz or .csv")

    # ------------------------------------------------------------------ dynamics
    @property
    def n_modes(self) -> int:
        return len(self.frequency_hz)

    @property
    def omega(self) -> np.ndarray:
        """Natural angular frequencies, rad/s."""
        return 2 * np.pi * self.frequency_hz

    def _index(self, directions):
        d = tuple(directions)
        for k in d:
            v.choice("direction", k, (1, 2, 3))
        return [k - 1 for k in d]

    def receptance(self, f, directions=(1, 2, 3)) -> np.ndarray:
        """Receptance H_ij(f) at the contact point, shape (len(f), n, n), m/N (e^{iwt} convention)."""
        idx = self._index(directions)
        w = 2 * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
        wn, zeta, phi = self.omega, self.damping_ratio, self.shape[:, idx]
        den = wn[None, :] ** 2 - w[:, None] ** 2 + 2j * zeta[None, :] * wn[None, :] * w[:, None]
        H = np.einsum("fn,ni,nj->fij", 1.0 / den, phi, phi)
        return H + self.residual_flexibility[np.ix_(idx, idx)][None]

    def impulse_response(self, t, directions=(2, 3)) -> np.ndarray:
        """Continuous impulse response h_ij(t), shape (len(t), n, n), m/(N s) (residual term excluded)."""
        idx = self._index(directions)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        wn, zeta, phi = self.omega, self.damping_ratio, self.shape[:, idx]
        wd = wn * np.sqrt(1 - zeta ** 2)
        h = np.exp(-zeta[None] * wn[None] * t[:, None]) * np.sin(wd[None] * t[:, None]) / wd[None]
        return np.einsum("tn,ni,nj->tij", h * (t[:, None] >= 0), phi, phi)

    def exponential(self, dt: float, directions=(2, 3)) -> "ModalGreen":
        r"""Exact discrete Green's function as a :class:`ModalGreen` (one term per mode, each knowing its mode).

        :math:`h = \mathrm{Im}(c e^{\lambda t})`, :math:`c = \phi_i\phi_j/\omega_d`,
        :math:`\lambda = -\zeta\omega_n + i\omega_d`, integrated over a step:
        :math:`g[m] = \mathrm{Re}(R z^m)`, :math:`R = -i c (z-1)/\lambda`, :math:`z = e^{\lambda\Delta t}`.
        Modes with no component in ``directions`` are dropped (they are not excited there); term ``p`` is
        mode ``mode[p]`` of this wheel (the order of its data file).
        """
        dt = v.positive("dt", dt)
        idx = self._index(directions)
        keep = np.any(self.shape[:, idx] != 0.0, axis=1)  # modes invisible in these directions add nothing
        wn, zeta, phi = self.omega[keep], self.damping_ratio[keep], self.shape[keep][:, idx]
        wd = wn * np.sqrt(1 - zeta ** 2)
        lam = -zeta * wn + 1j * wd
        z = np.exp(lam * dt)
        scale = -1j * (z - 1.0) / (lam * wd)
        R = scale[:, None, None] * phi[:, :, None] * phi[:, None, :]
        return ModalGreen(z, R, self.residual_flexibility[np.ix_(idx, idx)], dt, tuple(directions),
                          mode=np.flatnonzero(keep), n_modes=self.n_modes, lam=lam, phi=phi)

    def green(self, dt: float, n: int, directions=(2, 3)) -> np.ndarray:
        """Sampled discrete Green's function g_ij[m], m = 0..n-1, shape (n, ni, nj), m/N."""
        return self.exponential(dt, directions).sample(v.integer("n", n, lo=1))


@dataclass(frozen=True, eq=False)
class ModalGreen(ExponentialGreen):
    r"""A wheel's :class:`ExponentialGreen` from its modes (:meth:`ModalWheel.exponential`), which also
    keeps, per term ``p``, the mode it is: ``mode[p]`` (index into the wheel's ``n_modes`` modes),
    its pole :math:`\lambda_p = -\zeta\omega_n + i\omega_d` (rad/s) and its mass-normalised shape
    ``phi[p]`` in the Green's function's directions (kg^-1/2), so that the modal coordinates can be read
    from the recursion state (:mod:`kernels.squeal.wheel_power`). Sums (``+``) are plain ExponentialGreens;
    built without ``mode`` (e.g. ``type(g)(z, R, D, dt)``) it knows no modes, like a plain one.
    """

    mode: np.ndarray | None = None
    n_modes: int = 0
    lam: np.ndarray | None = None
    phi: np.ndarray | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.mode is None:  # built from plain Green's function data: no modes known
            return
        P, n = self.n_terms, len(self.directions)
        mode = np.asarray(self.mode, dtype=np.int64).reshape(P)
        if P and (mode.min() < 0 or mode.max() >= self.n_modes or np.any(np.diff(mode) <= 0)):
            raise ValueError(f"ModalGreen.mode = {mode} is not allowed: must increase within 0..{self.n_modes - 1}")
        lam = np.asarray(self.lam, dtype=complex).reshape(P)
        phi = v.array("ModalGreen.phi", np.asarray(self.phi, dtype=float).reshape(P, n), shape=(P, n))
        if not np.allclose(np.exp(lam * self.dt), self.z, rtol=1e-12, atol=0.0):
            raise ValueError("ModalGreen.lam does not match its poles z = exp(lam dt)")
        for name, a in (("mode", mode), ("lam", lam), ("phi", phi)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
