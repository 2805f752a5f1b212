"""Model parameters as frozen dataclasses, SI units throughout.

Only independent inputs are stored; derived quantities (shear modulus, time step, half-curvatures ...)
are properties, so nothing is stored twice. Every constructor validates its fields and raises
``ValueError`` naming the field, the value and what is allowed.

Default values are the seed's (Zenzerovic, Pieringer, Kropp, "Towards an engineering model for curve
squeal") where it gives them; the others are assumptions, marked ``(assumption)`` below.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass, field

from . import _validate as v
from . import registry
from .errors import InputFileMissing

KMH = 1.0 / 3.6  # m/s per km/h
#: the shipped wheel (kernels/data/wheel_c20_modes.npz); Case.wheel may name a section file instead
DEFAULT_WHEEL = "c20"
#: Case.traction_curve of a case whose SPOINT curve is derived from CONTACT (the default; else a CSV's path)
DERIVED_CURVE = "contact"
#: the seed's default impulse: 100 N for one step at the seed's 50 km/h and dx = 0.5 mm, N s
DEFAULT_SEED_IMPULSE = 100.0 * 0.5e-3 / (50.0 * KMH)
#: the seed's rail pad (kernels.dynamics.rail_beam.RailPad): Young's modulus, Pa, and loss factor
SEED_PAD_MODULUS, SEED_PAD_LOSS_FACTOR = 4.8e6, 0.25
#: which wheel modes a damper acts on (:mod:`kernels.dynamics.wheel_damper`)
DAMPER_FAMILIES = ("all", "axial", "radial")
#: how a case's run ends (kernels.squeal.state)
RUN_UNTIL = ("decided", "duration")
#: what is computed for a case: the time loop (``"time"``, :func:`kernels.simulate`) or the loop linearised
#: about steady rolling (``"linear"``, :func:`kernels.linear_stability`: a sweep's pre-screen)
ANALYSES = ("time", "linear")

#: contact models of the time-domain squeal model (:data:`kernels.registry.CONTACT_MODELS`)
MODELS = tuple(registry.CONTACT_MODELS)
#: rail models (:data:`kernels.registry.RAIL_MODELS`)
RAIL_MODELS = tuple(registry.RAIL_MODELS)
#: local friction laws (:class:`kernels.contact.friction_law.FrictionLaw`)
FRICTION_LAWS = ("coulomb", "linear", "rational", "exponential")
#: contact models that take a falling friction law so far (issue 28, first slice): SPOINT through its global
#: curve derived from CONTACT with the law, CONTACT with the law per element
FRICTION_LAW_MODELS = ("spoint", "contact", "contact-implicit")
#: contact models that take friction memory (``Case.friction_memory`` > 0): CONTACT per element
#: (:meth:`kernels.contact.friction_law.FrictionLaw.relax`), SPOINT on its global curve's level
#: (:class:`kernels.squeal.steppers.SpointStepper`; numpy only, the batch kernel refuses it)
FRICTION_MEMORY_MODELS = ("spoint", "contact", "contact-implicit")


def _field(default, units: str, long_name: str):
    """A dataclass field with its ``units`` and ``long_name`` (what the store writes on the variable)."""
    return field(default=default, metadata={"units": units, "long_name": long_name})


def _floats(obj):
    """Store every float field of a frozen dataclass as a Python float (an int or numpy scalar otherwise
    makes another case key); strings and bools in float fields were refused by the checks before."""
    for f in dataclasses.fields(obj):
        if f.type in ("float", float):
            object.__setattr__(obj, f.name, float(getattr(obj, f.name)))


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material.

    Parameters
    ----------
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson's ratio, in [0, 0.5).
    rho : float
        Density, kg/m^3.
    """

    E: float = _field(207e9, "Pa", "Young's modulus of wheel and rail")
    nu: float = _field(0.3, "1", "Poisson's ratio of wheel and rail")
    rho: float = _field(7860.0, "kg/m3", "density of wheel and rail")

    def __post_init__(self):
        # solids from rubber (rail pads: 4.8 MPa) to diamond, so a modulus in GPa or MPa given for Pa
        # fails here instead of as an unsolvable case; densities up to osmium's
        v.real("Material.E", self.E, lo=1e5, hi=1.2e12)
        v.real("Material.nu", self.nu, lo=0.0, hi=0.5, hi_open=True)
        v.real("Material.rho", self.rho, lo=0.0, lo_open=True, hi=2.3e4)
        _floats(self)

    @property
    def G(self) -> float:
        """Shear modulus G = E / (2 (1 + nu)), Pa."""
        return self.E / (2.0 * (1.0 + self.nu))


