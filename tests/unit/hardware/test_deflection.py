"""Unit tests of virtual_lab.hardware.deflection against closed forms.

Sources: end-loaded cantilever, Timoshenko, *Strength of Materials* I, and Roark's *Formulas for
Stress and Strain*, 7th ed., Table 8.1 case 1a (y = P L^3/(3EI), M = P (L - x)); full bridge with
(+eps, -eps, +eps, -eps) arms, Hoffmann (HBM 1989). Equation numbers: module docstring.
"""


import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.deflection import (
    DeflectionParams,
    DeflectionTransducer,
    IdealDeflectionTransducer,
    cantilever_surface_strain,
    cantilever_tip_force,
)

# Float64 products/quotients only: ~1e-15 relative rounding; 1e-12 leaves room for nothing else.
RTOL_FLOAT = 1e-12
INCH = 0.0254


def test_root_strain_hand_value():
    # Eq. (2) at x = 0: eps = 3 t w / (2 L^2); t = 1 mm, w = 1 mm, L = 50 mm -> 3e-6 / 5e-3 = 6e-4.
    assert cantilever_surface_strain(1e-3, 0.05, 1e-3) == pytest.approx(6e-4, rel=RTOL_FLOAT)
    # linear fall to zero at the tip: x = L/2 -> 3e-4, x = L -> 0
    assert cantilever_surface_strain(1e-3, 0.05, 1e-3, 0.025) == pytest.approx(3e-4, rel=RTOL_FLOAT)
    assert cantilever_surface_strain(1e-3, 0.05, 1e-3, 0.05) == 0.0


def test_strain_consistent_with_beam_theory():
    # eps = M c / (E I) with M = P L at the root, c = t/2 and P = 3 E I w / L^3 (Roark 1a):
    # independent route to Eq. (2) through the tip force of Eq. (1).
    L, t, b, E, w = 0.0508, 0.032 * INCH, 0.5 * INCH, 128e9, 2e-3
    p = cantilever_tip_force(w, L, t, b, E)
    inertia = b * t**3 / 12
    assert p == pytest.approx(3 * E * inertia * w / L**3, rel=RTOL_FLOAT)
    assert p * L * (t / 2) / (E * inertia) == pytest.approx(cantilever_surface_strain(w, L, t), rel=RTOL_FLOAT)


def test_output_exact_linear_and_sensitivity():
    # Bridge Eq. (5) with arms (+e, -e, +e, -e): e_out/V = GF eps / (1 + 2 R_L/R) exactly, so the
    # output is linear in the head movement; sensitivity V GF f 3 t (L - x) / (2 L^3 (1 + 2 rho)).
    p = DeflectionParams(lead_resistance=7.0, gauge_position=0.005, tip_fraction=0.5)
    tr = DeflectionTransducer(p)
    rho = 7.0 / 350.0
    d = np.array([-2e-3, 0.0, 1e-3, 2.5e-3])
    eps = 3 * p.blade_thickness * 0.5 * d * (p.blade_length - 0.005) / (2 * p.blade_length**3)
    np.testing.assert_allclose(tr.ratio(d), 2.0 * eps / (1 + 2 * rho), rtol=RTOL_FLOAT, atol=0.0)
    np.testing.assert_allclose(tr.output(d), 5.0 * 2.0 * eps / (1 + 2 * rho), rtol=RTOL_FLOAT, atol=0.0)
    s = 5.0 * 2.0 * 0.5 * 3 * p.blade_thickness * (p.blade_length - 0.005) / (2 * p.blade_length**3 * (1 + 2 * rho))
    np.testing.assert_allclose(tr.sensitivity(d), np.full(4, s), rtol=RTOL_FLOAT)


def test_default_figures_of_the_docstring():
    # Defaults: 0.1 in movement -> root strain 3 x 0.032 x 0.1 / (2 x 2^2) = 1.2e-3 (inches
    # cancel, hand value exact); 24 mV/V per inch -> 4.724 mV/mm at 5 V (hand 4.7244, rel 1e-4).
    tr = DeflectionTransducer()
    assert tr.surface_strain(0.1 * INCH) == pytest.approx(1.2e-3, rel=RTOL_FLOAT)
    assert tr.sensitivity() * 1e-3 == pytest.approx(4.7244e-3, rel=1e-4)


def test_ideal_equals_exact_without_leads():
    # The +-eps bridge is exactly linear (Eq. 3), so ideal and exact agree to rounding.
    d = np.linspace(-3e-3, 3e-3, 9)
    np.testing.assert_allclose(IdealDeflectionTransducer().output(d), DeflectionTransducer().output(d),
                               rtol=1e-12, atol=1e-18)


def test_blade_stiffness():
    # Eq. (1): 3 E I / L^3 per blade; two blades with tip motion f d store 2 x (1/2) k_b (f d)^2,
    # so k = 2 f^2 k_b. Defaults: I = 0.0127 x 0.00081280^3 / 12 -> 2 k_b = 3329 N/m (hand, rel 1e-3).
    p = DeflectionParams()
    kb = 3 * p.youngs_modulus * p.blade_width * p.blade_thickness**3 / 12 / p.blade_length**3
    assert DeflectionTransducer().stiffness == pytest.approx(2 * kb, rel=RTOL_FLOAT)
    assert DeflectionTransducer().stiffness == pytest.approx(3329.0, rel=1e-3)
    half = DeflectionTransducer(DeflectionParams(tip_fraction=0.5))
    assert half.stiffness == pytest.approx(0.5 * kb, rel=RTOL_FLOAT)
    assert half.force_on_head(2e-3) == pytest.approx(half.stiffness * 2e-3, rel=RTOL_FLOAT)


def test_preload_offset():
    # w = w0 + f d: preload shifts the strain by eps(w0) and leaves the sensitivity unchanged.
    tr = DeflectionTransducer(DeflectionParams(preload_deflection=1e-3))
    eps0 = cantilever_surface_strain(1e-3, 2 * INCH, 0.032 * INCH)
    assert tr.ratio(0.0) == pytest.approx(2.0 * eps0, rel=RTOL_FLOAT)
    assert tr.sensitivity() == pytest.approx(DeflectionTransducer().sensitivity(), rel=RTOL_FLOAT)


def test_bad_call_inputs_name_the_field():
    tr = DeflectionTransducer()
    for call, field in [
        (lambda: tr.output(np.inf), "head_movement"),
        (lambda: tr.output(1.0), "head_movement"),  # 1 m: surface strain 0.47, beyond any gauge
        (lambda: tr.output(1e-3, excitation=0.0), "excitation"),
        (lambda: cantilever_surface_strain(1e-3, 0.05, 1e-3, 0.06), "position"),
    ]:
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field


