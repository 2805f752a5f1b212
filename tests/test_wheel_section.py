"""A user's own wheel from a section file (issue 29): read, refused, solved, and equal to the default."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kernels.dynamics import wheel_fe as wf
from kernels.dynamics import wheel_section as ws
from kernels.dynamics.wheel_modal import ModalWheel
from kernels.dynamics.wheel_profile import WheelProfile
from kernels.params import Material


def _text(**changes) -> str:
    """The shipped example with ``key = value`` lines replaced (key as in the file)."""
    lines = ws.DEFAULT_SECTION_PATH.read_text().splitlines()
    for k, val in changes.items():
        hit = [i for i, ln in enumerate(lines) if ln.split("=")[0].strip() == k]
        assert hit, k
        lines[hit[0]] = f"{k} = {val}"
    return "\n".join(lines) + "\n"


def _mode(fe, n: int, kind: str = "axial") -> float:
    """Lowest frequency of the family ``kind`` with n nodal diameters, Hz."""
    sel = (fe.n == n) & (fe.kind == wf.KINDS.index(kind))
    return float(fe.frequency_hz[sel].min())


def test_the_shipped_example_is_the_default_wheel():
    """The example file reads back to the default section exactly, and its FE modes are the shipped
    default wheel's to 1e-6 (frequencies relative, shapes relative to the largest entry, each mode up to
    its sign: an eigenvector's sign is arbitrary and the squeal model uses phi phi^T only)."""
    sec = ws.read_section(ws.DEFAULT_SECTION_PATH)
    assert sec == ws.WheelSection()
    mine, shipped = sec.modes(), ModalWheel.from_file(wf.DEFAULT_MODES_PATH)
    assert mine.n_modes == shipped.n_modes == 57
    np.testing.assert_allclose(mine.frequency_hz, shipped.frequency_hz, rtol=1e-6)
    np.testing.assert_array_equal(mine.damping_ratio, shipped.damping_ratio)
    np.testing.assert_array_equal(mine.mode_n, shipped.mode_n)
    big = np.abs(shipped.shape).max()
    sign = np.sign(np.sum(mine.shape * shipped.shape, axis=1))
    assert np.all(sign != 0)
    assert np.max(np.abs(mine.shape * sign[:, None] - shipped.shape)) <= 1e-6 * big


def test_a_written_section_reads_back_equal(tmp_path):
    sec = ws.WheelSection(profile=WheelProfile(web_thickness_rim=0.026, web_bow=0.004),
                          material=Material(E=210e9, rho=7850.0), damping=(2e-3, 1e-2, 3e-4),
                          element_size=0.005, f_max=5000.0, name="thick web")
    assert ws.read_section(ws.write_section(sec, tmp_path / "w.toml")) == sec


def test_the_digest_follows_the_file_not_its_place(tmp_path):
    """A case keys its wheel by the file's bytes: a copy elsewhere has the same digest, an edit another."""
    a, b, c = tmp_path / "a.toml", tmp_path / "sub" / "b.toml", tmp_path / "c.toml"
    b.parent.mkdir()
    a.write_text(_text())
    b.write_text(_text())
    c.write_text(_text(web_thickness_rim_mm=24.0))
    assert ws.section_digest(a) == ws.section_digest(b) != ws.section_digest(c)


@pytest.mark.parametrize("changes, text, words", [
    ({"web_thickness_rim_mm": '"22"'}, None, "[profile] web_thickness_rim_mm = '22'"),
    ({"web_z_rim_mm": 80.0}, None, "WheelProfile.web_z_rim"),  # the web would miss the rim
    ({"bore_radius_mm": -5.0}, None, "WheelProfile.bore_radius"),
    ({"element_size_mm": 40.0}, None, "mesh.element_size_mm = 40"),
    ({"f_max_hz": 20000.0}, None, "mesh.f_max_hz = 20000"),
    ({"youngs_modulus_gpa": 207e9}, None, "Material.E"),  # Pa given where GPa is asked
    ({"n2_and_above": 1.5}, None, "damping.n2_and_above"),
    ({}, "[profile]\nrim_width_mm = 135.0\n", "lacks rolling_radius_mm"),
    ({}, "[profile]\nrim_widht_mm = 135.0\n", "unknown key 'rim_widht_mm' in [profile]"),
    ({}, "[wheels]\n", "unknown key 'wheels' in [top level]"),
    ({}, "[profile\n", "not valid TOML"),
])
def test_bad_sections_are_refused_naming_the_key(tmp_path, changes, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text if text is not None else _text(**changes))
    with pytest.raises(ValueError) as e:
        ws.read_section(path)
    assert words in str(e.value) and str(path) in str(e.value)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        ws.read_section(tmp_path / "nothing.toml")


