"""Compare the total forces Vollebregt's CONTACT prints in two ``.out`` files (a build against his shipped ``.ref_out``).

    python benchmarks/vollebregt_forces.py RUN.out REF.ref_out
    python benchmarks/vollebregt_forces.py --project EXE


Every case's block "TOTAL FORCES, TORSIONAL MOMENT, ELASTIC ENERGY, FRICTIONAL POWER" holds two rows of
printed numbers (FN, FX, FY, MZ, elastic energy, frictional power; FN/G, FX/(FSTAT FN), FY/(FSTAT FN),
approach, PMAX), 4 significant digits. Two builds (his ifort/Windows reference, this gfortran/MKL one)
may round the last printed digit differently, so a number agrees when it differs by at most one unit of
its last printed digit. Exit status 1 when the number of cases or any number differs beyond that.
``--project EXE``: runs this project's transient reference cases (``tests/data/contact_vollebregt.json``,
made by a build without MKL, i.e. without the FFT preconditioner) through the executable EXE and compares
the forces summed from its traction files with the stored ones: the FFT-preconditioned TangCG and NORM
must give the same forces to the references' accuracy (2e-6 of mu FN, F3 to 1e-6 relative).
Used by ``benchmarks/build_vollebregt.sh``.
"""

from __future__ import annotations

import re
import sys

HEADER = "TOTAL FORCES, TORSIONAL MOMENT"
_NUM = re.compile(r"^[-+]?(\d*)\.?(\d*)(?:[eE]([-+]?\d+))?$")


def _unit(token: str) -> float:
    """One unit of the last printed digit of ``token`` ("3.578E+04" -> 10, "6955." -> 1, "0.1162" -> 1e-4)."""
    m = _NUM.match(token)
    if m is None:
        raise ValueError(f"not a printed number: {token!r}")
    decimals = len(m.group(2))
    exponent = int(m.group(3) or 0)
    return 10.0 ** (exponent - decimals)


def forces(path: str) -> list[list[str]]:
    """The printed numbers of every TOTAL FORCES block in ``path``, one list of tokens per case."""
    lines = open(path, errors="replace").read().splitlines()
    blocks = []
    for k, line in enumerate(lines):
        if HEADER in line:
            # header, values, header, values
            blocks.append(lines[k + 2].split() + lines[k + 4].split())
    return blocks


def compare(run: str, ref: str) -> tuple[int, float]:
    """(cases compared, largest difference in units of the last printed digit); raises on a mismatch."""
    a, b = forces(run), forces(ref)
    if len(a) != len(b) or not a:
        raise ValueError(f"{run}: {len(a)} force blocks, {ref}: {len(b)}")
    worst = 0.0
    for i, (ra, rb) in enumerate(zip(a, b)):
        if len(ra) != len(rb):
            raise ValueError(f"case {i + 1}: {len(ra)} numbers against {len(rb)}")
        for ta, tb in zip(ra, rb):
            unit = max(_unit(ta), _unit(tb))
            d = abs(float(ta) - float(tb)) / unit
            worst = max(worst, d)
            if d > 1.0 + 1e-9:
                raise ValueError(f"case {i + 1}: {ta} against {tb} (|difference| {d:.1f} units of the last digit)")
    return len(a), worst


def project_cases(exe: str) -> float:
    """Largest |F1|, |F2| difference of ``exe`` from the project's transient references, of mu F3."""
    import json
    import os

    data_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data")
    sys.path.insert(0, data_dir)
    from make_contact_vollebregt import MU, _case, _run

    data = json.load(open(os.path.join(data_dir, "contact_vollebregt.json")))
    worst = 0.0
    for name, c in data["cases"].items():
        if c["kind"] != "transient":
            continue
        app = c["approach"]
        text = "".join(_case(k == 0, 2, fn=None if app else c["load"], pen=app[k] if app else None,
                             ceta=c["gy"][k], cphi=c["gw"]) for k in range(len(c["steps"])))
        steps = _run(os.path.abspath(exe), text)
        if len(steps) != len(c["steps"]):
            raise ValueError(f"{name}: {len(steps)} steps, the reference has {len(c['steps'])}")
        for k, (r, ref) in enumerate(zip(steps, c["steps"])):
            scale = MU * ref["F3"]
            d = max(abs(r["F1"] - ref["F1"]), abs(r["F2"] - ref["F2"])) / scale
            if d > 2e-6 or abs(r["F3"] / ref["F3"] - 1) > 1e-6:
                raise ValueError(f"{name} step {k + 1}: F = {r['F1']}, {r['F2']}, {r['F3']} against "
                                 f"{ref['F1']}, {ref['F2']}, {ref['F3']}")
            worst = max(worst, d)
        print(f"ok {name}: {len(steps)} steps")
    return worst


def main(argv):
    if argv[0] == "--project":
        try:
            worst = project_cases(argv[1])
        except ValueError as e:
            print(f"MISMATCH against tests/data/contact_vollebregt.json: {e}")
            return 1
        print(f"ok: the project's transient references, largest force difference {worst:.1e} of mu F3")
        return 0
    run, ref = argv
    try:
        n, worst = compare(run, ref)
    except ValueError as e:
        print(f"MISMATCH {run} vs {ref}: {e}")
        return 1
    print(f"ok {run} vs {ref}: {n} cases, printed forces equal to within {worst:.0f} unit(s) of the last digit")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
