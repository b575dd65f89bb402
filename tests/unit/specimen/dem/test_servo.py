"""The cell servo on a stand-in engine (no LAMMPS): a linear elastic cell, optionally with a
strength cap on σ_zz, which holds its state in memory and "restarts" from a copy."""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.dem.servo import Servo, ServoSettings

STIFF = 1e8 * np.array([[3.0, 1.0, 1.0], [1.0, 3.0, 1.0], [1.0, 1.0, 2.5]])  # dσ/dε [Pa]


class LinearCell:
    mean_radius = 0.001
    density = 2650.0
    dt = 1e-7

    def __init__(self, cap=np.inf):
        self.eps = np.zeros(3)
        self.cap = cap
        self.steps = 0
        self.saved = {}
        self.loads = 0
        self.moves = []

    def _stress(self):
        s = 1e5 + STIFF @ self.eps
        s[2] = min(s[2], self.cap)
        return s

    def measure(self):
        return {"stress": self._stress(), "unbalanced": 0.0, "contacts": 10, "sliding": 0.0}

    def move(self, dstrain, steps, damped=False):
        self.moves.append(np.array(dstrain))
        self.eps = self.eps + dstrain
        self.steps += steps

    def run(self, steps):
        self.steps += steps

    def strain(self):
        return self.eps.copy()

    def save_state(self, name):
        self.saved[name] = self.eps.copy()
        return name

    def load_state(self, path):
        self.loads += 1
        self.eps = self.saved[path].copy()


def test_servo_reaches_the_target_on_a_linear_cell():
    cell = LinearCell()
    servo = Servo(cell, ServoSettings(stress_tol=1e-8))
    target = np.array([1.2e5, 1.2e5, 1.5e5])
    report = servo.solve(target, contact_strain=1e-3)
    assert report.converged and report.reason == ""
    np.testing.assert_allclose(cell._stress(), target, rtol=1e-8)
    assert report.errors[-1] <= 1e-8 and len(report.errors) == report.moves + 1
    # straight path: every trial after the first starts again from the point's start state
    assert cell.loads == report.moves - 1


def test_probe_measures_the_tangent_and_restores_the_state():
    cell = LinearCell()
    servo = Servo(cell, ServoSettings())
    J = servo.probe(contact_strain=1e-3)
    np.testing.assert_allclose(J, STIFF, rtol=1e-9)
    assert np.all(cell.eps == 0.0) and servo.probed
    # with the measured tangent the first move lands on the linear cell's target
    report = servo.solve(np.array([1.1e5, 1.1e5, 1.3e5]), contact_strain=1e-3)
    assert report.converged and report.moves == 1


def test_incremental_path_moves_on_from_the_last_trial():
    cell = LinearCell()
    servo = Servo(cell, ServoSettings(path="incremental", stress_tol=1e-8))
    report = servo.solve(np.array([1.2e5, 1.2e5, 1.5e5]), contact_strain=1e-3)
    assert report.converged and cell.loads == 0


def test_a_target_past_the_strength_is_not_converged_and_stops_early():
    cell = LinearCell(cap=1.4e5)
    servo = Servo(cell, ServoSettings(max_moves=40, stall_moves=4))
    report = servo.solve(np.array([1.0e5, 1.0e5, 1.5e5]), contact_strain=1e-3)
    assert not report.converged
    assert report.reason.startswith("no equilibrium")
    assert report.moves < 12


@pytest.mark.parametrize("field, value", [("path", "zigzag"), ("stress_tol", 0.0), ("force_tol", float("nan")),
                                          ("max_moves", 0), ("relax_chunk", 1.5)])
def test_bad_settings(field, value):
    with pytest.raises(InputError):
        ServoSettings(**{field: value})
