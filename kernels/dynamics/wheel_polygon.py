r"""A wheel cross-section given as a polygon, and its unstructured 8-node quadrilateral mesh.

The polygon is the outline of the section in the :math:`(r, z)` half-plane (r from the axle centre line,
z axial from the nominal rolling circle, positive towards the flange), closed (the last vertex repeats the
first) and simple (no two edges cross). Named parts of the outline:

* the **bore**, the edges at the smallest radius: clamped to the axle (all three components zero), as the
  parametric section's;
* the **tread**, the edges at :math:`r` = ``rolling_radius`` over the axial extent ``tread``: the contact
  point lies on it;
* the **hub** below ``hub_radius``: shielded by the axle and the web junction, it does not radiate
  (:func:`kernels.dynamics.wheel_fe.radiating_edges`).

Mesh (:meth:`PolygonProfile.mesh`, element size h): the edges are divided into segments of at most 2h;
interior points of a triangular lattice of spacing 2h, at least 1.2 h from the outline, are added; their
Delaunay triangulation (:class:`scipy.spatial.Delaunay`) restricted to the polygon is checked to cover
it exactly (every outline segment an edge, the areas equal); each triangle is split into three
quadrilaterals through its centroid and edge midpoints (all angles of a quad of a good triangle below
180 degrees), and each quadrilateral becomes an 8-node serendipity element with straight sides. The
nodal-circle path (``radial_path``) is the shortest path along element edges from the middle of the bore
to the contact point (:func:`scipy.sparse.csgraph.dijkstra`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import Delaunay

from .. import _validate as v
from .wheel_profile import Mesh, merge_blocks

#: interior lattice points keep this many element sizes from the outline (a Delaunay triangle between the
#: outline and the lattice then has no angle near 0)
_MARGIN = 0.6
_TOL = 1e-9


def _segments_cross(p1, p2, p3, p4) -> bool:
    """Whether the closed segments p1-p2 and p3-p4 intersect (orientation test, collinear overlaps too)."""
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on(a, b, c):
        return min(a[0], b[0]) - _TOL <= c[0] <= max(a[0], b[0]) + _TOL and \
            min(a[1], b[1]) - _TOL <= c[1] <= max(a[1], b[1]) + _TOL

    d1, d2, d3, d4 = orient(p3, p4, p1), orient(p3, p4, p2), orient(p1, p2, p3), orient(p1, p2, p4)
    s = 1e-18
    if ((d1 > s and d2 < -s) or (d1 < -s and d2 > s)) and ((d3 > s and d4 < -s) or (d3 < -s and d4 > s)):
        return True
    return any(abs(d) <= s and on(a, b, c) for d, a, b, c in
               ((d1, p3, p4, p1), (d2, p3, p4, p2), (d3, p1, p2, p3), (d4, p1, p2, p4)))


@dataclass(frozen=True)
class PolygonProfile:
    """A wheel section as a closed polygon (module docstring); all lengths m.

    Parameters
    ----------
    r, z : tuple of float
        Vertices of the outline, the last equal to the first (closed), either orientation.
    rolling_radius : float
        Radius of the tread, m: the outline has edges at this radius over ``tread``.
    tread : tuple of float
        Axial extent (z_min, z_max) of the tread, m; it contains z = 0 (the nominal rolling circle).
    hub_radius : float
        Edges with both ends at r <= hub_radius do not radiate, m.
    """

    r: tuple
    z: tuple
    rolling_radius: float
    tread: tuple
    hub_radius: float

    def __post_init__(self):
        r = v.array("polygon.r_mm", self.r, shape=(None,), lo=0.0, lo_open=True)
        z = v.array("polygon.z_mm", self.z, shape=(len(r),))
        if len(r) < 4:
            raise ValueError(f"polygon.r_mm has {len(r)} vertices, not allowed: a closed polygon needs at least 3 "
                             "distinct vertices and the first repeated at the end")
        if r[0] != r[-1] or z[0] != z[-1]:
            raise ValueError(f"polygon is open: its last vertex ({1e3 * r[-1]:g}, {1e3 * z[-1]:g}) mm is not its "
                             f"first ({1e3 * r[0]:g}, {1e3 * z[0]:g}) mm; repeat the first vertex at the end")
        p = np.column_stack([r, z])[:-1]
        seg = np.hypot(*(np.roll(p, -1, axis=0) - p).T)
        if np.any(seg < 1e-6):
            k = int(np.argmin(seg))
            raise ValueError(f"polygon vertex {k} repeats vertex {k + 1} (an edge of {1e3 * seg[k]:g} mm); "
                             "remove one")
        n = len(p)
        for i in range(n):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue  # adjacent through the closing vertex
                if _segments_cross(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]):
                    raise ValueError(f"polygon is self-intersecting: edge {i} (vertices {i}-{i + 1}) crosses edge "
                                     f"{j} (vertices {j}-{(j + 1) % n}); an outline must not cross itself")
        R = v.positive("polygon.rolling_radius_mm", self.rolling_radius)
        lo, hi = v.array("polygon.tread_mm", self.tread, shape=(2,))
        if not lo < 0.0 < hi:
            raise ValueError(f"polygon.tread_mm = {[1e3 * lo, 1e3 * hi]} is not allowed: must be [z_min, z_max] "
                             "around 0 (the nominal rolling circle), z_min < 0 < z_max")
        if not self._on_outline(R, lo, hi, p):
            raise ValueError(f"polygon.tread_mm = {[1e3 * lo, 1e3 * hi]} at rolling_radius_mm = {1e3 * R:g} is not "
                             "allowed: the outline has no edges at that radius over the whole tread")
        v.real("polygon.hub_radius_mm", self.hub_radius, lo=float(r.min()), hi=R, hi_open=True)
        for name, val in (("r", tuple(map(float, r))), ("z", tuple(map(float, z))), ("tread", (float(lo), float(hi)))):
            object.__setattr__(self, name, val)

    @staticmethod
    def _on_outline(R, lo, hi, p) -> bool:
        q = np.roll(p, -1, axis=0)
        at = (np.abs(p[:, 0] - R) < _TOL) & (np.abs(q[:, 0] - R) < _TOL)
        spans = sorted((min(a, b), max(a, b)) for a, b in zip(p[at, 1], q[at, 1]))
        reach = lo
        for a, b in spans:
            if a > reach + _TOL:
                break
            reach = max(reach, b)
        return reach >= hi - _TOL

    @property
    def vertices(self) -> np.ndarray:
        """The outline's distinct vertices (n, 2), (r, z), m, counter-clockwise in (r, z)."""
        p = np.column_stack([self.r, self.z])[:-1]
        area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        return p if area2 > 0 else p[::-1]

    @property
    def area(self) -> float:
        p = self.vertices
        return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))

    @property
    def bore_radius(self) -> float:
        return min(self.r)

    @property
    def thinnest(self) -> float:
        """The smallest distance between a vertex and an edge not touching it, m: the narrowest part."""
        p = self.vertices
        n, best = len(p), math.inf
        for i in range(n):
            for j in range(n):
                if j in (i, (i - 1) % n):
                    continue
                a, b = p[j], p[(j + 1) % n]
                t = np.clip(np.dot(p[i] - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
                best = min(best, float(np.hypot(*(a + t * (b - a) - p[i]))))
        return best

    def contact_point(self, contact_offset: float = 0.0) -> tuple[float, float]:
        """(r, z) of the contact point on the tread, m; ``contact_offset`` positive towards the flange."""
        lo, hi = self.tread
        z = v.real("contact_offset", contact_offset, lo=lo, hi=hi)
        return self.rolling_radius, z

    def mesh(self, element_size: float) -> Mesh:
        """Unstructured 8-node mesh of the polygon with elements of about ``element_size`` m (module
        docstring). Groups: ``"bore"``, ``"tread"`` (sorted by z), ``"radial_path"``."""
        h = v.real("element_size", element_size, lo=0.0, lo_open=True, hi=0.5 * self.thinnest)
        H = 2.0 * h  # triangles of twice the size: each splits into quads of about h
        p = self.vertices
        pts = []
        for a, b in zip(p, np.roll(p, -1, axis=0)):
            k = max(1, math.ceil(np.hypot(*(b - a)) / H - 1e-9))
            pts.append(a + np.outer(np.arange(k) / k, b - a))
        boundary = np.vstack(pts)
        outline = MplPath(np.vstack([p, p[:1]]), closed=True)
        lo, hi = p.min(axis=0), p.max(axis=0)
        rr, zz = np.meshgrid(np.arange(lo[0], hi[0] + H, H), np.arange(lo[1], hi[1] + H, H * math.sqrt(3) / 2),
                             indexing="xy")
        rr = rr + 0.5 * H * (np.arange(rr.shape[0]) % 2)[:, None]  # every other row shifted: a triangular lattice
        lattice = np.column_stack([rr.ravel(), zz.ravel()])
        lattice = lattice[outline.contains_points(lattice)]
        lattice = lattice[_distance_to_outline(lattice, p) >= _MARGIN * H]
        xy = np.vstack([boundary, lattice])
        tri = Delaunay(xy).simplices
        cen = xy[tri].mean(axis=1)
        tri = tri[outline.contains_points(cen)]
        c = xy[tri]
        area2 = (c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1]) - (c[:, 2, 0] - c[:, 0, 0]) * (c[:, 1, 1] - c[:, 0, 1])
        tri[area2 < 0] = tri[area2 < 0][:, [0, 2, 1]]
        covered = 0.5 * float(np.abs(area2).sum())
        nb = len(boundary)
        edges = {tuple(sorted(e)) for t in tri for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
        missing = [k for k in range(nb) if tuple(sorted((k, (k + 1) % nb))) not in edges]
        if missing or not math.isclose(covered, self.area, rel_tol=1e-9):
            raise ValueError(f"element_size = {1e3 * h:g} mm: the triangulation does not follow the outline "
                             f"({len(missing)} outline segments missing, area {covered:.6g} against "
                             f"{self.area:.6g} m^2); use a smaller element size")
        blocks = [_quads(xy[t]) for t in tri]
        mesh = merge_blocks([(q, np.arange(8)[None]) for qs in blocks for q in qs])
        nodes = mesh.nodes
        bore = mesh.where(r=self.bore_radius, tol=1e-9)
        zlo, zhi = self.tread
        tread = np.flatnonzero((np.abs(nodes[:, 0] - self.rolling_radius) < 1e-9)
                               & (nodes[:, 1] >= zlo - 1e-9) & (nodes[:, 1] <= zhi + 1e-9))
        tread = tread[np.argsort(nodes[tread, 1])]
        return Mesh(nodes, mesh.elements, {"bore": bore, "tread": tread, "radial_path": self._path(mesh, bore)})

    def _path(self, mesh: Mesh, bore: np.ndarray) -> np.ndarray:
        """Node path along element edges from the middle of the bore to the contact point (z = 0)."""
        nodes, el = mesh.nodes, mesh.elements
        ring = el[:, [0, 4, 1, 5, 2, 6, 3, 7]]
        a, b = ring.ravel(), np.roll(ring, -1, axis=1).ravel()
        w = np.hypot(*(nodes[a] - nodes[b]).T)
        graph = coo_matrix((w, (a, b)), shape=(len(nodes), len(nodes))).tocsr()
        start = bore[np.argmin(np.abs(nodes[bore, 1] - np.median(nodes[bore, 1])))]
        end = int(np.argmin(np.hypot(nodes[:, 0] - self.rolling_radius, nodes[:, 1])))
        _, pred = dijkstra(graph, directed=False, indices=start, return_predecessors=True)
        path = [end]
        while path[-1] != start:
            path.append(int(pred[path[-1]]))
        return np.array(path[::-1])


def _distance_to_outline(points: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Distance of each point (m, 2) to the closed polygon p (n, 2)."""
    a, b = p, np.roll(p, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("mnk,nk->mn", points[:, None] - a[None], ab) / np.einsum("nk,nk->n", ab, ab), 0, 1)
    d = points[:, None] - (a[None] + t[..., None] * ab[None])
    return np.sqrt((d ** 2).sum(axis=2)).min(axis=1)


def _quads(c: np.ndarray) -> list[np.ndarray]:
    """Three straight-sided 8-node quadrilaterals (node order of :data:`kernels.dynamics.wheel_profile.Q8_NODES`)
    of a counter-clockwise triangle ``c`` (3, 2): each corner, its two edge midpoints and the centroid."""
    g = c.mean(axis=0)
    out = []
    for k in range(3):
        a, nxt, prv = c[k], c[(k + 1) % 3], c[(k - 1) % 3]
        corners = np.array([a, 0.5 * (a + nxt), g, 0.5 * (a + prv)])
        mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
        out.append(np.vstack([corners, mids]))
    return out
