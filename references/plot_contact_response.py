"""Contact transfer functions of CONTACT, SPOINT, transient FASTSIM and SPOINT-T at the default contact.

Writes ``references/contact_response.csv`` (one row per model, drive and frequency: the versioned reference that
``tests/test_contact_response.py`` and ``tests/test_spoint_t.py`` check) and the figure ``docs/contact_response.png``.
CONTACT dominates the cost: about 15 min on one core. Run from the repository root:

    OMP_NUM_THREADS=1 python -m references.plot_contact_response [--no-plot] [--only-plot]
"""

from __future__ import annotations

import argparse
import csv
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CSV = HERE / "contact_response.csv"
PNG = HERE.parent / "docs" / "contact_response.png"  # the figure lies with the other figures

#: drive frequencies, Hz (moved to the nearest leakage-free ones)
FREQUENCIES = (50, 100, 200, 350, 500, 700, 1000, 1400, 2000, 2800, 4000, 5000, 6000)
#: (name, gamma0, dgamma, ddelta m): small signal in partial slip; case 5's stick-slip amplitude (CONTACT's
#: 0.0060 at 2.17 kHz and SPOINT's 0.0052 in their 0.5 s histories on the waveguide rail); dgamma = |gamma0|;
#: a normal approach drive in partial slip
DRIVES = (
    ("small-0.0005", -0.0005, 1e-4, 0.0),
    ("small-0.002", -0.002, 1e-4, 0.0),
    ("small-0.004", -0.004, 1e-4, 0.0),
    ("case5-0.006", -0.01, 0.006, 0.0),
    ("case5-0.005", -0.01, 0.005, 0.0),
    ("full-0.01", -0.01, 0.01, 0.0),
    ("normal-0.002", -0.002, 0.0, 2e-7),
    ("normal-0.005", -0.005, 0.0, 2e-7),
)
MODELS = ("contact", "spoint", "fastsim", "spoint-t")


def compute(models=MODELS, drives=DRIVES, frequencies=FREQUENCIES):
    from threadpoolctl import threadpool_limits

    from kernels import default_case
    from kernels.contact.response import contact_response
    from kernels.contact.spoint_t_calibration import calibration_for

    case = default_case()
    rows = []
    with threadpool_limits(1):
        for name, g0, dg, dd in drives:
            for model in models:
                t0 = time.process_time()
                cal = calibration_for(case) if model == "spoint-t" else None
                for f in frequencies:
                    r = contact_response(case, model, f, dg, gamma0=g0, ddelta=dd, calibration=cal)
                    row = {"drive": name, **r.to_row()}
                    rows.append(row)
                print(f"{name:14s} {model:9s} {time.process_time() - t0:6.1f} s CPU", file=sys.stderr, flush=True)
    return rows


def write_csv(rows, path=CSV):
    keys = list(rows[0])
    with open(path, "w", newline="") as fh:
        fh.write(f"# kernels.contact.response.contact_response at default_case(); {platform.machine()}, "
                 f"numpy {np.__version__}; written by references/plot_contact_response.py\n")
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def read_csv(path=CSV) -> list[dict]:
    """The stored rows, numbers as floats."""
    with open(path) as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    out = []
    for r in csv.DictReader(lines):
        out.append({k: (val if k in ("drive", "model") else float(val)) for k, val in r.items()})
    return out


def first_harmonic(row, which="F2") -> complex:
    return complex(row[f"{which}_1_re"], row[f"{which}_1_im"])


def plot(rows, path=PNG):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("small-0.002", "small signal, $\\gamma_0 = -0.002$, $\\Delta\\gamma = 10^{-4}$"),
              ("case5-0.006", "case 5 stick-slip, $\\gamma_0 = -0.01$, $\\Delta\\gamma = 0.006$"),
              ("normal-0.002", "approach drive, $\\gamma_0 = -0.002$, $\\Delta\\delta = 0.2\\,\\mu$m")]
    style = {"contact": ("k", "-", "CONTACT"), "spoint": ("tab:red", "--", "SPOINT (seed K = K3/1.2)"),
             "fastsim": ("tab:green", ":", "transient FASTSIM"), "spoint-t": ("tab:blue", "-.", "SPOINT-T")}
    fig, ax = plt.subplots(2, 3, figsize=(14, 7.5), sharex=True)
    for j, (drive, title) in enumerate(panels):
        for model, (col, ls, label) in style.items():
            rs = [r for r in rows if r["drive"] == drive and r["model"] == model]
            if not rs:
                continue
            f = np.array([r["frequency"] for r in rs])
            X = np.array([(-1j * r["dgamma"]) if r["dgamma"] else (-1j * r["ddelta"] * np.exp(1j * r["phase"]))
                          for r in rs])
            H = np.array([first_harmonic(r) for r in rs]) / X
            ref = -1.0 if rs[0]["dgamma"] else 1.0  # creepage: the force opposes it; plot the lag of -H
            ax[0, j].semilogx(f, 20 * np.log10(np.abs(H)), color=col, ls=ls, label=label)
            ax[1, j].semilogx(f, np.degrees(np.angle(ref * H)), color=col, ls=ls, label=label)
        ax[0, j].set_title(title, fontsize=10)
        ax[1, j].set_xlabel("frequency (Hz)")
        ax[0, j].axvline(2167, color="0.7", lw=0.8)
        ax[1, j].axvline(2167, color="0.7", lw=0.8)
        ax[0, j].grid(True, which="both", alpha=0.3)
        ax[1, j].grid(True, which="both", alpha=0.3)
    ax[0, 0].set_ylabel("|F2,1 / input| (dB re 1 N or 1 N/m)")
    ax[1, 0].set_ylabel("phase (deg; creepage: of -H)")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Contact transfer functions at the default contact (50 km/h, dx = 0.5 mm, N = 50 kN, mu = 0.4); "
                 "grey: the 2.17 kHz wheel mode", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-plot", action="store_true")
    p.add_argument("--only-plot", action="store_true", help="redraw the PNG from the stored CSV")
    a = p.parse_args(argv)
    if a.only_plot:
        rows = read_csv()
    else:
        rows = compute()
        write_csv(rows)
    if not a.no_plot:
        plot(rows)


if __name__ == "__main__":
    main()
