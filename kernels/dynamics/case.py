"""Wheel and rail dynamics of a case, as discrete Green's functions on the case's time grid.

The squeal model only ever sees two :class:`~kernels.dynamics.greens.ExponentialGreen` objects (wheel and rail,
directions (2, 3)); where they come from (FE modes, beam or waveguide rail, a test's single mode) is
decided here, once per (speed, dx, contact position, rail model) and cached.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .greens import ExponentialGreen
from ..params import Case


@dataclass(frozen=True, eq=False)
class Dynamics:
    """Discrete Green's functions of wheel and rail at the contact point, directions (2, 3).

    Both are receptance-like: displacement of the body in the direction of the force applied *to that
    body* (so the rail's function is positive definite too); see :mod:`kernels.squeal.simulate` for how they enter.
    """

    wheel: ExponentialGreen
    rail: ExponentialGreen

    def __post_init__(self):
        for name in ("wheel", "rail"):
            g = getattr(self, name)
            if not isinstance(g, ExponentialGreen):
                raise ValueError(f"Dynamics.{name} = {g!r} is not allowed: must be an ExponentialGreen")
            if g.directions != (2, 3):
                raise ValueError(f"Dynamics.{name}.directions = {g.directions} is not allowed: must be (2, 3)")
        if not np.isclose(self.wheel.dt, self.rail.dt, rtol=1e-12, atol=0):
            raise ValueError(f"Dynamics: wheel dt = {self.wheel.dt} and rail dt = {self.rail.dt} differ")

    @property
    def dt(self) -> float:
        return self.wheel.dt

    @functools.cached_property
    def total(self) -> ExponentialGreen:
        """Wheel + rail: what the contact sees (relative displacement per contact force); built once."""
        return self.wheel + self.rail

    @classmethod
    def rigid(cls, dt: float) -> "Dynamics":
        """Rigid wheel and rail (all Green's functions zero)."""
        z = ExponentialGreen(np.zeros(0, complex), np.zeros((0, 2, 2), complex), np.zeros((2, 2)), dt)
        return cls(z, z)

    def check_case(self, case: Case):
        """Refuse Green's functions computed for another time step than the case's dx / V."""
        if not np.isclose(self.dt, case.dt, rtol=1e-9, atol=0):
            raise ValueError(f"Dynamics.dt = {self.dt:.9g} s does not match the case's dt = dx / speed = "
                             f"{case.dt:.9g} s: recompute the Green's functions for this speed and dx")


@functools.lru_cache(maxsize=32)
def _case_dynamics(speed: float, dx: float, contact_offset: float, rail_model: str,
                   rail_contact_offset: float) -> Dynamics:
    from .wheel_fe import default_wheel

    dt = dx / speed
    wheel = default_wheel(contact_offset)
    if rail_model == "beam":
        from .rail_beam import BeamRail
        rail = BeamRail().moving_exponential(speed, dt)
    else:
        from .rail_wfe import WFERail
        # the rail's directions are those of the force on the rail, -F: its lateral axis points away
        # from the flange (to the field side), so a gauge-side contact lies at negative section y
        # (0.0 - x, not -x: -0.0 would be another key than the shipped default rail's 0.0)
        rail = WFERail(contact_offset=0.0 - rail_contact_offset).moving_exponential(speed, dt)
    return Dynamics(wheel.exponential(dt, (2, 3)), rail)


def case_dynamics(case: Case) -> Dynamics:
    """Default wheel (FE modes of the 780 mm wheel) and rail of ``case``, on its time grid (cached)."""
    # the beam rail does not depend on the rail contact position: do not recompute it per offset
    rail_offset = case.rail_contact_offset if case.rail_model == "wfe" else 0.0
    return _case_dynamics(case.speed, case.dx, case.contact_offset, case.rail_model, rail_offset)
