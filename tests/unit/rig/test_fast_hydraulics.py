"""The compiled trapezoidal ram integrator against scipy's Radau on the same cycle, and the Radau
tolerance ``[rig] hydraulic_rtol`` reaching the solver.

Both solve the ODE of virtual_lab.hardware.hydraulics. The trapezoidal rule's global error is
O(dt²) with dt = 0.1 ms (internal rate pinned at 10 kHz here) against the chamber time constant
τ ≈ 1.7 ms: measured 1.6e-5 of the peak force against Radau at rtol 1e-9; tolerance 1e-4.
"""

import numpy as np
import pytest
from rig_testing import tti_text, with_rig_setting

from virtual_lab.rig.rig import Rig
from virtual_lab.rig.rigfile import parse_rig_text
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168


def _truth(solver, rtol=1e-6, E_psi=10e6, rate=10_000.0):
    text = tti_text()
    for key, value in (("hydraulic_solver", solver), ("hydraulic_rtol", rtol), ("internal_rate", rate)):
        text = with_rig_setting(text, key, value)
    spec = parse_rig_text(text)
    m = make_model("fcc", "consistent", Material(E=E_psi * PSI, nu=0.2, f=0.5, r=0.0025))
    return Rig(spec, m, 10 * PSI, seed=1).record_cycle(30 * PSI).truth


def _off(a, b):
    """Largest force and head-movement differences, relative to b's peaks."""
    return (np.abs(a.force - b.force).max() / b.force.max(),
            np.abs(a.head_movement - b.head_movement).max() / np.abs(b.head_movement).max())


@pytest.mark.parametrize("E_psi", [5e6, 20e6])
def test_trapezoid_matches_radau(E_psi):
    a, b = _truth("trapezoid", E_psi=E_psi), _truth("radau", 1e-6, E_psi=E_psi)
    assert max(_off(a, b)) <= 1e-4


def test_radau_rtol_of_the_rig_file_reaches_the_solver():
    """``[rig] hydraulic_rtol`` sets the Radau tolerance of ``Rig.record_cycle``. Against Radau at
    rtol 1e-9 (its own error ~1e-9 of the peak): rtol 1e-2, the loosest the rig file accepts, is
    off by a measured 9.6e-4 of the peak force (asserted > 1e-4: were the rtol not passed on, this
    run would be the default 1e-6 one, measured 2.2e-6 off); the default 1e-6 within 1e-5; and
    the trapezoid at 10 kHz within the 1e-4 of the module docstring (measured 1.6e-5)."""
    tight = _truth("radau", 1e-9)
    loose = _off(_truth("radau", 1e-2), tight)
    default = _off(_truth("radau", 1e-6), tight)
    trapezoid = _off(_truth("trapezoid", 1e-2), tight)  # the rtol is not the trapezoid's: unused
    assert loose[0] > 1e-4 and loose[1] > 1e-4
    assert max(default) < 1e-5
    assert max(trapezoid) <= 1e-4
