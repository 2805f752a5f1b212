r"""Parametric cross-section of a 780 mm metro wheel and its structured 8-node quadrilateral mesh.

The section lives in the :math:`(r, z)` half-plane of a body of revolution: :math:`r` radial from the
axle centre line, :math:`z` axial, zero at the nominal rolling circle (the tread point of radius
0.39 m) and positive towards the flange-side (back) face of the wheel, the lateral direction 2 of the
contact point.

Geometry (all dimensions are **assumptions**: the seed gives only the 780 mm diameter; they are typical
of a new 780 mm metro wheel, rim and flange after EN 13715 / UIC 510-2 proportions):

* rim: 135 mm wide, back (flange-side) face 70 mm from the rolling circle, 55 mm radial thickness below
  the tread; cylindrical tread (the 1:40 cone changes the radius by < 2.5 mm over the tread and is
  left out);
* flange: 28 mm high, 35 mm wide at its root, 20 mm at its tip, vertical back face;
* web: 22 mm thick at the rim, 30 mm at the hub, mid-plane at z = 0 at the rim and offset 35 mm towards
  the flange side at the hub, with a 10 mm bow (parabolic mid-line) -- the asymmetry that couples
  vertical and lateral motion at the contact point;
* hub: bore radius 92.5 mm (185 mm axle seat), outer radius 130 mm, 165 mm long, centred at z = 20 mm.
  No fillets at the web junctions.

The mesh is built from mapped blocks (rim split at the web and flange lines, flange, web, hub split at
the web), each a tensor grid of 8-node serendipity quadrilaterals; nodes of shared edges coincide by
construction and are merged with a k-d tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .. import _validate as v

#: node order of the 8-node element in (xi, eta) in [-1, 1]^2: corners counter-clockwise, then midsides
Q8_NODES = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [0, -1], [1, 0], [0, 1], [-1, 0]], dtype=float)


def q8_shape(xi, eta):
    r"""Serendipity shape functions of the 8-node quadrilateral and their derivatives.

    .. math::
        N_a = \tfrac14(1+\xi\xi_a)(1+\eta\eta_a)(\xi\xi_a+\eta\eta_a-1)\ \text{(corners)},\quad
        N_a = \tfrac12(1-\xi^2)(1+\eta\eta_a),\ \tfrac12(1+\xi\xi_a)(1-\eta^2)\ \text{(midsides)}

    (Zienkiewicz, Taylor & Zhu, *The Finite Element Method*, 7th ed., Sec. 6.4).

    Parameters
    ----------
    xi, eta : array_like
        Natural coordinates, same shape ``S``.

    Returns
    -------
    N : array (*S, 8)
    dN : array (*S, 2, 8)
        Derivatives with respect to (xi, eta).
    """
    xi = np.asarray(xi, dtype=float)[..., None]
    eta = np.asarray(eta, dtype=float)[..., None]
    xa, ea = Q8_NODES[:, 0], Q8_NODES[:, 1]
    corner = np.arange(8) < 4
    N = np.where(corner, 0.25 * (1 + xi * xa) * (1 + eta * ea) * (xi * xa + eta * ea - 1),
                 np.where(xa == 0, 0.5 * (1 - xi ** 2) * (1 + eta * ea), 0.5 * (1 + xi * xa) * (1 - eta ** 2)))
    dxi = np.where(corner, 0.25 * xa * (1 + eta * ea) * (2 * xi * xa + eta * ea),
                   np.where(xa == 0, -xi * (1 + eta * ea), 0.5 * xa * (1 - eta ** 2)))
    deta = np.where(corner, 0.25 * ea * (1 + xi * xa) * (xi * xa + 2 * eta * ea),
                    np.where(xa == 0, 0.5 * ea * (1 - xi ** 2), -eta * (1 + xi * xa)))
    return N, np.stack([dxi, deta], axis=-2)


@dataclass(frozen=True, eq=False)
class Mesh:
    """Mesh of an axisymmetric cross-section with 8-node quadrilaterals.

    Parameters
    ----------
    nodes : array (N, 2)
        Node coordinates (r, z), m; r >= 0.
    elements : int array (E, 8)
        Node indices, order :data:`Q8_NODES`, counter-clockwise in the (r, z) plane.
    groups : dict of str -> int array
        Named node sets (e.g. ``"bore"``, ``"tread"``, ``"radial_path"``).
    """

    nodes: np.ndarray
    elements: np.ndarray
    groups: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def where(self, r=None, z=None, tol: float = 1e-9) -> np.ndarray:
        """Indices of nodes on the line r = const and/or z = const (within ``tol``, m)."""
        mask = np.ones(self.n_nodes, dtype=bool)
        if r is not None:
            mask &= np.abs(self.nodes[:, 0] - r) < tol
        if z is not None:
            mask &= np.abs(self.nodes[:, 1] - z) < tol
        return np.flatnonzero(mask)

    def locate(self, point, tol: float = 1e-9):
        """Element and natural coordinates (xi, eta) of a point of the section (Newton inverse map).

        Raises ``ValueError`` if the point lies outside every element.
        """
        p = np.asarray(point, dtype=float)
        xy = self.nodes[self.elements]  # (E, 8, 2)
        lo, hi = xy.min(axis=1) - 1e-6, xy.max(axis=1) + 1e-6
        for e in np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1)):
            s = np.zeros(2)
            for _ in range(30):
                N, dN = q8_shape(s[0], s[1])
                res = N @ xy[e] - p
                J = dN @ xy[e]  # rows d/dxi, d/deta; columns r, z
                s = s - np.linalg.solve(J.T, res)
                if np.linalg.norm(res) < 1e-13:
                    break
            if np.all(np.abs(s) <= 1 + tol) and np.linalg.norm(q8_shape(*s)[0] @ xy[e] - p) < 1e-10:
                return int(e), s
        raise ValueError(f"point (r, z) = {tuple(p)} m lies outside the mesh")

    def interpolate(self, point, values) -> np.ndarray:
        """Finite element interpolation of nodal ``values`` (N, ...) at a point (r, z)."""
        e, s = self.locate(point)
        N, _ = q8_shape(*s)
        return np.tensordot(N, np.asarray(values)[self.elements[e]], axes=(0, 0))


def block_grid(mapping, na: int, nb: int):
    """Nodes and 8-node elements of one mapped block.

    Parameters
    ----------
    mapping : callable
        ``mapping(a, b) -> (r, z)`` for arrays ``a, b`` in [0, 1].
    na, nb : int
        Number of elements along a and b.

    Returns
    -------
    nodes : array ((2na+1)(2nb+1), 2), elements : int array (na nb, 8), index : callable (i, j) -> node
    """
    a, b = np.meshgrid(np.linspace(0, 1, 2 * na + 1), np.linspace(0, 1, 2 * nb + 1), indexing="ij")
    r, z = mapping(a, b)
    nodes = np.column_stack([np.ravel(r), np.ravel(z)])

    def index(i, j):
        return i * (2 * nb + 1) + j

    i, j = np.meshgrid(2 * np.arange(na), 2 * np.arange(nb), indexing="ij")
    i, j = i.ravel(), j.ravel()
    elements = np.column_stack([index(i, j), index(i + 2, j), index(i + 2, j + 2), index(i, j + 2),
                                index(i + 1, j), index(i + 2, j + 1), index(i + 1, j + 2), index(i, j + 1)])
    return nodes, elements, index


def merge_blocks(blocks, groups=None, tol: float = 1e-9) -> Mesh:
    """Merge block grids into one conforming mesh: coincident nodes (within ``tol``, m) become one.

    ``blocks`` is a list of ``(nodes, elements)``; ``groups`` maps names to lists of
    ``(block number, local node indices)``. Unused nodes (the centres of the block grids) are dropped
    and elements are oriented counter-clockwise in (r, z).
    """
    offsets = np.cumsum([0] + [len(b[0]) for b in blocks])
    allnodes = np.vstack([b[0] for b in blocks])
    elements = np.vstack([b[1] + o for b, o in zip(blocks, offsets)])
    pairs = cKDTree(allnodes).query_pairs(tol, output_type="ndarray")
    n = len(allnodes)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    elements = label[elements]
    used = np.unique(elements)
    renum = -np.ones(label.max() + 1, dtype=int)
    renum[used] = np.arange(len(used))
    rep = np.zeros((label.max() + 1, 2))
    rep[label] = allnodes
    nodes = rep[used]
    elements = renum[elements]
    c = nodes[elements[:, :4]]
    area2 = np.sum(c[:, :, 0] * np.roll(c[:, :, 1], -1, 1) - np.roll(c[:, :, 0], -1, 1) * c[:, :, 1], axis=1)
    flip = area2 < 0
    elements[flip] = elements[flip][:, [0, 3, 2, 1, 7, 6, 5, 4]]
    out = {}
    for name, parts in (groups or {}).items():
        idx = [renum[label[np.asarray(loc) + offsets[k]]] for k, loc in parts]
        idx = np.concatenate(idx)
        _, first = np.unique(idx, return_index=True)
        out[name] = idx[np.sort(first)]  # keep path order, drop repeats
    return Mesh(nodes, elements, out)


def _divisions(length: float, h: float, minimum: int = 1) -> int:
    return max(minimum, int(math.ceil(length / h - 1e-9)))


def rectangle_mesh(r0: float, r1: float, z0: float, z1: float, nr: int, nz: int) -> Mesh:
    """Structured mesh of the rectangular section [r0, r1] x [z0, z1] (an annular plate or ring), m.

    Groups: ``"inner"``, ``"outer"`` (r = r0, r1), ``"bottom"``, ``"top"`` (z = z0, z1).
    """
    r0 = v.real("rectangle_mesh.r0", r0, lo=0.0)
    r1 = v.real("rectangle_mesh.r1", r1, lo=r0, lo_open=True)
    z0 = v.real("rectangle_mesh.z0", z0)
    z1 = v.real("rectangle_mesh.z1", z1, lo=z0, lo_open=True)
    nr = v.integer("rectangle_mesh.nr", nr, lo=1)
    nz = v.integer("rectangle_mesh.nz", nz, lo=1)
    nodes, elements, _ = block_grid(lambda a, b: (r0 + (r1 - r0) * a, z0 + (z1 - z0) * b), nr, nz)
    mesh = merge_blocks([(nodes, elements)])
    return Mesh(mesh.nodes, mesh.elements, {"inner": mesh.where(r=r0), "outer": mesh.where(r=r1),
                                             "bottom": mesh.where(z=z0), "top": mesh.where(z=z1)})


@dataclass(frozen=True)
class WheelProfile:
    """Parametric wheel cross-section (defaults: 780 mm metro wheel, assumptions; see module docstring).

    Axial positions ``z`` are from the nominal rolling circle, positive towards the flange side, m.

    Parameters
    ----------
    rolling_radius : float
        Radius of the nominal rolling circle (tread), m.
    rim_width : float
        Axial width of the rim, m.
    back_face : float
        Axial distance from the rolling circle to the flange-side (back) face of the rim, m.
    rim_thickness : float
        Radial thickness of the rim below the tread, m.
    flange_height, flange_root_width, flange_tip_width : float
        Flange height above the tread, its axial width at the root and at the tip, m.
    web_thickness_rim, web_thickness_hub : float
        Axial web thickness at the rim and at the hub junctions, m.
    web_z_rim, web_z_hub : float
        Axial position of the web mid-plane at the rim and at the hub, m.
    web_bow : float
        Axial bow of the web mid-line at mid-height (parabolic, positive towards the flange side), m.
    bore_radius, hub_radius : float
        Hub bore and outer radius, m (the bore is clamped to the axle).
    hub_width, hub_z : float
        Axial length of the hub and position of its centre, m.
    """

    rolling_radius: float = 0.39
    rim_width: float = 0.135
    back_face: float = 0.070
    rim_thickness: float = 0.055
    flange_height: float = 0.028
    flange_root_width: float = 0.035
    flange_tip_width: float = 0.020
    web_thickness_rim: float = 0.022
    web_thickness_hub: float = 0.030
    web_z_rim: float = 0.0
    web_z_hub: float = 0.035
    web_bow: float = 0.010
    bore_radius: float = 0.0925
    hub_radius: float = 0.130
    hub_width: float = 0.165
    hub_z: float = 0.020

    def __post_init__(self):
        for name in ("rolling_radius", "rim_width", "back_face", "rim_thickness", "flange_height",
                     "flange_root_width", "flange_tip_width", "web_thickness_rim", "web_thickness_hub",
                     "bore_radius", "hub_radius", "hub_width"):
            v.positive(f"WheelProfile.{name}", getattr(self, name))
        for name in ("web_z_rim", "web_z_hub", "web_bow", "hub_z"):
            v.real(f"WheelProfile.{name}", getattr(self, name))
        v.real("WheelProfile.back_face", self.back_face, hi=self.rim_width, hi_open=True)
        v.real("WheelProfile.flange_tip_width", self.flange_tip_width, hi=self.flange_root_width)
        v.real("WheelProfile.flange_root_width", self.flange_root_width, hi=self.rim_width, hi_open=True)
        v.real("WheelProfile.rim_thickness", self.rim_thickness, hi=self.rolling_radius - self.hub_radius,
               hi_open=True)
        v.real("WheelProfile.hub_radius", self.hub_radius, lo=self.bore_radius, lo_open=True)
        zf, zr = self.tread
        # the web must meet the rim below the tread and the hub inside its length
        v.real("WheelProfile.web_z_rim", self.web_z_rim, lo=self.field_face + 0.5 * self.web_thickness_rim,
               lo_open=True, hi=zr - 0.5 * self.web_thickness_rim, hi_open=True)
        h0, h1 = self.hub_z - 0.5 * self.hub_width, self.hub_z + 0.5 * self.hub_width
        v.real("WheelProfile.web_z_hub", self.web_z_hub, lo=h0 + 0.5 * self.web_thickness_hub, lo_open=True,
               hi=h1 - 0.5 * self.web_thickness_hub, hi_open=True)

    @property
    def field_face(self) -> float:
        """Axial position of the field-side face of the rim, m."""
        return self.back_face - self.rim_width

    @property
    def tread(self) -> tuple[float, float]:
        """Axial extent (z_min, z_max) of the tread: field-side face to flange root, m."""
        return self.field_face, self.back_face - self.flange_root_width

    @property
    def rim_inner_radius(self) -> float:
        return self.rolling_radius - self.rim_thickness

    def contact_point(self, contact_offset: float = 0.0) -> tuple[float, float]:
        """(r, z) of the contact point on the tread, m; ``contact_offset`` positive towards the flange."""
        lo, hi = self.tread
        z = v.real("contact_offset", contact_offset, lo=lo, hi=hi)
        return self.rolling_radius, z

    def mesh(self, element_size: float = 0.006) -> Mesh:
        """Structured 8-node mesh of the section with elements of about ``element_size`` m.

        Groups: ``"bore"`` (r = bore radius, clamped), ``"tread"`` (tread nodes, sorted by z),
        ``"radial_path"`` (bore to tread along the hub, web mid-line and rim: nodal-circle counting).
        """
        h = v.real("element_size", element_size, lo=0.0, lo_open=True,
                   hi=0.5 * min(self.web_thickness_rim, self.rim_thickness))
        R, ri = self.rolling_radius, self.rim_inner_radius
        zf, zroot = self.tread
        zb = self.back_face
        tr, th = self.web_thickness_rim, self.web_thickness_hub
        zw = [zf, self.web_z_rim - tr / 2, self.web_z_rim + tr / 2, zroot, zb]
        h0, h1 = self.hub_z - self.hub_width / 2, self.hub_z + self.hub_width / 2
        zh = [h0, self.web_z_hub - th / 2, self.web_z_hub + th / 2, h1]
        nt = _divisions(max(tr, th), h, 2)  # same count across the web at both junctions
        nr_rim = _divisions(self.rim_thickness, h, 2)
        nr_hub = _divisions(self.hub_radius - self.bore_radius, h, 2)
        blocks, groups = [], {"bore": [], "tread": [], "radial_path": []}

        def rect(z0, z1, r0, r1, na, nb):
            return block_grid(lambda a, b: (r0 + (r1 - r0) * b, z0 + (z1 - z0) * a), na, nb)

        # hub, split at the web junction; the radial path starts up its middle column
        for k in range(3):
            na = nt if k == 1 else _divisions(zh[k + 1] - zh[k], h)
            nodes, el, idx = rect(zh[k], zh[k + 1], self.bore_radius, self.hub_radius, na, nr_hub)
            groups["bore"].append((len(blocks), idx(np.arange(2 * na + 1), 0)))
            if k == 1:
                groups["radial_path"].append((len(blocks), idx(nt, np.arange(2 * nr_hub + 1))))
            blocks.append((nodes, el))
        # web: mapped block between the two junctions, b across the thickness
        length = math.hypot(ri - self.hub_radius, self.web_z_rim - self.web_z_hub)
        ns = _divisions(length, h, 2)
        zr_, zh_, bow, rh = self.web_z_rim, self.web_z_hub, self.web_bow, self.hub_radius

        def web(a, b):  # a = 0 at the hub, 1 at the rim
            zc = zh_ + (zr_ - zh_) * a + 4 * bow * a * (1 - a)
            return rh + (ri - rh) * a, zc + (b - 0.5) * (th + (tr - th) * a)

        nodes, el, idx = block_grid(web, ns, nt)
        groups["radial_path"].append((len(blocks), idx(np.arange(2 * ns + 1), nt)))
        blocks.append((nodes, el))
        # rim, split at the web and flange-root lines
        for k in range(4):
            na = nt if k == 1 else _divisions(zw[k + 1] - zw[k], h)
            nodes, el, idx = rect(zw[k], zw[k + 1], ri, R, na, nr_rim)
            if k == 1:
                groups["radial_path"].append((len(blocks), idx(nt, np.arange(2 * nr_rim + 1))))
            if k < 3:
                groups["tread"].append((len(blocks), idx(np.arange(2 * na + 1), 2 * nr_rim)))
            blocks.append((nodes, el))
        # flange on the last rim block, vertical back face
        na = _divisions(zb - zroot, h)
        nf = _divisions(self.flange_height, h, 2)
        ht, wt, wr = self.flange_height, self.flange_tip_width, self.flange_root_width

        def flange(a, b):
            z0 = zroot + (zb - wt - zroot) * b
            return R + ht * b, z0 + (zb - z0) * a

        nodes, el, _ = block_grid(flange, na, nf)
        blocks.append((nodes, el))
        mesh = merge_blocks(blocks, groups)
        tread = mesh.groups["tread"]
        return Mesh(mesh.nodes, mesh.elements, {**mesh.groups, "tread": tread[np.argsort(mesh.nodes[tread, 1])]})