#: wheel and rail steel of the seed (E = 207 GPa, nu = 0.3, rho = 7860 kg/m^3)
STEEL = Material()


@dataclass(frozen=True)
class ContactGeometry:
    """Principal radii at the wheel/rail contact point, m.

    Parameters
    ----------
    wheel_radius : float
        Rolling radius of the wheel (780 mm wheel: 0.39 m, seed).
    rail_crown_radius : float
        Transverse radius of the rail head at the contact point (0.3 m, assumption: BV50 crown).
    wheel_profile_radius : float
        Transverse radius of the wheel tread, positive convex; ``inf`` for a conical tread (assumption).
    """

    wheel_radius: float = _field(0.39, "m", "wheel rolling radius")
    rail_crown_radius: float = _field(0.30, "m", "rail head transverse radius")
    wheel_profile_radius: float = _field(math.inf, "m", "wheel tread transverse radius")

    def __post_init__(self):
        # up to roller-rig sizes; a rail crown flatter than 100 m is a flat head (wheel_profile_radius inf)
        v.real("ContactGeometry.wheel_radius", self.wheel_radius, lo=0.0, lo_open=True, hi=5.0)
        v.real("ContactGeometry.rail_crown_radius", self.rail_crown_radius, lo=0.0, lo_open=True, hi=100.0)
        if not (self.wheel_profile_radius == math.inf or self.wheel_profile_radius > 0):
            v.real("ContactGeometry.wheel_profile_radius", self.wheel_profile_radius, lo=0.0, lo_open=True)
        if self.B <= 0:
            raise ValueError("ContactGeometry: lateral half-curvature B must be > 0")
        _floats(self)

    @property
    def A(self) -> float:
        """Half-curvature in the rolling direction, A = 1/(2 R_wheel), 1/m."""
        return 0.5 / self.wheel_radius

    @property
    def B(self) -> float:
        """Lateral half-curvature, B = 1/(2 R_crown) + 1/(2 R_profile), 1/m."""
        return 0.5 / self.rail_crown_radius + 0.5 / self.wheel_profile_radius