def test_the_coarsest_mesh_allowed_stays_within_one_percent():
    """Two elements across the thinnest part (11 mm for the 22 mm web) is the coarsest mesh a section
    may ask for; its frequencies below 6 kHz stay within 1 % of the default 5.5 mm mesh (measured 0.59 %,
    the same mode count); 11.5 mm is refused."""
    fine = ws.WheelSection().fe()
    coarse = ws.WheelSection(element_size=0.011).fe()
    assert len(coarse.n) == len(fine.n)
    for n in np.unique(fine.n):
        a, b = np.sort(fine.frequency_hz[fine.n == n]), np.sort(coarse.frequency_hz[coarse.n == n])
        np.testing.assert_allclose(b, a, rtol=1e-2)
    with pytest.raises(ValueError, match="mesh.element_size_mm = 11.5 is not allowed: too coarse"):
        ws.WheelSection(element_size=0.0115)


@pytest.mark.slow
def test_a_thicker_web_raises_the_two_nodal_diameter_mode():
    r"""Web thickness h 22 -> 26 -> 30 mm at the rim (h + 8 mm at the hub): the (2, 0) axial mode rises, but less than a plate's
    :math:`f \propto h` (Kirchhoff: :math:`f \propto \sqrt{D/\rho h} \propto h`): the rim, whose mass and
    stiffness do not change with h, carries much of the mode. Measured 2026-12-25: 444.8, 457.2, 472.3 Hz,
    d ln f / d ln h = 0.16 and 0.23 -- the exponent lies strictly between 0 (rim alone) and 1 (plate alone), and
    grows with h as the web's share of the stiffness does."""
    f = []
    for h in (0.022, 0.026, 0.030):
        p = dataclasses.replace(WheelProfile(), web_thickness_rim=h, web_thickness_hub=h + 0.008)
        f.append(_mode(ws.WheelSection(profile=p).fe(), 2))
    slope = np.diff(np.log(f)) / np.diff(np.log([0.022, 0.026, 0.030]))
    assert f[0] == pytest.approx(444.8, abs=0.5)
    assert np.all(slope > 0.0) and np.all(slope < 1.0)
    assert slope[1] > slope[0]


