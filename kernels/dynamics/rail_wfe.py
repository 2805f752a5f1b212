r"""Waveguide finite element (SAFE) rail on a pad: wavenumbers, receptances, moving Green's functions.

Semi-analytical finite elements (Gavric, J. Sound Vib. 185, 1995; Nilsson et al., J. Sound Vib. 321,
2009): the rail is uniform along x, so the displacement is :math:`u = N(y,z)\,q\,e^{i(\omega t-\kappa x)}`
with 9-node elements over the cross-section (:mod:`kernels.dynamics.rail_section`). With the strain
:math:`\varepsilon = (B_{yz} - i\kappa B_x) q` (Voigt order xx, yy, zz, yz, xz, xy) the dynamic stiffness
per unit length is

.. math::
    \mathbf K(\kappa,\omega) = K_0 + i\kappa K_1 + \kappa^2 K_2 - \omega^2 M,\qquad
    K_0 = \int B_{yz}^T D B_{yz},\ K_1 = \int (B_x^T D B_{yz} - B_{yz}^T D B_x),\
    K_2 = \int B_x^T D B_x,\ M = \int \rho N^T N .

:math:`K_1` couples only the axial dofs :math:`a = u_x` to the in-plane dofs :math:`b = (u_y, u_z)`, so
scaling :math:`u_x` by :math:`i` (:math:`T^{-1}\mathbf K T`, :math:`T = \mathrm{diag}(i, 1, 1)`) makes
:math:`\mathbf K` complex symmetric, :math:`\kappa K_1 \to \kappa\,[[0, C],[C^T, 0]]`. Writing
:math:`a = \kappa\tilde a` the quadratic eigenproblem in :math:`\kappa` becomes a *linear* one in
:math:`\lambda = \kappa^2` of the size of the mesh (not twice it):

.. math::
    \begin{bmatrix} K_{0a} - \omega^2 M_a & C \\ 0 & K_{0b} - \omega^2 M_b \end{bmatrix}
    \begin{bmatrix}\tilde a\\ b\end{bmatrix}
    = -\lambda \begin{bmatrix} K_{2a} & 0 \\ C^T & K_{2b}\end{bmatrix}
    \begin{bmatrix}\tilde a\\ b\end{bmatrix},

solved densely with ``scipy.linalg.eig``; each root gives the pair :math:`\pm\kappa`. The wave of a pair
that carries energy away from a load at x = 0 towards x > 0 is the one that *decays* there,
:math:`\mathrm{Im}\,\kappa < 0` (every material is damped, so no root is real). Closing the inverse
wavenumber transform :math:`u(x) = \frac{1}{2\pi}\int \mathbf K^{-1} f e^{-i\kappa x} d\kappa` in the lower
half plane (Gavric 1995; :math:`\mathbf K` symmetric, so left = right eigenvectors) gives the transfer
receptance as a sum over all the decaying waves

.. math::
    Y(x,\omega) = \sum_r A_r e^{-i\kappa_r|x|},\qquad
    A_r = \frac{-i\,(L\phi_r)(L\phi_r)^T}{\phi_r^T\,\partial_\kappa\mathbf K(\kappa_r)\,\phi_r},\quad
    \phi_r^T\partial_\kappa\mathbf K\phi_r
      = 2\kappa_r(\tilde a^T C b + \lambda_r\tilde a^T K_{2a}\tilde a + b^T K_{2b} b),

exact for the discretised section (no modal truncation; :math:`K_2` is non-singular so the
contour at infinity contributes nothing). :math:`L` picks the displacement at the contact point.

Near field: a point force on a solid FE mesh has a local compliance that grows without bound as the
mesh is refined (the 1/r field of a point load in 3D); in this model it is carried by the strongly
evanescent waves, :math:`|\mathrm{Im}\,\kappa|` of hundreds to thousands per metre. That local
deformation is what the Hertz contact spring already describes, so the waves decaying within about the
contact-patch size, :math:`|\mathrm{Im}\,\kappa| > \kappa_c` (default 100 1/m, decay length 10 mm), are
left out (cosine taper to :math:`1.5\kappa_c`). What remains is mesh-converged (tests: within 6 % against
a mesh four times finer; the full sum differs by 30-150 % between the two meshes).

Symmetry: the section is symmetric about ``y = 0``; the waves split into symmetric ones (vertical
bending, extension, foot flapping: :math:`u_y = 0` on the plane) and antisymmetric ones (lateral bending,
torsion, web bending: :math:`u_x = u_z = 0` on the plane), each solved on the half mesh (four times
cheaper); the full response is :math:`\frac12(Y_s + Y_a)` for half-mesh receptances with the force on
one side. ``symmetric=False`` solves the full mesh (the test's independent check).

Sign convention (as :class:`kernels.dynamics.rail_beam.BeamRail`): the receptance is the rail displacement at the
contact point in the direction of a unit force applied to the rail there, directions (2, 3) =
(lateral y, vertical *downwards*), time convention :math:`e^{i\omega t}`; ``contact_offset`` is the
lateral position of the contact point from the head centre line, positive along +y. Then
:math:`Y_{23} = Y_{32}` and, at low frequency, :math:`Y_{23} > 0` for a positive offset: a downward force
at +y twists the section about its shear centre (low in the web, below the head), the head top moves
towards +y.

Moving Green's function (:meth:`WFERail.moving_exponential`). The wave solutions do not depend on the
speed: :meth:`WFERail.wave_solutions` is the wave expansion on a frequency grid refined where the point
receptance is sharp (the lateral rail-on-pad resonance of the seed's soft pad is 5 Hz wide at 80 Hz) for
every time step of :data:`SPEED_RANGE` x :data:`DX_RANGE`, computed once per rail (about a minute) and
cached in memory and on disk. Per (V, dt) only the Filon quadrature of
:func:`kernels.dynamics.moving_green.moving_green` over as many steps as the slowest resonance needs
(:meth:`WFERail.decay_steps`) and the vector fit of :func:`kernels.dynamics.expfit.fit_exponentials`
remain (seconds). A sweep computes :meth:`WFERail.wave_solutions` first, then the Green's functions of its
speeds in parallel; each process reads the waves from the disk cache. Long phases are logged (INFO) on the
logger ``kernels.dynamics.rail_wfe``.

Limit (measured; the same with the per-step grids this replaces): the first sample g[0], the rail's
instantaneous flexibility over one step, comes mostly from the band above ``f_max``, where the section's
waves are not resolved (many branches cut on, each a peak a few per cent wide), and from the power-law
tail beyond the grid's top at 10/dt. It depends on where the grid ends: moving the top by one node (3 %)
changes g[0] by under 1 % at 20 and 50 km/h (dx = 0.5 mm), by up to 18 % at 30, 40 and 60 km/h, by 30-120 %
from 80 km/h, and by 56 % (vertical) at 50 km/h with dx = 0.25 mm; a 0.5 % grid above ``f_max`` does not
remove it (80 km/h: 2.7-3.8e-10 m/N vertical). The samples m >= 1 (first 300, L2) move by 1e-5 to 1.4e-3,
2.5e-3 and 1e-2 vertical at 120 and 200 km/h.

Damping (assumptions): rail steel with a constant (hysteretic) loss factor ``rail_loss_factor`` (0.02,
the value TWINS-type rail models use); the pad with the damping law and loss factor of its
:class:`kernels.dynamics.rail_beam.RailPad` applied to its modulus (viscous by default:
:math:`E_p(1 + i\eta\omega/\omega_{ref})`).
"""

