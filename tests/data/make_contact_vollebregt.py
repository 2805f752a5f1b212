"""Reference forces from Vollebregt's CONTACT for ``tests/test_contact_vollebregt.py``.

    python tests/data/make_contact_vollebregt.py /path/to/contact_exe

Needs an executable of Vollebregt's CONTACT (open-source version, https://github.com/eve70a/CONTACT,
Apache-2.0; measured with revision 2707 of 2025-07-23 compiled with gfortran 12, no MKL, one thread).
Writes ``contact_vollebregt.json`` next to this file: per case the inputs, and per time step the total
forces and spin moment summed from the tractions CONTACT writes to its ``.mat`` files (6 significant
digits per element; CONTACT's iterations stopped at EPS = 1e-6), and the number of stick elements.

Cases (module 3, quasi-identical half-spaces, CHI = 0, DQ = DX, SI units in the JSON):

* ``steady_*``: steady rolling (T = 3), the default contact on 24 x 22 elements of 0.5 mm over
  x in [-6, 6] mm, y in [-5.5, 5.5] mm, FN = 40 kN (issue 16's table), with and without spin;
* ``fastsim_case1``: CONTACT's own example ``examples/fastsim.inp``, case 1, read from its input;
* ``transient_*``: transient rolling from rest in contact-fixed coordinates (T = 2), one case per step,
  FN or the approach PEN prescribed, CETA per step (a varying CETA is the project's ``shift2 / dx``).

Falling friction (issue 28, ``friction_cases``, for ``tests/test_contact_vollebregt_friction.py``):
``python tests/data/make_contact_vollebregt.py /path/to/contact_exe friction`` adds them and leaves the
rest of the JSON as it is (measured with the same revision built with MKL FFTs, -O3, which reproduces
the Coulomb references above to 5e-7 of mu N). Per law of :data:`FRICTION_LAWS` (CONTACT's L = 2, 3,
4, one term, MEMDST = 0) steady rolling at :data:`FRICTION_STEADY` and transient rolling from rest at
:data:`FRICTION_TRANSIENT`, at the default case's speed; per step also the slip count, the slowest
slip velocities and CONTACT's outer-iteration log (:func:`_outer_iterations`), whose 1e-3 stopping
rule sets the tolerance of the comparison. That rule also bounds how reproducible his own falling-friction
results are: his example ``examples/veldep_fric.inp`` run with this build prints the forces of his
``veldep_fric.ref_out`` in 3 of its 4 printed cases, the fourth (a time step started from above, the
example's multiple-solution demonstration) Fx/(mu Fn) 0.5637 against 0.5638.

Two-term laws (issue 28, ``two_term_cases``): ``python tests/data/make_contact_vollebregt.py
/path/to/contact_exe twoterm`` adds them (same build), the rest untouched: the laws of :data:`TWO_TERM_LAWS`
(his FKIN, F1, SABSH1, F2, SABSH2, MEMDST = 0) at :data:`FRICTION_STEADY` and :data:`FRICTION_TRANSIENT`.

Friction memory (issue 28, ``friction_memory_cases``): ``python tests/data/make_contact_vollebregt.py
/path/to/contact_exe memory`` adds them (same build), the rest untouched: the laws of :data:`MEMORY_LAWS`
with his MEMDST (mm) and MEM_S0 (mm/s) from the law's ``memory_distance`` and ``memory_velocity``, at
:data:`MEMORY_STEADY` and :data:`MEMORY_TRANSIENT`, recorded as the friction cases.
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

G = 207e9 / 2.6
A, B = 1 / 0.78, 1 / 0.6
NU, MU, N = 0.3, 0.4, 40e3
WINDOW = (-6e-3, 6e-3, -5.5e-3, 5.5e-3)
NX, NY, DX = 24, 22, 0.5e-3


#: CONTACT's L-digit (friction law) of each falling kind of :class:`kernels.contact.friction_law.FrictionLaw`
L_DIGIT = {"linear": 2, "rational": 3, "exponential": 4}
#: the name of the law's first term in CONTACT's input (``m_friclaw.f90``, ``fric_input``)
TERM = {"linear": "FLIN1", "rational": "FRAT1", "exponential": "FEXP1"}


def _case(first, tang, *, fn=None, pen=None, cksi=0.0, ceta=0.0, cphi=0.0, eps=1e-6, convexgs=False,
          matfil=1, output=3, warm=False, grid=None, law=None, speed=None, maxin=200):
    """One CONTACT case (SI in, CONTACT's mm, N, rad/mm out), flags as in CONTACT's examples.

    MATFIL = 1 writes the tractions to a ``.mat`` file; ``convexgs``: solver ConvexGS (G = 2, CONTACT's
    default relaxation 0.9 / 1.0) instead of the default TangCG for transient rolling; ``warm``: a step
    after the first starts from the previous solution (I = 3) instead of a rough estimate (I = 0);
    ``grid``: (nx, ny) elements over :data:`WINDOW` instead of the references' 24 x 22
    (``benchmarks/bench_vollebregt.py``), the rolling step dq then the element length.
    ``law``: a falling :class:`~kernels.contact.friction_law.FrictionLaw` (first case; later cases keep
    it, L = 1), written as CONTACT's L = 2, 3, 4 with one term: FKIN = mu_k, FLIN1 / FRAT1 / FEXP1 =
    mu_s - mu_k, SABSH1 = velocity (mm/s), no second term, MEMDST = 0 (no friction memory: theta = 0
    in ``m_stang.f90``); ``speed``: the rolling speed VELOC (m/s), which turns CONTACT's shift per step
    into the slip velocity |S| / dt, dt = DQ / VELOC (default the Coulomb references' 13888.9 mm/s);
    ``maxin``: MAXIN, which bounds CONTACT's TANG iterations summed over all outer (slip-velocity)
    iterations of a case, and those outer iterations to MAXIN - 10.
    """
    gdigit = (2 if convexgs else 0) if first else 1
    idigit = 3 if warm and not first else 0
    ldigit = 0 if law is None else L_DIGIT[law.kind]
    lines = [" 3 MODULE",
             f"  {2 if first else 0}0{tang}{1 if fn is not None else 0}00     P-B-T-N-F-S",
             f"  {ldigit}22020     L-D-C-M-Z-E" if first else "  100000     L-D-C-M-Z-E",
             f" 00{gdigit}{idigit}{matfil}{output}41   X-H-G-I-A-O-W-R"]
    if first:
        lines.append(f"   999  {maxin}   30    1   {eps:g}    MAXGS, MAXIN, MAXNR, MAXOUT, EPS")
        if convexgs:
            lines.append("   0.9  1.0  0  0.5    OMEGAH, OMEGAS, INISLP, OMGSLP")
    value = fn if fn is not None else pen * 1e3
    lines.append(f"  {float(value)!r}  {float(cksi)!r}  {float(ceta)!r}  {float(cphi) * 1e-3!r}   FN/PEN, CKSI, CETA, CPHI")
    if first:
        g = G * 1e-6
        if grid is None:
            dq, size = f"{DX * 1e3}", f"{NX} {NY} {WINDOW[0] * 1e3} {WINDOW[2] * 1e3} {DX * 1e3} {DX * 1e3}"
        else:
            nx, ny = grid
            dx, dy = (WINDOW[1] - WINDOW[0]) / nx, (WINDOW[3] - WINDOW[2]) / ny
            dq = f"{dx * 1e3!r}"
            size = f"{nx} {ny} {WINDOW[0] * 1e3!r} {WINDOW[2] * 1e3!r} {dx * 1e3!r} {dy * 1e3!r}"
        if law is None:
            lines.append(f"   {MU}  {MU}    FSTAT, FKIN")
        else:
            lines += [_law_line(law), _memory_line(law)]
        veloc = "13888.9" if speed is None else f"{speed * 1e3!r}"
        lines += [f"   0.000  {dq}   {veloc}     CHI, DQ, VELOC",
                  f"   {NU}  {NU}  {g!r}  {g!r}   POISS 1,2,  GG 1,2",
                  "    1      IPOTCN",
                  f"   {size}   MX, MY, XL, YL, DX, DY",
                  "    1    1      IBASE, IPLAN",
                  f"  {A * 1e-3!r}  0.0  {B * 1e-3!r}  0.0  0.0  0.0     B(1:6)"]
    return "\n".join(lines) + "\n"


def _law_line(law):
    """CONTACT's FKIN, F1, SABSH1 (mm/s), F2, SABSH2 (mm/s) line of ``law``: a one-term law with
    F1 = mu_s - mu_k, F2 = SABSH2 = 0 (as the first friction references), a two-term law its terms."""
    (a1, v1), *second = law.all_terms
    a2, v2 = second[0] if second else (0.0, 0.0)
    return (f"   {law.mu_kinetic!r}  {a1!r}  {v1 * 1e3!r}  {a2!r}  {v2 * 1e3!r}"
            f"    FKIN, {TERM[law.kind]}, SABSH1, 2nd term, SABSH2")


def _memory_line(law):
    """CONTACT's MEMDST (mm), MEM_S0 (mm/s) line of ``law``: ``0.0  1.0`` without memory (the friction
    references' input, theta = 0 in ``m_stang.f90``), else the law's memory_distance and memory_velocity."""
    if law.memory_distance == 0.0:
        return "   0.0  1.0    MEMDST, MEM_S0"
    return f"   {law.memory_distance * 1e3!r}  {law.memory_velocity * 1e3!r}    MEMDST, MEM_S0"


def _forces(mat, speed=None):
    """FN, FX, FY (N), MZ (N m) about the grid origin, the stick and slip counts from one ``.mat`` file;
    with the rolling ``speed`` (m/s) also ``slowest_slip``: the 8 smallest slip velocities of the slip
    elements, ``SREL`` (|S| / DQ) times the speed, m/s (elements that may be stick within tolerance)."""
    lines = open(mat).read().splitlines()
    for k, line in enumerate(lines):
        if line.startswith("%   MX    MY"):
            mx, my, xl, yl, dx, dy = (float(t) for t in lines[k + 1].split()[:6])
        if line.startswith("%    I    IGS"):
            cols = line[1:].split()
            data = np.array([[float(t) for t in r.split()] for r in lines[k + 1:] if r.strip()])
            break
    d = {c: data[:, j] for j, c in enumerate(cols)}
    i = d["I"].astype(int) - 1
    x = xl + (i % int(mx) + 0.5) * dx
    y = yl + (i // int(mx) + 0.5) * dy
    area = dx * dy  # mm^2, tractions N/mm^2
    out = {"F1": float(d["PX"].sum() * area), "F2": float(d["PY"].sum() * area),
           "F3": float(d["PN"].sum() * area), "Mz": float((x * d["PY"] - y * d["PX"]).sum() * area * 1e-3),
           "stick": int((d["IGS"] == 1).sum()), "slip": int((d["IGS"] == 2).sum())}
    if speed is not None:
        out["slowest_slip"] = [float(t) for t in np.sort(d["SREL"][d["IGS"] == 2] * speed)[:8]]
    return out


def _outer_iterations(stdout):
    """Per case, CONTACT's outer (slip-velocity) iterations from its screen log (flow W = 4).

    ``m_stang.f90`` prints per outer iteration ``|Sk-Sk-1|, .001 |Sk|`` (mm/s): the RMS over the contact
    of the change of the slip velocity and a thousandth of its RMS, and stops when the first is at most
    the second. Returns per case {"outer": count, "dslip": the last change, "dslip_prev": the one before
    (None after one iteration), "slip_rms": the RMS slip velocity}, m/s.
    """
    cases, cur = [], None
    for line in stdout.splitlines():
        if line.startswith(" Case "):
            cur = []
            cases.append(cur)
        elif "Vel-dep: |Sk-Sk-1|" in line:
            cur.append([float(t) * 1e-3 for t in line.split(":")[-1].split()])
    return [{"outer": len(c), "dslip": c[-1][0], "dslip_prev": c[-2][0] if len(c) > 1 else None,
             "slip_rms": c[-1][1] * 1e3} for c in cases]


def _run(exe, text, friction_speed=None):
    """Run CONTACT on ``text``; per case the forces of :func:`_forces`, and with a falling law (its
    rolling speed ``friction_speed``, m/s) those of :func:`_outer_iterations` (an error if CONTACT
    reports one: MAXIN reached, no convergence)."""
    with tempfile.TemporaryDirectory() as tmp:
        with open(os.path.join(tmp, "c.inp"), "w") as f:
            f.write(text + " 0 MODULE\n")
        out = subprocess.run([exe, "2", "c"], cwd=tmp, check=True, capture_output=True, timeout=3600,
                             text=True).stdout
        steps = [_forces(m, friction_speed) for m in sorted(glob.glob(os.path.join(tmp, "c.[0-9]*.mat")))]
    if friction_speed is not None:
        if "ERROR" in out:
            raise RuntimeError("CONTACT: " + "; ".join(ln.strip() for ln in out.splitlines() if "ERROR" in ln))
        its = _outer_iterations(out)
        assert len(its) == len(steps), (len(its), len(steps))
        steps = [dict(st, **it) for st, it in zip(steps, its)]
    return steps


def main(exe):
    cases = {}
    steady = {"steady_eta-0.001": (0.0, -0.001, 0.0), "steady_eta-0.002": (0.0, -0.002, 0.0),
              "steady_eta-0.005": (0.0, -0.005, 0.0), "steady_eta-0.002_phi+0.5": (0.0, -0.002, 0.5),
              "steady_eta-0.002_phi-0.5": (0.0, -0.002, -0.5), "steady_eta-0.002_phi+2": (0.0, -0.002, 2.0),
              "steady_xi+0.001_phi+1": (0.001, 0.0, 1.0), "steady_xi-0.0005_eta-0.001_phi-1.5": (-0.0005, -0.001, -1.5)}
    for name, (gx, gy, gw) in steady.items():
        (res,) = _run(exe, _case(True, 3, fn=N, cksi=gx, ceta=gy, cphi=gw))
        cases[name] = {"kind": "steady", "gx": gx, "gy": gy, "gw": gw, "load": N, "steps": [res]}
    rng = np.random.default_rng(1)
    from kernels.contact.hertz import hertz
    delta = hertz(A, B, N, G, NU).delta
    transient = {
        "transient_eta-0.01_from_rest": dict(n=20, gy=[-0.01] * 20, gw=0.0),
        "transient_eta-0.002_phi+0.5_from_rest": dict(n=30, gy=[-0.002] * 30, gw=0.5),
        "transient_approach_varying_phi-1": dict(n=40, gy=list(-0.003 + rng.normal(0, 2e-4, 40)), gw=-1.0,
                                                 approach=[delta * (1 + 0.02 * np.sin(0.7 * k)) for k in range(40)]),
        "transient_approach_varying_no_spin": dict(n=40, gy=list(-0.002 + rng.normal(0, 2e-4, 40)), gw=0.0,
                                                   approach=[delta * (1 + 0.02 * np.sin(0.7 * k)) for k in range(40)]),
    }
    for name, c in transient.items():
        app = c.get("approach")
        text = "".join(_case(k == 0, 2, fn=None if app else N, pen=app[k] if app else None, ceta=c["gy"][k],
                             cphi=c["gw"]) for k in range(c["n"]))
        steps = _run(exe, text)
        assert len(steps) == c["n"], name
        cases[name] = {"kind": "transient", "gx": 0.0, "gy": [float(g) for g in c["gy"]], "gw": c["gw"],
                       "load": None if app else N, "approach": [float(a) for a in app] if app else None,
                       "steps": steps}
    # CONTACT's own example: examples/fastsim.inp, case 1 (a = 8, b = 4 mm, 44 x 44 over 1.1 x the ellipse)
    fastsim1 = """ 3 MODULE
  203100     P-B-T-N-F-S
  022020     L-D-C-M-Z-E
 0001341   H-G-I-A-O-W-R
    80   200    5    1      1e-6    MAXGS , MAXIN , MAXNR , MAXOUT, EPS
   82000.     0.000     -0.000625   0.000625        FN, CKSI, CETA, CPHI
   0.300      0.300                                 FSTAT, FKIN
   0.000      0.400      30000.                     CHI, DQ, VELOC
   0.280      0.280      82000.     82000.          POISS 1,2,  GG 1,2
   -3                                               IPOTCN
   44   44     8.000      4.000      1.100          MX,MY,AA,BB,SCALE
"""
    (res,) = _run(exe, fastsim1)
    cases["fastsim_case1"] = {"kind": "steady", "a": 8e-3, "b": 4e-3, "load": 82e3, "G": 82e9, "nu": 0.28,
                              "mu": 0.3, "gx": 0.0, "gy": -6.25e-4, "gw": 0.625, "nx": 44, "ny": 44,
                              "margin": 1.1, "steps": [res]}
    out = {"source": "Vollebregt's CONTACT, open-source version, revision 2707 (2025-07-23), "
                     "github.com/eve70a/CONTACT, gfortran 12 build; forces summed from the .mat tractions",
           "default_contact": {"A": A, "B": B, "G": G, "nu": NU, "mu": MU, "window": WINDOW, "dx": DX,
                               "nx": NX, "ny": NY},
           "cases": cases}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "contact_vollebregt.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {path}: {len(cases)} cases")


#: falling laws of the friction references: mu_s = MU, mu_k, halving velocity v (m/s), each kind
FRICTION_LAWS = [(kind, 0.25, v) for v in (0.5, 0.1) for kind in ("linear", "rational", "exponential")]
#: steady creepages (gx, gy, gw 1/m): partial slip, near full slip, full slip, longitudinal, spin both signs
FRICTION_STEADY = {"eta-0.001": (0.0, -0.001, 0.0), "eta-0.003": (0.0, -0.003, 0.0), "eta-0.01": (0.0, -0.01, 0.0),
                   "eta-0.05": (0.0, -0.05, 0.0), "xi+0.002": (0.002, 0.0, 0.0),
                   "eta-0.002_phi+0.5": (0.0, -0.002, 0.5), "eta+0.002_phi+0.5": (0.0, 0.002, 0.5)}
#: transient cases from rest: per step gy, and gw (1/m)
FRICTION_TRANSIENT = {"eta-0.003_phi+0.5_from_rest": ([-0.003] * 12, 0.5),
                      "eta-0.01_from_rest": ([-0.01] * 16, 0.0),
                      "eta-0.003_reversed": ([-0.003] * 8 + [0.003] * 8, 0.0)}


def friction(exe):
    """Falling-friction references (issue 28) added to the JSON as ``friction_cases``, the rest untouched.

    Default contact and grid as the Coulomb cases, load N, the default case's speed; per law of
    :data:`FRICTION_LAWS` steady rolling at :data:`FRICTION_STEADY` and transient rolling from rest
    (T = 2, one CONTACT case per step, L = 1 keeps the law) at :data:`FRICTION_TRANSIENT`. MAXIN = 1000:
    the outer iterations share it. Per step the forces, stick and slip counts and CONTACT's last outer
    iteration (:func:`_outer_iterations`).
    """
    from kernels import default_case
    from kernels.contact.friction_law import FrictionLaw
    speed = default_case().speed
    cases = {}
    for kind, mu_k, vel in FRICTION_LAWS:
        rec = {"law": {"kind": kind, "mu_static": MU, "mu_kinetic": mu_k, "velocity": vel, "memory_distance": 0.0},
               "speed": speed, "load": N}
        cases |= _law_cases(exe, FrictionLaw(kind, MU, mu_k, velocity=vel), rec, f"{kind}_v{vel:g}", FRICTION_STEADY,
                            FRICTION_TRANSIENT)
    _store("friction", cases, ("Vollebregt's CONTACT, open-source version, revision 2707 (2025-07-23), "
                               "github.com/eve70a/CONTACT, gfortran 12 build with MKL FFTs, -O3; forces summed "
                               "from the .mat tractions, outer iterations from its screen log (W = 4)"))


def _law_cases(exe, law, rec, tag, steady, transient) -> dict:
    """His runs of one law: steady rolling at each of ``steady`` (name -> gx, gy, gw) and transient rolling from
    rest at each of ``transient`` (name -> per-step gy, gw), as ``{tag_steady_name: ..., tag_transient_name: ...}``
    records (``rec`` and the run's creepages and steps)."""
    speed = rec["speed"]
    cases = {}
    for name, (gx, gy, gw) in steady.items():
        steps = _run(exe, _case(True, 3, fn=N, cksi=gx, ceta=gy, cphi=gw, law=law, speed=speed, maxin=1000),
                     friction_speed=speed)
        cases[f"{tag}_steady_{name}"] = dict(rec, kind="steady", gx=gx, gy=gy, gw=gw, steps=steps)
    for name, (gys, gw) in transient.items():
        text = "".join(_case(k == 0, 2, fn=N, ceta=g, cphi=gw, law=law, speed=speed, maxin=1000)
                       for k, g in enumerate(gys))
        steps = _run(exe, text, friction_speed=speed)
        assert len(steps) == len(gys), name
        cases[f"{tag}_transient_{name}"] = dict(rec, kind="transient", gx=0.0, gy=gys, gw=gw, steps=steps)
    return cases


def _store(name: str, cases: dict, source: str | None = None) -> None:
    """Write ``cases`` into the JSON as ``<name>_cases`` with ``<name>_source`` (default: the friction
    references' source), the rest untouched."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "contact_vollebregt.json")
    with open(path) as f:
        out = json.load(f)
    out[f"{name}_source"] = source or out["friction_source"]
    out[f"{name}_cases"] = cases
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {path}: {len(cases)} {name.replace('_', ' ')} cases")


#: friction memory references (issue 28): the two steepest laws of :data:`FRICTION_LAWS` (the chatter
#: laws at v = 0.1 m/s), each with two memories (memory_distance m, memory_velocity m/s): 10 um at his
#: default 10 mm/s, 100 um at 50 mm/s
MEMORY_LAWS = [(kind, 0.25, 0.1, d, s0) for kind in ("exponential", "linear") for d, s0 in ((1e-5, 0.01), (1e-4, 0.05))]
#: steady creepages of the memory references (a subset of :data:`FRICTION_STEADY`)
MEMORY_STEADY = {k: FRICTION_STEADY[k] for k in ("eta-0.001", "eta-0.003", "eta-0.01", "eta-0.05", "xi+0.002",
                                                 "eta-0.002_phi+0.5")}
#: transient runs of the memory references: the chatter run (eta = -0.01 from rest) and the reversal
MEMORY_TRANSIENT = {k: FRICTION_TRANSIENT[k] for k in ("eta-0.01_from_rest", "eta-0.003_reversed")}


def friction_memory(exe):
    """Friction-memory references (issue 28) added to the JSON as ``friction_memory_cases``, the rest
    untouched: as :func:`friction`, for the laws with memory of :data:`MEMORY_LAWS` (his MEMDST, MEM_S0,
    ``m_stang.f90`` lines 311-333) at :data:`MEMORY_STEADY` and :data:`MEMORY_TRANSIENT`."""
    from kernels import default_case
    from kernels.contact.friction_law import FrictionLaw
    speed = default_case().speed
    cases = {}
    for kind, mu_k, vel, d, s0 in MEMORY_LAWS:
        law = FrictionLaw(kind, MU, mu_k, velocity=vel, memory_distance=d, memory_velocity=s0)
        rec = {"law": {"kind": kind, "mu_static": MU, "mu_kinetic": mu_k, "velocity": vel, "memory_distance": d,
                       "memory_velocity": s0}, "speed": speed, "load": N}
        cases |= _law_cases(exe, law, rec, f"{kind}_v{vel:g}_mem{d * 1e6:g}um_s{s0 * 1e3:g}mm", MEMORY_STEADY,
                            MEMORY_TRANSIENT)
    _store("friction_memory", cases)


#: two-term references (issue 28): mu_k and CONTACT's two terms ((F1, SABSH1), (F2, SABSH2)) in SI (m/s), each
#: kind: a mild law (a slow and a moderate term) and one whose second term is steep (0.1 falling over 0.1 m/s
#: on a slow 0.05 over 2 m/s)
TWO_TERM_LAWS = [(kind, 0.25, terms) for terms in (((0.1, 0.5), (0.05, 0.2)), ((0.05, 2.0), (0.1, 0.1)))
                 for kind in ("linear", "rational", "exponential")]


def two_term(exe):
    """Two-term references (issue 28) added to the JSON as ``two_term_cases``, the rest untouched: as
    :func:`friction`, for the laws of :data:`TWO_TERM_LAWS` (his FKIN, F1, SABSH1, F2, SABSH2; MEMDST = 0)
    at :data:`FRICTION_STEADY` and :data:`FRICTION_TRANSIENT`."""
    from kernels import default_case
    from kernels.contact.friction_law import FrictionLaw
    speed = default_case().speed
    cases = {}
    for kind, mu_k, terms in TWO_TERM_LAWS:
        law = FrictionLaw(kind, mu_kinetic=mu_k, terms=terms)
        assert len(law.terms) == 2, law
        rec = {"law": {"kind": kind, "mu_static": law.mu_static, "mu_kinetic": mu_k,
                       "terms": [list(t) for t in terms], "memory_distance": 0.0}, "speed": speed, "load": N}
        cases |= _law_cases(exe, law, rec, f"{kind}_" + "_".join(f"a{a:g}v{v:g}" for a, v in terms), FRICTION_STEADY,
                            FRICTION_TRANSIENT)
    _store("two_term", cases)


if __name__ == "__main__":
    # python make_contact_vollebregt.py EXE [friction | memory | twoterm]: all references, or only the friction
    # ones, the friction memory ones or the two-term ones
    if sys.argv[2:] == ["friction"]:
        friction(os.path.abspath(sys.argv[1]))
    elif sys.argv[2:] == ["memory"]:
        friction_memory(os.path.abspath(sys.argv[1]))
    elif sys.argv[2:] == ["twoterm"]:
        two_term(os.path.abspath(sys.argv[1]))
    else:
        main(os.path.abspath(sys.argv[1]))
        friction(os.path.abspath(sys.argv[1]))
        friction_memory(os.path.abspath(sys.argv[1]))
        two_term(os.path.abspath(sys.argv[1]))
