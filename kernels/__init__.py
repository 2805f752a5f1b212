"""curve-squeal physics and numerics: parameters, body dynamics, contact models, time stepping.

Nothing in ``kernels`` imports ``services`` or ``sweeps``.
"""

import os as _os

_os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")  # taichi phones home otherwise

from .params import Case, ContactGeometry, Material, MODELS, STEEL, default_case  # noqa: E402
from .dynamics.greens import ExponentialGreen, RecursiveConvolution, direct_convolution  # noqa: E402
from .dynamics.wheel_modal import ModalWheel  # noqa: E402
from .dynamics.wheel_fe import default_wheel, wheel_modes  # noqa: E402
from .contact.hertz import HertzContact, hertz  # noqa: E402
from .contact.kalker import kalker_coefficients, linear_creep_forces  # noqa: E402
from .contact.friction import FrictionCurve  # noqa: E402
from .contact.friction_law import FrictionLaw  # noqa: E402
from .contact.fastsim import FastsimResult, fastsim, fastsim_transient  # noqa: E402
from .contact.contact import (ContactResult, TransientContact, contact_rolling, contact_shift,  # noqa: E402
                              hertz_window)
from .contact.global_friction import friction_curve_for, friction_curve_from_contact  # noqa: E402
from .dynamics.moving_green import WaveExpansion, frequency_grid, moving_green  # noqa: E402
from .dynamics.expfit import fit_exponentials  # noqa: E402
from .dynamics.rail_beam import BeamRail, RailPad  # noqa: E402
from .dynamics.case import Dynamics, case_dynamics  # noqa: E402
from .squeal.metrics import METRICS, lateral_force_level  # noqa: E402
from .squeal.simulate import TimeHistory, simulate  # noqa: E402
from .batch.simulate import simulate_batch  # noqa: E402
from .stability import linear_stability  # noqa: E402

__all__ = [
    "Case", "ContactGeometry", "Material", "MODELS", "STEEL", "default_case",
    "ExponentialGreen", "RecursiveConvolution", "direct_convolution", "ModalWheel", "default_wheel",
    "wheel_modes", "HertzContact", "hertz", "kalker_coefficients", "linear_creep_forces", "FrictionCurve", "FrictionLaw",
    "FastsimResult", "fastsim", "fastsim_transient", "ContactResult", "TransientContact", "contact_rolling",
    "contact_shift", "friction_curve_from_contact", "hertz_window", "WaveExpansion", "frequency_grid", "moving_green", "fit_exponentials", "BeamRail",
    "RailPad", "Dynamics", "case_dynamics", "METRICS",
    "lateral_force_level", "TimeHistory", "friction_curve_for", "simulate", "simulate_batch", "linear_stability",
]
