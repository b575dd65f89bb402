"""Unit tests of virtual_lab.hardware.bridge against closed forms of the Wheatstone bridge.

Sources: Hoffmann, *An Introduction to Measurements using Strain Gages* (HBM 1989), ch. 7;
Dally & Riley, *Experimental Stress Analysis*, Wheatstone bridge chapter. Equation numbers refer
to the module docstring of virtual_lab/hardware/bridge.py.
"""


import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import (
    Bridge,
    BridgeParams,
    IdealBridge,
    bridge_ratio,
    lead_attenuation,
    linear_bridge_ratio,
    poisson_full_bridge_ratio,
)

# Float64 evaluation of a handful of products and quotients: relative rounding ~1e-15;
# 1e-12 leaves room for it and nothing else.
RTOL_FLOAT = 1e-12


def test_quarter_bridge_hand_value():
    # Eq. (1): R1 = 351, others 350 -> 351/701 - 1/2 = 1/1402 exactly (hand computation).
    assert bridge_ratio(351.0, 350.0, 350.0, 350.0) == pytest.approx(1.0 / 1402.0, rel=RTOL_FLOAT)


def test_full_bridge_plus_minus_hand_value():
    # Eq. (1): R1 = R3 = 350.7, R2 = R4 = 349.3 -> 350.7/700 - 349.3/700 = 1.4/700 = 0.002.
    assert bridge_ratio(350.7, 349.3, 350.7, 349.3) == pytest.approx(0.002, rel=RTOL_FLOAT)


def test_quarter_bridge_from_strain():
    # Quarter bridge, Hoffmann ch. 7: e/V = GF eps / (4 + 2 GF eps); GF = 2, eps = 1e-3
    # -> 0.002 / 4.004.
    b = Bridge()
    assert b.ratio([1e-3, 0.0, 0.0, 0.0]) == pytest.approx(0.002 / 4.004, rel=RTOL_FLOAT)


def test_arm_sign_pattern_matches_eq1():
    # Eq. (1) evaluated directly on the arm resistances must equal Bridge.ratio (Eq. 2 form)
    # for arbitrary arm strains and an initially unbalanced bridge.
    rng = np.random.default_rng(1)
    eps = rng.uniform(-3e-3, 3e-3, size=(50, 4))
    params = BridgeParams(arm_resistance=(350.0, 349.0, 351.5, 350.2))
    b = Bridge(params)
    r = b.arm_resistances(eps)
    np.testing.assert_allclose(b.ratio(eps), bridge_ratio(*r.T), rtol=1e-10, atol=1e-16)
    # 1e-10: Eq. (1) itself loses ~ 1e-16/1e-4 relative to cancellation of two numbers ~1/2.


def test_poisson_full_bridge_closed_form_and_hand_value():
    # Derivation (Eq. 6): y1 = y3 = GF eps, y2 = y4 = -nu GF eps in Eq. (2):
    #   N = (y1 - y2)(2 + y1 + y2), D = (2 + y1 + y2)^2  ->  e/V = (y1 - y2)/(2 + y1 + y2)
    #     = GF eps (1 + nu) / (2 + GF eps (1 - nu)) = [GF eps (1+nu)/2] / [1 + GF eps (1-nu)/2].
    # Hand value GF = 2, nu = 0.3, eps = 1e-3: R1 = 350.7, R2 = 349.79 -> 0.91 / 700.49.
    gf, nu, eps = 2.0, 0.3, 1e-3
    assert poisson_full_bridge_ratio(eps, gf, nu) == pytest.approx(0.91 / 700.49, rel=RTOL_FLOAT)
    b = Bridge(BridgeParams(gauge_factor=gf))
    e = np.array([1e-4, 5e-4, 1e-3, 5e-3, -1e-4, -1e-3, -5e-3])
    strains = np.stack([e, -nu * e, e, -nu * e], axis=-1)
    closed = gf * e * (1 + nu) / 2 / (1 + gf * e * (1 - nu) / 2)
    np.testing.assert_allclose(b.ratio(strains), closed, rtol=RTOL_FLOAT)
    np.testing.assert_allclose(poisson_full_bridge_ratio(e, gf, nu), closed, rtol=RTOL_FLOAT)


def test_poisson_full_bridge_nonlinearity_sign_and_magnitude():
    # Eq. (6): exact/linear = 1/(1+u), u = GF eps (1-nu)/2, so exact/linear - 1 = -u/(1+u)
    # = -u + u^2/(1+u): below linear in tension, above in compression, deviation -u to within
    # u^2/(1-|u|). At 1000 microstrain, nu = 0.33: -0.067 % in tension, +0.067 % in compression.
    gf, nu = 2.0, 0.33
    b = Bridge(BridgeParams(gauge_factor=gf))
    for eps in (1e-3, -1e-3, 2.5e-3, -2.5e-3):
        strains = [eps, -nu * eps, eps, -nu * eps]
        linear = gf * eps * (1 + nu) / 2
        rel = b.ratio(strains) / linear - 1.0
        u = gf * eps * (1 - nu) / 2
        assert np.sign(rel) == -np.sign(eps)
        # exact relative deviation; rel ~ 1e-3 is formed by subtracting 1 from a ratio, leaving
        # ~1e-16 absolute rounding, hence rtol 1e-9
        assert rel == pytest.approx(-u / (1 + u), rel=1e-9)
        # equality holds for u < 0; 1e-6 covers the ~1e-10 relative rounding of rel + u
        assert abs(rel - (-u)) <= u**2 / (1 - abs(u)) * (1 + 1e-6)


