r"""Axisymmetric finite element wheel with a circumferential Fourier expansion: modes at the contact point.

For each number of nodal diameters :math:`n` the 3D displacement of a body of revolution is
(Zienkiewicz, Taylor & Zhu, *The Finite Element Method*, 7th ed., Ch. 9, "semi-analytical" method)

.. math::
    u_r = U_r(r,z)\cos n\theta,\qquad u_\theta = U_\theta(r,z)\sin n\theta,\qquad
    u_z = U_z(r,z)\cos n\theta

("cos" symmetry) and the same with :math:`\theta \to \theta + \pi/(2n)` ("sin" symmetry, same
frequencies). With the strains of cylindrical coordinates

.. math::
    \varepsilon_{rr} = U_{r,r},\ \varepsilon_{\theta\theta} = (U_r + nU_\theta)/r,\
    \varepsilon_{zz} = U_{z,z},\ \gamma_{rz} = U_{r,z} + U_{z,r},\
    \gamma_{r\theta} = -nU_r/r + U_{\theta,r} - U_\theta/r,\ \gamma_{\theta z} = U_{\theta,z} - nU_z/r

the 3D energies reduce to integrals over the (r, z) section, weighted by the circumferential integral
:math:`c_n = \int_0^{2\pi}\cos^2 n\theta\,d\theta = \pi` (:math:`n \ge 1`), :math:`2\pi` (:math:`n = 0`):

.. math::
    K_n = c_n\int B_n^T D B_n\, r\,dr\,dz, \qquad M_n = c_n\int \rho N^T N\, r\,dr\,dz,

so vectors normalised with :math:`M_n` are mass-normalised 3D modes. For :math:`n = 0` the same
matrices hold the (r, z) modes and the torsional (:math:`U_\theta`) modes, uncoupled.

Elements: 8-node serendipity quadrilaterals (quadratic, free of shear locking in bending),
3 x 3 Gauss integration, consistent mass. Boundary condition of the wheel: the hub bore is clamped
(all three components zero; the press fit on a rigid axle). The generalised eigenproblem
:math:`K\phi = \omega^2 M\phi` is solved per :math:`n` by ARPACK in shift-invert mode
(:func:`scipy.sparse.linalg.eigsh`).

Contact point (bottom of the wheel, :math:`\theta = 0`): a "cos" mode has :math:`u_\theta = 0` there and a
"sin" mode only :math:`u_\theta`, so the shape components in the squeal model's directions are

* direction 1 (longitudinal) = :math:`u_\theta` (sign: +theta; it never couples to 2, 3 at theta = 0),
* direction 2 (lateral) = :math:`u_z`, positive from the field-side face towards the flange,
* direction 3 (vertical, upward) = :math:`-u_r` (radially inward at the contact point).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.linalg import eigh
from scipy.sparse.linalg import eigsh

from .. import _validate as v
from ..params import Material
from .wheel_modal import ModalWheel
from .wheel_polygon import PolygonProfile
from .wheel_profile import Mesh, WheelProfile, q8_shape

#: file of the default wheel's modes (contact_offset = 0), written by :func:`write_default_modes`
DEFAULT_MODES_PATH = Path(__file__).parents[1] / "data" / "wheel_c20_modes.npz"

#: default element size of the wheel mesh, m: frequencies below 6 kHz within 0.3 % of a mesh of half the
#: size (convergence ~h^1.6, limited by the re-entrant corners of the section without fillets)
DEFAULT_ELEMENT_SIZE = 0.0055

#: default modal damping ratios (n = 0, n = 1, n >= 2). Assumption after the values used for railway
#: wheels in TWINS-type models (Thompson, *Railway Noise and Vibration*, Elsevier 2009, Ch. 5): about
#: 1e-4 for the lightly damped modes with n >= 2 nodal diameters; the n = 0 and n = 1 modes move the
#: axle (axial translation, rotation) and are damped by it and the bearings, 1e-3 and 1e-2.
DEFAULT_DAMPING = (1e-3, 1e-2, 1e-4)

KINDS = ("radial", "circumferential", "axial")

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(3)


def fourier_weight(n: int) -> float:
    r"""Circumferential integral :math:`c_n = \int_0^{2\pi}\cos^2 n\theta\, d\theta`: 2 pi for n = 0, else pi."""
    return 2 * math.pi if n == 0 else math.pi


def _elasticity(material: Material) -> np.ndarray:
    """Isotropic 6 x 6 elasticity matrix, strain order (rr, tt, zz, rz, rt, tz), engineering shear, Pa."""
    lam = material.E * material.nu / ((1 + material.nu) * (1 - 2 * material.nu))
    G = material.G
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[np.arange(3), np.arange(3)] = lam + 2 * G
    D[np.arange(3, 6), np.arange(3, 6)] = G
    return D


def _gauss_geometry(mesh: Mesh):
    """Shape functions, Cartesian derivatives, radius and weight x |J| at the 3 x 3 Gauss points."""
    xi, eta = np.meshgrid(_GAUSS_X, _GAUSS_X, indexing="ij")
    w = np.outer(_GAUSS_W, _GAUSS_W).ravel()
    N, dN = q8_shape(xi.ravel(), eta.ravel())  # (9, 8), (9, 2, 8)
    xy = mesh.nodes[mesh.elements]  # (E, 8, 2)
    J = np.einsum("gka,eal->egkl", dN, xy)  # (E, 9, 2, 2)
    detJ = np.linalg.det(J)
    if np.any(detJ <= 0):
        raise ValueError("mesh has elements with non-positive Jacobian (distorted or inverted)")
    dNx = np.linalg.solve(J, np.broadcast_to(dN, J.shape[:2] + dN.shape[1:]))  # d/dr, d/dz: (E, 9, 2, 8)
    r = np.einsum("ga,ea->eg", N, xy[..., 0])
    return N, dNx, r, w[None, :] * detJ


def element_matrices(mesh: Mesh, material: Material, n: int):
    """Element stiffness and consistent mass matrices for harmonic ``n``, each (E, 24, 24).

    Element dof order: node-major, components (U_r, U_theta, U_z). Units N/m and kg.
    """
    N, dNx, r, wdet = _gauss_geometry(mesh)
    E, G = r.shape
    Nr = np.broadcast_to(N, (E, G, 8)) / r[..., None]
    B = np.zeros((E, G, 6, 8, 3))
    B[..., 0, :, 0] = dNx[..., 0, :]
    B[..., 1, :, 0] = Nr
    B[..., 1, :, 1] = n * Nr
    B[..., 2, :, 2] = dNx[..., 1, :]
    B[..., 3, :, 0] = dNx[..., 1, :]
    B[..., 3, :, 2] = dNx[..., 0, :]
    B[..., 4, :, 0] = -n * Nr
    B[..., 4, :, 1] = dNx[..., 0, :] - Nr
    B[..., 5, :, 1] = dNx[..., 1, :]
    B[..., 5, :, 2] = -n * Nr
    B = B.reshape(E, G, 6, 24)
    c = fourier_weight(n)
    wr = c * wdet * r
    Ke = np.einsum("eg,egik,ij,egjl->ekl", wr, B, _elasticity(material), B, optimize=True)
    Ms = np.einsum("eg,ga,gb->eab", material.rho * wr, N, N)
    Me = np.einsum("eab,ij->eaibj", Ms, np.eye(3)).reshape(E, 24, 24)
    return Ke, Me


def assemble(mesh: Mesh, material: Material, n: int):
    """Global sparse stiffness K (N/m) and mass M (kg) for harmonic ``n``, dofs 3 * node + component."""
    n = v.integer("n", n, lo=0)
    Ke, Me = element_matrices(mesh, material, n)
    dof = (3 * mesh.elements[:, :, None] + np.arange(3)).reshape(len(mesh.elements), 24)
    rows = np.repeat(dof, 24, axis=1).ravel()
    cols = np.tile(dof, (1, 24)).ravel()
    size = 3 * mesh.n_nodes
    K = sp.csc_matrix((Ke.ravel(), (rows, cols)), shape=(size, size))
    M = sp.csc_matrix((Me.ravel(), (rows, cols)), shape=(size, size))
    return K, M


def free_dofs(mesh: Mesh, fixed) -> np.ndarray:
    """Indices of free dofs; ``fixed`` is an iterable of (node indices, components) pairs to clamp."""
    mask = np.ones(3 * mesh.n_nodes, dtype=bool)
    for nodes, comps in fixed:
        for c in np.atleast_1d(comps):
            mask[3 * np.asarray(nodes) + int(c)] = False
    return np.flatnonzero(mask)


def solve_modes(K, M, free, f_max: float, k0: int = 16):
    r"""All modes of :math:`K\phi = \omega^2 M\phi` with :math:`f \le f_{max}`, mass-normalised.

    Shift-invert Lanczos about a small negative shift (so free bodies with rigid modes are fine); the
    number of requested modes doubles until one lies above ``f_max``.

    Returns
    -------
    f : array (m,), Hz;  phi : array (ndof, m), kg^-1/2 (zero on clamped dofs).
    """
    Kf, Mf = K[free][:, free].tocsc(), M[free][:, free].tocsc()
    nf = len(free)
    w_max2 = (2 * math.pi * f_max) ** 2
    sigma = -1e-4 * w_max2
    k = min(k0, nf - 1)
    while True:
        if k >= nf - 1:  # small problem: dense solve is exact and cheaper
            lam, vec = eigh(Kf.toarray(), Mf.toarray())
        else:
            lam, vec = eigsh(Kf, k=k, M=Mf, sigma=sigma, which="LM", tol=0.0)
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
        if lam[-1] > w_max2 or k >= nf - 1:
            break
        k = min(2 * k, nf - 1)
    keep = lam <= w_max2
    lam, vec = np.clip(lam[keep], 0.0, None), vec[:, keep]
    vec = vec / np.sqrt(np.einsum("im,im->m", vec, Mf @ vec))
    phi = np.zeros((K.shape[0], vec.shape[1]))
    phi[free] = vec
    return np.sqrt(lam) / (2 * math.pi), phi


def classify(mesh: Mesh, M, phi) -> tuple[np.ndarray, np.ndarray]:
    """Kind of each mode (index into :data:`KINDS`) from its kinetic energy per component, and the
    share of the dominant component, 0..1."""
    e = np.stack([np.einsum("im,im->m", phi[c::3], M[c::3, c::3] @ phi[c::3]) for c in range(3)])
    e = e / e.sum(axis=0)
    return np.argmax(e, axis=0), e.max(axis=0)


def nodal_circles(values, threshold: float = 0.05) -> int:
    """Number of sign changes along a path (bore to tread), ignoring amplitudes below ``threshold`` x max."""
    u = np.asarray(values, dtype=float)
    u = u[np.abs(u) > threshold * np.abs(u).max()] if np.any(u) else u[:0]
    return int(np.count_nonzero(np.diff(np.sign(u)) != 0))


@dataclass(frozen=True, eq=False)
class WheelFE:
    """Modes of an axisymmetric wheel, all harmonics, with their section shapes.

    Attributes
    ----------
    profile : WheelProfile
    material : Material
    mesh : Mesh
    n : int array (m,)
        Nodal diameters of each 2D mode (each n >= 1 mode stands for a cos and a sin 3D mode).
    frequency_hz : array (m,)
        Natural frequencies, Hz.
    kind : int array (m,)
        Index into :data:`KINDS` (dominant kinetic-energy component).
    purity : array (m,)
        Share of the kinetic energy in that component.
    circles : int array (m,)
        Nodal circles: sign changes of the dominant component along the bore-to-tread path.
    shape : array (m, N, 3)
        Mass-normalised section shapes (U_r, U_theta, U_z) at the nodes, kg^-1/2.
    """

    profile: WheelProfile
    material: Material
    mesh: Mesh
    n: np.ndarray
    frequency_hz: np.ndarray
    kind: np.ndarray
    purity: np.ndarray
    circles: np.ndarray
    shape: np.ndarray

    def contact_shapes(self, contact_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """3D modes at the contact point: (n, symmetry 'cos'/'sin', shape (m3, 3) in directions 1, 2, 3).

        Every n >= 1 mode gives a 'cos' row (0, u_z, -u_r) and a 'sin' row (u_theta, 0, 0); n = 0 gives
        one row (u_theta, u_z, -u_r).
        """
        point = self.profile.contact_point(contact_offset)
        U = self.mesh.interpolate(point, np.moveaxis(self.shape, 0, 1))  # (m, 3)
        rows, ns, sym = [], [], []
        for k, n in enumerate(self.n):
            ur, ut, uz = U[k]
            if n == 0:
                rows.append((ut, uz, -ur)), ns.append(0), sym.append("cos")
            else:
                rows += [(0.0, uz, -ur), (ut, 0.0, 0.0)]
                ns += [n, n]
                sym += ["cos", "sin"]
        return np.array(ns), np.array(sym), np.array(rows).reshape(-1, 3)

    def table(self) -> str:
        """Text table of the modes: n, nodal circles, kind, frequency."""
        lines = [f"{'n':>3} {'m':>3} {'kind':<16} {'f / Hz':>9} {'purity':>7}"]
        for i in np.lexsort((self.frequency_hz, self.n)):
            lines.append(f"{self.n[i]:>3} {self.circles[i]:>3} {KINDS[self.kind[i]]:<16} "
                         f"{self.frequency_hz[i]:>9.1f} {self.purity[i]:>7.2f}")
        return "\n".join(lines)


def _check_inputs(profile, material, n_max, f_max, element_size):
    profile = WheelProfile() if profile is None else profile
    material = Material() if material is None else material
    if not isinstance(profile, WheelProfile | PolygonProfile):
        raise ValueError(f"profile = {profile!r} is not allowed: must be a WheelProfile or a PolygonProfile")
    if not isinstance(material, Material):
        raise ValueError(f"material = {material!r} is not allowed: must be a Material")
    if n_max is not None:
        n_max = v.integer("n_max", n_max, lo=0, hi=80)
    f_max = v.real("f_max", f_max, lo=0.0, lo_open=True, hi=50e3)
    element_size = v.positive("element_size", element_size)
    return profile, material, n_max, f_max, element_size


@functools.lru_cache(maxsize=8)
def _solve_wheel(profile, material, n_max, f_max, element_size) -> WheelFE:
    mesh = profile.mesh(element_size)
    free = free_dofs(mesh, [(mesh.groups["bore"], (0, 1, 2))])
    path = mesh.groups["radial_path"]
    out = {k: [] for k in ("n", "f", "kind", "purity", "circles", "shape")}
    n = 0
    while True:
        K, M = assemble(mesh, material, n)
        f, phi = solve_modes(K, M, free, f_max)
        kind, purity = classify(mesh, M, phi)
        U = phi.reshape(mesh.n_nodes, 3, -1)
        out["n"] += [n] * len(f)
        out["f"] += list(f)
        out["kind"] += list(kind)
        out["purity"] += list(purity)
        out["circles"] += [nodal_circles(U[path, kind[m], m]) for m in range(len(f))]
        out["shape"] += [U[:, :, m] for m in range(len(f))]
        # the lowest frequency grows with n beyond n = 1: stop at the first empty harmonic
        if (n_max is not None and n >= n_max) or (n_max is None and n >= 2 and len(f) == 0):
            break
        if n_max is None and n >= 80:
            raise ValueError(f"f_max = {f_max!r} needs more than 80 nodal diameters; reduce it or give n_max")
        n += 1
    shape = np.array(out["shape"]).reshape(-1, mesh.n_nodes, 3)
    return WheelFE(profile, material, mesh, np.array(out["n"], dtype=int), np.array(out["f"]),
                   np.array(out["kind"], dtype=int), np.array(out["purity"]),
                   np.array(out["circles"], dtype=int), shape)


def wheel_fe(profile=None, *, n_max=None, f_max: float = 6000.0, material=None,
             element_size: float = DEFAULT_ELEMENT_SIZE) -> WheelFE:
    """Build and solve the axisymmetric FE wheel for n = 0..n_max (default: all n with modes <= f_max).

    Parameters
    ----------
    profile : WheelProfile, optional
        Cross-section (default: the 780 mm metro wheel of :class:`WheelProfile`).
    n_max : int, optional
        Highest number of nodal diameters; ``None`` stops at the first n >= 2 without modes <= f_max.
    f_max : float
        Highest natural frequency kept, Hz.
    material : Material, optional
        Default: the seed's steel (E = 207 GPa, nu = 0.3, rho = 7860 kg/m^3).
    element_size : float
        Target element size, m.
    """
    return _solve_wheel(*_check_inputs(profile, material, n_max, f_max, element_size))


def _damping_ratios(damping, n: np.ndarray) -> np.ndarray:
    if np.ndim(damping) == 0:
        z = v.real("damping", damping, lo=0.0, hi=1.0, hi_open=True)
        return np.full(len(n), z)
    d = v.array("damping", damping, shape=(3,), lo=0.0, hi=1.0, hi_open=True)
    return d[np.minimum(n, 2)]


def wheel_modes(profile=None, *, n_max=None, f_max: float = 6000.0, contact_offset: float = 0.0,
                damping=DEFAULT_DAMPING, material=None,
                element_size: float = DEFAULT_ELEMENT_SIZE) -> ModalWheel:
    r"""Modal wheel at a contact point on the tread, from the axisymmetric FE model.

    Parameters
    ----------
    profile, n_max, f_max, material, element_size
        As :func:`wheel_fe` (hub bore clamped).
    contact_offset : float
        Lateral position of the contact point on the tread from the nominal rolling circle, positive
        towards the flange, m; must lie on the tread (``profile.tread``).
    damping : float or (3,) sequence
        Modal damping ratio: one value for all modes, or (n = 0, n = 1, n >= 2); default
        :data:`DEFAULT_DAMPING`.

    Returns
    -------
    ModalWheel
        Frequencies in Hz, damping ratios, mass-normalised 3D shapes at the contact point in kg^-1/2,
        columns = directions (1 longitudinal = u_theta, 2 lateral = u_z towards the flange, 3 vertical
        upward = -u_r). Each n >= 1 mode appears twice (cos and sin symmetry).
    """
    profile, material, n_max, f_max, element_size = _check_inputs(profile, material, n_max, f_max, element_size)
    profile.contact_point(contact_offset)  # fail before the FE solve
    _damping_ratios(damping, np.zeros(1, dtype=int))
    fe = _solve_wheel(profile, material, n_max, f_max, element_size)
    n, _, shape = fe.contact_shapes(contact_offset)
    rep = np.where(fe.n == 0, 1, 2)
    f = np.repeat(fe.frequency_hz, rep)
    return ModalWheel(f, _damping_ratios(damping, n), shape, mode_n=n,
                      mode_kind=tuple(KINDS[k] for k in np.repeat(fe.kind, rep)))


def write_default_modes(path=None) -> Path:
    """Generate the default wheel's modal data (contact_offset = 0) and write it as ``.npz``.

    Default path :data:`DEFAULT_MODES_PATH`; the file's contents as :func:`write_modes`.
    """
    return write_modes(DEFAULT_MODES_PATH if path is None else path, wheel_fe(), wheel_modes(),
                       description="780 mm C20 metro wheel, axisymmetric FE modes at the contact point (curve-squeal)",
                       generator="kernels.dynamics.wheel_fe.write_default_modes",
                       damping=f"modal damping ratios (n=0, n=1, n>=2) = {DEFAULT_DAMPING} (assumption)",
                       f_max=6000.0, element_size=DEFAULT_ELEMENT_SIZE)


def write_modes(path, fe: WheelFE, wheel: ModalWheel, *, description: str, generator: str, damping: str,
                f_max: float, element_size: float) -> Path:
    """Write a solved wheel's modes at the contact point (``wheel``, contact_offset = 0, from ``fe``) as ``.npz``.

    The file holds ``frequency_hz``, ``damping_ratio``, ``shape`` (directions 1, 2, 3),
    ``residual_flexibility`` (zero) and descriptive attributes, including per-mode ``mode_n``,
    ``mode_symmetry``, ``mode_kind``, ``mode_circles`` (JSON lists).
    """
    path = Path(path)
    n, sym, _ = fe.contact_shapes(0.0)
    rep = np.where(fe.n == 0, 1, 2)
    attrs = {
        "description": description,
        "generator": generator,
        "profile": repr(fe.profile),
        "material": repr(fe.material),
        "boundary_condition": "hub bore clamped",
        "contact_point": (f"contact_offset = 0 m (nominal rolling circle, r = {fe.profile.rolling_radius:g} m), "
                          "theta = 0"),
        "directions": "1 = longitudinal (u_theta), 2 = lateral (u_z, towards the flange), 3 = vertical up (-u_r)",
        "damping": damping,
        "f_max_hz": f"{f_max:g}",
        "element_size_m": str(element_size),
        "mode_symmetry": json.dumps(sym.tolist()),
        "mode_circles": json.dumps(np.repeat(fe.circles, rep).tolist()),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    wheel.save(path, **attrs)
    from ..shipped import record  # noqa: PLC0415  (the manifest follows a regenerated shipped file)
    record(path, "`squeal wheel-modes`")
    return path


@functools.lru_cache(maxsize=16)
def default_wheel(contact_offset: float = 0.0) -> ModalWheel:
    """The default wheel (profile, steel, damping of this module): loaded from :data:`DEFAULT_MODES_PATH`
    for ``contact_offset = 0`` (computed if the file is missing), else computed by :func:`wheel_modes`."""
    if float(contact_offset) == 0.0 and DEFAULT_MODES_PATH.exists():
        from ..shipped import checked  # a damaged shipped file fails here, named
        return ModalWheel.from_file(checked(DEFAULT_MODES_PATH))
    return wheel_modes(contact_offset=contact_offset)


#: Q8 element edges as (corner, mid-side, corner) local node numbers, order :data:`wheel_profile.Q8_NODES`
_Q8_EDGES = np.array([[0, 4, 1], [1, 5, 2], [2, 6, 3], [3, 7, 0]])


def boundary_edges(mesh: Mesh) -> np.ndarray:
    """Quadratic edges (corner, mid-side, corner node indices), (B, 3), that belong to one element only."""
    edges = mesh.elements[:, _Q8_EDGES].reshape(-1, 3)
    key = np.sort(edges[:, [0, 2]], axis=1)
    _, inverse, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return edges[count[inverse.ravel()] == 1]


def radiating_edges(fe: WheelFE) -> tuple[np.ndarray, np.ndarray]:
    """Boundary edges of the radiating surfaces (web faces, rim faces, tread, flange) and which are axial.

    The hub is left out (bore clamped to the axle, hub faces and hub outer surface shielded by the axle
    and the web junction: every edge with both ends at r <= hub radius). An edge is "axial" when its
    normal is mostly along z at its middle (web and rim faces), else "radial" (tread, flange, rim
    underside).

    Returns
    -------
    edges : int array (B, 3) node indices;  axial : bool array (B,)
    """
    edges = boundary_edges(fe.mesh)
    rz = fe.mesh.nodes[edges]
    hub = np.all(rz[:, [0, 2], 0] <= fe.profile.hub_radius + 1e-9, axis=1)
    edges, rz = edges[~hub], rz[~hub]
    tangent = rz[:, 2] - rz[:, 0]
    return edges, np.abs(tangent[:, 0]) > np.abs(tangent[:, 1])


def mode_surface_averages(fe: WheelFE | None = None) -> dict:
    r"""Radiating area and mean-square normal velocity per unit modal velocity of every 3D wheel mode.

    For a mass-normalised mode :math:`\phi` and modal velocity :math:`\dot\eta` (kg^1/2 m/s) the surface
    velocity is :math:`\phi\dot\eta`; the result is
    :math:`\langle v_n^2\rangle/\dot\eta^2 = (c_n/S)\int (\Phi_r n_r + \Phi_z n_z)^2 r\,ds` (1/kg) over the
    axial and the radial parts of :func:`radiating_edges`, each over its own area (equation in
    :mod:`kernels.sound.surface`; circumferential mean of :math:`\cos^2 n\theta` = 1/2 for n >= 1, 1 for
    n = 0). A 'cos' and a 'sin' 3D mode of the same 2D mode have the same values.

    Parameters
    ----------
    fe : WheelFE, optional
        Default :func:`wheel_fe` () (the default wheel, same solve as :func:`write_default_modes`).

    Returns
    -------
    dict of arrays over the 3D modes in the order of :func:`wheel_modes` (and the modes file):
    ``frequency_hz`` (Hz), ``n``, ``symmetry`` ('cos'/'sin'), ``kind`` (:data:`KINDS` index),
    ``circles``, ``area_axial``, ``area_radial`` (m^2, the same for all modes), ``ms_axial``,
    ``ms_radial`` (1/kg).
    """
    from ..sound.surface import surface_mean_square

    fe = wheel_fe() if fe is None else fe
    edges, axial = radiating_edges(fe)
    rz = fe.mesh.nodes[edges]
    U = fe.shape[:, :, [0, 2]][:, edges]  # (m, B, 3, 2): U_r, U_z
    U = np.moveaxis(U, 0, -1)  # (B, 3, 2, m)
    S_ax, ms_ax = surface_mean_square(rz, U, fe.n, parts=axial)
    S_rad, ms_rad = surface_mean_square(rz, U, fe.n, parts=~axial)
    n, sym, _ = fe.contact_shapes(0.0)
    rep = np.where(fe.n == 0, 1, 2)
    return {
        "frequency_hz": np.repeat(fe.frequency_hz, rep), "n": n, "symmetry": sym,
        "kind": np.repeat(fe.kind, rep), "circles": np.repeat(fe.circles, rep),
        "area_axial": np.full(len(n), S_ax), "area_radial": np.full(len(n), S_rad),
        "ms_axial": np.repeat(ms_ax, rep), "ms_radial": np.repeat(ms_rad, rep),
    }
