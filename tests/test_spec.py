"""Sweep specs: parsing, expansion, case identity, and the errors for bad specs."""

import itertools
import math

import pytest

from kernels import Case, default_case
from kernels.params import case_from_record, case_key, case_record
from sweeps import load_spec, parse_spec, shipped_specs

BASE = """
[sweep]
name = "t"

[axes]
mu = [0.3, 0.4]
gy = {start = 0.0, stop = -0.02, num = 3}

[run]
duration = 0.1
"""


def test_shipped_specs_parse_and_expand():
    assert {"demo", "paper", "nightly", "mitigation", "friction_management"} <= set(shipped_specs())
    demo = load_spec("demo")
    cases = demo.cases()
    spoint = [c for c in cases if c.model == "spoint"]
    assert sorted({c.mu for c in spoint}) == [0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]
    assert sorted({c.gy for c in spoint}) == [-0.03, -0.025, -0.02, -0.015, -0.0125, -0.01, -0.0075,
                                              -0.005, -0.0025, 0.0]
    assert len(spoint) == 80
    fastsim = [(c.mu, c.gy) for c in cases if c.model == "fastsim"]
    assert sorted(fastsim) == [(0.4, -0.03), (0.4, -0.01), (0.5, -0.03), (0.5, -0.01)]
    assert all(c.duration == demo.duration for c in cases)
    assert len({case_key(c) for c in cases}) == len(cases)


def test_paper_spec_is_the_seed_study():
    paper = load_spec("paper")
    cases = paper.cases()
    sp = [c for c in cases if c.model == "spoint"]
    assert min(c.mu for c in sp) == 0.3 and max(c.mu for c in sp) == 0.6
    assert max(c.gy for c in sp) == 0.0 and min(c.gy for c in sp) == -0.05
    assert len(sp) == len(paper.axes["mu"]) * len(paper.axes["gy"])
    contact = {(c.mu, c.gy) for c in cases if c.model == "contact"}
    assert (0.4, -0.01) in contact  # the seed's case 5
    assert contact <= {(c.mu, c.gy) for c in sp}
    assert all(c.speed == pytest.approx(50 / 3.6) and c.dx == 0.5e-3 for c in cases)


def test_ranges_include_stop_and_are_clean():
    spec = parse_spec(BASE.replace("mu = [0.3, 0.4]", "mu = {start = 0.3, stop = 0.6, step = 0.05}"))
    assert spec.axes["mu"] == (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)
    assert spec.axes["gy"] == (0.0, -0.01, -0.02)
    grid = list(itertools.product(spec.axes["mu"], spec.axes["gy"]))
    assert [(c.mu, c.gy) for c in spec.cases()] == grid  # last axis fastest


def test_fixed_and_sub_tables_reach_every_case():
    spec = parse_spec(BASE + """
[fixed]
preload = 40e3
rail_model = "beam"
geometry = {wheel_radius = 0.45}
material = {E = 210e9}
""")
    for c in spec.cases():
        assert c.preload == 40e3 and c.geometry.wheel_radius == 0.45 and c.material.E == 210e9
        assert c.material.nu == default_case().material.nu


def test_reference_subgrid_points_and_dedupe():
    spec = parse_spec(BASE + """
[[reference]]
model = "contact"
mu = [0.4]
gy = [-0.01, -0.02]
duration = 0.05

[[reference]]
model = "fastsim"
cases = [{mu = 0.3, gy = -0.01}, {mu = 0.4}]

[[reference]]
model = "spoint"          # the grid's own model: nothing new
""")
    cases = spec.cases()
    contact = [(c.mu, c.gy, c.duration) for c in cases if c.model == "contact"]
    assert contact == [(0.4, -0.01, 0.05), (0.4, -0.02, 0.05)]
    fastsim = [(c.mu, c.gy) for c in cases if c.model == "fastsim"]
    assert fastsim == [(0.3, -0.01), (0.4, 0.0), (0.4, -0.01), (0.4, -0.02)]
    assert len(cases) == 6 + 2 + 4


def test_case_key_and_record_round_trip():
    c = default_case(mu=0.35, gy=-0.02)
    assert case_from_record(case_record(c)) == c
    assert case_key(c) == case_key(Case(mu=0.35, gy=-0.02))
    keys = {case_key(c.replace(**{k: v})) for k, v in
            [("mu", 0.36), ("gy", -0.021), ("speed", 10.0), ("model", "contact"), ("preload", 4e4)]}
    assert len(keys | {case_key(c)}) == 6


def test_hash_ignores_comments_but_not_values():
    a = parse_spec(BASE)
    assert parse_spec("# a comment\n" + BASE).hash == a.hash
    assert parse_spec(BASE.replace("0.4]", "0.45]")).hash != a.hash


