"""benchmarks/vollebregt_forces.py: the printed-force comparison that verifies a build of Vollebregt's CONTACT."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "vollebregt_forces", Path(__file__).parent.parent / "benchmarks" / "vollebregt_forces.py")
vf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vf)

# the layout of a case's block in CONTACT's .out (examples/carter2d.ref_out, case 1)
BLOCK = """ TOTAL FORCES, TORSIONAL MOMENT, ELASTIC ENERGY, FRICTIONAL POWER
     FN          FX          FY          MZ         ELAST.EN.   FRIC.POWER
     {fn}       {fx}       0.000       0.000      0.1162      -47.62
     FN/G      FX/FSTAT/FN  FY/FSTAT/FN  APPROACH     PMAX
        0.4363      0.6480       0.000   6.492E-03       113.9
"""


def _write(tmp_path, name, *cases):
    p = tmp_path / name
    p.write_text("".join(BLOCK.format(fn=fn, fx=fx) for fn, fx in cases))
    return str(p)


@pytest.mark.parametrize("token, unit", [("3.578E+04", 10.0), ("6955.", 1.0), ("0.1162", 1e-4),
                                         ("6.492E-03", 1e-6), ("-47.62", 1e-2)])
def test_unit_of_last_printed_digit(token, unit):
    assert vf._unit(token) == pytest.approx(unit)


def test_one_unit_of_rounding_passes_two_fail(tmp_path):
    ref = _write(tmp_path, "a.ref_out", ("3.578E+04", "6955."), ("3.578E+04", "6955."))
    assert vf.compare(_write(tmp_path, "b.out", ("3.579E+04", "6955."), ("3.578E+04", "6954.")), ref) == (2, 1.0)
    with pytest.raises(ValueError, match="6957. against 6955."):
        vf.compare(_write(tmp_path, "c.out", ("3.578E+04", "6955."), ("3.578E+04", "6957.")), ref)


def test_nan_and_missing_cases_fail(tmp_path):
    ref = _write(tmp_path, "a.ref_out", ("3.578E+04", "6955."), ("3.578E+04", "6955."))
    with pytest.raises(ValueError):
        vf.compare(_write(tmp_path, "b.out", ("3.578E+04", "NaN"), ("3.578E+04", "6955.")), ref)
    with pytest.raises(ValueError, match="1 force blocks"):
        vf.compare(_write(tmp_path, "c.out", ("3.578E+04", "6955.")), ref)
