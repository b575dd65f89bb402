"""Unit tests of virtual_lab.hardware.load_cell against closed forms.

Sources: Timoshenko & Goodier, *Theory of Elasticity* (uniform compression of a bar, Eqs. 1-3 of
the module docstring); Hoffmann, *An Introduction to Measurements using Strain Gages* (HBM 1989),
full bridge with Poisson gauges (Eq. 4); Eq. 5 is its derivative (derived in the module docstring).
"""


import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.load_cell import (
    IdealLoadCell,
    LoadCell,
    LoadCellParams,
    make_load_cell,
    tube_area,
)

# Float64 products/quotients only: ~1e-15 relative rounding; 1e-12 leaves room for nothing else.
RTOL_FLOAT = 1e-12
LBF = 4.4482216152605  # [N]


def test_default_area_hand_value():
    # Eq. (1): OD 1.25 in, wall 0.065 in -> ID 1.12 in; A = pi/4 (1.5625 - 1.2544) in^2
    # = 0.241981 in^2 = 1.56117e-4 m^2 (hand value rounded to 6 digits -> rel 1e-5).
    cell = LoadCell()
    assert cell.area == pytest.approx(np.pi / 4 * 0.3081 * 0.0254**2, rel=RTOL_FLOAT)
    assert cell.area == pytest.approx(1.56117e-4, rel=1e-5)
    assert tube_area(0.02, 0.0) == pytest.approx(np.pi * 1e-4, rel=RTOL_FLOAT)


def test_axial_and_hoop_strain():
    # Eqs. (2)-(3): eps_ax = -F/(EA), eps_hoop = +nu F/(EA); F = 1000 N.
    cell = LoadCell()
    ea = 68.9e9 * cell.area
    assert cell.axial_strain(1000.0) == pytest.approx(-1000.0 / ea, rel=RTOL_FLOAT)
    assert cell.hoop_strain(1000.0) == pytest.approx(0.33 * 1000.0 / ea, rel=RTOL_FLOAT)
    np.testing.assert_allclose(cell.arm_strains(1000.0), np.array([0.33, -1, 0.33, -1]) * 1000.0 / ea, rtol=RTOL_FLOAT)


def test_exact_output_closed_form_vectorised():
    # Eq. (4): e/V = [k(1+nu)/2]/[1 - k(1-nu)/2], k = GF F/(EA), over tension and compression.
    cell = LoadCell()
    ea = cell.axial_stiffness
    f = np.array([[-9000.0, -100.0, 0.0], [1.0, 4000.0, 9000.0]])
    k = 2.0 * f / ea
    closed = k * 1.33 / 2 / (1 - k * 0.67 / 2)
    ratio = cell.ratio(f)
    assert ratio.shape == f.shape
    np.testing.assert_allclose(ratio, closed, rtol=RTOL_FLOAT, atol=0.0)
    np.testing.assert_allclose(cell.output(f), 5.0 * closed, rtol=RTOL_FLOAT, atol=0.0)
    np.testing.assert_allclose(cell.output(f, excitation=np.array([[4.0], [6.0]])),
                               np.array([[4.0], [6.0]]) * closed, rtol=RTOL_FLOAT, atol=0.0)


def test_nonlinearity_sign_and_full_scale_output():
    # Eq. (4): compression gives more than the linear k(1+nu)/2 by the factor 1/(1 - k(1-nu)/2);
    # at 2000 lbf: eps = 8.2708e-4 (hand: 8896.44 N / (68.9 GPa x 1.56117e-4 m^2)), linear
    # output 2 x 8.2708e-4 x 1.33 / 2 = 1.10002e-3 V/V (hand value, 5 digits -> rel 1e-4), excess
    # k(1-nu)/2 = 5.54e-4 relative (to within its square, ~3e-7).
    cell = LoadCell()
    f = 2000 * LBF
    linear = 2.0 * f / cell.axial_stiffness * 1.33 / 2
    assert linear == pytest.approx(1.10002e-3, rel=1e-4)
    excess = cell.ratio(f) / linear - 1.0
    assert excess == pytest.approx(2.0 * f / cell.axial_stiffness * 0.67 / 2, abs=1e-6)
    assert excess > 0 and cell.ratio(-f) / -linear - 1.0 < 0