BAD = [
    # (description, change to BASE, fragments the message must contain)
    ("unknown section", BASE + "\n[axis]\nmu = [1]\n", ["'axis'", "top level", "allowed keys"]),
    ("unknown axis field", BASE.replace("mu = [", "muu = ["), ["'muu'", "[axes]", "did you mean 'mu'"]),
    ("wrong type", BASE.replace("mu = [0.3, 0.4]", 'mu = [0.3, "0.4"]'), ["[axes] mu", "'0.4'", "number"]),
    ("empty axis", BASE.replace("mu = [0.3, 0.4]", "mu = []"), ["[axes] mu", "[]", "at least one"]),
    ("impossible mu", BASE.replace("mu = [0.3, 0.4]", "mu = [0.3, 3.0]"), ["[axes] mu", "3.0", "<= 2"]),
    ("negative preload", BASE + "\n[fixed]\npreload = -5.0\n", ["[fixed] preload", "-5.0", "> 0"]),
    ("unknown model", BASE + '\n[fixed]\nmodel = "spiont"\n', ["[fixed] model", "'spiont'", "contact"]),
    ("duplicate values", BASE.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.3]"), ["[axes] mu", "distinct"]),
    ("range num and step", BASE.replace("num = 3", "num = 3, step = 0.01"), ["[axes] gy", "exactly one"]),
    ("range wrong direction", BASE.replace("num = 3", "step = 0.01"), ["[axes] gy.step", "0.01"]),
    ("too short for window", BASE.replace("duration = 0.1", "duration = 0.01"),
     ["[run] duration", "0.01", "analysis window"]),
    ("tail too long", BASE + "tail = 100000\n", ["[run] tail", "100000"]),
    ("chunk not int", BASE + "chunk = 2.5\n", ["[run] chunk", "2.5", "integer"]),
    ("fixed and axis", BASE + "\n[fixed]\nmu = 0.5\n", ["[fixed] mu", "also an axis"]),
    ("reference off grid", BASE + "\n[reference]\nmu = [0.45]\n", ["[reference] mu", "0.45", "not a value"]),
    ("reference unknown key", BASE + "\n[reference]\nmodle = 'contact'\n", ["'modle'", "did you mean 'model'"]),
    ("reference bad model", BASE + "\n[reference]\nmodel = 'kontact'\n", ["[reference] model", "'kontact'"]),
    ("no name", BASE.replace('name = "t"', ""), ["[sweep] name", "required"]),
    ("not toml", BASE + "\n[run\n", ["not valid TOML"]),
    ("bad sub-table", BASE + "\n[fixed]\ngeometry = {wheel_radius = -1.0}\n", ["[fixed] geometry", "wheel_radius"]),
]


@pytest.mark.parametrize("text, fragments", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_specs_name_file_key_and_value(tmp_path, text, fragments):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_spec(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_missing_spec_lists_shipped():
    with pytest.raises(ValueError, match="shipped specs: .*demo"):
        load_spec("no-such-sweep")
    assert math.isclose(load_spec("demo").duration, 3.0)


def test_speed_in_kmh_is_stored_in_si_bit_for_bit():
    from kernels.params import KMH
    spec = parse_spec(BASE + "\n[fixed]\nspeed_kmh = 50\n")
    assert {c.speed for c in spec.cases()} == {default_case().speed}  # the shipped Green's functions match
    spec = parse_spec(BASE.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4]\nspeed_kmh = {start = 30, stop = 50, "
                                   "step = 20}") + '\n[[reference]]\nmodel = "contact"\nspeed_kmh = [30]\n'
                      "cases = [{speed_kmh = 30, mu = 0.4}]\n")
    assert list(spec.axes) == ["mu", "speed", "gy"] and spec.axes["speed"] == (30 * KMH, 50 * KMH)
    contact = [(c.mu, c.speed) for c in spec.cases() if c.model == "contact"]
    assert contact == [(0.4, 30 * KMH)] * 3  # the point, at each gy
    with pytest.raises(ValueError, match=r"\[axes\] speed = \[10.0\] .* already an axis \(as speed_kmh\)"):
        parse_spec(BASE.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4]\nspeed_kmh = [30]\nspeed = [10.0]"))
    with pytest.raises(ValueError, match=r"\[reference\] speed_kmh = 40 .* not a value of the axis \(\[30.0, 50.0\]\)"):
        parse_spec(BASE.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4]\nspeed_kmh = [30, 50]")
                   + '\n[[reference]]\nspeed_kmh = [40]\n')


