"""The registries of contact models and rail models: one entry per model, looked up by name.

A new contact model or rail is one new module plus one entry here; everything else (``Case``
validation, the squeal loop, the batch runner, sweeps, the store, reports) finds it through these
tables. Entries name their implementation as ``"module:attribute"`` and are imported on first use, so
this module imports nothing heavy (``kernels.params`` reads it).
"""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass


def load(path: str):
    """The object named by ``"package.module:attribute"``."""
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class ContactModel:
    """A contact model of the squeal loop.

    Parameters
    ----------
    name : str
        What ``Case.model`` and sweep specs call it.
    description : str
        One line for listings and reports.
    stepper : str
        ``"module:Class"`` of its numpy reference step in the squeal loop (:mod:`kernels.squeal.steppers`),
        the ground truth of any batch kernel.
    batch : str or None
        ``"module:function"`` of its Taichi batch runner (:mod:`kernels.batch`), None: run case by case.
    friction_curve : bool
        Whether it uses the CONTACT-derived global friction curve (:mod:`kernels.contact.global_friction`).
    lagged : bool
        Whether the dynamics reach it one step late (g(0) neglected, paper eqs. 3.1-3.2: CONTACT, FASTSIM)
        rather than through an implicit step (SPOINT, SPOINT-T).
    calibration : str or None
        ``"module:function"`` deriving its per-contact calibration from a case (cached; a sweep derives
        each once per ``Case.friction_key``, stores it and hands it on), None: it needs none.
    step_seconds : float
        Wall seconds per time step of one case on one core, default contact (measured, 2026-12-22, 2 shared
        cores: batch models per case-step in a batch; numpy models averaged over a case 5 run): the prior of
        the progress line's estimate and of the warning before a long case-by-case run.
    """

    name: str
    description: str
    stepper: str
    _: dataclasses.KW_ONLY
    batch: str | None = None
    friction_curve: bool = False
    lagged: bool = True
    calibration: str | None = None
    step_seconds: float = 5e-3


@dataclass(frozen=True)
class RailModel:
    """A rail model: where the rail's moving Green's function of a case comes from.

    Parameters
    ----------
    name : str
        What ``Case.rail_model`` calls it.
    description : str
        One line for listings and reports.
    rail : str
        ``"module:Class"`` of a :class:`kernels.dynamics.rails.Rail` with a ``for_case(case)`` constructor.
    resolves_contact_offset : bool
        Whether its Green's function depends on ``Case.rail_contact_offset`` (a rail with torsion);
        otherwise cases differing only in that offset share one set of Green's functions.
    """

    name: str
    description: str
    rail: str
    _: dataclasses.KW_ONLY
    resolves_contact_offset: bool


CONTACT_MODELS = {m.name: m for m in (
    ContactModel("spoint", "single-point contact, Hertz normal + CONTACT-derived global friction curve",
                 "kernels.squeal.steppers:SpointStepper", batch="kernels.batch.spoint:run_batch",
                 friction_curve=True, lagged=False, step_seconds=5e-7),
    ContactModel("spoint-t", "SPOINT with tangential dynamics calibrated from CONTACT's transfer function",
                 "kernels.squeal.steppers:SpointTStepper", batch="kernels.batch.spoint_t:run_batch",
                 friction_curve=True, lagged=False, calibration="kernels.contact.spoint_t_calibration:calibration_for",
                 step_seconds=6e-7),
    ContactModel("fastsim", "Kalker's FASTSIM on the Hertz ellipse, transient (with memory)",
                 "kernels.squeal.steppers:FastsimStepper", batch="kernels.batch.fastsim:run_batch",
                 step_seconds=3e-6),
    ContactModel("fastsim-steady", "Kalker's steady FASTSIM called every step (no memory)",
                 "kernels.squeal.steppers:FastsimStepper", step_seconds=2.8e-4),
    # CONTACT: 1.2 ms per step over the first 10 ms of case 5, 2-9 ms over its whole run (warm starts
    # converge slower once the stick zone moves)
    ContactModel("contact", "Kalker's CONTACT: non-Hertzian NORM + transient TANG on the half-space",
                 "kernels.squeal.steppers:ContactStepper", step_seconds=5e-3),
    ContactModel("contact-implicit", "CONTACT with the dynamics' instantaneous term g(0) in every step "
                 "(implicit coupling, Newton on F2, F3)", "kernels.squeal.steppers:ContactImplicitStepper",
                 lagged=False, step_seconds=9e-3),
    ContactModel("fastsim-implicit", "transient FASTSIM with the dynamics' instantaneous term g(0) in every "
                 "step (implicit coupling)", "kernels.squeal.steppers:FastsimImplicitStepper", lagged=False,
                 step_seconds=4.3e-4),
)}

RAIL_MODELS = {r.name: r for r in (
    RailModel("beam", "Timoshenko beams on a pad (fast; no torsion)", "kernels.dynamics.rail_beam:BeamRail",
              resolves_contact_offset=False),
    RailModel("wfe", "waveguide finite element rail on a pad (the seed's)", "kernels.dynamics.rail_wfe:WFERail",
              resolves_contact_offset=True),
)}
