"""Rail pad stiffness and damping as case fields (issue 29), on both rails."""

import numpy as np
import pytest

from kernels import default_case
from kernels.dynamics.case import case_dynamics
from kernels.dynamics.rail_beam import RailPad
from kernels.dynamics.rails import rail_for
from kernels.params import SEED_PAD_LOSS_FACTOR, SEED_PAD_MODULUS


def test_default_pad_is_the_seed_pad_on_both_rails():
    for rail in ("beam", "wfe"):
        c = default_case(rail_model=rail)
        assert rail_for(c).pad == RailPad() and (RailPad().E, RailPad().loss_factor) == (
            SEED_PAD_MODULUS, SEED_PAD_LOSS_FACTOR)
    wfe = rail_for(default_case(pad_modulus=19.2e6, pad_loss_factor=0.1))
    assert (wfe.pad.E, wfe.pad.loss_factor) == (19.2e6, 0.1)


@pytest.mark.parametrize("modulus", [1.2e6, 19.2e6])
def test_rail_on_pad_resonances_move_as_the_foundation_formula_says(modulus):
    r"""Beam on an elastic foundation: the rail-on-pad resonance :math:`f_0 = \sqrt{s/m'}/2\pi` with
    :math:`s \propto E_{pad}`; the point receptance peaks 1.6-1.9 % below it (damping and the beam's bending
    stiffness), so four times the modulus doubles both peaks (measured 1.996 vertically, 1.999 laterally)."""
    f = np.linspace(20, 1500, 30000)
    peaks = {}
    for E in (SEED_PAD_MODULUS, modulus):
        rail = rail_for(default_case(rail_model="beam", pad_modulus=E))
        H = rail.receptance(f)
        for d, i in ((3, 1), (2, 0)):
            f0 = np.sqrt(rail.pad.stiffness(d) / rail.mass_per_length) / (2 * np.pi)
            fp = f[np.argmax(np.abs(H[:, i, i]))]
            assert fp == pytest.approx(f0, rel=0.03)
            peaks[E, d] = fp
    for d in (2, 3):
        assert peaks[modulus, d] / peaks[SEED_PAD_MODULUS, d] == pytest.approx(np.sqrt(modulus / SEED_PAD_MODULUS),
                                                                                rel=0.01)


def test_pad_loss_factor_widens_the_resonance():
    """Half-power bandwidth of the vertical rail-on-pad resonance grows with the pad's loss factor."""
    f = np.linspace(50, 600, 40000)

    def width(eta):
        H = np.abs(rail_for(default_case(rail_model="beam", pad_loss_factor=eta)).receptance(f)[:, 1, 1])
        above = f[H >= H.max() / np.sqrt(2)]
        return above.max() - above.min()

    assert width(0.1) < width(0.25) < width(0.5)


def test_the_pad_is_in_the_dynamics_key():
    c = default_case(rail_model="beam")
    stiff = c.replace(pad_modulus=19.2e6)
    assert c.dynamics_key != stiff.dynamics_key and c.dynamics_key[5] == (SEED_PAD_MODULUS, SEED_PAD_LOSS_FACTOR)
    assert case_dynamics(stiff).rail is not case_dynamics(c).rail
    assert np.array_equal(case_dynamics(stiff).wheel.z, case_dynamics(c).wheel.z)


@pytest.mark.parametrize("field, value", [("pad_modulus", 0.0), ("pad_modulus", 5e9), ("pad_loss_factor", -0.1),
                                          ("pad_loss_factor", 3.0)])
def test_bad_pad_values_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=rf"Case\.{field} = "):
        default_case(**{field: value})