def test_linear_limit_and_ideal_bridge():
    # Eq. (3) is the first-order term of Eq. (2): for |GF eps| ~ 2e-8 the relative difference is
    # of order GF eps ~ 1e-8 (quadratic terms), so 1e-7 bounds it with margin.
    eps = np.array([[1e-8, -3e-9, 7e-9, 2e-9]])
    exact = Bridge().ratio(eps)
    lin = 2.0 * (eps[0, 0] - eps[0, 1] + eps[0, 2] - eps[0, 3]) / 4.0
    assert exact[0] == pytest.approx(lin, rel=1e-7)
    # The ideal bridge is Eq. (3) to rounding, whatever the strain, leads or temperature.
    big = np.array([3e-3, -1e-3, 2e-3, 5e-4])
    ideal = IdealBridge(BridgeParams(lead_resistance=10.0, temperature_compensated=False))
    expected = 2.0 * (3e-3 + 1e-3 + 2e-3 - 5e-4) / 4.0
    assert ideal.ratio(big, temperature_change=30.0) == pytest.approx(expected, rel=RTOL_FLOAT)
    assert linear_bridge_ratio(big, 2.0) == pytest.approx(expected, rel=RTOL_FLOAT)
    assert ideal.output(big, 5.0) == pytest.approx(5.0 * expected, rel=RTOL_FLOAT)


def test_lead_resistance_attenuates_excitation():
    # Eq. (4): equal 350 ohm arms -> R_b = 350 ohm; R_L = 5 ohm per conductor ->
    # V_b/V_ex = 350/360. A +-eps full bridge (e/V = GF eps without leads) gives GF eps 350/360.
    p = BridgeParams(lead_resistance=5.0)
    b = Bridge(p)
    eps = 1e-3
    assert b.excitation_attenuation() == pytest.approx(350.0 / 360.0, rel=RTOL_FLOAT)
    assert lead_attenuation(350.0, 5.0) == pytest.approx(350.0 / 360.0, rel=RTOL_FLOAT)
    assert b.ratio([eps, -eps, eps, -eps]) == pytest.approx(2.0 * eps * 350.0 / 360.0, rel=RTOL_FLOAT)
    # Eq. (5) for a quarter bridge with leads: y1 = x -> x / ((2+x)*2 + 2 rho (4 + x)).
    x = 2.0 * eps
    rho = 5.0 / 350.0
    assert b.ratio([eps, 0, 0, 0]) == pytest.approx(x / (2 * (2 + x) + 2 * rho * (4 + x)), rel=RTOL_FLOAT)


def test_input_and_output_resistance():
    # Equal arms R: R_in = (2R)(2R)/(4R) = R; R_out = R/2 + R/2 + 2 R_L = R + 2 R_L.
    b = Bridge(BridgeParams(lead_resistance=2.0))
    assert b.input_resistance() == pytest.approx(350.0, rel=RTOL_FLOAT)
    assert b.output_resistance() == pytest.approx(354.0, rel=RTOL_FLOAT)


def test_temperature_drift():
    # Equal arms, uniform dT: all y_i equal -> N = 0 exactly (Eq. 2): a full bridge cancels it.
    for comp in (True, False):
        b = Bridge(BridgeParams(temperature_compensated=comp))
        assert b.ratio([0.0, 0.0, 0.0, 0.0], temperature_change=25.0) == 0.0
    # dT on arm 1 only: quarter bridge of apparent strain c dT, e/V = GF c dT / (4 + 2 GF c dT)
    # with c = 1.8e-6 /K (compensated) or 1.0e-5 /K (uncompensated), the module defaults.
    dT = np.array([10.0, 0.0, 0.0, 0.0])
    for comp, c in ((True, 1.8e-6), (False, 1.0e-5)):
        b = Bridge(BridgeParams(temperature_compensated=comp))
        x = 2.0 * c * 10.0
        assert b.ratio([0.0, 0.0, 0.0, 0.0], temperature_change=dT) == pytest.approx(x / (4 + 2 * x), rel=RTOL_FLOAT)
    assert IdealBridge().ratio([0.0] * 4, temperature_change=dT) == 0.0


def test_ratio_derivative_quarter_bridge():
    # d/d eps [GF eps / (4 + 2 GF eps)] = 4 GF / (4 + 2 GF eps)^2 (differentiating the closed form).
    b = Bridge()
    eps = 2e-3
    d = b.ratio_derivative([eps, 0, 0, 0], [1.0, 0, 0, 0])
    assert d == pytest.approx(4 * 2.0 / (4 + 4 * eps) ** 2, rel=RTOL_FLOAT)
    assert IdealBridge().ratio_derivative([eps, 0, 0, 0], [1.0, 0, 0, 0]) == pytest.approx(0.5, rel=RTOL_FLOAT)


def test_vectorised_shapes():
    eps = np.zeros((3, 5, 4))
    assert Bridge().ratio(eps).shape == (3, 5)
    assert Bridge().output(eps, np.full((3, 5), 5.0)).shape == (3, 5)


def test_bad_call_inputs_name_the_field():
    b = Bridge()
    cases = [
        (lambda: b.ratio([np.nan, 0, 0, 0]), "strains"),
        (lambda: b.ratio([0, 0, 0]), "strains"),
        (lambda: b.ratio([-0.6, 0, 0, 0]), "strains"),  # GF eps = -1.2: negative resistance
        (lambda: b.ratio([0.2, 0, 0, 0]), "strains"),  # beyond the 0.1 gauge strain limit
        (lambda: b.output([0, 0, 0, 0], 0.0), "excitation"),
        (lambda: b.ratio([0, 0, 0, 0], temperature_change=np.inf), "temperature_change"),
        (lambda: bridge_ratio(350, -1, 350, 350), "r2"),
        (lambda: BridgeParams.equal_arms(350.0, 2.0, lead_resistence=1.0), "lead_resistence"),
    ]
    for call, field in cases:
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field


