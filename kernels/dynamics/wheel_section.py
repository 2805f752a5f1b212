r"""A user's own wheel: its cross-section, material, damping and mesh read from a TOML file.

The file describes the section, either parametric (``[profile]``: the fields of
:class:`~kernels.dynamics.wheel_profile.WheelProfile`, rim, flange, bowed web, hub) or as a polygon
(``[polygon]``: the outline's vertices, the tread and the hub, :class:`~kernels.dynamics.wheel_polygon.PolygonProfile`,
meshed unstructured); dimensions in mm, the unit in every key's name; and the material, the modal
damping per family and the mesh, and is solved by the axisymmetric FE wheel
(:func:`~kernels.dynamics.wheel_fe.wheel_modes`, hub bore clamped). :func:`write_section` writes any
section, :data:`DEFAULT_SECTION_PATH` is the default wheel written that way: the example a user copies
and edits. Every profile key is required (a wheel's geometry is never filled in silently); the
material, damping and mesh tables may be left out and then take the defaults of the shipped wheel.

Too coarse: the mesh needs two quadratic elements across the thinnest web or rim part (the mesh's own
limit). At that limit the default wheel's frequencies below 6 kHz lie within 0.6 % of a mesh of half
the element size (measured: 11 mm against 5.5 mm); the shortest wave there, the web's bending wave
(190 mm at 6 kHz), spans 17 such elements, so below :data:`F_MAX_LIMIT` the thickness is what binds.
The shipped examples: :data:`DEFAULT_SECTION_PATH` (the default wheel, parametric) and
:data:`POLYGON_EXAMPLE_PATH` (the default wheel with a straight web as a polygon: its frequencies lie
within 0.03 % of the parametric section's with the same straight web).
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .. import _validate as v
from ..params import Material, wheel_digest
from .wheel_fe import DEFAULT_DAMPING, DEFAULT_ELEMENT_SIZE, KINDS, wheel_fe, wheel_modes, write_modes
from .wheel_polygon import PolygonProfile
from .wheel_profile import WheelProfile

#: the default wheel's section as a section file (written by :func:`write_section`; the user's example)
DEFAULT_SECTION_PATH = Path(__file__).parents[1] / "data" / "wheel_c20_section.toml"
#: the default wheel with a straight web as a polygon section file (:func:`c20_polygon`)
POLYGON_EXAMPLE_PATH = Path(__file__).parents[1] / "data" / "wheel_c20_polygon.toml"

#: highest f_max, Hz: the radiation model holds below about 6 kHz (:mod:`kernels.sound.radiation`) and
#: squeal lies below 10 kHz; at 10 kHz the web's bending wave still spans 13 elements of the coarsest mesh
F_MAX_LIMIT = 10e3

_PROFILE_KEYS = tuple(f"{f.name}_mm" for f in fields(WheelProfile))
_MATERIAL_KEYS = ("youngs_modulus_gpa", "poisson_ratio", "density_kg_m3")
_DAMPING_KEYS = ("n0", "n1", "n2_and_above")
_MESH_KEYS = ("element_size_mm", "f_max_hz")
_POLYGON_KEYS = ("r_mm", "z_mm", "rolling_radius_mm", "tread_mm", "hub_radius_mm")
_SECTIONS = {"wheel": ("name", "description"), "profile": _PROFILE_KEYS, "polygon": _POLYGON_KEYS,
             "material": _MATERIAL_KEYS,
             "damping": _DAMPING_KEYS, "mesh": _MESH_KEYS}


@dataclass(frozen=True)
class WheelSection:
    """A wheel as the FE model solves it: section, material, modal damping and mesh.

    Parameters
    ----------
    profile : WheelProfile or PolygonProfile
        Cross-section, m.
    material : Material
        Isotropic material (E in Pa, nu, rho in kg/m^3).
    damping : tuple of float
        Modal damping ratios (n = 0, n = 1, n >= 2 nodal diameters), -.
    element_size : float
        Target element size, m.
    f_max : float
        Highest natural frequency kept, Hz.
    name : str
        A short name for figures and tables.
    """

    profile: WheelProfile | PolygonProfile = WheelProfile()
    material: Material = Material()
    damping: tuple = DEFAULT_DAMPING
    element_size: float = DEFAULT_ELEMENT_SIZE
    f_max: float = 6000.0
    name: str = "c20"

    def __post_init__(self):
        if not isinstance(self.profile, WheelProfile | PolygonProfile):
            raise ValueError(f"WheelSection.profile = {self.profile!r} is not allowed: must be a WheelProfile or "
                             "a PolygonProfile")
        if not isinstance(self.material, Material):
            raise ValueError(f"WheelSection.material = {self.material!r} is not allowed: must be a Material")
        d = tuple(float(v.real(f"damping.{k}", z, lo=0.0, hi=1.0, hi_open=True))
                  for k, z in zip(_DAMPING_KEYS, self.damping, strict=True))
        object.__setattr__(self, "damping", d)
        f_max = v.real("mesh.f_max_hz", self.f_max, lo=100.0, hi=F_MAX_LIMIT)
        h = v.positive("mesh.element_size_mm", self.element_size)
        p = self.profile
        thin = p.thinnest if isinstance(p, PolygonProfile) else min(p.web_thickness_rim, p.rim_thickness)
        if h > 0.5 * thin:
            raise ValueError(f"mesh.element_size_mm = {1e3 * h:g} is not allowed: too coarse; must be <= "
                             f"{500 * thin:.4g} mm, two elements across the thinnest part of the section "
                             f"({1e3 * thin:.4g} mm)")
        object.__setattr__(self, "element_size", float(h))
        object.__setattr__(self, "f_max", float(f_max))

    def modes(self, contact_offset: float = 0.0):
        """The section's :class:`~kernels.dynamics.wheel_modal.ModalWheel` at a contact point on the tread
        (``contact_offset`` m from the rolling circle, positive towards the flange)."""
        return wheel_modes(self.profile, contact_offset=contact_offset, damping=self.damping,
                           material=self.material, element_size=self.element_size, f_max=self.f_max)

    def fe(self):
        """The solved axisymmetric FE wheel (:class:`~kernels.dynamics.wheel_fe.WheelFE`)."""
        return wheel_fe(self.profile, material=self.material, element_size=self.element_size, f_max=self.f_max)


def _unknown(source: str, where: str, table: dict, allowed) -> None:
    for k in table:
        if k not in allowed:
            raise ValueError(f"{source}: unknown key {k!r} in [{where}]; allowed: {', '.join(allowed)}")


def _number(source: str, where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{source}: [{where}] {key} = {value!r} is not allowed: must be a number")
    return float(value)


def _parametric(prof: dict, source: str) -> WheelProfile:
    missing = [k for k in _PROFILE_KEYS if k not in prof]
    if missing:
        raise ValueError(f"{source}: [profile] lacks {', '.join(missing)}: every dimension of the section is "
                         f"required (mm); copy {DEFAULT_SECTION_PATH.name} and edit it")
    try:
        return WheelProfile(**{k[:-3]: _number(source, "profile", k, prof[k]) / 1e3 for k in _PROFILE_KEYS})
    except ValueError as e:  # the profile's checks name its fields in m: say which key of the file
        raise ValueError(f"{source}: [profile] {e} (the file gives mm: key '<field>_mm')") from None


def _polygon(poly: dict, source: str) -> PolygonProfile:
    missing = [k for k in _POLYGON_KEYS if k not in poly]
    if missing:
        raise ValueError(f"{source}: [polygon] lacks {', '.join(missing)}; copy {POLYGON_EXAMPLE_PATH.name} and "
                         "edit it")
    lists = {}
    for k in ("r_mm", "z_mm", "tread_mm"):
        val = poly[k]
        if not isinstance(val, list) or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in val):
            raise ValueError(f"{source}: [polygon] {k} = {val!r} is not allowed: must be a list of numbers (mm)")
        lists[k] = tuple(x / 1e3 for x in val)
    if len(lists["r_mm"]) != len(lists["z_mm"]):
        raise ValueError(f"{source}: [polygon] r_mm has {len(lists['r_mm'])} values and z_mm {len(lists['z_mm'])}: "
                         "one (r, z) pair per vertex")
    try:
        return PolygonProfile(lists["r_mm"], lists["z_mm"],
                              _number(source, "polygon", "rolling_radius_mm", poly["rolling_radius_mm"]) / 1e3,
                              lists["tread_mm"], _number(source, "polygon", "hub_radius_mm", poly["hub_radius_mm"]) / 1e3)
    except ValueError as e:
        raise ValueError(f"{source}: [polygon] {e}") from None


def parse_section(doc: dict, source: str = "section") -> WheelSection:
    """A :class:`WheelSection` from a section file's tables (see :func:`read_section`).

    Every error names the file, the table and key, the value and what is allowed.
    """
    _unknown(source, "top level", doc, tuple(_SECTIONS))
    for name, allowed in _SECTIONS.items():
        table = doc.get(name, {})
        if not isinstance(table, dict):
            raise ValueError(f"{source}: {name} = {table!r} is not allowed: must be a table [{name}]")
        _unknown(source, name, table, allowed)
    if ("profile" in doc) == ("polygon" in doc):
        raise ValueError(f"{source}: give the section as exactly one of [profile] (parametric) or [polygon] "
                         f"(an outline); see {DEFAULT_SECTION_PATH.name} and {POLYGON_EXAMPLE_PATH.name}")
    profile = _polygon(doc["polygon"], source) if "polygon" in doc else _parametric(doc["profile"], source)
    mat = doc.get("material", {})
    base = Material()
    gpa, nu, rho = (_number(source, "material", k, mat.get(k, d))
                    for k, d in zip(_MATERIAL_KEYS, (1e-9 * base.E, base.nu, base.rho)))
    try:
        material = Material(E=1e9 * gpa, nu=nu, rho=rho)
    except ValueError as e:
        raise ValueError(f"{source}: [material] youngs_modulus_gpa = {gpa!r}, poisson_ratio = {nu!r}, "
                         f"density_kg_m3 = {rho!r}: {e} (E in Pa = 1e9 x youngs_modulus_gpa)") from None
    default = WheelSection()
    damp = doc.get("damping", {})
    damping = tuple(_number(source, "damping", k, damp.get(k, d)) for k, d in zip(_DAMPING_KEYS, default.damping))
    mesh = doc.get("mesh", {})
    wheel = doc.get("wheel", {})
    name = wheel.get("name", "own wheel")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{source}: [wheel] name = {name!r} is not allowed: must be a non-empty string")
    try:
        return WheelSection(profile, material, damping,
                            _number(source, "mesh", "element_size_mm",
                                    mesh.get("element_size_mm", _mm(default.element_size))) / 1e3,
                            _number(source, "mesh", "f_max_hz", mesh.get("f_max_hz", default.f_max)), name)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


def read_section(path) -> WheelSection:
    """Read a wheel section file (TOML).

    Tables: ``[wheel]`` name, description; ``[profile]`` every :class:`WheelProfile` field as
    ``<field>_mm`` (required); ``[material]`` youngs_modulus_gpa, poisson_ratio, density_kg_m3;
    ``[damping]`` n0, n1, n2_and_above (modal damping ratios); ``[mesh]`` element_size_mm, f_max_hz.
    The shipped example is :data:`DEFAULT_SECTION_PATH`.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"wheel section {str(path)!r} is not allowed: no such file (a TOML section file, "
                         f"e.g. a copy of {DEFAULT_SECTION_PATH})")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"wheel section {str(path)!r}: not valid TOML: {e}") from None
    return parse_section(doc, str(path))


