"""Unit tests of virtual_lab.hardware.bridge_balance against closed forms.

Sources: shunt calibration, Hoffmann, *An Introduction to Measurements using Strain Gages*
(HBM 1989); exact Ornstein-Uhlenbeck update, Gillespie, Phys. Rev. E 54, 2084 (1996).
Equation numbers refer to the module docstring.
"""


import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import Bridge, BridgeParams, IdealBridge
from virtual_lab.hardware.bridge_balance import (
    ATTENUATION_STEPS,
    DRIFT_GRID_STEP,
    BridgeBalanceParams,
    BridgeBalanceUnit,
    IdealBridgeBalanceUnit,
    shunt_equivalent_strain,
    shunt_fraction,
)
from virtual_lab.hardware.load_cell import IdealLoadCell, LoadCell

# Float64 products/quotients only: ~1e-15 relative rounding; 1e-12 leaves room for nothing else.
RTOL_FLOAT = 1e-12


def test_shunt_equivalent_strain_derivation():
    # R_cal across R: R' = R R_cal/(R + R_cal) = R (1 - R/(R + R_cal)), so dR/R = -R/(R + R_cal)
    # (Eq. 5); a gauge gives dR/R = GF eps, hence eps_eq = -R / (GF (R + R_cal)).
    # R = 350 ohm, R_cal = 100 kohm, GF = 2: -350 / 200700 = -1.7438964e-3.
    assert shunt_fraction(350.0, 100e3) == pytest.approx(-350.0 / 100350.0, rel=RTOL_FLOAT)
    assert shunt_equivalent_strain(350.0, 100e3, 2.0) == pytest.approx(-350.0 / 200700.0, rel=RTOL_FLOAT)
    unit = BridgeBalanceUnit()
    assert unit.shunt_equivalent_strain(Bridge()) == pytest.approx(-350.0 / 200700.0, rel=RTOL_FLOAT)


def test_calibration_ratio_exact_closed_form():
    # Equal arms, no leads, shunt on arm 1: y1 = delta in bridge Eq. (2) -> delta / (4 + 2 delta);
    # on arm 2: -delta / (4 + 2 delta). With leads (Eq. 5): delta / (2(2 + delta) + 2 rho (4 + delta)).
    delta = -350.0 / 100350.0
    b = Bridge()
    arm1 = BridgeBalanceUnit(BridgeBalanceParams(calibration_arm=1))
    arm2 = BridgeBalanceUnit()
    assert arm1.calibration_ratio(b) == pytest.approx(delta / (4 + 2 * delta), rel=RTOL_FLOAT)
    assert arm2.calibration_ratio(b) == pytest.approx(-delta / (4 + 2 * delta), rel=RTOL_FLOAT)
    rho = 5.0 / 350.0
    lb = Bridge(BridgeParams(lead_resistance=5.0))
    assert arm1.calibration_ratio(lb) == pytest.approx(delta / (2 * (2 + delta) + 2 * rho * (4 + delta)), rel=RTOL_FLOAT)
    # ideal bridge: linear delta/4
    assert arm1.calibration_ratio(IdealBridge()) == pytest.approx(delta / 4, rel=RTOL_FLOAT)


def test_shunt_equals_equivalent_strain_in_the_arm():
    # By construction R0 (1 + GF eps_eq) = R0 R_cal/(R0 + R_cal): the exact bridge output with
    # eps_eq in the calibration arm equals the shunt-cal output, also on an unbalanced bridge.
    b = Bridge(BridgeParams(arm_resistance=(350.0, 349.2, 350.9, 350.4), lead_resistance=2.0))
    for arm in (1, 2, 3, 4):
        unit = BridgeBalanceUnit(BridgeBalanceParams(calibration_arm=arm))
        strains = np.zeros(4)
        strains[arm - 1] = unit.shunt_equivalent_strain(b)
        expected = b.ratio(strains) - b.ratio(np.zeros(4))
        assert unit.calibration_ratio(b) == pytest.approx(expected, rel=1e-9)
        # 1e-9: difference of two ratios that both carry the ~3e-4 initial unbalance.


