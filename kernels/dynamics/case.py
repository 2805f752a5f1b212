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
def _case_dynamics(key: tuple) -> Dynamics:
    from .rails import rail_for
    from .wheel_damper import with_damper
    from .wheel_fe import default_wheel

    rail_model, dx, speed, contact_offset, rail_contact_offset, (pad_modulus, pad_loss), damper, *own = key
    case = Case(rail_model=rail_model, dx=dx, speed=speed, contact_offset=contact_offset,
                rail_contact_offset=rail_contact_offset, pad_modulus=pad_modulus, pad_loss_factor=pad_loss)
    dt = case.dt
    rail = rail_for(case).moving_exponential(speed, dt)
    if own:  # a wheel section file (kernels.dynamics.wheel_section)
        from .wheel_section import case_wheel
        wheel = case_wheel(own[0], contact_offset)
    else:
        wheel = default_wheel(contact_offset)
    if damper:
        wheel = with_damper(wheel, *damper)
    return Dynamics(wheel.exponential(dt, (2, 3)), rail)


def case_dynamics(case: Case) -> Dynamics:
    """The case's wheel (FE modes of the default 780 mm wheel or of its section file, with the case's wheel
    damper) and the case's rail on its time grid; one object per :attr:`kernels.params.Case.dynamics_key`
    (cached in memory; the rail's Green's function and an own wheel's modes on disk)."""
    return _case_dynamics(case.dynamics_key)


def prepare_dynamics(case: Case) -> bool:
    """Compute (or read) what the Green's functions of ``case`` need and cache it on disk, so that
    :func:`case_dynamics` is served from the cache in any process afterwards. Returns whether anything had
    to be computed. A sweep runs this once per dynamics key (as dask tasks) before the cases."""
    if dynamics_ready(case):
        return False
    from .rails import rail_for

    rail = rail_for(case)
    rail.prepare()
    rail.moving_exponential(case.speed, case.dt)
    return True


def prepare_rail(case: Case) -> None:
    """The speed-independent part of the case's rail (the waveguide's wave solutions), computed and cached
    once per rail: run it before the per-speed :func:`prepare_dynamics` of many speeds."""
    from .rails import rail_for

    rail_for(case).prepare()


def dynamics_ready(case: Case) -> bool:
    """Whether :func:`case_dynamics` of ``case`` needs no computation of the rail's Green's function
    (shipped or in the disk cache, where every computed one is written); the wheel's modes are shipped
    and their recursion costs milliseconds."""
    from .rails import rail_for

    return rail_for(case).is_ready(case.speed, case.dt)