from __future__ import annotations

import functools
import json
import logging
import time
import warnings
from pathlib import Path
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from .. import _validate as v
from .greens import ExponentialGreen
from .moving_green import WaveExpansion, frequency_grid, moving_green
from ..params import Material
from .rail_beam import BeamRail, RailPad
from .rail_section import RailSection, SectionMesh, section_properties

logger = logging.getLogger(__name__)

#: cache format version: bump when the model changes, so stale disk caches are not reused
CACHE_VERSION = 3
#: speeds (m/s) and element lengths dx (m) the wave solutions are refined and checked for (20-200 km/h,
#: 0.25-1 mm, with dt = dx/V >= :data:`DT_FIT_MIN`); outside them :meth:`WFERail.moving_exponential` warns,
#: and a time step outside :data:`DT_RANGE` gets wave solutions refined for a range extended to it
SPEED_RANGE = (20.0 / 3.6, 200.0 / 3.6)
DX_RANGE = (0.25e-3, 1e-3)
#: the time steps dt = dx / V of that range, s (4.5 us .. 180 us)
DT_RANGE = (DX_RANGE[0] / SPEED_RANGE[1], DX_RANGE[1] / SPEED_RANGE[0])
#: the smallest step at which the fit to 1e-3 was measured to succeed (200 km/h at dx = 0.5 mm: 42 terms); at
#: 4.5 us (200 km/h at 0.25 mm, 111 000 steps) it stopped at 1.07e-3 with 101 terms: warned about below
DT_FIT_MIN = 9e-6
#: refinement of the wave solutions' frequency grid: L2 tolerance and most bisection rounds
WAVE_RTOL = 3e-4
WAVE_ROUNDS = 8
#: (speed V m/s, dx m) at which the default rail's fitted moving Green's function ships with the package:
#: the seed's 50 km/h at dx = 0.5 mm and at 0.25 mm (the dx-halving check) and the nightly sweep's
#: 30 km/h; regenerate with :func:`write_shipped_greens` when the model changes (``tests/test_rail_wfe.py``
#: fails on a stale key)
SHIPPED_GREENS = ((50.0 / 3.6, 0.5e-3), (50.0 / 3.6, 0.25e-3), (30.0 / 3.6, 0.5e-3))
SHIPPED_DIR = Path(__file__).parents[1] / "data"
#: rough costs on the development machine (2 shared cores), for the expected durations that are logged:
#: quadrature per (frequency node x wave x step), fit per step
_FILON_SECONDS = 7e-9
_FIT_SECONDS = 4e-4


# ---------------------------------------------------------------------------------------- matrices

def isotropic_D(E: float, nu: float) -> np.ndarray:
    r"""Isotropic elasticity matrix (6, 6), Voigt order (xx, yy, zz, yz, xz, xy), engineering shear, Pa.

    :math:`\lambda = E\nu/((1+\nu)(1-2\nu))`, :math:`G = E/(2(1+\nu))`.
    """
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    G = E / (2 * (1 + nu))
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[np.arange(3), np.arange(3)] += 2 * G
    D[np.arange(3, 6), np.arange(3, 6)] = G
    return D


@dataclass(frozen=True, eq=False)
class SAFEMatrices:
    """Undamped SAFE matrices per unit length of one material region, node-major dofs ``3 node + (x, y, z)``.

    Attributes
    ----------
    K0, K2 : (n, n)
        In-plane and axial stiffness, N/m^2 and N.
    K1 : (n, n)
        Skew coupling, N/m (``K(kappa) = K0 + i kappa K1 + kappa^2 K2 - omega^2 M``).
    M : (n, n)
        Mass, kg/m^3 times m^2 = kg/m.
    """

    K0: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    M: np.ndarray


def safe_matrices(mesh: SectionMesh, material: Material, elements=None) -> SAFEMatrices:
    r"""Assemble :math:`K_0, K_1, K_2, M` (module docstring) over the elements selected by ``elements``.

    Parameters
    ----------
    mesh : SectionMesh
        The cross-section mesh.
    material : Material
        Isotropic material of these elements (undamped; damping enters as complex factors).
    elements : bool array (E,), optional
        Elements to include (default all).
    """
    q = mesh.quadrature()
    sel = np.ones(len(mesh.elements), bool) if elements is None else np.asarray(elements, bool)
    N, Ny, Nz, wd = q.N[sel], q.dNy[sel], q.dNz[sel], q.wdet[sel]
    ne, ng = wd.shape
    Byz = np.zeros((ne, ng, 6, 27))
    Bx = np.zeros((ne, ng, 6, 27))
    Byz[..., 1, 1::3] = Ny
    Byz[..., 2, 2::3] = Nz
    Byz[..., 3, 1::3] = Nz
    Byz[..., 3, 2::3] = Ny
    Byz[..., 4, 0::3] = Nz
    Byz[..., 5, 0::3] = Ny
    Bx[..., 0, 0::3] = N
    Bx[..., 4, 2::3] = N
    Bx[..., 5, 1::3] = N
    D = isotropic_D(material.E, material.nu)
    k0 = np.einsum("egki,kl,eglj,eg->eij", Byz, D, Byz, wd)
    k2 = np.einsum("egki,kl,eglj,eg->eij", Bx, D, Bx, wd)
    kxy = np.einsum("egki,kl,eglj,eg->eij", Bx, D, Byz, wd)
    k1 = kxy - kxy.transpose(0, 2, 1)
    m9 = material.rho * np.einsum("egi,egj,eg->eij", N, N, wd)
    me = np.zeros((ne, 27, 27))
    for c in range(3):
        me[:, c::3, c::3] = m9
    dofs = (3 * mesh.elements[sel][:, :, None] + np.arange(3)).reshape(ne, 27)
    n = 3 * mesh.n_nodes
    out = []
    for ke in (k0, k1, k2, me):
        K = np.zeros((n, n))
        np.add.at(K, (dofs[:, :, None], dofs[:, None, :]), ke)
        out.append(K)
    return SAFEMatrices(*out)


