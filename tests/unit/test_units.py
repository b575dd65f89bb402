"""Unit tests of virtual_lab.units: parsing numbers and quantities into SI, display, errors.

Source of the conversion factors: NIST Special Publication 811 (2008), Appendix B —
1 in = 0.0254 m exactly, 1 lbf = 4.448 221 615 260 5 N exactly, 1 psi = 6894.757 293 168 Pa
(rounded to 13 significant digits in the table: relative 5e-14).
Tolerance 1e-12 relative: one or two float64 products and quotients (rounding ~1e-16 each)
and the psi table rounding; nothing else may differ.
"""

import subprocess
import sys

import numpy as np
import pytest

from virtual_lab import units as U
from virtual_lab.errors import InputError

PSI = 6894.757293168  # [Pa] NIST SP 811
IN = 0.0254  # [m] NIST SP 811, exact
LBF = 4.4482216152605  # [N] NIST SP 811, exact
RTOL = 1e-12


@pytest.mark.parametrize("kind, system, factor", [
    ("stress", "us", PSI), ("modulus", "us", PSI), ("length", "us", IN), ("force", "us", LBF),
    ("energy", "us", IN * LBF), ("dimensionless", "us", 1.0),
    ("stress", "si", 1.0), ("modulus", "si", 1.0), ("length", "si", 1.0), ("force", "si", 1.0),
    ("energy", "si", 1.0), ("dimensionless", "si", 1.0),
])
def test_bare_numbers_are_in_the_system_unit(kind, system, factor):
    for value in (30, 30.0, "30", " 30 ", "3e1"):
        assert U.parse_quantity(value, kind, system, "--x") == pytest.approx(30.0 * factor, rel=RTOL)


@pytest.mark.parametrize("text, kind, si", [
    ("30 psi", "stress", 30 * PSI),
    ("206.8 kPa", "stress", 206.8e3),
    ("206.842718795 kPa", "stress", 30 * PSI),  # 30 psi to 12 digits
    ("5e6 psi", "modulus", 5e6 * PSI),
    ("68.9 GPa", "modulus", 68.9e9),
    ("0.5 in", "length", 0.5 * IN),
    ("2.54 mm", "length", 2.54e-3),
    ("10 lbf", "force", 10 * LBF),
    ("10 lb", "force", 10 * LBF),  # a mass unit for a force: its weight (the report's lb)
    ("2 lb/in**2", "stress", 2 * PSI),
    ("1 in*lb", "energy", IN * LBF),
    ("44.5 N", "force", 44.5),
    ("20 %", "dimensionless", 0.2),
])
def test_quantities_convert_to_si(text, kind, si):
    for system in ("us", "si"):  # a unit given overrides the system
        assert U.parse_quantity(text, kind, system, "--x") == pytest.approx(si, rel=RTOL)


@pytest.mark.parametrize("text, kind", [
    ("30 in", "stress"), ("30 psi", "length"), ("10 psi", "force"), ("0.2 psi", "dimensionless"),
    ("3 kg", "energy"), ("10 s", "force"),
])
def test_wrong_dimension_names_field_value_and_allowed(text, kind):
    with pytest.raises(InputError) as err:
        U.parse_quantity(text, kind, "us", "--sigma3")
    assert err.value.field == "--sigma3"
    assert err.value.value == text
    msg = str(err.value)
    assert msg.startswith(f"--sigma3 = {text!r} is invalid: allowed ")
    if kind != "dimensionless":
        assert U.unit_label(kind, "us") in msg


@pytest.mark.parametrize("value", ["abc", "30 (", "", "   ", "nan", "inf", "-inf psi", "1/0 psi", "1 +",
                                   '"x"', None, True, float("nan"), float("inf"), [30],
                                   # a unit without its number is not "1 unit" (issue 13 item 10)
                                   "psi", "ksi", " kPa ", "-psi", "e3 psi", "lb/in^2"])
def test_unparsable_or_non_finite_values_raise(value):
    with pytest.raises(InputError) as err:
        U.parse_quantity(value, "stress", "us", "--modulus")
    assert "--modulus" in str(err.value)
    assert "psi" in err.value.allowed


def test_to_display_inverts_parse():
    for kind in ("stress", "length", "force", "energy"):
        for system in U.UNIT_SYSTEMS:
            si = U.parse_quantity("12.5", kind, system, "--x")
            assert U.to_display(si, kind, system) == pytest.approx(12.5, rel=RTOL)
    assert U.to_display(30 * PSI, "stress", "us") == pytest.approx(30.0, rel=RTOL)
    assert U.to_display(IN, "length", "us") == pytest.approx(1.0, rel=RTOL)
    assert U.to_display(LBF, "force", "us") == pytest.approx(1.0, rel=RTOL)
    assert U.to_display(None, "stress", "us") is None
    arr = U.to_display(np.array([PSI, 2 * PSI]), "stress", "us")
    np.testing.assert_allclose(arr, [1.0, 2.0], rtol=RTOL)


def test_labels():
    assert [U.unit_label(k, "us") for k in ("stress", "modulus", "length", "force", "strain")] == \
        ["psi", "psi", "in", "lb", "in/in"]
    assert [U.unit_label(k, "si") for k in ("stress", "modulus", "length", "force", "energy")] == \
        ["Pa", "Pa", "m", "N", "J"]
    assert U.unit_label("dimensionless", "us") == ""


def test_unknown_system_or_kind():
    with pytest.raises(InputError, match="units"):
        U.parse_quantity("1", "stress", "cgs", "--x")
    with pytest.raises(InputError, match="kind"):
        U.parse_quantity("1", "speed", "us", "--x")


def test_registry_is_a_lazy_singleton():
    assert U.registry() is U.registry()
    # bare numbers never build it (pint's import and registry cost about a second), nor do the
    # units of the frozen table (U.PINT_FACTORS); a unit outside it does
    code = ("import sys; from virtual_lab import units as U; "
            "U.parse_quantity('30', 'stress', 'us', '--x'); U.parse_quantity(5, 'length', 'si', '--x'); "
            "assert 'pint' not in sys.modules, 'pint imported for a bare number'; "
            "U.parse_quantity('30 psi', 'stress', 'us', '--x'); U.parse_quantity('0.1 in', 'length', 'us', '--x'); "
            "assert 'pint' not in sys.modules, 'pint imported for a unit of the table'; "
            "U.parse_quantity('2 bar', 'stress', 'us', '--x'); assert 'pint' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