def test_equivalent_force_through_sensitivity():
    # F_eq = dr_cal / (dr/dF at 0); equal arms, arm 2 shunted: dr_cal = -delta/(4 + 2 delta) and
    # dr/dF = GF (1 + nu) / (2 E A) (Eq. 5 of load_cell at F = 0, no leads).
    cell = LoadCell()
    delta = -350.0 / 100350.0
    f_eq = (-delta / (4 + 2 * delta)) / (2.0 * 1.33 / (2 * cell.axial_stiffness))
    unit = BridgeBalanceUnit()
    assert unit.equivalent_measurand(cell) == pytest.approx(f_eq, rel=RTOL_FLOAT)
    # ideal chain: delta/4 over the same sensitivity
    ideal = IdealLoadCell()
    assert unit.equivalent_measurand(ideal) == pytest.approx((-delta / 4) / (2.0 * 1.33 / (2 * cell.axial_stiffness)), rel=RTOL_FLOAT)


def test_calibration_step_in_time_series():
    # Step of height V_reg dr_cal / A on t0 <= t < t1 only; V_reg = 5 V x 1.002, A = 10.
    unit = BridgeBalanceUnit(BridgeBalanceParams(attenuation=10.0))
    t = np.arange(10) * 0.1
    v = np.linspace(0.0, 1e-3, 10)
    out = unit.add_calibration_step(t, v, 0.2, 0.5, Bridge())
    height = 5.0 * 1.002 * unit.calibration_ratio(Bridge()) / 10.0
    on = np.array([0, 0, 1, 1, 1, 0, 0, 0, 0, 0], dtype=bool)
    np.testing.assert_allclose(out[on] - v[on], height, rtol=1e-9)  # subtraction of ~1e-3 values
    np.testing.assert_array_equal(out[~on], v[~on])
    exc = np.full(10, 4.0)
    out2 = unit.add_calibration_step(t, v, 0.2, 0.5, Bridge(), excitation=exc)
    np.testing.assert_allclose(out2[on] - v[on], 4.0 * unit.calibration_ratio(Bridge()) / 10.0, rtol=1e-9)


def test_balance_resolution_and_range():
    # Eq. (3): b = q round(r0/q), |r0 - b| <= q/2 inside the range; beyond it b = +-b_max and an event.
    unit = BridgeBalanceUnit()
    q = unit.params.balance_resolution
    for r0 in np.random.default_rng(3).uniform(-4.9e-3, 4.9e-3, 200):
        setting, events = unit.balance(r0)
        assert events == []
        assert abs(setting / q - round(setting / q)) < 1e-6
        assert abs(unit.residual_offset(r0)) <= q / 2 * (1 + 1e-9)  # rounding of r0/q only
    assert unit.balance(1e308)[0] == pytest.approx(5e-3, rel=RTOL_FLOAT)  # clipped, finite
    setting, events = unit.balance(7e-3)
    assert setting == pytest.approx(5e-3, rel=RTOL_FLOAT)
    assert [e.kind for e in events] == ["balance_out_of_range"]
    ideal_setting, ideal_events = IdealBridgeBalanceUnit().balance(7.123456e-3)
    assert ideal_setting == 7.123456e-3 and ideal_events == []


def test_output_formula():
    # Eq. (4): e = V (r - b) / A.
    unit = BridgeBalanceUnit(BridgeBalanceParams(attenuation=2.0))
    r = np.array([1e-4, 5e-4, 1e-3])
    np.testing.assert_allclose(unit.output(r, 6.0, 1e-4), 6.0 * (r - 1e-4) / 2.0, rtol=RTOL_FLOAT, atol=1e-18)
    np.testing.assert_allclose(unit.output(r), 5.0 * 1.002 * r / 2.0, rtol=RTOL_FLOAT)
    np.testing.assert_allclose(IdealBridgeBalanceUnit().output(r), 5.0 * r, rtol=RTOL_FLOAT)


