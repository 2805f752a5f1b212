"""Shared test settings, and small analytic body models for the squeal-model tests."""

import os

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("CURVE_SQUEAL_TI_DEBUG", "1")  # Taichi kernels bounds-checked in tests

import numpy as np

from kernels import ModalWheel
from kernels.dynamics.case import Dynamics
from kernels.contact.friction import FrictionCurve
from kernels.contact.hertz import hertz


def hertz_of(case):
    return hertz(case.geometry.A, case.geometry.B, case.preload, case.material.G, case.material.nu)


def kalker_curve(case):
    """Rising, saturating simplified-theory curve of the case's contact (no falling branch)."""
    return FrictionCurve.kalker_simplified(hertz_of(case), case.speed, case.mu, case.material.nu)


def one_mode_dynamics(case, phi3, phi2=0.15, f_wheel=2000.0, zeta=1e-3):
    """One wheel mode (lateral phi2, vertical phi3, kg^-1/2) on a one-mode vertical rail (1856 Hz, 50 kg).

    With saturated (constant) friction this is the smallest system with the mode-coupling instability:
    the friction force couples the normal dynamics into the wheel mode, and the coupled stiffness is
    non-symmetric only when phi2 * phi3 != 0.
    """
    wheel = ModalWheel([f_wheel], [zeta], [[0.0, phi2, phi3]]).exponential(case.dt)
    rail = ModalWheel([1856.0], [0.02], [[0.0, 0.0, 1 / np.sqrt(50.0)]]).exponential(case.dt)
    return Dynamics(wheel, rail)