@dataclass(frozen=True)
class Case:
    """One time-domain squeal simulation.

    Sign convention (used by every contact model): ``F1, F2`` are the tangential forces *on the wheel*,
    ``F3 >= 0`` the compressive normal force; creepages are Kalker's, the rigid slip velocity of the
    wheel relative to the rail divided by ``speed``, so in steady rolling ``F2 = -mu(gy V) F3 sign(gy)``.

    Parameters
    ----------
    speed : float
        Rolling speed V, m/s (seed: 50 km/h).
    dx : float
        Element / rolling step length, m (seed: 0.5 mm); the time step is ``dx / speed``.
    preload : float
        Static normal load on the wheel, N (assumption: 50 kN, a metro wheel load).
    gx, gy : float
        Longitudinal and lateral creepage, -.  Seed case 5: ``gy = -0.01``.
    gw : float
        Spin creepage, 1/m.
    mu : float
        Friction coefficient at zero slip (Coulomb's, or the static one of a falling law), -. Seed case 5: 0.4.
    duration : float
        The cap of the simulated time, s: a case runs until its state is decided (decaying, limit cycle,
        irregular; :mod:`kernels.squeal.state`) and then for its analysis window, at most ``duration``
        (default 3 s: every case of the shipped specs decides within it; the paper's fixed 0.5 s reports the
        growth phase of slowly growing cases).
    run_until : str
        ``"decided"`` (default): stop once the state is decided and the analysis window after it is done;
        ``"duration"``: run the whole ``duration`` and classify at the end (the paper's fixed-time protocol).
    model : str
        Contact model, one of ``MODELS``.
    contact_offset : float
        Lateral position of the contact point on the wheel tread, from the nominal rolling circle,
        positive towards the flange, m.
    rail_contact_offset : float
        Lateral position of the contact point on the rail head from its centre line, positive towards
        the gauge side, m (the wheel's flange side, so a centred wheelset, whose nominal rolling circle
        runs over the rail centre line, has ``rail_contact_offset = contact_offset``); within the
        BV50-like head, +-35 mm. Only the waveguide rail resolves it (the beam rail has no torsion).
    rail_model : str
        ``"wfe"`` (default: the seed's waveguide FE rail, :class:`kernels.dynamics.rail_wfe.WFERail`; its Green's
        function is shipped for the seed's speed and dx, computed and cached once elsewhere) or ``"beam"``
        (Timoshenko beams on a pad: fast, the cross-check).
    tangential_stiffness_factor : float
        SPOINT: tangential contact stiffness / normal contact stiffness (seed: 1.2, after [12]).
    seed_impulse : float
        Lateral impulse added to the contact force in the first step, N s (the force ``seed_impulse / dt``
        for one step): the static start is an exact equilibrium, and an unstable equilibrium needs a seed to
        leave it. An impulse, not a force, so that the start of the growth does not move with the step
        (a force for one step is an impulse proportional to dt: halving dx started it 6 dB lower).
        Default 3.6e-3 N s = 100 N for the default step of 36 us (0.5 % of the default creep force); 0 for
        none.
    pad_modulus : float
        Young's modulus of the rail pad, Pa (seed: 4.8 MPa, a soft pad: 84 MN/m^2 per metre of rail
        vertically under the beam's 140 mm wide, 10 mm thick layer; stiff pads are 10-100x that), both rails
        (:class:`kernels.dynamics.rail_beam.RailPad`). Its rail-on-pad resonances move as
        sqrt(s / m'), s the pad stiffness per length, m' the rail mass per length.
    pad_loss_factor : float
        Loss factor of the rail pad at its rail-on-pad resonance, in [0, 2] (seed: 0.25).
    wheel_damper_zeta : float
        Damping ratio a wheel damper adds to the wheel modes it acts on, -, in [0, 0.2]; 0 (default): no
        damper. The default wheel's n >= 2 modes have 1e-4 of their own; ring dampers and tuned absorbers
        give 1e-3 ... 1e-2 (:mod:`kernels.dynamics.wheel_damper`).
    wheel_damper_n_min : int
        Lowest number of nodal diameters the damper acts on (default 2: the squealing modes; n = 0, 1 move
        the whole rim with the axle).
    wheel_damper_family : str
        Which modes of n >= ``wheel_damper_n_min`` it acts on: ``"all"`` (default), ``"axial"``
        (out of plane) or ``"radial"`` (in plane, radial and circumferential).
    wheel : str
        The wheel: ``"c20"`` (default, the shipped 780 mm wheel) or the path of a wheel section file
        (:mod:`kernels.dynamics.wheel_section`; checked when a sweep's spec is read and when the case's
        dynamics are built, its FE modes solved once per file content and cached). Its bytes, not its
        path, enter the case key.
    material : Material
        Wheel and rail material (identical bodies).
    geometry : ContactGeometry
        Radii at the contact.
    friction_law : str
        Local friction law of the contact elements, one of ``FRICTION_LAWS``: ``"coulomb"`` (default,
        constant ``mu``) or a falling law mu(s) = mu_k + (mu - mu_k) f(s/v) of the slip
        velocity s (:class:`kernels.contact.friction_law.FrictionLaw`); models ``FRICTION_LAW_MODELS``.
    mu_kinetic : float
        mu_k = mu(s -> infinity), -; the default NaN means "not given" and is replaced by ``mu`` (no fall),
        so a constructed Case always holds a number. ``"coulomb"`` has no kinetic level: it is set to ``mu``
        there (with ``friction_velocity`` set to 1.0), so Coulomb cases have one identity.
    friction_velocity : float
        v, slip velocity at which the falling part is halved, m/s (default 1.0).
    friction_memory : float
        Friction memory distance d_c, m, >= 0 (default 0: no memory): the coefficient relaxes towards the
        law's mu(s) over a slid distance d_c (:meth:`kernels.contact.friction_law.FrictionLaw.relax`);
        models ``FRICTION_MEMORY_MODELS``, a falling law only (a constant law has nothing to remember), and
        not with ``analysis = "linear"`` (the linearisation has no memory state yet).
    friction_memory_velocity : float
        Background slip velocity s_0 of the memory, m/s, >= 0 (default 0.01, Vollebregt's CONTACT
        ``mem_s0``): below it the relaxation does not slow further. Used only with a memory.
    friction_amplitude2, friction_velocity2 : float
        The second term of a two-term law (CONTACT's second term, :class:`kernels.contact.friction_law.FrictionLaw`
        ``terms``): amplitude a_2 (-, in [-2, 2]) and halving velocity v_2 (m/s, default 1.0) of
        mu(s) = mu_k + a_1 f(s/v_1) + a_2 f_2(s/v_2), with a_1 = mu - mu_k - a_2 and v_1 = ``friction_velocity``
        (so ``mu`` stays mu at zero slip); default a_2 = 0: the one-term law (both fields then out of the case
        key). ``"coulomb"`` has no second term: a_2 is set to 0 there, v_2 to 1.0 wherever a_2 = 0.
    traction_curve : str
        SPOINT's global friction curve as a measured traction curve: the path of a CSV of slip velocity
        (m/s) or creepage against traction coefficient (:func:`kernels.contact.friction_fit.read_traction_curve`;
        :func:`kernels.contact.global_friction.friction_curve_from_traction`), used instead of the curve derived
        from CONTACT; ``"contact"`` (default, ``DERIVED_CURVE``): derived. Model ``"spoint"`` with
        ``friction_law = "coulomb"`` only (the curve is the whole friction model), and ``mu`` must be the
        curve's largest traction coefficient (checked where the curve is read, before the case runs). Its
        bytes, not its path, enter the case key.
    analysis : str
        What is computed, one of ``ANALYSES``: ``"time"`` (default) runs the time loop; ``"linear"`` gives
        the growth rate, frequency and wheel mode of the least stable root of the loop with contact model
        ``model`` linearised about steady rolling (:func:`kernels.linear_stability`; a sweep's
        ``[prescreen]``): no time-domain metric, no squeal verdict. ``duration``, ``run_until`` and
        ``seed_impulse`` do not enter it.
    """

    speed: float = _field(50.0 * KMH, "m/s", "rolling speed V")
    dx: float = _field(0.5e-3, "m", "rolling step length (time step dx / V)")
    preload: float = _field(50e3, "N", "static normal load")
    gx: float = _field(0.0, "1", "longitudinal creepage")
    gy: float = _field(-0.01, "1", "lateral creepage")
    gw: float = _field(0.0, "1/m", "spin creepage")
    mu: float = _field(0.4, "1", "friction coefficient at zero slip (Coulomb's for a constant law)")
    duration: float = _field(3.0, "s", "cap of the simulated time")
    run_until: str = _field("decided", "1", "how a run ends: once its state is decided, or at its duration")
    model: str = _field("spoint", "1", "contact model")
    contact_offset: float = _field(0.0, "m", "lateral contact position on the tread from the rolling circle")
    rail_contact_offset: float = _field(0.0, "m", "lateral contact position on the rail head from its centre "
                                        "line, positive towards the gauge side")
    rail_model: str = _field("wfe", "1", "rail model")
    tangential_stiffness_factor: float = _field(1.2, "1", "SPOINT tangential over normal contact stiffness")
    seed_impulse: float = _field(DEFAULT_SEED_IMPULSE, "N s", "initial lateral impulse on the contact")
    pad_modulus: float = _field(SEED_PAD_MODULUS, "Pa", "Young's modulus of the rail pad")
    pad_loss_factor: float = _field(SEED_PAD_LOSS_FACTOR, "1", "loss factor of the rail pad")
    wheel_damper_zeta: float = _field(0.0, "1", "damping ratio added by the wheel damper")
    wheel_damper_n_min: int = _field(2, "1", "lowest number of nodal diameters the wheel damper acts on")
    wheel_damper_family: str = _field("all", "1", "wheel mode family the wheel damper acts on")
    wheel: str = _field(DEFAULT_WHEEL, "1", "wheel: the shipped default or a wheel section file")
    material: Material = field(default_factory=Material)
    geometry: ContactGeometry = field(default_factory=ContactGeometry)
    friction_law: str = _field("coulomb", "1", "local friction law")
    mu_kinetic: float = _field(math.nan, "1", "kinetic friction coefficient (at large slip velocity)")
    friction_velocity: float = _field(1.0, "m/s", "slip velocity halving the falling friction")
    friction_memory: float = _field(0.0, "m", "friction memory distance")
    friction_memory_velocity: float = _field(0.01, "m/s", "background slip velocity of the friction memory")
    friction_amplitude2: float = _field(0.0, "1", "amplitude of the second term of the local friction law")
    friction_velocity2: float = _field(1.0, "m/s", "slip velocity halving the second term of the local friction "
                                       "law")
    analysis: str = _field("time", "1", "what is computed: the time loop, or the loop linearised about steady "
                           "rolling")
    traction_curve: str = _field(DERIVED_CURVE, "1", "SPOINT's global friction curve: a measured traction curve "
                                 "file, or 'contact' (derived from CONTACT)")

    def __post_init__(self):
        # physical ranges: a value outside them is a unit slip or a typo, and would otherwise fail (or
        # run for days) only after the sweep started
        v.real("Case.speed", self.speed, lo=0.0, lo_open=True, hi=150.0)  # m/s: 540 km/h
        # a step longer than about half the default contact (2a = 10.5 mm) cannot resolve it
        v.real("Case.dx", self.dx, lo=1e-6, hi=5e-3)
        v.real("Case.preload", self.preload, lo=0.0, lo_open=True, hi=1e6)  # N: 5x a heavy-haul wheel load
        v.real("Case.gx", self.gx, lo=-1.0, hi=1.0)
        v.real("Case.gy", self.gy, lo=-1.0, hi=1.0)
        v.real("Case.gw", self.gw, lo=-50.0, hi=50.0)  # 1/m: flange contact gives ~2.5
        # mu = 0: no creep force, no friction curve to derive
        v.real("Case.mu", self.mu, lo=0.0, lo_open=True, hi=2.0)
        # s: a minute of curving at 50 km/h is 830 m of curve; the step count has its own cap in sweeps
        v.real("Case.duration", self.duration, lo=0.0, lo_open=True, hi=60.0)
        v.choice("Case.model", self.model, MODELS)
        v.choice("Case.run_until", self.run_until, RUN_UNTIL)
        # the tread of the default wheel profile (kernels.dynamics.wheel_profile.WheelProfile().tread)
        v.real("Case.contact_offset", self.contact_offset, lo=-0.065, hi=0.035)
        # half the head width of the default rail section (kernels.dynamics.rail_section.RailSection().head_width)
        v.real("Case.rail_contact_offset", self.rail_contact_offset, lo=-0.035, hi=0.035)
        v.choice("Case.rail_model", self.rail_model, RAIL_MODELS)
        v.real("Case.tangential_stiffness_factor", self.tangential_stiffness_factor, lo=0.0, lo_open=True,
               hi=10.0)
        # a perturbation, not a load: its one-step force at most the preload
        v.real("Case.seed_impulse", self.seed_impulse, lo=-float(self.preload) * self.dx / self.speed,
               hi=float(self.preload) * self.dx / self.speed)
        # Pa: a foam under-sleeper pad is ~1 MPa, a stiff studded pad ~100 MPa in this layer model
        v.real("Case.pad_modulus", self.pad_modulus, lo=1e5, hi=1e9)
        v.real("Case.pad_loss_factor", self.pad_loss_factor, lo=0.0, hi=2.0)
        v.real("Case.wheel_damper_zeta", self.wheel_damper_zeta, lo=0.0, hi=0.2)
        n_min = self.wheel_damper_n_min
        if isinstance(n_min, float) and n_min.is_integer():  # a spec's numbers arrive as floats
            n_min = int(n_min)
        object.__setattr__(self, "wheel_damper_n_min", v.integer("Case.wheel_damper_n_min", n_min, lo=0, hi=20))
        v.choice("Case.wheel_damper_family", self.wheel_damper_family, DAMPER_FAMILIES)
        if self.wheel != DEFAULT_WHEEL:
            if not isinstance(self.wheel, str) or not self.wheel:
                raise ValueError(f"Case.wheel = {self.wheel!r} is not allowed: must be {DEFAULT_WHEEL!r} or the "
                                 "path of a wheel section file (TOML)")
            # its contents are checked where the wheel is built (kernels.dynamics.wheel_section.read_section:
            # a sweep's spec does it for every wheel before the store) -- params stays below the FE wheel
            if not os.path.isfile(self.wheel):
                raise InputFileMissing(f"Case.wheel = {self.wheel!r} is not allowed: no such file; must be "
                                       f"{DEFAULT_WHEEL!r} or the path of a wheel section file (TOML, e.g. a copy of "
                                       "kernels/data/wheel_c20_section.toml)")
        if not isinstance(self.material, Material):
            raise ValueError(f"Case.material = {self.material!r} is not allowed: must be a Material")
        if not isinstance(self.geometry, ContactGeometry):
            raise ValueError(f"Case.geometry = {self.geometry!r} is not allowed: must be a ContactGeometry")
        v.choice("Case.friction_law", self.friction_law, FRICTION_LAWS)
        if self.friction_law == "coulomb":
            # no kinetic level, no velocity: one identity for every Coulomb case (sweeps may cross the axes)
            object.__setattr__(self, "mu_kinetic", float(self.mu))
            object.__setattr__(self, "friction_velocity", 1.0)
        elif isinstance(self.mu_kinetic, float) and math.isnan(self.mu_kinetic):
            object.__setattr__(self, "mu_kinetic", float(self.mu))
        v.real("Case.mu_kinetic", self.mu_kinetic, lo=0.0, lo_open=True, hi=2.0)
        v.real("Case.friction_velocity", self.friction_velocity, lo=0.0, lo_open=True, hi=150.0)
        # m: Vollebregt's examples use 0.1-10 mm; a metre is a unit slip
        v.real("Case.friction_memory", self.friction_memory, lo=0.0, hi=1.0)
        v.real("Case.friction_memory_velocity", self.friction_memory_velocity, lo=0.0, hi=150.0)
        v.real("Case.friction_amplitude2", self.friction_amplitude2, lo=-2.0, hi=2.0)
        v.real("Case.friction_velocity2", self.friction_velocity2, lo=0.0, lo_open=True, hi=150.0)
        if self.friction_law == "coulomb":  # no second term either (as mu_kinetic above)
            object.__setattr__(self, "friction_amplitude2", 0.0)
        if self.friction_amplitude2 == 0:  # no second term: one identity, whatever its velocity
            object.__setattr__(self, "friction_velocity2", 1.0)
        falling = self.friction_law != "coulomb" and (self.mu_kinetic != self.mu or self.friction_amplitude2 != 0)
        if self.friction_memory != 0 and falling:  # a constant law has nothing to remember
            if self.model not in FRICTION_MEMORY_MODELS:
                raise ValueError(f"Case.friction_memory = {self.friction_memory!r} is not allowed with model "
                                 f"{self.model!r}: friction memory is built for models "
                                 f"{list(FRICTION_MEMORY_MODELS)} (issue 28); use friction_memory = 0")
            if self.analysis != "time":
                raise ValueError(f"Case.friction_memory = {self.friction_memory!r} is not allowed with analysis "
                                 f"{self.analysis!r}: the linearisation (kernels.stability) has no memory state; "
                                 "use analysis = 'time' or friction_memory = 0")
        if falling and self.model not in FRICTION_LAW_MODELS:
            raise ValueError(f"Case.friction_law = {self.friction_law!r} is not allowed with model "
                             f"{self.model!r}: a falling law is built for models {list(FRICTION_LAW_MODELS)} so "
                             "far (issue 28)")
        object.__setattr__(self, "mu_kinetic", float(self.mu_kinetic))
        if self.friction_amplitude2 != 0:  # the law's own checks (mu(s) > 0), named as the Case's fields
            try:
                self.local_friction
            except ValueError as e:
                raise ValueError(f"Case.friction_amplitude2 = {self.friction_amplitude2!r} is not allowed with mu = "
                                 f"{self.mu!r}, mu_kinetic = {self.mu_kinetic!r}: {e}") from None
        if self.traction_curve != DERIVED_CURVE:
            if not isinstance(self.traction_curve, str) or not os.path.isfile(self.traction_curve):
                raise InputFileMissing(f"Case.traction_curve = {self.traction_curve!r} is not allowed: no such file; "
                                       f"must be {DERIVED_CURVE!r} (the curve derived from CONTACT) or the path of a "
                                       "traction-curve CSV (header slip_velocity,traction or creepage,traction)")
            # its contents are read where the curve is built (kernels.contact.global_friction), not here:
            # params stays below CONTACT
            if self.model != "spoint":
                raise ValueError(f"Case.traction_curve = {self.traction_curve!r} is not allowed with model "
                                 f"{self.model!r}: a measured curve is SPOINT's global friction curve (model 'spoint')")
            if self.friction_law != "coulomb":
                raise ValueError(f"Case.traction_curve = {self.traction_curve!r} is not allowed with friction_law = "
                                 f"{self.friction_law!r}: the measured curve is the whole friction model of SPOINT; "
                                 "a local law's curve is derived from CONTACT (give one or the other)")
        # every model has a linearisation (kernels.stability.LINEAR_MODELS; a spec's [prescreen] checks it)
        v.choice("Case.analysis", self.analysis, ANALYSES)
        _floats(self)
        if self.duration < 2 * self.dt:
            raise ValueError(f"Case.duration = {self.duration!r} is not allowed: must cover at least two "
                             f"time steps (dt = dx / speed = {self.dt:g} s)")

    @property
    def dt(self) -> float:
        """Time step dt = dx / V, s."""
        return self.dx / self.speed

    @property
    def seed_force(self) -> float:
        """The seed's force in the first step, ``seed_impulse / dt``, N."""
        return self.seed_impulse / self.dt

    @property
    def n_steps(self) -> int:
        """Number of time steps, round(duration / dt)."""
        return int(round(self.duration / self.dt))

    def replace(self, **changes) -> "Case":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def hertz(self):
        """The Hertz contact at the preload (:func:`kernels.contact.hertz.hertz` of the case's radii,
        load and material): the static state every contact model starts from."""
        from .contact.hertz import hertz

        g, m = self.geometry, self.material
        return hertz(g.A, g.B, self.preload, m.G, m.nu)

    # -- identity: what a derived quantity depends on ------------------------------------------------
    @property
    def dynamics_key(self) -> tuple:
        """(rail_model, dx, speed, contact_offset, rail_contact_offset, pad, wheel_damper): the inputs of
        the case's wheel and rail Green's functions (:func:`kernels.dynamics.case.case_dynamics`);
        ``rail_contact_offset`` is 0.0 for a rail that does not resolve it
        (:data:`kernels.registry.RAIL_MODELS`), so such cases share one set; ``pad`` is (pad_modulus,
        pad_loss_factor); ``wheel_damper`` is (zeta, n_min, family), ``()`` without a damper. Cases with
        equal keys share their dynamics."""
        resolves = registry.RAIL_MODELS[self.rail_model].resolves_contact_offset
        damper = ((self.wheel_damper_zeta, self.wheel_damper_n_min, self.wheel_damper_family)
                  if self.wheel_damper_zeta > 0 else ())
        key = (self.rail_model, self.dx, self.speed, self.contact_offset,
               self.rail_contact_offset if resolves else 0.0, (self.pad_modulus, self.pad_loss_factor), damper)
        return key if self.wheel == DEFAULT_WHEEL else key + (self.wheel_identity,)

    @property
    def wheel_identity(self) -> tuple:
        """``()`` for the default wheel, else (digest, path): what the wheel is (its file's bytes,
        :func:`wheel_digest`) and where to read it."""
        if self.wheel == DEFAULT_WHEEL:
            return ()
        return (wheel_digest(self.wheel), str(self.wheel))

    @property
    def uses_traction_curve(self) -> bool:
        """True when SPOINT's global curve is the measured ``traction_curve`` file, not derived from CONTACT."""
        return self.traction_curve != DERIVED_CURVE

    @property
    def local_friction(self):
        """The case's local friction law, a :class:`kernels.contact.friction_law.FrictionLaw`."""
        return _friction_law(self.friction_law, self.mu, self.mu_kinetic, self.friction_velocity,
                             self.friction_memory, self.friction_amplitude2, self.friction_velocity2,
                             self.friction_memory_velocity)

    @property
    def curve_friction(self):
        """The local law the case's global friction curve is derived from: :attr:`local_friction` without
        its memory (SPOINT relaxes its global curve itself, :class:`kernels.squeal.steppers.SpointStepper`,
        so the memory must not enter the curve too; cases differing only in memory share one curve)."""
        return _friction_law(self.friction_law, self.mu, self.mu_kinetic, self.friction_velocity, 0.0,
                             self.friction_amplitude2, self.friction_velocity2)

    @property
    def friction_key(self) -> tuple:
        """(mu, A, B, preload, G, nu, speed, dx), and the local law's key
        (:attr:`kernels.contact.friction_law.FrictionLaw.key`) appended when it is not constant: the inputs
        of the case's global friction curve (:mod:`kernels.contact.global_friction`); cases with equal keys
        share one curve, and Coulomb cases keep the key they had before falling friction. With a measured
        ``traction_curve`` ``("traction_curve", digest)`` (:func:`wheel_digest` of the file) is appended
        instead. The law is :attr:`curve_friction` (no memory): a memory case has the key of its case
        without memory."""
        g, m = self.geometry, self.material
        key = (self.mu, g.A, g.B, self.preload, m.G, m.nu, self.speed, self.dx)
        if self.uses_traction_curve:  # a measured curve: what the file is (its bytes)
            return key + (("traction_curve", wheel_digest(self.traction_curve)),)
        law = self.curve_friction
        return key if law.is_constant else key + (law.key,)