def test_excitation_without_drift_and_ideal():
    # Eq. (1) with sigma = 0: V = V_nom (1 + e_reg) exactly; ideal: V_nom exactly.
    t = np.linspace(0.0, 100.0, 11)
    np.testing.assert_array_equal(BridgeBalanceUnit().excitation(t), np.full(11, 5.0 * 1.002))
    drifting = BridgeBalanceParams(drift_rms=0.01)
    np.testing.assert_array_equal(IdealBridgeBalanceUnit(drifting).excitation(t, rng=None), np.full(11, 5.0))


def test_drift_follows_exact_ou_update():
    # Eq. (2) evaluated by hand from the same seeded normals, on a uniform grid (filter path)
    # and a non-uniform one (loop path). Same arithmetic up to summation order -> rtol 1e-12.
    sigma, tau = 0.01, 100.0
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=sigma, drift_time_constant=tau, regulation_error=0.0))
    for t in (np.arange(50) * 2.0, np.cumsum(np.random.default_rng(5).uniform(0.1, 30.0, 50))):
        n = np.random.default_rng(7).standard_normal(t.size)
        x = np.empty(t.size)
        x[0] = sigma * n[0]
        for k in range(1, t.size):
            phi = np.exp(-(t[k] - t[k - 1]) / tau)
            x[k] = x[k - 1] * phi + sigma * np.sqrt(1 - phi**2) * n[k]
        np.testing.assert_allclose(unit.excitation(t, np.random.default_rng(7)), 5.0 * (1 + x), rtol=RTOL_FLOAT)


def test_drift_statistics():
    # Stationary OU: std sigma, lag correlation exp(-dt/tau) = exp(-0.1) = 0.9048.
    # n = 40000, dt = tau/10: ~2000 independent samples -> std of the sample std ~1.6 %
    # (tolerance 8 %, 5 sigma); std of the lag-1 correlation ~ sqrt((1-phi^2)/n) = 0.002 (tol 0.02).
    sigma, tau = 0.005, 10.0
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=sigma, drift_time_constant=tau, regulation_error=0.0))
    v = unit.excitation(np.arange(40000) * 1.0, np.random.default_rng(11))
    x = v / 5.0 - 1.0
    assert np.std(x) == pytest.approx(sigma, rel=0.08)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(np.exp(-0.1), abs=0.02)


def test_grid_drift_is_one_function_of_time_whatever_the_sampling():
    """With ``grid_step`` the drift is drawn on the fixed grid j h and interpolated: two samplings
    of one record (10 kHz, 5 kHz, 3 kHz over 2 s) from the same seed see the same drift. At common
    times the values agree to rounding (the same piecewise-linear function evaluated at the same
    floats: 1e-12); at the grid points they are Eq. (2) drawn on the grid itself; a longer record
    keeps the shorter one's drift. A fast drift (tau = 1 s, sigma = 1 %) so that it moves by
    ~1.4e-3 per 0.01-s grid step, far above rounding."""
    sigma, tau, h = 0.01, 1.0, DRIFT_GRID_STEP
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=sigma, drift_time_constant=tau, regulation_error=0.0))

    def drift(rate, duration=2.0):
        t = np.arange(int(round(duration * rate))) / rate
        return t, unit.excitation(t, np.random.default_rng(3), grid_step=h) / 5.0 - 1.0

    t10, x10 = drift(10_000)
    t5, x5 = drift(5_000)
    t3, x3 = drift(3_000)
    np.testing.assert_allclose(x5, x10[::2], rtol=1e-12, atol=1e-12 * sigma)
    np.testing.assert_allclose(x3[::3], x10[::10], rtol=1e-12, atol=1e-12 * sigma)
    grid = np.arange(201) * h  # [0, 2 s]: the 10-kHz record ends at 1.9999 s, inside the last step
    on_grid = unit.excitation(grid, np.random.default_rng(3)) / 5.0 - 1.0
    np.testing.assert_allclose(x10[::100], on_grid[:-1], rtol=1e-12, atol=1e-12 * sigma)
    assert np.abs(np.diff(on_grid)).max() > 1e-4  # the drift moves: the comparison means something
    t_long, x_long = drift(10_000, duration=4.0)
    np.testing.assert_allclose(x_long[: t10.size], x10, rtol=1e-12, atol=1e-12 * sigma)
    # between grid points: linear (the midpoint is the mean of its neighbours)
    np.testing.assert_allclose(x10[50:-100:100], 0.5 * (on_grid[:-2] + on_grid[1:-1]), rtol=1e-12, atol=1e-12 * sigma)


