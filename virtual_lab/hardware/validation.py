"""Input checks shared by the hardware components and the rig: ranges, finite arrays, choices.

Every check raises :class:`~virtual_lab.errors.InputError` naming the field, the value and what
is allowed; nothing here returns NaN or inf.  A parameter dataclass declares its limits in a
class-level ``RANGES`` (field -> (lo, hi), ``None`` for unbounded) and its units in ``UNITS``;
:func:`check_ranges` checks every listed field (tuples element by element, a field whose default
is ``None`` may be ``None``).
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from ..errors import InputError

__all__ = ["check_range", "check_ranges", "check_finite", "all_finite", "check_choice", "check_bool", "finite_result",
           "scalar_or_array", "as_generator", "parameters_of", "memo_on_array", "read_only"]


def _allowed(lo, hi, unit: str) -> str:
    low = "-inf" if lo is None else lo
    high = "inf" if hi is None else hi
    return f"[{low}, {high}] {unit}".rstrip()


def check_range(field: str, value, lo=None, hi=None, unit: str = ""):
    """``value`` if it is a real number (not a bool) in [lo, hi] (``None``: unbounded);
    InputError(field, value, "[lo, hi] unit") otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(field, value, f"a real number in {_allowed(lo, hi, unit)}")
    v = float(value)
    if not math.isfinite(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
        raise InputError(field, value, _allowed(lo, hi, unit))
    return value


def check_ranges(params, prefix: str = "") -> None:
    """Check the fields of a parameter dataclass listed in its ``RANGES`` (see the module
    docstring); the field is named ``prefix + name`` (``name[i]`` for a tuple element)."""
    cls = type(params)
    units = getattr(cls, "UNITS", {})
    optional = {f.name for f in fields(params) if f.default is None}
    for name, (lo, hi) in cls.RANGES.items():
        value = getattr(params, name)
        if value is None and name in optional:
            continue
        items = list(enumerate(value)) if isinstance(value, tuple) else [(None, value)]
        for i, v in items:
            label = prefix + (name if i is None else f"{name}[{i}]")
            check_range(label, v, lo, hi, units.get(name, ""))


def check_finite(field: str, x, *, positive: bool = False) -> np.ndarray:
    """``x`` as a float array; InputError naming ``field`` if it is not finite (or not > 0)."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, x, "a real number or array of real numbers") from None
    if not all_finite(arr):
        raise InputError(field, x, "finite values (no NaN or inf)")
    if positive and arr.size and not _MIN(arr, None) > 0.0:
        raise InputError(field, x, "values > 0")
    return arr


_MAX, _MIN = np.maximum.reduce, np.minimum.reduce


def all_finite(arr: np.ndarray) -> bool:
    """Whether every element of the float array is finite: its largest and smallest elements are
    (a NaN propagates through both reductions; two reductions cost less than a mask)."""
    if not arr.size:
        return True
    return math.isfinite(_MAX(arr, None)) and math.isfinite(_MIN(arr, None))


def finite_result(field: str, value, x: np.ndarray) -> np.ndarray:
    """``x`` if every element is finite; InputError naming the input ``field`` that made an
    overflowing result otherwise."""
    if not all_finite(np.asarray(x, dtype=float)):
        raise InputError(field, value, "values small enough for a finite result")
    return x


def check_choice(field: str, value, choices) -> None:
    """InputError unless ``value`` is one of ``choices`` (a bool never is)."""
    try:
        ok = not isinstance(value, bool) and value in choices
    except TypeError:  # an unhashable value tested against a dict
        ok = False
    if not ok:
        raise InputError(field, value, f"one of {tuple(choices)}")


def check_bool(field: str, value) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(field, value, "True or False")


def scalar_or_array(x: np.ndarray):
    """A 0-d array as a numpy scalar, any other array unchanged."""
    return x[()] if x.ndim == 0 else x


def as_generator(rng, *, needed_for: str = "a random draw") -> np.random.Generator:
    """A ``numpy.random.Generator`` from a Generator or an integer seed >= 0; InputError otherwise."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise InputError("rng", rng, f"a numpy.random.Generator or a seed >= 0 (needed for {needed_for})")


def parameters_of(cls: type, params):
    """``params`` if it is a ``cls`` (a parameter dataclass), ``cls()`` (its defaults) if None;
    InputError("params", ...) otherwise."""
    if params is None:
        return cls()
    if not isinstance(params, cls):
        raise InputError("params", params, f"a {cls.__name__} instance")
    return params


_ARRAY_MEMO: dict = {}
_ARRAY_MEMO_SIZE = 64


def memo_on_array(t: np.ndarray, key, compute):
    """``compute(t)``, remembered for the read-only array ``t`` itself (its identity) and ``key``.

    The rig's time grid of a cycle is one read-only array shared by its cycles, so what the
    hardware derives from it (steps, validity, filter constants) is derived once.  A writeable
    array (or a view, whose base could) is never remembered; the memo holds ``t`` so its identity
    cannot be reused while remembered, and keeps the last few entries."""
    if not isinstance(t, np.ndarray) or t.flags.writeable or not t.flags.owndata:
        return compute(t)
    slot = (id(t), key)
    hit = _ARRAY_MEMO.get(slot)
    if hit is not None and hit[0] is t:
        return hit[1]
    value = compute(t)
    if len(_ARRAY_MEMO) >= _ARRAY_MEMO_SIZE:
        del _ARRAY_MEMO[next(iter(_ARRAY_MEMO))]
    _ARRAY_MEMO[slot] = (t, value)
    return value


def read_only(x) -> np.ndarray:
    """``x`` as a C-contiguous float64 array that cannot be written: ``x`` itself if it is one, a
    read-only view of it otherwise (no copy unless the layout or dtype needs one).

    A compiled kernel is specialised on its arrays' writability as well as their layout, so an
    input passed sometimes writeable and sometimes read-only (the rig's shared time grid) is
    compiled, cached and loaded twice; the kernels' callers pass the arrays a kernel only reads
    through this, so each kernel has one specialisation (issue 11)."""
    a = np.ascontiguousarray(x, dtype=float)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a
