"""virtual_lab.units.to_si: the values of the Python API (SI numbers, texts with units, pint
quantities of any registry, lists of them) as SI floats or arrays.

Expected values come from pint itself (the conversion the command line uses too), so equality
is exact: the function may only multiply a magnitude by pint's factor for its unit.  The psi
of virtual_lab.constants (NIST SP 811) and pint's agree to a few ulp (1e-15 relative).
"""

import subprocess
import sys

import numpy as np
import pytest

from virtual_lab import units
from virtual_lab.constants import INCH, POUND_FORCE, PSI
from virtual_lab.errors import InputError


def pint_si(magnitude, unit, si_unit):
    return units.registry().Quantity(magnitude, unit).to(si_unit).magnitude


def test_bare_numbers_are_si_and_keep_their_shape():
    assert units.to_si(30, "stress", "sigma3") == 30.0
    assert isinstance(units.to_si(30, "stress", "sigma3"), float)
    assert units.to_si(np.float32(0.5), "length", "radius") == 0.5
    got = units.to_si([1.0, 2.0, 3.0], "stress", "dsigma1")
    assert isinstance(got, np.ndarray) and got.tolist() == [1.0, 2.0, 3.0]
    assert units.to_si(np.array([[1.0, 2.0]]), "stress", "path").shape == (1, 2)
    assert units.to_si("30", "stress", "sigma3") == 30.0  # a text with a number only is SI too


@pytest.mark.parametrize("text, kind, magnitude, unit, si_unit", [
    ("30 psi", "stress", 30, "psi", "Pa"),
    ("206.8 kPa", "stress", 206.8, "kPa", "Pa"),
    ("0.1 in", "length", 0.1, "inch", "m"),
    ("44.5 N", "force", 44.5, "N", "N"),
    ("50 ms", "time", 50, "ms", "s"),
    ("20 %", "dimensionless", 20, "percent", ""),
])
def test_texts_convert_as_pint_does(text, kind, magnitude, unit, si_unit):
    assert units.to_si(text, kind, "x") == pint_si(magnitude, unit, si_unit)


def test_us_units_match_the_constants():
    # NIST SP 811 factors of virtual_lab.constants; pint builds them in another order (a few ulp)
    assert units.to_si("30 psi", "stress", "x") == pytest.approx(30 * PSI, rel=1e-15)
    assert units.to_si("0.1 in", "length", "x") == pytest.approx(0.1 * INCH, rel=1e-15)
    assert units.to_si("10 lb", "force", "x") == pytest.approx(10 * POUND_FORCE, rel=1e-15)  # lb = lbf, as in the report


def test_pint_quantities_of_any_registry_and_mixed_lists():
    import pint

    other = pint.UnitRegistry()
    assert units.to_si(other.Quantity(30, "psi"), "stress", "x") == pint_si(1, "psi", "Pa") * 30
    arr = units.to_si(other.Quantity([1.0, 2.0], "kPa"), "stress", "x")
    assert arr.tolist() == [1000.0, 2000.0]
    mixed = units.to_si([1000.0, "2 kPa", other.Quantity(3, "kPa")], "stress", "x")
    assert mixed.tolist() == [1000.0, 2000.0, 3000.0]
    pairs = units.to_si([("2 kPa", 1000.0), ("3 kPa", "1 kPa")], "stress", "path")
    assert pairs.tolist() == [[2000.0, 1000.0], [3000.0, 1000.0]]


@pytest.mark.parametrize("value", ["psi", " kPa", "30 in", "abc", "", "nan", "inf psi", None, True, float("nan"),
                                   [1.0, float("inf")], {"a": 1}, [[1.0, 2.0], [3.0]], ["1 kPa", "psi"]])
def test_bad_values_name_the_field(value):
    with pytest.raises(InputError) as err:
        units.to_si(value, "stress", "modulus")
    assert err.value.field == "modulus"
    assert "[Pa]" in err.value.allowed and "psi" in err.value.allowed


def test_a_quantity_of_the_wrong_dimension_names_the_field():
    with pytest.raises(InputError) as err:
        units.to_si(units.registry().Quantity(3, "m"), "stress", "sigma3")
    assert err.value.field == "sigma3"


def test_bare_numbers_never_import_pint(tmp_path):
    code = ("import sys\nfrom virtual_lab import units\n"
            "units.to_si(3.0, 'stress', 'x'); units.to_si([1, 2], 'length', 'x'); units.to_si('4', 'time', 'x')\n"
            "assert 'pint' not in sys.modules\n"
            "units.to_si('4 s', 'time', 'x'); assert 'pint' not in sys.modules  # a unit of units.PINT_FACTORS\n"
            "units.to_si('4 fortnight', 'time', 'x'); assert 'pint' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)