def section_digest(path) -> str:
    """The digest a case keys its wheel by: SHA-256 of the file's bytes (:func:`kernels.params.wheel_digest`),
    16 hex digits."""
    return wheel_digest(path)


def write_section_modes(path, section: WheelSection, source: str = "") -> Path:
    """Solve a section's FE modes and write them (contact_offset = 0) as ``.npz``
    (:func:`kernels.dynamics.wheel_fe.write_modes`); ``source`` is where the section came from."""
    return write_modes(path, section.fe(), section.modes(),
                       description=(f"wheel {section.name!r}{' from ' + source if source else ''}, axisymmetric "
                                    "FE modes at the contact point (curve-squeal)"),
                       generator="kernels.dynamics.wheel_section.write_section_modes",
                       damping=f"modal damping ratios (n=0, n=1, n>=2) = {section.damping}",
                       f_max=section.f_max, element_size=section.element_size)


def c20_polygon() -> PolygonProfile:
    """The default wheel's section with a straight web (``web_bow = 0``) as a polygon (15 vertices)."""
    P = WheelProfile(web_bow=0.0)
    R, ri, (zf, zroot), zb = P.rolling_radius, P.rim_inner_radius, P.tread, P.back_face
    tr, th = P.web_thickness_rim, P.web_thickness_hub
    h0, h1 = P.hub_z - P.hub_width / 2, P.hub_z + P.hub_width / 2
    verts = [(P.bore_radius, h0), (P.bore_radius, h1), (P.hub_radius, h1), (P.hub_radius, P.web_z_hub + th / 2),
             (ri, P.web_z_rim + tr / 2), (ri, zb), (R + P.flange_height, zb),
             (R + P.flange_height, zb - P.flange_tip_width), (R, zroot), (R, zf), (ri, zf),
             (ri, P.web_z_rim - tr / 2), (P.hub_radius, P.web_z_hub - th / 2), (P.hub_radius, h0),
             (P.bore_radius, h0)]
    r, z = zip(*[(_mm(a) / 1e3, _mm(b) / 1e3) for a, b in verts])
    return PolygonProfile(r, z, R, P.tread, P.hub_radius)