@pytest.mark.parametrize("change, fragment", [
    ("speed_ms = [80.0]", r"speed_ms = \[80.0\] is outside 1.38889..33.3333 m/s, .* one in km/h speed_kmh"),
    ("speed_kmh = [250]", r"speed_kmh = \[250.0\] is outside 5..120 km/h"),
    ("speed_kmh = [3]", r"speed_kmh = \[3.0\] is outside 5..120 km/h"),
    ('speed = ["150 km/h"]', r"speed = \[150.0\] is outside 5..120 km/h"),
    ('speed = ["50 m/s"]', r"speed = \[180.0\] is outside 5..120 km/h"),
    ("preload = [500e3]", r"preload = \[500000.0\] is outside 1000..250000 N"),
    ("gy = [-0.3]", r"gy = \[-0.3\] is outside -0.1..0.1"),
])
def test_implausible_values_are_warned_about(change, fragment):
    from sweeps.spec import ImplausibleValueWarning
    text = BASE.replace("gy = {start = 0.0, stop = -0.02, num = 3}", change if change.startswith("gy") else
                        "gy = [-0.01]\n" + change).replace("duration = 0.1", "duration = 1.0")  # 1000+ steps at 3 km/h
    with pytest.warns(ImplausibleValueWarning, match=fragment):
        parse_spec(text, "w.toml")


def test_shipped_specs_are_plausible():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in shipped_specs():
            load_spec(name)


@pytest.mark.parametrize("where, text, shown", [
    ("axes", "speed = [50]", "[axes] speed = [50]"),
    ("axes", "speed = [50.0, 80.0]", "[axes] speed = [50.0, 80.0]"),
    ("fixed", "speed = 50", "[fixed] speed = 50"),
    ("axes", "speed = {start = 30, stop = 50, num = 2}", "[axes] speed = {"),
])
def test_a_bare_speed_is_refused_with_the_ways_to_write_it(where, text, shown):
    """issue 30: `speed = 50` (meant km/h) ran at 180 km/h; a speed now needs its unit."""
    spec = BASE.replace("gy = {", text + "\ngy = {") if where == "axes" else BASE + f"\n[fixed]\n{text}\n"
    with pytest.raises(ValueError) as info:
        parse_spec(spec, "s.toml")
    msg = str(info.value)
    assert msg.startswith(f"s.toml: {shown}"), msg
    assert "speed_kmh" in msg and "speed_ms" in msg and ("km/h" in msg), msg


def test_a_speed_with_its_unit_is_the_same_case_whichever_way_it_is_written():
    from kernels.params import KMH
    forms = ['speed_kmh = 50', 'speed = "50 km/h"', 'speed = " 50km/h "', f'speed_ms = {50 * KMH!r}',
             f'speed = "{50 * KMH!r} m/s"']
    keys = [{case_key(c) for c in parse_spec(BASE + f"\n[fixed]\n{f}\n").cases()} for f in forms]
    assert all(k == keys[0] for k in keys)
    assert {c.speed for c in parse_spec(BASE + '\n[fixed]\nspeed = "50 km/h"\n').cases()} == {default_case().speed}
    spec = parse_spec(BASE.replace("gy = {", 'speed = ["30 km/h", "8 m/s"]\ngy = {')
                      + '\n[[reference]]\nmodel = "contact"\nspeed = "30 km/h"\nmu = [0.3]\n'
                      + '\n[[reference]]\nmodel = "contact"\ncases = [{speed = "8 m/s", mu = 0.4}]\n')
    assert spec.axes["speed"] == (30 * KMH, 8.0)
    assert {c.speed for c in spec.cases() if c.model == "contact"} == {30 * KMH, 8.0}
    for bad, frag in [('speed = "50 kmh"', "'50 kmh' is not a speed with its unit"),
                      ('speed = "fast"', "e.g. \"50 km/h\""), ('speed_kmh = "50 km/h"', "must be a finite number")]:
        with pytest.raises(ValueError, match=frag):
            parse_spec(BASE + f"\n[fixed]\n{bad}\n", "s.toml")
    with pytest.raises(ValueError, match=r"\[reference\] speed = '40 km/h' .* not a value of the axis \(\['30 km/h'\]\)"):
        parse_spec(BASE.replace("gy = {", 'speed = ["30 km/h"]\ngy = {') + '\n[[reference]]\nspeed = "40 km/h"\n')


def test_case_keys_survive_new_options():
    """A store's cases are found again by their keys: an option added to Case later (friction laws, pads,
    wheel dampers) and left unused does not enter the key, so the default case keeps the key it had before
    those options existed (2e2746441a280e2f, computed by the code of 2026-12-21), and cases that differ
    only in an unused option's settings are one case."""
    c = default_case()
    assert case_key(c) == "2e2746441a280e2f"
    assert case_key(c.replace(wheel_damper_family="axial", wheel_damper_n_min=3)) == case_key(c)
    assert case_key(c.replace(friction_law="exponential")) == case_key(c)  # mu_kinetic = mu: no fall
    for changed in (dict(wheel_damper_zeta=0.002), dict(pad_modulus=19.2e6), dict(pad_loss_factor=0.3),
                    dict(friction_law="exponential", mu_kinetic=0.3)):
        assert case_key(c.replace(**changed)) != case_key(c)