# ---------------------------------------------------------------------------------------- one waveguide

def decaying_root(lam):
    r"""The root :math:`\kappa = \pm\sqrt\lambda` with :math:`\mathrm{Im}\,\kappa < 0` (decay for x > 0).

    A root on the real axis (undamped, propagating) is taken with :math:`\mathrm{Re}\,\kappa > 0`.
    """
    k = np.sqrt(np.asarray(lam, dtype=complex))
    tiny = np.abs(k.imag) <= 1e-9 * np.abs(k)
    flip = np.where(tiny, k.real < 0, k.imag > 0)
    return np.where(flip, -k, k)


@dataclass(frozen=True, eq=False)
class Waveguide:
    """SAFE matrices of one symmetry family, reduced to its free dofs and split into axial/in-plane blocks.

    ``groups`` holds, per material group (rail steel, pad), the blocks ``K0a, K0b, K2a, K2b, C`` so that a
    frequency-dependent complex modulus factor can scale each group; ``Ma, Mb`` are the total mass blocks.
    ``L`` (2, n_b) takes the in-plane dofs to (lateral, downward) displacement at the contact point, and
    ``scale`` is 1 (full mesh) or 1/2 (half mesh, module docstring).
    """

    groups: tuple
    Ma: np.ndarray
    Mb: np.ndarray
    L: np.ndarray
    scale: float
    symmetric: bool | None  # True/False for a half-mesh family, None for the full mesh

    @property
    def n(self) -> int:
        return len(self.Ma) + len(self.Mb)

    def _blocks(self, omega: float, factors):
        f = lambda name: sum(c * g[name] for c, g in zip(factors, self.groups))  # noqa: E731
        return f("K0a"), f("K0b"), f("K2a"), f("K2b"), f("C")

    def solve(self, omega: float, factors, vectors: bool = True):
        r"""Roots at one frequency: :math:`\kappa` (n,) with Im < 0 and, with ``vectors``, amplitudes A (n, 2, 2).

        ``factors`` are the complex modulus factors of the material groups at this frequency.
        """
        K0a, K0b, K2a, K2b, C = self._blocks(omega, factors)
        w2 = omega * omega
        Pt = np.hstack([K0a - w2 * self.Ma, C])
        Pb = np.hstack([np.zeros((len(K0b), len(K0a))), K0b - w2 * self.Mb])
        # Q^{-1} P for the block lower-triangular Q = [[K2a, 0], [C^T, K2b]]
        Yt = sla.solve(K2a, Pt, assume_a="sym")
        Yb = sla.solve(K2b, Pb - C.T @ Yt, assume_a="sym")
        X = -np.vstack([Yt, Yb])
        if not vectors:
            return decaying_root(sla.eigvals(X, overwrite_a=True, check_finite=False))
        lam, V = sla.eig(X, overwrite_a=True, check_finite=False)
        kappa = decaying_root(lam)
        na = len(K0a)
        at, b = V[:na], V[na:]
        norm = 2 * kappa * ((at * (C @ b)).sum(axis=0) + lam * (at * (K2a @ at)).sum(axis=0)
                            + (b * (K2b @ b)).sum(axis=0))
        Lb = self.L @ b  # (2, n)
        A = (-1j * self.scale) * Lb.T[:, :, None] * Lb.T[:, None, :] / norm[:, None, None]
        return kappa, A


def build_waveguide(mesh: SectionMesh, materials, contact_weights: np.ndarray, lateral_sign: float,
                    family: bool | None) -> Waveguide:
    """Reduce the SAFE matrices of ``mesh`` to one symmetry family (or the full mesh, ``family=None``).

    Parameters
    ----------
    mesh : SectionMesh
        Full, symmetric cross-section mesh.
    materials : sequence of Material
        Material of each region (index = region id); each region is one damping group.
    contact_weights : array (n_nodes,)
        Interpolation weights of the contact point on the head top (:meth:`SectionMesh.edge_interpolation`).
    lateral_sign : float
        +1, or -1 for a contact point mirrored from -y (the half model holds y >= 0 only).
    family : bool or None
        True: symmetric waves; False: antisymmetric; None: full mesh, no symmetry used.
    """
    y = mesh.nodes[:, 0]
    tol = 1e-9
    if family is None:
        elements = np.ones(len(mesh.elements), bool)
    else:
        centroid = y[mesh.elements].mean(axis=1)
        elements = centroid > 0
    used = np.zeros(mesh.n_nodes, bool)
    used[mesh.elements[elements].ravel()] = True
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[mesh.fixed] = True
    fixed[~used] = True
    if family is not None:
        plane = np.abs(y) < tol
        if family:
            fixed[plane, 1] = True
        else:
            fixed[plane, 0] = True
            fixed[plane, 2] = True
    free = ~fixed.ravel()
    dof_a = np.flatnonzero(free & (np.arange(free.size) % 3 == 0))
    dof_b = np.flatnonzero(free & (np.arange(free.size) % 3 != 0))
    groups, Ma, Mb = [], 0.0, 0.0
    for reg, mat in enumerate(materials):
        m = safe_matrices(mesh, mat, elements & (mesh.region == reg))
        groups.append(dict(K0a=m.K0[np.ix_(dof_a, dof_a)], K0b=m.K0[np.ix_(dof_b, dof_b)],
                           K2a=m.K2[np.ix_(dof_a, dof_a)], K2b=m.K2[np.ix_(dof_b, dof_b)],
                           C=m.K1[np.ix_(dof_a, dof_b)]))
        Ma = Ma + m.M[np.ix_(dof_a, dof_a)]
        Mb = Mb + m.M[np.ix_(dof_b, dof_b)]
    L = np.zeros((2, 3 * mesh.n_nodes))
    L[0, 1::3] = lateral_sign * contact_weights
    L[1, 2::3] = -contact_weights  # direction 3 points down, z up
    return Waveguide(groups=tuple(groups), Ma=Ma, Mb=Mb, L=L[:, dof_b], scale=1.0 if family is None else 0.5,
                     symmetric=family)