def _stat(path) -> tuple:
    st = os.stat(path)
    return (os.path.abspath(path), st.st_mtime_ns, st.st_size)


def wheel_digest(path) -> str:
    """SHA-256 (16 hex digits) of a case's input file's bytes (a wheel section file, a traction curve):
    what the file is, wherever it lies; read once per file state (every case of a sweep asks)."""
    return _digest(_stat(path))


@functools.lru_cache(maxsize=64)
def _digest(stat: tuple) -> str:
    with open(stat[0], "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:16]


@functools.lru_cache(maxsize=1024)
def _friction_law(kind, mu_static, mu_kinetic, velocity, memory_distance, amplitude2=0.0, velocity2=1.0,
                  memory_velocity=0.01):
    """:class:`kernels.contact.friction_law.FrictionLaw` cached by value (it is immutable): its validation
    ran for every case on every ``friction_key`` (issue 32: 0.03-0.07 s of a 1000-case batch). A second
    term (``amplitude2`` != 0) makes the two-term law with a_1 = mu_static - mu_kinetic - amplitude2."""
    from .contact.friction_law import FrictionLaw

    if amplitude2 == 0.0:
        return FrictionLaw(kind, mu_static, mu_kinetic, velocity, memory_distance, memory_velocity)
    terms = ((mu_static - mu_kinetic - amplitude2, velocity), (amplitude2, velocity2))
    return FrictionLaw(kind, mu_static, mu_kinetic, velocity, memory_distance, memory_velocity, terms=terms)


# -- case identity: the flat record the store and the specs use, and the case key -----------------------

def _sub_tables() -> dict:
    """Case fields holding a parameter dataclass: name -> class (``material``, ``geometry``)."""
    return {"material": Material, "geometry": ContactGeometry}


def case_record(case: Case) -> dict:
    """All parameters of ``case`` as one flat mapping: Case fields, ``material_*`` and ``geometry_*``."""
    rec = {}
    for f in dataclasses.fields(case):
        val = getattr(case, f.name)
        if dataclasses.is_dataclass(val):
            for g in dataclasses.fields(val):
                rec[f"{f.name}_{g.name}"] = getattr(val, g.name)
        else:
            rec[f.name] = val
    return rec


def case_from_record(rec: dict) -> Case:
    """Inverse of :func:`case_record` (extra keys are ignored; numpy scalars become Python scalars). A Case
    field missing from ``rec`` takes its default: a record written before the field existed (an older
    store) ran with what the default is (a field is only ever added with the default that keeps the old
    physics: no damper, the seed's pad)."""
    def plain(x):
        return x.item() if hasattr(x, "item") and not isinstance(x, (str, bytes)) else x

    subs = _sub_tables()
    kw = {f.name: plain(rec[f.name]) for f in dataclasses.fields(Case) if f.name not in subs and f.name in rec}
    for name, cls in subs.items():
        kw[name] = cls(**{g.name: plain(rec[f"{name}_{g.name}"]) for g in dataclasses.fields(cls)})
    return Case(**kw)


#: options added to Case after stores existed: (fields, whether a case leaves the option unused); an unused
#: option's fields stay out of the case key, so that a case without it keeps the key it had before the
#: option existed (and cases that differ only in an unused option's settings share one key)
UNUSED_OPTIONS = (
    (("friction_law", "mu_kinetic", "friction_velocity", "friction_memory"), lambda c: c.local_friction.is_constant),
    (("friction_amplitude2", "friction_velocity2"), lambda c: c.friction_amplitude2 == 0.0),
    (("pad_modulus", "pad_loss_factor"),
     lambda c: (c.pad_modulus, c.pad_loss_factor) == (SEED_PAD_MODULUS, SEED_PAD_LOSS_FACTOR)),
    (("wheel_damper_zeta", "wheel_damper_n_min", "wheel_damper_family"), lambda c: c.wheel_damper_zeta == 0.0),
    (("analysis",), lambda c: c.analysis == "time"),
    (("friction_memory_velocity",), lambda c: not c.local_friction.has_memory),
    (("wheel",), lambda c: c.wheel == DEFAULT_WHEEL),
    (("traction_curve",), lambda c: not c.uses_traction_curve),
)


def case_key(case: Case) -> str:
    """A stable 16-hex-digit hash of the parameters of ``case`` (the store's ``case_key``): all of them but
    the fields of the options it leaves unused (:data:`UNUSED_OPTIONS`)."""
    rec = case_record(case)
    for fields_, unused in UNUSED_OPTIONS:
        if unused(case):
            for f in fields_:
                del rec[f]
    if "wheel" in rec:  # what the wheel is, not where its file lies
        rec["wheel"] = case.wheel_identity[0]
    if "traction_curve" in rec:  # likewise the measured curve
        rec["traction_curve"] = wheel_digest(case.traction_curve)
    text = json.dumps(rec, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def parameter_attrs() -> dict:
    """Flat parameter name (as :func:`case_record`) -> (units, long_name), from the fields' metadata."""
    out = {}
    for f in dataclasses.fields(Case):
        cls = _sub_tables().get(f.name)
        if cls is None:
            out[f.name] = (f.metadata["units"], f.metadata["long_name"])
        else:
            for g in dataclasses.fields(cls):
                out[f"{f.name}_{g.name}"] = (g.metadata["units"], g.metadata["long_name"])
    return out


def default_case(**overrides) -> Case:
    """The seed's default case: V = 50 km/h, dx = 0.5 mm, case 5 (gy = -0.01, mu = 0.4).

    Keyword arguments override fields of :class:`Case`.
    """
    return Case(**overrides)
