"""Write docs/wheel_receptance.png: receptance of the default FE wheel at the contact point.

Run: ``python docs/plot_wheel_receptance.py [out.png]``. Lateral H22, vertical H33 and the
lateral/vertical cross receptance |H23| (directions of kernels.dynamics.wheel_modal), from
:func:`kernels.dynamics.wheel_fe.default_wheel` (contact at the nominal rolling circle); the axial (n, 0) modes
are labelled with their number of nodal diameters.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kernels.dynamics.wheel_fe import DEFAULT_MODES_PATH, default_wheel  # noqa: E402


def plot_wheel_receptance(path=None) -> Path:
    """Plot the contact-point receptance magnitudes of the default wheel to ``path`` (PNG)."""
    path = Path(path) if path else Path(__file__).with_name("wheel_receptance.png")
    wheel = default_wheel()
    # the resonances themselves are on the grid: with damping ratios ~1e-4 the peaks are narrow
    f = np.union1d(np.geomspace(50.0, 6000.0, 4000), wheel.frequency_hz)
    H = wheel.receptance(f, directions=(2, 3))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.semilogy(f, np.abs(H[:, 0, 0]), label="lateral $|H_{22}|$")
    ax.semilogy(f, np.abs(H[:, 1, 1]), label="vertical $|H_{33}|$")
    ax.semilogy(f, np.abs(H[:, 0, 1]), label="cross $|H_{23}|$", lw=0.9)
    with np.load(DEFAULT_MODES_PATH) as d:
        n = json.loads(str(d["mode_n"]))
        kind = json.loads(str(d["mode_kind"]))
        circles = json.loads(str(d["mode_circles"]))
        sym = json.loads(str(d["mode_symmetry"]))
    for k, fk in enumerate(wheel.frequency_hz):
        if kind[k] == "axial" and circles[k] == 0 and sym[k] == "cos" and n[k] >= 2:
            ax.annotate(f"n={n[k]}", (fk, np.abs(wheel.receptance([fk], (2,))[0, 0, 0])),
                        textcoords="offset points", xytext=(3, 3), fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("frequency / Hz")
    ax.set_ylabel("receptance / (m/N)")
    ax.set_title("780 mm metro wheel (axisymmetric FE, hub clamped), contact at the rolling circle",
                 fontsize=10)
    ax.set_ylim(top=ax.get_ylim()[1] * 10)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


if __name__ == "__main__":
    print(plot_wheel_receptance(sys.argv[1] if len(sys.argv) > 1 else None))
