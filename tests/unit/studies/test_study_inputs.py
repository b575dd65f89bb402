"""Every study refuses bad input with an InputError naming the field, before it writes anything."""

import pytest

from virtual_lab.errors import InputError
from virtual_lab.studies import instrument_error, reduction_validation, speed_error

BAD_INPUT = {
    instrument_error: [
        ({"samples": 0}, "--samples"),
        ({"parameters": ["sunspots"]}, "parameters"),
        ({"parameters": []}, "parameters"),
        ({"replicates": 0}, "replicates"),
        ({"seed": -2}, "--seed"),
    ],
    reduction_validation: [
        ({"protocols": ["nonsense"]}, "protocols"),
        ({"protocols": []}, "protocols"),
        ({"components": []}, "components"),
        ({"components": ["lamp"]}, "components"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"seed": -1}, "--seed"),
    ],
    speed_error: [
        ({"knobs": ["warp"]}, "knobs"),
        ({"knobs": []}, "knobs"),
        ({"knobs": {"internal_rate": ()}}, "knobs.internal_rate"),
        ({"knobs": {"internal_rate": (50.0,)}}, "knobs.internal_rate"),
        ({"repeats": 0}, "repeats"),
        ({"reference": {"internal_rate": 1e4}}, "reference"),
        ({"drift": "yes"}, "drift"),
    ],
}
CASES = [pytest.param(study, kwargs, field, id=f"{study.__name__.rsplit('.', 1)[-1]}-{field}-{i}")
         for study, cases in BAD_INPUT.items() for i, (kwargs, field) in enumerate(cases)]


@pytest.mark.parametrize("study, kwargs, field", CASES)
def test_bad_input_is_refused_and_nothing_written(tmp_path, study, kwargs, field):
    out = tmp_path / "o"
    with pytest.raises(InputError) as info:
        study.run(out, executor="serial", **kwargs)
    assert info.value.field == field
    assert not out.exists()