def _mm(x: float) -> float:
    # m to mm without the product's last-digit noise, so a written file reads back to the same metres
    return round(1e3 * x, 9)


def write_section(section: WheelSection, path, description: str = "") -> Path:
    """Write ``section`` as a section file that :func:`read_section` reads back equal."""
    path = Path(path)
    p, m = section.profile, section.material
    lines = ["# A wheel for curve-squeal (kernels.dynamics.wheel_section): copy, edit, and give the file as",
             "# `wheel` in a sweep's [fixed] table or to `squeal wheel-modes --section FILE`.",
             "# z is axial from the nominal rolling circle, positive towards the flange; r from the axle.",
             "", "[wheel]", f"name = {section.name!r}".replace("'", '"'),
             f"description = {description!r}".replace("'", '"'), ""]
    if isinstance(p, PolygonProfile):
        lines += ["[polygon]  # mm; the outline closed (last vertex = first), the bore (smallest r) clamped",
                  f"r_mm = {[_mm(x) for x in p.r]}", f"z_mm = {[_mm(x) for x in p.z]}",
                  f"rolling_radius_mm = {_mm(p.rolling_radius)!r}",
                  f"tread_mm = {[_mm(x) for x in p.tread]}  # its axial extent at rolling_radius_mm",
                  f"hub_radius_mm = {_mm(p.hub_radius)!r}  # edges below it do not radiate"]
    else:
        lines += ["[profile]  # mm; every key required (kernels.dynamics.wheel_profile.WheelProfile)"]
        lines += [f"{f.name}_mm = {_mm(getattr(p, f.name))!r}" for f in fields(WheelProfile)]
    lines += ["", "[material]", f"youngs_modulus_gpa = {1e-9 * m.E!r}", f"poisson_ratio = {m.nu!r}",
              f"density_kg_m3 = {m.rho!r}", "", "[damping]  # modal damping ratios by nodal diameters"]
    lines += [f"{k} = {z!r}" for k, z in zip(_DAMPING_KEYS, section.damping)]
    lines += ["", "[mesh]", f"element_size_mm = {_mm(section.element_size)!r}", f"f_max_hz = {section.f_max!r}", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path


# -- a case's wheel: solved once per section content, cached on disk ------------------------------------

def _solved(section: WheelSection, contact_offset: float) -> dict:
    from ..sound.radiation import _FIELDS, wheel_radiation  # noqa: PLC0415  (sound builds on dynamics)
    fe = section.fe()
    wheel, rad = section.modes(contact_offset), wheel_radiation(fe)
    return {"frequency_hz": wheel.frequency_hz, "damping_ratio": wheel.damping_ratio, "shape": wheel.shape,
            "mode_n": np.asarray(wheel.mode_n), "mode_kind": np.array([KINDS.index(k) for k in wheel.mode_kind]),
            **{f"radiation_{k}": getattr(rad, k) for k in _FIELDS}, "radiation_radius": np.asarray(rad.radius)}


@functools.lru_cache(maxsize=32)
def _cached(digest: str, path: str, contact_offset: float) -> dict:
    from ..cache import npz_cached  # noqa: PLC0415
    section = read_section(path)
    if section_digest(path) != digest:
        raise ValueError(f"wheel section {path!r} changed while the sweep ran (its digest is no longer "
                         f"{digest}); run the sweep again")
    return npz_cached("wheel_section", (digest, float(contact_offset)), lambda: _solved(section, contact_offset),
                      _solved)


def case_wheel(identity: tuple, contact_offset: float):
    """The :class:`~kernels.dynamics.wheel_modal.ModalWheel` of a case's own wheel at its contact point;
    ``identity`` is :attr:`kernels.params.Case.wheel_identity` (digest, path)."""
    from .wheel_modal import ModalWheel  # noqa: PLC0415
    d = _cached(*identity, float(contact_offset))
    return ModalWheel(d["frequency_hz"], d["damping_ratio"], d["shape"], mode_n=d["mode_n"],
                      mode_kind=tuple(KINDS[k] for k in d["mode_kind"]))


def case_radiation(identity: tuple):
    """The :class:`~kernels.sound.radiation.WheelRadiation` of a case's own wheel (its FE modes)."""
    from ..sound.radiation import _FIELDS, WheelRadiation  # noqa: PLC0415
    d = _cached(*identity, 0.0)
    return WheelRadiation(*(d[f"radiation_{k}"] for k in _FIELDS), float(d["radiation_radius"]),
                          {"source": identity[1], "digest": identity[0]})
