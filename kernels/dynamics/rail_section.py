r"""Parametric BV50-like rail cross-section, its structured 9-node quadrilateral mesh, and section properties.

Coordinates of the cross-section: ``y`` lateral (direction 2), ``z`` vertical *upwards* from the underside
of the rail foot (the waveguide model turns this into direction 3 = downwards), the rail axis is ``x``.
The section is symmetric about ``y = 0``.

Profile (all values are **assumptions**): a Swedish BV50 rail (close to EN 13674-1 profile 50E3) is
about 155 mm high, 70 mm over the head and 133–135 mm over the foot, with a web of about 14–15 mm and a
mass of 49–50 kg/m. The dimensions below are rounded values in that range, recalled from those
standards' tables and *not* checked against them; the profile is a polygon of straight segments
(no fillets, no crown radius, no head-side radii) tuned so that the steel mass is 50 kg/m, which the
tests check. The mesh is built by mapping the unit square onto the quadrilateral blocks of the profile
(head sides, head centre, web, foot centre, foot flanges, pad), so no triangulation library is needed;
block edges are shared, so the mesh is conforming.

Element: the 9-node Lagrangian quadrilateral (biquadratic), integrated with 3x3 Gauss points: with one
element through the 10–25 mm foot and web thickness it still bends without locking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg as sla
from scipy.special import roots_legendre

from .. import _validate as v

# ---------------------------------------------------------------------------------------- Q9 element

_XI = np.array([-1.0, 0.0, 1.0])


def _lagrange3(s):
    """Quadratic Lagrange polynomials on nodes (-1, 0, 1) and their derivatives at points ``s``."""
    s = np.asarray(s, dtype=float)
    L = np.stack([0.5 * s * (s - 1.0), 1.0 - s * s, 0.5 * s * (s + 1.0)], axis=-1)
    dL = np.stack([s - 0.5, -2.0 * s, s + 0.5], axis=-1)
    return L, dL


def q9_shape(xi, eta):
    """Shape functions of the 9-node quadrilateral, local node ``3*j + i`` at ``(XI[i], XI[j])``.

    Returns ``N, dN/dxi, dN/deta``, each of shape ``(..., 9)``.
    """
    Lx, dLx = _lagrange3(xi)
    Ly, dLy = _lagrange3(eta)
    N = (Ly[..., :, None] * Lx[..., None, :]).reshape(*Lx.shape[:-1], 9)
    Nx = (Ly[..., :, None] * dLx[..., None, :]).reshape(*Lx.shape[:-1], 9)
    Ny = (dLy[..., :, None] * Lx[..., None, :]).reshape(*Lx.shape[:-1], 9)
    return N, Nx, Ny


@dataclass(frozen=True, eq=False)
class QuadratureData:
    """Shape functions and their global derivatives at the 3x3 Gauss points of every element.

    Attributes
    ----------
    N : (E, G, 9)
        Shape function values.
    dNy, dNz : (E, G, 9)
        Derivatives with respect to ``y`` and ``z``, 1/m.
    wdet : (E, G)
        Gauss weight times Jacobian determinant, m^2.
    y, z : (E, G)
        Coordinates of the Gauss points, m.
    """

    N: np.ndarray
    dNy: np.ndarray
    dNz: np.ndarray
    wdet: np.ndarray
    y: np.ndarray
    z: np.ndarray


# ---------------------------------------------------------------------------------------- mesh

@dataclass(frozen=True, eq=False)
class SectionMesh:
    """A conforming 9-node quadrilateral mesh of a cross-section.

    Attributes
    ----------
    nodes : float array (N, 2)
        Node coordinates ``(y, z)``, m.
    elements : int array (E, 9)
        Node indices, local order ``3*j + i`` (``i`` along the first block direction).
    region : int array (E,)
        Material region of every element (0 = rail steel, 1 = pad).
    fixed : int array
        Nodes with all displacements suppressed (the pad base), may be empty.
    top : int array (S, 3)
        The quadratic edges along the top of the head, each (left, middle, right) node, sorted by ``y``.
    """

    nodes: np.ndarray
    elements: np.ndarray
    region: np.ndarray
    fixed: np.ndarray
    top: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def quadrature(self) -> QuadratureData:
        """Gauss-point data of every element (3x3 Gauss–Legendre rule)."""
        g, w = roots_legendre(3)
        xi, eta = np.meshgrid(g, g, indexing="xy")
        wts = (w[None, :] * w[:, None]).ravel()
        N, Nxi, Neta = q9_shape(xi.ravel(), eta.ravel())  # (G, 9)
        X = self.nodes[self.elements]  # (E, 9, 2)
        J11 = Nxi @ X[..., 0].T  # dy/dxi, (G, E)
        J12 = Nxi @ X[..., 1].T  # dz/dxi
        J21 = Neta @ X[..., 0].T
        J22 = Neta @ X[..., 1].T
        det = J11 * J22 - J12 * J21
        if np.any(det <= 0):
            raise ValueError("SectionMesh: an element has a non-positive Jacobian (inverted or degenerate)")
        dNy = (J22[..., None] * Nxi[:, None, :] - J12[..., None] * Neta[:, None, :]) / det[..., None]
        dNz = (-J21[..., None] * Nxi[:, None, :] + J11[..., None] * Neta[:, None, :]) / det[..., None]
        E = len(self.elements)
        return QuadratureData(N=np.broadcast_to(N, (E,) + N.shape), dNy=dNy.transpose(1, 0, 2),
                              dNz=dNz.transpose(1, 0, 2), wdet=(det * wts[:, None]).T,
                              y=(N @ X[..., 0].T).T, z=(N @ X[..., 1].T).T)

    def edge_interpolation(self, y: float) -> np.ndarray:
        """Weights (n_nodes,) that interpolate a nodal field on the head top at lateral position ``y``.

        The same weights distribute a point force there onto the nodes (consistent load vector), so the
        point receptance built with them is symmetric.
        """
        ys = self.nodes[self.top, 0]
        lo, hi = ys[:, 0].min(), ys[:, 2].max()
        y = v.real("contact y", y, lo=lo, hi=hi)
        s = int(np.clip(np.searchsorted(ys[:, 2], y), 0, len(ys) - 1))
        y0, y2 = ys[s, 0], ys[s, 2]
        L, _ = _lagrange3(2.0 * (y - y0) / (y2 - y0) - 1.0)
        w = np.zeros(self.n_nodes)
        w[self.top[s]] = L
        return w


def block_grid(corners, ns: int, nt: int) -> np.ndarray:
    r"""Nodes of a quadrilateral block by bilinear mapping of the unit square.

    :math:`P(s,t) = (1-s)(1-t)P_0 + s(1-t)P_1 + s t P_2 + (1-s) t P_3` on a ``(2 ns + 1) x (2 nt + 1)``
    grid (corners counter-clockwise in ``(y, z)``). Returns an array ``(2ns+1, 2nt+1, 2)``, m.
    """
    P = np.asarray(corners, dtype=float)
    s = np.linspace(0.0, 1.0, 2 * ns + 1)[:, None, None]
    t = np.linspace(0.0, 1.0, 2 * nt + 1)[None, :, None]
    return (1 - s) * (1 - t) * P[0] + s * (1 - t) * P[1] + s * t * P[2] + (1 - s) * t * P[3]


def merge_blocks(blocks, *, fixed_z: float | None = None, top_z: float | None = None,
                 tol: float = 1e-9) -> SectionMesh:
    """Assemble mapped blocks into one conforming mesh; coincident nodes (within ``tol``, m) are merged.

    Parameters
    ----------
    blocks : iterable of (grid, region)
        ``grid`` from :func:`block_grid`, ``region`` its material id.
    fixed_z : float, optional
        Nodes at this height are fixed (the pad base), m.
    top_z : float, optional
        Element edges at this height form :attr:`SectionMesh.top`, m.
    """
    index: dict = {}
    coords: list = []
    elements, region = [], []

    def node(p):
        key = (round(p[0] / tol), round(p[1] / tol))
        if key not in index:
            index[key] = len(coords)
            coords.append(p)
        return index[key]

    for grid, reg in blocks:
        ids = np.array([[node(grid[i, j]) for j in range(grid.shape[1])] for i in range(grid.shape[0])])
        for a in range((grid.shape[0] - 1) // 2):
            for b in range((grid.shape[1] - 1) // 2):
                elements.append([ids[2 * a + i, 2 * b + j] for j in range(3) for i in range(3)])
                region.append(reg)
    nodes = np.array(coords)
    elements = np.array(elements, dtype=int)
    fixed = np.flatnonzero(np.abs(nodes[:, 1] - fixed_z) < tol) if fixed_z is not None else np.zeros(0, int)
    top = []
    if top_z is not None:
        for el in elements:
            edge = el[6:9]  # local row j = 2
            if np.all(np.abs(nodes[edge, 1] - top_z) < tol):
                top.append(edge if nodes[edge[0], 0] < nodes[edge[2], 0] else edge[::-1])
    top = np.array(sorted(top, key=lambda e: nodes[e[0], 0]), dtype=int).reshape(-1, 3)
    return SectionMesh(nodes=nodes, elements=elements, region=np.array(region, dtype=int),
                       fixed=fixed, top=top)


def rectangle_mesh(width: float, height: float, ny: int, nz: int) -> SectionMesh:
    """A ``width x height`` rectangle centred on ``y = 0`` with its base at ``z = 0``, ``ny x nz`` elements.

    Free (no fixed nodes), region 0; the top edge is at ``z = height``. Used to test the waveguide
    formulation against beam, rod and torsion theory.
    """
    width = v.positive("rectangle width", width)
    height = v.positive("rectangle height", height)
    ny = v.integer("rectangle ny", ny, lo=1)
    nz = v.integer("rectangle nz", nz, lo=1)
    half = 0.5 * width
    # two blocks so that y = 0 is a node line (needed by the symmetric half model)
    left = block_grid([(-half, 0), (0, 0), (0, height), (-half, height)], ny, nz)
    right = block_grid([(0, 0), (half, 0), (half, height), (0, height)], ny, nz)
    return merge_blocks([(left, 0), (right, 0)], top_z=height)


# ---------------------------------------------------------------------------------------- rail profile

@dataclass(frozen=True)
class RailSection:
    """BV50-like 50 kg/m rail profile and its mesh density (all dimensions are assumptions, m).

    Parameters
    ----------
    height : float
        Rail height, foot underside to head top (155 mm).
    head_width : float
        Width of the head (70 mm).
    head_depth : float
        Depth of the head on the centre line, top to the head/web junction (43 mm).
    head_edge_depth : float
        Depth of the head at its sides, top to the underside of the head (35 mm).
    web_thickness : float
        Web thickness (14 mm).
    foot_width : float
        Width of the foot (133 mm); the pad covers the whole foot.
    foot_root_thickness : float
        Foot thickness under the web (25 mm).
    foot_edge_thickness : float
        Foot thickness at its edges (10 mm).
    n_flange, n_head_side, n_web, n_head, n_foot, n_pad : int
        Elements across a foot flange, across a head side, along the web, through the head, through
        the foot and through the pad. The web and head centre have one element per half thickness.
    """

    height: float = 0.155
    head_width: float = 0.070
    head_depth: float = 0.043
    head_edge_depth: float = 0.035
    web_thickness: float = 0.014
    foot_width: float = 0.133
    foot_root_thickness: float = 0.025
    foot_edge_thickness: float = 0.010
    n_flange: int = 2
    n_head_side: int = 1
    n_web: int = 2
    n_head: int = 2
    n_foot: int = 1
    n_pad: int = 1

    def __post_init__(self):
        for name in ("height", "head_width", "head_depth", "head_edge_depth", "web_thickness",
                     "foot_width", "foot_root_thickness", "foot_edge_thickness"):
            v.positive(f"RailSection.{name}", getattr(self, name))
        for name in ("n_flange", "n_head_side", "n_web", "n_head", "n_foot", "n_pad"):
            v.integer(f"RailSection.{name}", getattr(self, name), lo=1, hi=20)
        v.real("RailSection.web_thickness", self.web_thickness, lo=0.0, lo_open=True,
               hi=min(self.head_width, self.foot_width), hi_open=True)
        v.real("RailSection.foot_edge_thickness", self.foot_edge_thickness, lo=0.0, lo_open=True,
               hi=self.foot_root_thickness)
        v.real("RailSection.head_edge_depth", self.head_edge_depth, lo=0.0, lo_open=True, hi=self.head_depth)
        v.real("RailSection.head_depth", self.head_depth, lo=0.0, lo_open=True,
               hi=self.height - self.foot_root_thickness, hi_open=True)

    def outline(self) -> np.ndarray:
        """Rail outline as a closed counter-clockwise polygon ``(P, 2)`` in ``(y, z)``, m."""
        w, bh, bf, H = 0.5 * self.web_thickness, 0.5 * self.head_width, 0.5 * self.foot_width, self.height
        zr, ze = self.foot_root_thickness, self.foot_edge_thickness
        zh, zhe = H - self.head_depth, H - self.head_edge_depth
        right = [(0.0, 0.0), (bf, 0.0), (bf, ze), (w, zr), (w, zh), (bh, zhe), (bh, H), (0.0, H)]
        left = [(-y, z) for y, z in reversed(right[1:-1])]
        return np.array(right + left)

    def mesh(self, pad_thickness: float | None = None) -> SectionMesh:
        """Mesh of the rail (region 0) and, if ``pad_thickness`` is given, of the pad (region 1, m thick).

        The pad lies under the whole foot, its base (``z = -pad_thickness``) is fixed.
        """
        w, bh, bf, H = 0.5 * self.web_thickness, 0.5 * self.head_width, 0.5 * self.foot_width, self.height
        zr, ze = self.foot_root_thickness, self.foot_edge_thickness
        zh, zhe = H - self.head_depth, H - self.head_edge_depth
        blocks = []
        for s in (-1.0, 1.0):  # left and right halves; corners kept counter-clockwise
            def quad(p0, p1, p2, p3, ns, nt, reg=0):
                pts = [p0, p1, p2, p3] if s > 0 else [(-p1[0], p1[1]), (-p0[0], p0[1]),
                                                       (-p3[0], p3[1]), (-p2[0], p2[1])]
                blocks.append((block_grid(pts, ns, nt), reg))

            quad((0, 0), (w, 0), (w, zr), (0, zr), 1, self.n_foot)
            quad((w, 0), (bf, 0), (bf, ze), (w, zr), self.n_flange, self.n_foot)
            quad((0, zr), (w, zr), (w, zh), (0, zh), 1, self.n_web)
            quad((0, zh), (w, zh), (w, H), (0, H), 1, self.n_head)
            quad((w, zh), (bh, zhe), (bh, H), (w, H), self.n_head_side, self.n_head)
            if pad_thickness is not None:
                t = -pad_thickness
                quad((0, t), (w, t), (w, 0), (0, 0), 1, self.n_pad, 1)
                quad((w, t), (bf, t), (bf, 0), (w, 0), self.n_flange, self.n_pad, 1)
        fixed = None if pad_thickness is None else -v.positive("pad thickness", pad_thickness)
        return merge_blocks(blocks, fixed_z=fixed, top_z=H)


# ---------------------------------------------------------------------------------------- properties

@dataclass(frozen=True)
class SectionProperties:
    """Beam properties of a cross-section, computed on its mesh.

    Attributes
    ----------
    area : float
        Area A, m^2.
    centroid_z : float
        Height of the centroid above ``z = 0``, m.
    I_y : float
        Second moment of area about the horizontal centroidal axis (vertical bending), m^4.
    I_z : float
        Second moment of area about the vertical axis (lateral bending), m^4.
    J : float
        Saint-Venant torsion constant, m^4.
    shear_coefficient_z, shear_coefficient_y : float
        Timoshenko shear coefficients for vertical and lateral shear force, -.
    """

    area: float
    centroid_z: float
    I_y: float
    I_z: float
    J: float
    shear_coefficient_z: float
    shear_coefficient_y: float

    @property
    def polar(self) -> float:
        """Polar moment of area about the centroid, I_y + I_z, m^4."""
        return self.I_y + self.I_z


def _scalar_laplacian(mesh: SectionMesh, q: QuadratureData, sel: np.ndarray):
    """Stiffness matrix of :math:`\\int \\nabla N_a\\cdot\\nabla N_b\\,dA` over the elements ``sel``."""
    n = mesh.n_nodes
    K = np.zeros((n, n))
    ke = np.einsum("egi,egj,eg->eij", q.dNy[sel], q.dNy[sel], q.wdet[sel]) + \
        np.einsum("egi,egj,eg->eij", q.dNz[sel], q.dNz[sel], q.wdet[sel])
    el = mesh.elements[sel]
    np.add.at(K, (el[:, :, None], el[:, None, :]), ke)
    return K


def section_properties(mesh: SectionMesh, region: int = 0) -> SectionProperties:
    r"""Area, second moments, torsion constant and shear coefficients of the elements of one region.

    Torsion (Saint-Venant): the warping function :math:`\omega` solves
    :math:`\int\nabla\omega\cdot\nabla v\,dA = \int (z\,\partial_y v - y\,\partial_z v)\,dA` (centroidal
    coordinates), and :math:`J = \int (y^2 + z^2 + y\,\partial_z\omega - z\,\partial_y\omega)\,dA`
    (Timoshenko & Goodier, *Theory of Elasticity*, §104). Shear (Timoshenko's energy definition with the
    :math:`\nu = 0` flexure field): for a shear force :math:`V` along ``z`` the shear stress is
    :math:`\tau = \nabla\varphi`, :math:`\nabla^2\varphi = V z / I_y`, :math:`\partial_n\varphi = 0`, and
    :math:`k_z = V^2 / (A\int|\tau|^2\,dA)` (5/6 for a rectangle; Cowper, J. Appl. Mech. 33, 1966, gives
    the small :math:`\nu` correction, 0.85 at :math:`\nu = 0.3`).
    """
    sel = mesh.region == region
    if not np.any(sel):
        raise ValueError(f"section_properties: region = {region!r} is not allowed: no element has it")
    q = mesh.quadrature()
    wd, y, z = q.wdet[sel], q.y[sel], q.z[sel]
    A = wd.sum()
    zc = (wd * z).sum() / A
    yc = (wd * y).sum() / A
    yb, zb = y - yc, z - zc
    Iy = (wd * zb ** 2).sum()
    Iz = (wd * yb ** 2).sum()
    K = _scalar_laplacian(mesh, q, sel)
    used = np.unique(mesh.elements[sel])
    Ku = K[np.ix_(used, used)]
    el = mesh.elements[sel]
    n = mesh.n_nodes

    def load(density):  # \int density_a(y, z) dA assembled from (E, G, 9) integrands
        f = np.zeros(n)
        np.add.at(f, el, np.einsum("egi,eg->ei", density, wd))
        return f[used]

    def solve_neumann(f):  # singular pure-Neumann problem: fix the constant with a Lagrange multiplier
        m = load(q.N[sel])
        big = np.block([[Ku, m[:, None]], [m[None, :], np.zeros((1, 1))]])
        sol = sla.solve(big, np.concatenate([f, [0.0]]), assume_a="sym")
        return sol[:-1]

    def grad(u_used):
        u = np.zeros(n)
        u[used] = u_used
        return np.einsum("egi,ei->eg", q.dNy[sel], u[el]), np.einsum("egi,ei->eg", q.dNz[sel], u[el])

    omega = solve_neumann(load(zb[..., None] * q.dNy[sel] - yb[..., None] * q.dNz[sel]))
    wy, wz = grad(omega)
    J = (wd * (yb ** 2 + zb ** 2 + yb * wz - zb * wy)).sum()

    def shear_coefficient(coord, inertia):
        phi = solve_neumann(-load(coord[..., None] * q.N[sel]) / inertia)  # weak form of lap(phi) = c/I
        py, pz = grad(phi)
        return 1.0 / (A * (wd * (py ** 2 + pz ** 2)).sum())

    return SectionProperties(area=float(A), centroid_z=float(zc), I_y=float(Iy), I_z=float(Iz), J=float(J),
                             shear_coefficient_z=float(shear_coefficient(zb, Iy)),
                             shear_coefficient_y=float(shear_coefficient(yb, Iz)))