def track_waves(omega, kappa, *others):
    """Reorder the columns of ``kappa`` (n_w, n_r) so that each column follows one wave branch.

    Between consecutive frequencies the roots are matched to the linear extrapolation of the two
    previous ones by minimum total distance (``scipy.optimize.linear_sum_assignment``), so that a
    column's wavenumber and amplitude vary smoothly (what the Filon quadrature of
    :func:`kernels.dynamics.moving_green.moving_green` interpolates). ``others`` (n_w, n_r, ...) are permuted alike.
    """
    kappa = np.array(kappa)
    others = [np.array(o) for o in others]
    for i in range(1, len(omega)):
        pred = kappa[i - 1]
        if i >= 2:
            s = (omega[i] - omega[i - 1]) / (omega[i - 1] - omega[i - 2])
            pred = kappa[i - 1] + s * (kappa[i - 1] - kappa[i - 2])
        cost = np.abs(pred[:, None] - kappa[i][None, :])
        _, perm = linear_sum_assignment(cost)
        kappa[i] = kappa[i][perm]
        for o in others:
            o[i] = o[i][perm]
    return (kappa, *others)


# ---------------------------------------------------------------------------------------- rail model

@dataclass(frozen=True)
class Dispersion:
    """Wavenumbers of the decaying waves, sorted per frequency by attenuation.

    Attributes
    ----------
    omega : (n_w,)
        Angular frequency, rad/s.
    kappa : complex (n_w, n_r)
        Wavenumbers with Im < 0, 1/m, least attenuated first.
    symmetric : bool (n_w, n_r)
        True for waves symmetric about the section's vertical centre plane.
    """

    omega: np.ndarray
    kappa: np.ndarray
    symmetric: np.ndarray