def test_grid_drift_statistics_against_the_closed_form():
    """The grid drift is the stationary OU process (Eq. 2): mean 0, variance sigma^2,
    correlation exp(-lag / tau). Sampled at its N = 400,000 grid points (h = tau / 10,
    phi = exp(-0.1)), the estimators' standard deviations for an AR(1) sequence are: sample mean
    sigma sqrt((1 + phi) / ((1 - phi) N)) = 7.1e-3 sigma; sample std (relative)
    sqrt((1 + phi^2) / (2 N (1 - phi^2))) = 3.5e-3; lag-1 correlation (Bartlett)
    sqrt((1 - phi^2) / N) = 6.7e-4, i.e. 7.4e-3 relative on the correlation time
    tau = -h / ln(rho_1); lag-10 correlation (lag = tau, exp(-1) = 0.368) 3.9e-3. Tolerances:
    5 standard deviations each (0.036 sigma, 1.8 %, 3.7 %, 0.02)."""
    sigma, tau, h, n = 0.005, 10.0, 1.0, 400_000
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=sigma, drift_time_constant=tau, regulation_error=0.0))
    t = np.arange(n) * h
    x = unit.excitation(t, np.random.default_rng(2024), grid_step=h) / 5.0 - 1.0
    assert abs(np.mean(x)) < 0.036 * sigma
    assert np.std(x) == pytest.approx(sigma, rel=0.018)
    rho1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert -h / np.log(rho1) == pytest.approx(tau, rel=0.037)
    assert np.corrcoef(x[:-10], x[10:])[0, 1] == pytest.approx(np.exp(-1.0), abs=0.02)


def test_grid_step_is_validated():
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=0.01, drift_time_constant=100.0))
    t = np.arange(5.0)
    for step in (0.0, -0.01, np.nan, 200.0):
        with pytest.raises(InputError) as exc:
            unit.excitation(t, 1, grid_step=step)
        assert exc.value.field == "grid_step"


def test_seeded_determinism():
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=0.002))
    t = np.linspace(0.0, 3600.0, 500)
    a = unit.excitation(t, np.random.default_rng(42))
    b = unit.excitation(t, np.random.default_rng(42))
    c = unit.excitation(t, 42)
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_bad_inputs_name_the_field():
    unit = BridgeBalanceUnit(BridgeBalanceParams(drift_rms=0.01))
    t = np.arange(5.0)
    for call, field in [
        (lambda: unit.excitation(t), "rng"),
        (lambda: unit.excitation(t[::-1], 1), "times"),
        (lambda: unit.add_calibration_step(t, np.zeros(5), 2.0, 1.0, Bridge()), "t1"),
        (lambda: unit.add_calibration_step(t, np.zeros(4), 1.0, 2.0, Bridge()), "volts"),
        (lambda: unit.output([1e-3], excitation=0.0), "excitation"),
        (lambda: unit.balance(np.nan), "offset_ratio"),
        (lambda: unit.output([1e308], excitation=50.0), "ratio"),  # overflow, not inf out
        (lambda: unit.calibration_ratio("bridge"), "bridge"),
    ]:
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field


def test_attenuation_steps_include_unity():
    assert 1.0 in ATTENUATION_STEPS