def test_wheel_modes_command_solves_a_section_file(tmp_path, monkeypatch, capsys):
    """`squeal wheel-modes --section FILE`: the table printed, the modes written into the cache under the
    section's name and digest, and the figure's data (every mode) beside it; the modes written are the
    section's own (a 26 mm web: its (2, 0) mode, not the default's 444.8 Hz)."""
    from services import cli
    monkeypatch.setenv("CURVE_SQUEAL_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "thick.toml"
    path.write_text(_text(name='"thick web"', web_thickness_rim_mm=26.0))
    assert cli.main(["wheel-modes", "--section", str(path)]) == 0
    out = capsys.readouterr().out
    npz = tmp_path / "cache" / "wheel_modes" / f"thick_web-{ws.section_digest(path)}.npz"
    assert str(npz) in out and "wheel 'thick web'" in out
    fe = ws.read_section(path).fe()
    f20 = _mode(fe, 2)
    assert f20 == pytest.approx(450.7, abs=0.5) and f"{f20:9.1f}" in out
    wheel = ModalWheel.from_file(npz)
    np.testing.assert_allclose(np.unique(wheel.frequency_hz), np.unique(fe.frequency_hz), rtol=1e-12)
    import pandas as pd
    rows = pd.read_csv(npz.with_suffix(".csv"))
    assert len(rows) == len(fe.n) and npz.with_suffix(".png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="shipped default wheel"):
        cli._wheel_modes(type("A", (), {"section": str(path), "out": str(wf.DEFAULT_MODES_PATH), "plot": None})())


@pytest.fixture(scope="module")
def own_wheels(tmp_path_factory):
    """A copy of the default wheel's section file, and a wheel with a 26 mm web (34 mm at the hub)."""
    d = tmp_path_factory.mktemp("wheels")
    same, thick = d / "c20-copy.toml", d / "thick.toml"
    same.write_text(_text(name='"copy"'))
    thick.write_text(_text(name='"thick web"', web_thickness_rim_mm=26.0, web_thickness_hub_mm=34.0))
    return str(same), str(thick)


def test_a_case_keeps_its_key_and_names_its_wheel(own_wheels, tmp_path):
    """The default wheel leaves the case key as it was; a section file enters it by its contents (a moved
    copy gives the same key, an edited one another); a bad file or a contact point off its tread is
    refused when the case is made."""
    from kernels.params import Case, case_key
    same, thick = own_wheels
    assert case_key(Case()) == "2e2746441a280e2f"
    moved = tmp_path / "moved.toml"
    moved.write_text(open(same).read())
    assert case_key(Case(wheel=same)) == case_key(Case(wheel=str(moved))) != case_key(Case())
    assert case_key(Case(wheel=thick)) != case_key(Case(wheel=same))
    with pytest.raises(ValueError, match="Case.wheel = '.*nothing.toml' is not allowed: no such file"):
        Case(wheel=str(tmp_path / "nothing.toml"))
    # a bad file or a contact point off its tread: refused by the spec, naming where it was set
    from sweeps import parse_spec
    narrow = tmp_path / "narrow.toml"
    narrow.write_text(_text(rim_width_mm=100.0, back_face_mm=60.0))  # tread from -40 to +25 mm
    spec = '[sweep]\nname = "w"\n[axes]\nmu = [0.4]\n[fixed]\nwheel = "{}"\ncontact_offset = {}\n'
    parse_spec(spec.format(narrow, -0.03))
    with pytest.raises(ValueError, match=r"\[fixed\] wheel = .*narrow.toml.*contact_offset = -0.05"):
        parse_spec(spec.format(narrow, -0.05))
    broken = tmp_path / "broken.toml"
    broken.write_text(_text(web_z_rim_mm=80.0))
    with pytest.raises(ValueError, match=r"\[fixed\] wheel = .*broken.toml.*WheelProfile.web_z_rim"):
        parse_spec(spec.format(broken, 0.0))


@pytest.mark.slow
def test_the_default_wheel_as_a_section_file_runs_as_the_default(own_wheels):
    """Case 5 with the default wheel given as a section file: the loop's results equal the default
    wheel's to 1e-6 (the modes are solved again, not read: they agree to 3e-11 in frequency), the sound
    from the section's own radiation data too; its batch run equals its loop."""
    import kernels
    from kernels.params import Case
    same, _ = own_wheels
    base = Case(mu=0.4, gy=-0.01, duration=0.3, run_until="duration")
    a = kernels.simulate(base).metrics()
    b_th = kernels.simulate(base.replace(wheel=same))
    b = b_th.metrics()
    for k in ("L_F2", "dominant_frequency", "growth_rate", "L_WA", "L_pA"):
        assert b[k] == pytest.approx(a[k], rel=1e-6, abs=1e-9), k
    assert "sound_power_mode" in a and "sound_power_mode" not in b
    batch = kernels.simulate_batch([base.replace(wheel=same)])
    for k in ("L_F2", "growth_rate", "L_WA"):
        assert float(np.asarray(batch[k])[0]) == pytest.approx(b[k], rel=1e-9, abs=1e-12), k
    assert np.isnan(np.asarray(batch["sound_power_mode"])[0]).all()


@pytest.mark.slow
def test_an_own_wheel_grows_at_its_linear_rate(own_wheels):
    """A 26 mm web moves the unstable (2, 0) mode up; case 5's growth in the time loop equals the linear
    stability analysis of the same wheel within 5 % (the issue-25 criterion), and differs from the
    default wheel's."""
    import kernels
    from kernels.params import Case
    _, thick = own_wheels
    case = Case(mu=0.4, gy=-0.01, wheel=thick, duration=0.4, run_until="duration")
    lin = kernels.linear_stability(case)
    base = kernels.linear_stability(case.replace(wheel="c20"))
    assert lin.growth_rate > 0 and abs(lin.frequency - base.frequency) > 2.0
    m = kernels.simulate(case).metrics()
    assert m["growth_rate"] == pytest.approx(lin.growth_rate, rel=0.05)
    assert m["growth_frequency"] == pytest.approx(lin.frequency, rel=0.01)


@pytest.mark.slow
def test_an_own_wheel_as_a_measure_in_a_sweep(tmp_path):
    """A spec names a section file beside it (relative path, resolved from the spec's folder) as a
    measure; the sweep runs both wheels (batch), stores the wheel's absolute path, gives the own wheel's
    sound from its own radiation data, and the mitigation table compares it with the baseline."""
    from services import runner
    from services import store as st
    from services.mitigations import mitigation_rows
    from sweeps import load_spec
    (tmp_path / "thick.toml").write_text(_text(name='"thick web"', web_thickness_rim_mm=26.0,
                                               web_thickness_hub_mm=34.0))
    spec_path = tmp_path / "wheels.toml"
    spec_path.write_text('[sweep]\nname = "wheels"\n[axes]\nmu = [0.4, 0.5]\n[fixed]\ngy = -0.01\n'
                         '[[measure]]\nname = "thick web"\nwheel = "thick.toml"\n[run]\nduration = 1.0\n')
    spec = load_spec(spec_path)
    assert spec.references[0].fixed["wheel"] == str((tmp_path / "thick.toml").resolve())
    url = str(tmp_path / "w.zarr")
    runner.run_sweep(spec, url, workers=1, progress=None)
    ds = st.open_dataset(url)
    wheel = np.array([str(w) for w in ds["wheel"].values])
    assert sorted(set(wheel)) == sorted({"c20", str((tmp_path / "thick.toml").resolve())})
    own = wheel != "c20"
    assert np.isfinite(ds["L_WA"].values).all() and np.isfinite(ds["growth_rate"].values).all()
    assert np.isnan(ds["sound_power_mode"].values[own]).all()
    assert np.isfinite(ds["sound_power_mode"].values[~own]).any()
    assert not np.allclose(ds["growth_rate"].values[own], ds["growth_rate"].values[~own], rtol=1e-3)
    rows = mitigation_rows(ds)
    assert [r["measure"] for r in rows] == ["thick web"] and rows[0]["cases"] == 2
    # shared without its wheel file: the store verifies (the own wheel's keys left unchecked) and reports
    (tmp_path / "thick.toml").rename(tmp_path / "elsewhere.toml")
    assert st.verify(url).ok
    from services.report import write_report
    assert write_report(url, tmp_path / "report").is_file()
    assert mitigation_rows(st.open_dataset(url)) == []  # the measure's cases cannot be paired without it


# -- polygon sections ----------------------------------------------------------------------------------

def _frequencies_by_n(fe) -> dict:
    return {int(n): np.sort(fe.frequency_hz[fe.n == n]) for n in np.unique(fe.n)}


@pytest.mark.slow
def test_the_polygon_example_equals_the_parametric_section_it_outlines():
    """The shipped polygon example is the default wheel with a straight web, outlined. Meshed unstructured
    (Delaunay triangles split into quadrilaterals) it has 993 elements against the structured mesh's 767;
    every natural frequency below 6 kHz agrees within 0.1 % (measured 0.028 %), mode by mode with the same
    mode count per n, and the radiating areas are the same surfaces (to 1e-9)."""
    from kernels.sound.radiation import wheel_radiation
    sec = ws.read_section(ws.POLYGON_EXAMPLE_PATH)
    assert sec.profile == ws.c20_polygon()
    poly = sec.fe()
    grid = wf.wheel_fe(WheelProfile(web_bow=0.0))
    a, b = _frequencies_by_n(grid), _frequencies_by_n(poly)
    assert a.keys() == b.keys()
    for n in a:
        assert len(a[n]) == len(b[n]), n
        np.testing.assert_allclose(b[n], a[n], rtol=1e-3, err_msg=f"n = {n}")
    # nodal circles are counted along another path (the shortest one from bore to tread, not the web's
    # mid-line): 2 of the 32 modes count one more, so they are not compared
    ra, rb = wheel_radiation(grid), wheel_radiation(poly)
    assert rb.area_axial[0] == pytest.approx(ra.area_axial[0], rel=1e-9)
    assert rb.area_radial[0] == pytest.approx(ra.area_radial[0], rel=1e-9)


@pytest.mark.parametrize("poly, words", [
    ({"r_mm": [100, 390, 390, 100, 100], "z_mm": [-5, -5, 5, 5, -4]}, "polygon is open"),
    ({"r_mm": [100, 390, 100, 390, 100], "z_mm": [-5, -5, 5, 5, -5]}, "polygon is self-intersecting"),
    ({"r_mm": [100, 390, 390, 390, 100, 100], "z_mm": [-5, -5, -5, 5, 5, -5]}, "repeats vertex"),
    ({"tread_mm": [-20, 20]}, "no edges at that radius over the whole tread"),
    ({"rolling_radius_mm": 380}, "no edges at that radius"),
    ({"z_mm": [-5, -5, 5, 5]}, "r_mm has 5 values and z_mm 4"),
    ({"r_mm": "100, 390"}, "must be a list of numbers"),
    ({"hub_radius_mm": 50}, "polygon.hub_radius_mm"),
])
def test_bad_polygons_are_refused_with_the_reason(tmp_path, poly, words):
    """Open, self-intersecting, degenerate outlines and a tread off the outline are refused naming the
    [polygon] key or the edges."""
    doc = {"r_mm": [100, 390, 390, 100, 100], "z_mm": [-5, -5, 5, 5, -5], "rolling_radius_mm": 390,
           "tread_mm": [-5, 5], "hub_radius_mm": 100} | poly
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        ws.parse_section({"polygon": doc, "mesh": {"element_size_mm": 2.5}}, "p.toml")


def test_a_polygon_section_refuses_a_mesh_too_coarse_for_its_thinnest_part():
    doc = {"r_mm": [100, 390, 390, 100, 100], "z_mm": [-5, -5, 5, 5, -5], "rolling_radius_mm": 390,
           "tread_mm": [-5, 5], "hub_radius_mm": 100}
    ws.parse_section({"polygon": doc, "mesh": {"element_size_mm": 5.0}})
    with pytest.raises(ValueError, match=r"element_size_mm = 5.5 is not allowed: too coarse; must be <= 5 mm"):
        ws.parse_section({"polygon": doc, "mesh": {"element_size_mm": 5.5}}, "p.toml")
    with pytest.raises(ValueError, match="exactly one of"):
        ws.parse_section({"polygon": doc, "profile": {}}, "p.toml")


def test_input_files_in_a_spec_are_taken_from_its_folder(tmp_path, own_wheels):
    """`wheel` and `traction_curve` name files: a relative path in a spec file is its folder's; the
    values that name no file (the kernels' own) stay as they are."""
    from kernels import params
    from sweeps import load_spec
    from sweeps import spec as sp
    assert sp.INPUT_FILES == {"wheel": params.DEFAULT_WHEEL, "traction_curve": params.DERIVED_CURVE}
    sub = tmp_path / "specs"
    sub.mkdir()
    (sub / "w.toml").write_text(open(own_wheels[1]).read())
    (sub / "s.toml").write_text('[sweep]\nname = "w"\n[axes]\nwheel = ["c20", "w.toml"]\n[fixed]\nmu = 0.4\n')
    spec = load_spec(sub / "s.toml")
    assert spec.axes["wheel"] == ("c20", str((sub / "w.toml").resolve()))
