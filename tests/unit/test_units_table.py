"""The frozen table of pint's factors (virtual_lab.units.PINT_FACTORS, PINT_OFFSETS) gives the
same doubles as pint itself: every entry, for values spread over the float range (signs, zero,
tiny, huge, integers), through each path that reads it — rig files (``convert`` against
``Quantity(v, unit).to(target)``), typed quantities (``parse_quantity`` with and without the
table) and protocol texts (``table_quantity`` against ``Quantity(text).to(target)``).  Exact
equality, no tolerance: the table exists to skip importing pint, never to change a value.
"""

import math

import numpy as np
import pytest

from virtual_lab import units as U

pint = pytest.importorskip("pint")

#: values met in files and typed by people, and the awkward ones
VALUES = [0.0, -0.0, 1.0, -1.0, 0.1, 0.2, 1.8, 5.0, 30.0, 2.5e-3, 1e-300, 1e300, 123456789.0, 10e6,
          *np.random.default_rng(11).uniform(-1e4, 1e4, 40).tolist(),
          *np.exp(np.random.default_rng(12).uniform(-300, 300, 40)).tolist()]
KIND_OF_TARGET = {"Pa": "stress", "m": "length", "N": "force", "J": "energy", "s": "time", "": "strain",
                  "dimensionless": "dimensionless"}


def _same(a: float, b: float) -> bool:
    return math.copysign(1.0, a) == math.copysign(1.0, b) and (a == b or (a != a and b != b))


@pytest.mark.parametrize("pair", sorted(U.PINT_FACTORS) + sorted(U.PINT_OFFSETS))
def test_convert_is_pint_bit_for_bit(pair):
    unit, target = pair
    ureg = U.registry()
    for v in VALUES:
        try:
            expected = float(ureg.Quantity(v, unit).to(target).magnitude)
        except pint.DimensionalityError:  # a mass for a force: parse_quantity's weight path
            expected = None
        if expected is None:
            continue
        got = U.convert(v, unit, target)
        assert _same(got, expected), (pair, v, got, expected)


@pytest.mark.parametrize("pair", sorted(p for p in U.PINT_FACTORS if p[1] in KIND_OF_TARGET))
def test_typed_quantities_are_pint_bit_for_bit(pair):
    unit, target = pair
    kind = KIND_OF_TARGET[target]
    for v in VALUES:
        for text in (f"{v!r} {unit}", f"{v!r}{unit}", f" {v:.6g}  {unit} "):
            if "inf" in text or "nan" in text:
                continue
            got, expected = (_outcome(parse, text, kind) for parse in (
                lambda t, k: U.parse_quantity(t, k, "us", "--x"),
                lambda t, k: U._parse_with_pint(t, t.strip(), U._kind(k), "us", "--x")))
            assert got == expected if isinstance(got, str) else _same(got, expected), (text, got, expected)


def _outcome(parse, text, kind):
    """The value, or the error's text (an overflow to inf is refused by both paths alike)."""
    try:
        return parse(text, kind)
    except U.InputError as exc:
        return str(exc)


@pytest.mark.parametrize("text, target", [
    ("0.2 s", "s"), ("1.8 s", "s"), ("30 day", "s"), ("50 ms", "s"), ("2 min", "s"), ("5 %", "dimensionless"),
    ("-3 psi", "Pa"), ("+.5 in", "m"), ("1e-3 in", "m"), ("7. lbf", "N"), ("-0 %", ""),
])
def test_protocol_texts_are_pint_bit_for_bit(text, target):
    got = U.table_quantity(text, target)
    assert got is not None
    assert _same(got, float(U.registry().Quantity(text).to(target).magnitude))


@pytest.mark.parametrize("text", ["30 psi psi", "psi", "30 bar", "3 * psi", "30 in", "1/2 s", "", "20 degC"])
def test_texts_outside_the_table_are_left_to_pint(text):
    assert U.table_quantity(text, "Pa") is None
    assert U.table_quantity(text, "K") is None  # pint refuses an offset unit in an expression