def test_exact_sensitivity_with_leads_closed_form():
    # Eq. (5): dV/dF = V GF (1+nu)(2 + 4 rho) / (EA (2 + 4 rho - k(1-nu))^2), rho = R_L/R.
    cell = LoadCell(LoadCellParams(lead_resistance=3.5))
    rho = 3.5 / 350.0
    ea = cell.axial_stiffness
    f = np.array([0.0, 2000.0, 8000.0])
    k = 2.0 * f / ea
    closed = 5.0 * 2.0 * 1.33 * (2 + 4 * rho) / (ea * (2 + 4 * rho - k * 0.67) ** 2)
    np.testing.assert_allclose(cell.sensitivity(f), closed, rtol=RTOL_FLOAT)
    # and the output with leads: k(1+nu)/(2 + 4 rho - k(1-nu))
    np.testing.assert_allclose(cell.ratio(f), k * 1.33 / (2 + 4 * rho - k * 0.67), rtol=RTOL_FLOAT, atol=0.0)


def test_ideal_cell_is_exactly_linear():
    # Ideal: e = V GF (1+nu) F / (2 EA) (Eq. 4 linearised), independent of leads and temperature.
    cell = IdealLoadCell(LoadCellParams(lead_resistance=10.0))
    ea = cell.axial_stiffness
    f = np.linspace(-9000.0, 9000.0, 7)
    np.testing.assert_allclose(cell.output(f, temperature_change=20.0), 5.0 * 2.0 * 1.33 * f / (2 * ea), rtol=RTOL_FLOAT, atol=1e-18)
    np.testing.assert_allclose(cell.sensitivity(f), np.full(7, 5.0 * 2.0 * 1.33 / (2 * ea)), rtol=RTOL_FLOAT)


def test_uniform_temperature_cancels_in_exact_cell():
    # Bridge Eq. (2): four equal arms with equal apparent strain -> N = 0 exactly.
    cell = LoadCell(LoadCellParams(temperature_compensated=False))
    assert cell.output(0.0, temperature_change=15.0) == 0.0


def test_bad_call_inputs_name_the_field():
    cell = LoadCell()
    for call, field in [
        (lambda: cell.output(np.nan), "force"),
        (lambda: cell.output(1e300), "force"),  # strain far beyond any gauge: no inf/NaN out
        (lambda: cell.output(100.0, excitation=0.0), "excitation"),
        (lambda: cell.output(100.0, excitation=-5.0), "excitation"),
    ]:
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field


def test_linear_version_is_the_exact_cells_zero_force_sensitivity():
    """The "linear" load cell (the bridge non-linearity switched off): e/V = (d(e/V)/dF at 0) F
    exactly, the same small-signal sensitivity and calibration as the exact cell (leads
    included); the exact Poisson bridge reads more in compression (Eq. 4), by the relative
    k(1 − ν)/(2 + 4 R_L/R) at full scale — 1.1 mV/V of 2000 lbf with k ~ 1.65e-3."""
    from virtual_lab.hardware.load_cell import LinearLoadCell

    p = LoadCellParams(lead_resistance=0.5)
    exact, linear = LoadCell(p), make_load_cell(p, "linear")
    assert type(linear) is LinearLoadCell
    F = np.linspace(0.0, 8896.0, 9)
    s0 = float(exact.ratio_sensitivity())
    assert linear.ratio(F).tobytes() == (s0 * F).tobytes()
    assert float(linear.ratio_sensitivity(5000.0)) == s0
    k = p.gauge_factor * F[-1] / (p.youngs_modulus * exact.area)
    nonlinearity = k * (1 - p.poisson_ratio) / (2 + 4 * p.lead_resistance / p.gauge_resistance)
    assert exact.ratio(F[-1]) / linear.ratio(F[-1]) - 1 == pytest.approx(nonlinearity, rel=1e-3)
