r"""A wheel damper: damping added to the wheel modes it acts on.

Squeal runs on lightly damped wheel modes with two or more nodal diameters (n >= 2): their modal damping
ratio is about 1e-4 (the default wheel: ``wheel_fe.DEFAULT_DAMPING``), set by the steel and the joints, and
the measures railways fit — ring dampers in a groove of the rim, tuned absorbers bolted to the web or rim,
constrained-layer treatments of the web — raise it to 1e-3 ... 1e-2. They act on the modes that deform
the rim in its plane or out of it (n >= 2); the n = 0 and n = 1 modes couple to the axle and move the whole
rim, and a rim damper barely deforms with them. The damper is modelled as added modal damping,

.. math::
    \zeta_n \to \zeta_n + \zeta_d \quad \text{for every mode with } n \ge n_\min
    \text{ of the chosen family,}

which leaves the modes' shapes and frequencies as they are (a damper's mass is small against the rim's).
For a mode that grows at :math:`\sigma` without it, linear theory gives the growth with it as
:math:`\sigma - \zeta_d\omega_n` when the mode's shape is not changed by the coupling (the added term
:math:`2\zeta_d\omega_n\dot\eta` of the modal equation), an estimate :func:`kernels.linear_stability`
computes exactly.

Families (:data:`kernels.dynamics.wheel_modal.MODE_KINDS`): ``"axial"`` — out-of-plane modes (what
squeal excites through the lateral creep force; what web absorbers act on); ``"radial"`` — in-plane
modes, radial and circumferential (ring dampers act on both families, tuned absorbers on the one they are
tuned and oriented for); ``"all"`` — both.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import _validate as v
from ..params import DAMPER_FAMILIES
from .wheel_modal import ModalWheel

_FAMILY_KINDS = {"all": ("axial", "radial", "circumferential"), "axial": ("axial",),
                 "radial": ("radial", "circumferential")}


def damped_modes(wheel: ModalWheel, n_min: int = 2, family: str = "all") -> np.ndarray:
    """Which modes of ``wheel`` the damper acts on: bool (n_modes,).

    Parameters
    ----------
    wheel : ModalWheel
        Must know its modes' nodal diameters and kinds (``mode_n``, ``mode_kind``).
    n_min : int
        Lowest number of nodal diameters damped.
    family : str
        One of :data:`DAMPER_FAMILIES`.
    """
    v.choice("wheel_damper_family", family, DAMPER_FAMILIES)
    n_min = v.integer("wheel_damper_n_min", n_min, lo=0)
    if wheel.mode_n is None or wheel.mode_kind is None:
        raise ValueError("a wheel damper needs the wheel's nodal diameters and mode kinds (ModalWheel.mode_n "
                         "and mode_kind): this wheel's modal data has none; give them in its .npz file")
    kinds = np.array(wheel.mode_kind)
    return (wheel.mode_n >= n_min) & np.isin(kinds, _FAMILY_KINDS[family])


def with_damper(wheel: ModalWheel, zeta: float, n_min: int = 2, family: str = "all") -> ModalWheel:
    r"""``wheel`` with :math:`\zeta_d` = ``zeta`` added to the damping ratio of every mode the damper acts
    on (:func:`damped_modes`); ``zeta = 0`` returns ``wheel`` itself (the same object, so that results
    without a damper stay bitwise those of the undamped wheel)."""
    zeta = v.real("wheel_damper_zeta", zeta, lo=0.0, hi=0.2)
    which = damped_modes(wheel, n_min, family)
    if zeta == 0.0:
        return wheel
    z = wheel.damping_ratio + np.where(which, zeta, 0.0)
    return dataclasses.replace(wheel, damping_ratio=z)