@dataclass(frozen=True)
class WFERail:
    r"""Continuously supported rail as a SAFE waveguide on a pad layer (module docstring).

    Parameters
    ----------
    section : RailSection
        Rail profile and mesh density.
    pad : RailPad
        Pad material, thickness and damping (the beam model's object). The pad covers the whole foot,
        so the WFE pad width is ``section.foot_width`` and ``pad.width`` is not used.
    contact_offset : float
        Lateral position of the contact point on the head top from the centre line (+y), m, within
        half the head width.
    material : Material
        Rail steel (seed: as the wheel).
    rail_loss_factor : float
        Constant loss factor of the rail steel (assumption 0.02), in (0, 0.5].
    f_max : float
        Highest frequency of the wave expansion used for the moving Green's function, Hz (default 6 kHz,
        the squeal range); above it the response is extrapolated by
        :func:`kernels.dynamics.moving_green.moving_green`'s power-law tail beyond the last node up to 10/dt.
    symmetric : bool
        Solve symmetric and antisymmetric waves on the half mesh (default) or the full mesh.
    near_field_cutoff : float
        :math:`\kappa_c`, 1/m: waves decaying faster than :math:`|\mathrm{Im}\,\kappa| = \kappa_c` are the
        local deformation under the point force (module docstring, "Near field") and are left out, with a
        cosine taper up to :math:`1.5\kappa_c`. Default 100 1/m (decay length 10 mm, the contact-patch
        scale); a huge value keeps all waves.
    """

    section: RailSection = field(default_factory=RailSection)
    pad: RailPad = field(default_factory=RailPad)
    contact_offset: float = 0.0
    material: Material = field(default_factory=Material)
    rail_loss_factor: float = 0.02
    f_max: float = 6000.0
    symmetric: bool = True
    near_field_cutoff: float = 100.0

    directions = (2, 3)

    def __post_init__(self):
        if not isinstance(self.section, RailSection):
            raise ValueError(f"WFERail.section = {self.section!r} is not allowed: must be a RailSection")
        if not isinstance(self.pad, RailPad):
            raise ValueError(f"WFERail.pad = {self.pad!r} is not allowed: must be a RailPad")
        if not isinstance(self.material, Material):
            raise ValueError(f"WFERail.material = {self.material!r} is not allowed: must be a Material")
        half = 0.5 * self.section.head_width
        v.real("WFERail.contact_offset", self.contact_offset, lo=-half, hi=half)
        v.real("WFERail.rail_loss_factor", self.rail_loss_factor, lo=0.0, hi=0.5, lo_open=True)
        v.real("WFERail.f_max", self.f_max, lo=100.0, hi=1e5)
        v.positive("WFERail.near_field_cutoff", self.near_field_cutoff)
        if not isinstance(self.symmetric, bool):
            raise ValueError(f"WFERail.symmetric = {self.symmetric!r} is not allowed: must be True or False")

    # ------------------------------------------------------------------ model pieces
    @property
    def mesh(self) -> SectionMesh:
        """Mesh of rail (region 0) and pad (region 1)."""
        return _mesh(self.section, self.pad.thickness)

    def section_properties(self):
        """Beam properties (:class:`kernels.dynamics.rail_section.SectionProperties`) of the rail part of the mesh."""
        return _properties(self.section)

    def pad_reference_omega(self) -> float:
        r"""Angular frequency at which a viscous pad has its loss factor, rad/s.

        ``pad.reference_frequency`` if set, else (as :class:`kernels.dynamics.rail_beam.RailPad`) the vertical
        rail-on-pad resonance, here :math:`\sqrt{s_3/m'}` with this mesh's pad stiffness and rail mass.
        """
        if self.pad.reference_frequency is not None:
            return 2 * np.pi * self.pad.reference_frequency
        return float(np.sqrt(self.pad_stiffness(3) / (self.material.rho * self.section_properties().area)))

    def _factors(self, omega: float):
        """Complex modulus factors (steel, pad) at angular frequency ``omega`` >= 0."""
        eta = self.rail_loss_factor if omega > 0 else 0.0
        if self.pad.damping == "viscous":
            pad = 1 + 1j * self.pad.loss_factor * omega / self.pad_reference_omega()
        else:
            pad = 1 + 1j * (self.pad.loss_factor if omega > 0 else 0.0)
        return (1 + 1j * eta, pad)

    def _families(self):
        return _waveguides(self.section, self.pad.thickness, self.pad.E, self.pad.nu, self.pad.rho,
                           self.material, self.contact_offset, self.symmetric)

    # ------------------------------------------------------------------ public API
    def pad_stiffness(self, direction: int = 3) -> float:
        r"""Static stiffness per length of the meshed pad under a rigid foot, N/m^2.

        Direction 3: the foot pushed down uniformly; 2: the foot moved laterally (pad shear), computed from
        the pad's :math:`K_0` condensed onto its top nodes (interior pad nodes free).
        """
        v.choice("direction", direction, (2, 3))
        return _pad_stiffness(self.section, self.pad.thickness, self.pad.E, self.pad.nu, direction)

    def equivalent_beam(self, theory: str = "timoshenko") -> BeamRail:
        """The Timoshenko beam with this mesh's section properties and this pad's static vertical stiffness.

        The beam's :class:`RailPad` keeps E, nu, thickness and damping and gets the width that makes
        ``RailPad.stiffness(3)`` equal :meth:`pad_stiffness` (3) (only the vertical direction matches).
        """
        p = self.section_properties()
        pad = self.pad
        width = self.pad_stiffness(3) * pad.thickness * (1 - pad.nu ** 2) / pad.E
        return BeamRail(material=self.material, area=p.area, I_vertical=p.I_y, I_lateral=p.I_z,
                        kappa_vertical=p.shear_coefficient_z, kappa_lateral=p.shear_coefficient_y,
                        pad=RailPad(E=pad.E, nu=pad.nu, rho=pad.rho, width=width, thickness=pad.thickness,
                                    loss_factor=pad.loss_factor, damping=pad.damping,
                                    reference_frequency=pad.reference_frequency),
                        theory=theory)

    def near_field_weight(self, kappa) -> np.ndarray:
        r"""Weight of each wave in the receptance: 1 for :math:`|\mathrm{Im}\,\kappa| \le \kappa_c`, 0 above
        :math:`1.5\kappa_c`, :math:`\cos^2` in between."""
        s = np.clip((np.abs(np.imag(kappa)) / self.near_field_cutoff - 1.0) / 0.5, 0.0, 1.0)
        return np.where(s < 1.0, np.cos(0.5 * np.pi * s) ** 2, 0.0)

    def _solve(self, omega: float, vectors=True):
        with _one_blas_thread():
            return self._solve_families(omega, vectors)

    def _solve_families(self, omega: float, vectors):
        fams = self._families()
        fac = self._factors(omega)
        if not vectors:
            return [fam.solve(omega, fac, vectors=False) for fam in fams]
        out = []
        for fam in fams:
            k, A = fam.solve(omega, fac)
            out.append((k, A * self.near_field_weight(k)[:, None, None]))
        return out

    def dispersion(self, omega) -> Dispersion:
        """Wavenumbers (Im < 0) of all waves at angular frequencies ``omega`` (rad/s, >= 0)."""
        w = v.array("omega", np.atleast_1d(omega), shape=(None,), lo=0.0)
        ks, sym = [], []
        for wi in w:
            parts = self._solve(wi, vectors=False)
            k = np.concatenate(parts)
            s = np.concatenate([np.full(len(p), fam.symmetric is not False)
                                for p, fam in zip(parts, self._families())])
            order = np.argsort(np.abs(k.imag), kind="stable")
            ks.append(k[order])
            sym.append(s[order])
        return Dispersion(w, np.array(ks), np.array(sym))

    def waves(self, omega, track: bool = True) -> WaveExpansion:
        """Wave expansion at ``omega`` (rad/s, > 0, increasing), columns tracked in frequency (:func:`track_waves`).

        Holds the waves that are not near field (:meth:`near_field_weight` > 0 at some frequency).
        """
        w = v.array("omega", np.atleast_1d(omega), shape=(None,), lo=0.0, lo_open=True)
        return self._expansion(w, [self._solve(wi) for wi in w], track)

    def _expansion(self, w, solutions, track=True) -> WaveExpansion:
        """:class:`WaveExpansion` from the per-frequency solutions ``[[(kappa, A) per family] per omega]``."""
        k_all, A_all = [], []
        for j in range(len(self._families())):
            k = np.array([sol[j][0] for sol in solutions])
            A = np.array([sol[j][1] for sol in solutions])
            if track:
                k, A = track_waves(w, k, A)
            keep = np.any(self.near_field_weight(k) > 0, axis=0)  # near-field branches carry nothing
            k_all.append(k[:, keep])
            A_all.append(A[:, keep])
        return WaveExpansion(w, np.concatenate(k_all, axis=1), np.concatenate(A_all, axis=1), self.directions)

    def wave_solutions(self, dt_range=DT_RANGE, *, rtol: float = WAVE_RTOL, rounds: int = WAVE_ROUNDS,
                       disk_cache: bool = True) -> WaveExpansion:
        r"""Speed-independent wave expansion on a frequency grid refined for every time step in ``dt_range``.

        Starts from :meth:`green_frequencies` (``dt_range[0]``: its top node 10/dt serves every larger
        step) and bisects, up to ``rounds`` times, every interval below ``f_max`` whose linear-interpolation
        error would carry more than its share of the allowed L2 error of the moving Green's function at
        any of five steps log-spaced over ``dt_range``. By Parseval the L2 norm of g is that of
        :math:`H = Y(0,\omega)\,Z(\omega)`, :math:`|Z| = |2\sin(\omega\Delta t/2)/\omega|` (the step
        average); an interval of width h has the interpolation error :math:`|H''| h^2/8` (second divided
        differences), and is bisected when :math:`|H''|^2 h^5/64 > \mathrm{rtol}^2 \int|H|^2 d\omega /
        N_{intervals}` for some direction and some step. Needed because the lateral rail-on-pad resonance
        (80 Hz, 5 Hz wide with the seed's soft pad) is far narrower than the waves' cut-ons: on the
        unrefined 10 Hz grid the lateral g was 15.8 % off (L2, against a three times stricter refinement; a
        grid four times finer everywhere: 2.1 %). The speed enters only the quadrature
        (:func:`kernels.dynamics.moving_green.moving_green`), so one expansion serves every (V, dt); a
        single step, ``dt_range = (dt, dt)``, gives the grid refined for that step alone.

        Cached in memory and, with ``disk_cache``, on disk (:func:`kernels.cache.npz_cached`, keyed by the
        rail, ``dt_range``, ``rtol``, ``rounds`` and the source of the computing code).
        """
        if np.shape(dt_range) != (2,):
            raise ValueError(f"dt_range = {dt_range!r} is not allowed: must be (smallest, largest) step, s")
        lo, hi = (v.positive("dt_range", d) for d in dt_range)
        if hi < lo:
            raise ValueError(f"dt_range = {dt_range!r} is not allowed: must be (smallest, largest) step")
        rtol = v.real("rtol", rtol, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        rounds = v.integer("rounds", rounds, lo=0)
        return _wave_solutions(self, lo, hi, rtol, rounds, bool(disk_cache))

    def receptance(self, f, x: float = 0.0) -> np.ndarray:
        """Transfer receptance Y_ij(x, f), shape (n_f, 2, 2), m/N, at frequencies ``f`` (Hz, >= 0), distance x (m)."""
        f = v.array("f", np.atleast_1d(f), shape=(None,), lo=0.0)
        x = abs(v.real("x", x))
        out = np.zeros((len(f), 2, 2), complex)
        for i, fi in enumerate(f):
            for k, A in self._solve(2 * np.pi * fi):
                out[i] += np.einsum("r,rij->ij", np.exp(-1j * k * x), A)
        return out

    def green_frequencies(self, dt: float, *, f_fine: float = 10.0, rel: float = 0.01,
                          rel_high: float = 0.03) -> np.ndarray:
        """Frequency nodes (rad/s) of the moving Green's function.

        :func:`kernels.dynamics.moving_green.frequency_grid` (``f_fine`` Hz, relative spacing ``rel``) up to
        ``f_max``, continued geometrically with ratio ``1 + rel_high`` up to 10/dt (the quadrature's
        minimum top node) where that lies higher. Above ``f_max`` the mesh is coarse for the waves, so that
        band only completes the first few samples of g.
        """
        dt = v.positive("dt", dt)
        rel_high = v.real("rel_high", rel_high, lo=0.0, hi=0.5, lo_open=True)
        w = frequency_grid(dt, f_fine=f_fine, rel=rel, omega_max_dt=2 * np.pi * self.f_max * dt)
        top = 10.0 / dt
        if w[-1] < top:
            n = int(np.ceil(np.log(top / w[-1]) / np.log1p(rel_high)))
            w = np.concatenate([w, w[-1] * (top / w[-1]) ** (np.arange(1, n + 1) / n)])
        return w

    def moving_green(self, V: float, dt: float, n: int, omega=None) -> np.ndarray:
        """Moving Green's function g[m] (n, 2, 2), m/N, via :func:`kernels.dynamics.moving_green.moving_green`.

        On the grid ``omega`` (rad/s) if given, else on that of :meth:`wave_solutions` (for dt).
        """
        waves = _step_waves(self, dt, True) if omega is None else self.waves(omega)
        return moving_green(waves, V, dt, n)

    def decay_steps(self, dt: float, tol: float, waves: WaveExpansion | None = None,
                    duration_min: float = 0.02) -> int:
        r"""Steps after which the moving Green's function has decayed below ``tol`` (a bound).

        Two slow decays: a cross-section wave at its cut-on (zero group velocity), damped by the steel
        only, rate :math:`\eta\,\omega_c/2` with :math:`\omega_c = 2\pi\cdot 500` Hz below the lowest
        such cut-on; and the rail-on-pad resonances below 500 Hz, whose rate is half their half-power
        bandwidth :math:`\Delta\omega/2`, measured on the point receptance of ``waves`` (default
        :meth:`wave_solutions`) -- the lateral one is the slowest (seed pad: 80 Hz, about 16 1/s).
        A factor 1.5 of margin, and at least ``duration_min`` seconds.
        """
        dt = v.positive("dt", dt)
        tol = v.real("tol", tol, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        waves = self.wave_solutions(wave_range(dt)) if waves is None else waves
        rate = 0.5 * self.rail_loss_factor * 2 * np.pi * 500.0
        Y = waves.receptance(0.0)
        low = waves.omega < 2 * np.pi * 500.0
        for d in range(Y.shape[1]):
            a, w = np.abs(Y[low, d, d]), waves.omega[low]
            k = int(np.argmax(a))
            if 0 < k < len(a) - 1:
                level = a[k] / np.sqrt(2.0)
                lo_i = k - np.argmax(a[k::-1] < level)       # last node below the level on either side
                hi_i = k + np.argmax(a[k:] < level)
                if a[lo_i] < level and a[hi_i] < level:
                    # linear interpolation of the two crossings
                    w_lo = np.interp(level, [a[lo_i], a[lo_i + 1]], [w[lo_i], w[lo_i + 1]])
                    w_hi = np.interp(level, [a[hi_i], a[hi_i - 1]], [w[hi_i], w[hi_i - 1]])
                    rate = min(rate, 0.5 * (w_hi - w_lo))
        steps = int(np.ceil(1.5 * np.log(1.0 / tol) / (rate * dt)))
        return max(steps, int(np.ceil(duration_min / dt)))

    @classmethod
    def for_case(cls, case) -> "WFERail":
        """The default waveguide rail on the case's pad with the case's contact point on the head.

        The rail's directions are those of the force on the rail (-F): its lateral axis points away from
        the flange (to the field side), so a gauge-side contact lies at negative section y (``0.0 - x``,
        not ``-x``: -0.0 would be another key than the shipped default rail's 0.0).
        """
        return cls(contact_offset=0.0 - case.rail_contact_offset,
                   pad=RailPad(E=case.pad_modulus, loss_factor=case.pad_loss_factor))

    def prepare(self) -> None:
        """Compute (or read from the cache) the speed-independent wave solutions, once per rail."""
        self.wave_solutions()

    def is_ready(self, V: float, dt: float, tol: float = 1e-3) -> bool:
        """Whether :meth:`moving_exponential` (V, dt, tol) is served without computing: shipped or cached."""
        from ..cache import is_cached

        return _shipped_green(self, float(V), float(dt), float(tol)) is not None or \
            is_cached("wfe_moving_green", (CACHE_VERSION, self, float(V), float(dt), float(tol)), _moving_exponential)

    def moving_exponential(self, V: float, dt: float, tol: float = 1e-3, *,
                           disk_cache: bool = True) -> ExponentialGreen:
        """The moving Green's function at speed ``V`` (m/s) and step ``dt`` (s), fitted by damped exponentials
        to ``tol`` (:func:`kernels.dynamics.expfit.fit_exponentials`; measured for the default rail: see
        ``tests/test_rail_wfe.py``).

        From the speed-independent :meth:`wave_solutions` (computed once per rail, or read from the cache),
        then per (V, dt) the quadrature and the fit (seconds). Warns where ``V`` or ``dx = V dt`` lies outside
        :data:`SPEED_RANGE` / :data:`DX_RANGE` or ``dt`` below :data:`DT_FIT_MIN`; a ``dt`` outside
        :data:`DT_RANGE` gets wave solutions refined for a range extended to it. Cached in memory per (rail, V, dt, tol) and, with ``disk_cache``, as
        ``.npz`` in ``$CURVE_SQUEAL_CACHE`` (default ``~/.cache/curve-squeal``); the default rail at the
        (speed, dx) of :data:`SHIPPED_GREENS` is read from the package's data.
        """
        V = v.positive("V", V)
        dt = v.positive("dt", dt)
        tol = v.real("tol", tol, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        _check_range(V, dt)
        return _moving_exponential(self, float(V), float(dt), float(tol), bool(disk_cache))


def wave_range(dt: float) -> tuple[float, float]:
    """The step range of the wave solutions that serve ``dt``: :data:`DT_RANGE`, extended to ``dt`` if outside."""
    dt = v.positive("dt", dt)
    return (min(DT_RANGE[0], dt), max(DT_RANGE[1], dt))


def _step_waves(rail: WFERail, dt: float, disk_cache: bool) -> WaveExpansion:
    """The wave solutions that serve ``dt``, on their nodes up to the first at or above 10/dt: as
    :meth:`WFERail.green_frequencies` (dt) ends, so the band above ``f_max``, which only completes the first
    samples of g (its instantaneous part), ends where that of the grid built for dt alone does."""
    return rail.wave_solutions(wave_range(dt), disk_cache=disk_cache).up_to(10.0 / dt)


def _check_range(V: float, dt: float):
    dx = V * dt
    out = []
    if not SPEED_RANGE[0] * (1 - 1e-9) <= V <= SPEED_RANGE[1] * (1 + 1e-9):
        out.append(f"V = {V * 3.6:.4g} km/h lies outside {SPEED_RANGE[0] * 3.6:.0f}-{SPEED_RANGE[1] * 3.6:.0f} km/h")
    if not DX_RANGE[0] * (1 - 1e-9) <= dx <= DX_RANGE[1] * (1 + 1e-9):
        out.append(f"dx = V dt = {dx * 1e3:.4g} mm lies outside {DX_RANGE[0] * 1e3:g}-{DX_RANGE[1] * 1e3:g} mm")
    if dt < DT_FIT_MIN * (1 - 1e-9):
        out.append(f"dt = {dt * 1e6:.4g} us lies below {DT_FIT_MIN * 1e6:g} us (the exponential fit may not reach "
                   "its tolerance: at 4.5 us it stopped at 1.07e-3 with 101 terms)")
    if out:
        extra = "" if DT_RANGE[0] <= dt <= DT_RANGE[1] else \
            f"; dt = {dt * 1e6:.4g} us needs wave solutions refined for it (computed afresh, about a minute)"
        warnings.warn("WFERail.moving_exponential: " + " and ".join(out) + ", where the waveguide rail's "
                      "Green's functions were not checked" + extra, stacklevel=3)


# ---------------------------------------------------------------------------------------- caches

def _one_blas_thread():
    """BLAS/LAPACK limited to one thread: their threads only slow down the small dense eigenproblems of a
    section (measured 81 against 233 ms per frequency for the default rail on 2 cores)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1, user_api="blas")


def _describe(rail: WFERail) -> str:
    default = WFERail()
    changed = [f"{f}={getattr(rail, f)!r}" for f in ("contact_offset", "f_max", "rail_loss_factor",
                                                     "near_field_cutoff", "symmetric")
               if getattr(rail, f) != getattr(default, f)]
    if (rail.section, rail.pad, rail.material) != (default.section, default.pad, default.material):
        changed.append("own section/pad/material")
    return "WFERail(" + ", ".join(changed) + ")"


def _refine_criterion(w, Y, dts, rtol, top):
    """Intervals of ``w`` to bisect (module docstring of :meth:`WFERail.wave_solutions`), for any step in dts."""
    h = np.diff(w)
    bad = np.zeros(len(h), bool)
    for dt in dts:
        H = Y * np.abs(2 * np.sin(0.5 * w * dt) / w)[:, None, None]
        slope = np.diff(H, axis=0) / h[:, None, None]
        d2 = np.zeros_like(H)
        d2[1:-1] = 2 * np.diff(slope, axis=0) / (h[1:] + h[:-1])[:, None, None]
        curv = np.maximum(np.abs(d2[:-1]), np.abs(d2[1:]))  # per interval, (n_w - 1, 2, 2)
        err2 = (curv ** 2).sum(axis=2) * (h ** 5 / 64)[:, None]  # per interval and output
        total = ((np.abs(H[:-1]) ** 2 + np.abs(H[1:]) ** 2).sum(axis=2) * (0.5 * h)[:, None]).sum(axis=0)
        bad |= np.any(err2 > rtol ** 2 * total[None, :] / len(h), axis=1)
    return bad & (w[1:] <= top)


def _solve_refined(rail: WFERail, dt_lo: float, dt_hi: float, rtol: float, rounds: int) -> WaveExpansion:
    start = time.perf_counter()
    w = rail.green_frequencies(dt_lo)
    sols = [rail._solve(w[0])]                     # builds the section's matrices
    one = time.perf_counter()
    sols.append(rail._solve(w[1]))
    logger.info("wave solutions of %s for dt %.3g-%.3g us: %d frequencies up to %.0f kHz (expected ~%.0f s, "
                "then the refinement)", _describe(rail), dt_lo * 1e6, dt_hi * 1e6, len(w), w[-1] / 2e3 / np.pi,
                (time.perf_counter() - one) * len(w))
    sols += [rail._solve(wi) for wi in w[2:]]
    top = 2 * np.pi * rail.f_max
    dts = np.geomspace(dt_lo, dt_hi, 5) if dt_hi > dt_lo else np.array([dt_lo])
    per = (time.perf_counter() - start) / len(w)
    for r in range(rounds):
        Y = np.array([sum(A.sum(axis=0) for _, A in sol) for sol in sols])  # (n_w, 2, 2)
        bad = _refine_criterion(w, Y, dts, rtol, top)
        if not bad.any():
            break
        mid = 0.5 * (w[:-1] + w[1:])[bad]
        logger.info("wave solutions: refinement round %d, %d more frequencies (expected ~%.0f s)", r + 1,
                    len(mid), per * len(mid))
        w = np.concatenate([w, mid])
        sols = sols + [rail._solve(wi) for wi in mid]
        order = np.argsort(w, kind="stable")
        w, sols = w[order], [sols[i] for i in order]
    waves = rail._expansion(w, sols)
    logger.info("wave solutions of %s: %d frequencies, %d waves, took %.1f s", _describe(rail), len(w),
                waves.n_waves, time.perf_counter() - start)
    return waves


@functools.lru_cache(maxsize=4)
def _wave_solutions(rail: WFERail, dt_lo: float, dt_hi: float, rtol: float, rounds: int,
                    disk_cache: bool) -> WaveExpansion:
    if not disk_cache:
        return _solve_refined(rail, dt_lo, dt_hi, rtol, rounds)
    from ..cache import npz_cached

    def build():
        waves = _solve_refined(rail, dt_lo, dt_hi, rtol, rounds)
        return dict(omega=waves.omega, k=waves.k, A=waves.A)

    d = npz_cached("wfe_waves", (CACHE_VERSION, rail, dt_lo, dt_hi, rtol, rounds), build, _wave_solutions)
    return WaveExpansion(d["omega"], d["k"], d["A"], rail.directions)


@functools.lru_cache(maxsize=8)
def _mesh(section: RailSection, pad_thickness: float) -> SectionMesh:
    return section.mesh(pad_thickness)


@functools.lru_cache(maxsize=8)
def _properties(section: RailSection):
    return section_properties(section.mesh(), region=0)


@functools.lru_cache(maxsize=16)
def _pad_stiffness(section: RailSection, thickness: float, E: float, nu: float, direction: int) -> float:
    mesh = _mesh(section, thickness)
    K0 = safe_matrices(mesh, Material(E, nu, 1.0), mesh.region == 1).K0
    pad_nodes = np.unique(mesh.elements[mesh.region == 1])
    top = pad_nodes[np.abs(mesh.nodes[pad_nodes, 1]) < 1e-9]
    inner = np.setdiff1d(pad_nodes, np.concatenate([top, mesh.fixed]))
    u = np.zeros(3 * mesh.n_nodes)
    u[3 * top + (1 if direction == 2 else 2)] = 1.0  # rigid foot displacement
    di = (3 * inner[:, None] + np.arange(3)).ravel()
    u[di] = -np.linalg.solve(K0[np.ix_(di, di)], K0[di] @ u)  # interior pad nodes in equilibrium
    return float(u @ K0 @ u)


@functools.lru_cache(maxsize=16)
def _waveguides(section, pad_thickness, pad_E, pad_nu, pad_rho, material, offset, symmetric):
    mesh = _mesh(section, pad_thickness)
    materials = (material, Material(pad_E, pad_nu, pad_rho))
    weights = mesh.edge_interpolation(abs(offset) if symmetric else offset)
    if not symmetric:
        return (build_waveguide(mesh, materials, weights, 1.0, None),)
    sign = -1.0 if offset < 0 else 1.0
    return tuple(build_waveguide(mesh, materials, weights, sign, fam) for fam in (True, False))


def _green_arrays(green: ExponentialGreen) -> dict:
    return dict(z=green.z, R=green.R, D=green.D, dt=green.dt, directions=np.array(green.directions),
                fit_error=green.fit_error)


def _from_arrays(d) -> ExponentialGreen:
    return ExponentialGreen(d["z"], d["R"], d["D"], float(d["dt"]), tuple(int(i) for i in d["directions"]),
                            fit_error=np.asarray(d["fit_error"]))


def _shipped_key(rail: WFERail, V: float, dt: float, tol: float) -> str:
    lo, hi = wave_range(dt)
    return json.dumps([CACHE_VERSION, repr(rail), repr(V), repr(dt), repr(tol), repr(lo), repr(hi),
                       repr(WAVE_RTOL), WAVE_ROUNDS])


def shipped_green_inputs():
    """(rail, V, dt, tol, path) of each :data:`SHIPPED_GREENS` entry: the default rail, the cases' dt."""
    from ..params import default_case

    out = []
    for speed, dx in SHIPPED_GREENS:
        case = default_case(speed=speed, dx=dx)  # dt exactly as a case computes it: the key is its repr
        path = SHIPPED_DIR / f"wfe_rail_green_{speed * 3.6:.0f}kmh_dx{dx * 1e6:.0f}um.npz"
        out.append((WFERail(), float(case.speed), float(case.dt), 1e-3, path))
    return out


def write_shipped_greens(which=None) -> list[Path]:
    """Compute the shipped fitted moving Green's functions afresh (no caches) and write them as ``.npz``.

    ``which``: indices into :data:`SHIPPED_GREENS` (default: all).
    """
    entries = shipped_green_inputs()
    paths = []
    for i in range(len(entries)) if which is None else which:
        rail, V, dt, tol, path = entries[i]
        green = _moving_exponential(rail, V, dt, tol, False)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, key=np.asarray(_shipped_key(rail, V, dt, tol)), **_green_arrays(green))
        from ..shipped import record  # the manifest follows a regenerated shipped file
        record(path, "kernels.dynamics.rail_wfe.write_shipped_greens()")
        paths.append(path)
    return paths


def _shipped_green(rail: WFERail, V: float, dt: float, tol: float) -> ExponentialGreen | None:
    # only the file named for these inputs is opened; its stored key must still match (stale otherwise)
    key = _shipped_key(rail, V, dt, tol)
    for *inputs, path in shipped_green_inputs():
        if _shipped_key(*inputs) == key and path.is_file():
            from ..shipped import checked  # a damaged shipped file fails here, named
            with np.load(checked(path)) as f:
                if str(f["key"]) == key:
                    return _from_arrays(f)
    return None


@functools.lru_cache(maxsize=32)
def _moving_exponential(rail: WFERail, V: float, dt: float, tol: float, disk_cache: bool) -> ExponentialGreen:
    if disk_cache:
        from ..cache import npz_cached

        shipped = _shipped_green(rail, V, dt, tol)
        if shipped is not None:
            return shipped
        d = npz_cached("wfe_moving_green", (CACHE_VERSION, rail, V, dt, tol),
                       lambda: _green_arrays(_fitted_green(rail, V, dt, tol, True)), _moving_exponential)
        return _from_arrays(d)
    return _fitted_green(rail, V, dt, tol, False)


def _fitted_green(rail: WFERail, V: float, dt: float, tol: float, disk_cache: bool) -> ExponentialGreen:
    """Quadrature and fit at (V, dt) on the wave solutions (read from the disk cache with ``disk_cache``)."""
    from .expfit import fit_exponentials

    waves = _step_waves(rail, dt, disk_cache)
    n = rail.decay_steps(dt, tol, waves)
    label = f"V = {V * 3.6:.4g} km/h, dx = {V * dt * 1e3:.4g} mm"
    logger.info("moving Green's function of %s at %s: quadrature over %d steps (expected ~%.0f s)",
                _describe(rail), label, n, _FILON_SECONDS * waves.k.size * n)
    start = time.perf_counter()
    g = moving_green(waves, V, dt, n)
    mid = time.perf_counter()
    logger.info("moving Green's function at %s: quadrature took %.1f s; exponential fit to %g (expected ~%.0f s)",
                label, mid - start, tol, _FIT_SECONDS * n)
    green = fit_exponentials(g, dt, tol=tol, directions=rail.directions)
    logger.info("moving Green's function at %s: fit took %.1f s, %d terms, errors %s", label,
                time.perf_counter() - mid, green.n_terms, ", ".join(f"{e:.2g}" for e in green.fit_error))
    return green
