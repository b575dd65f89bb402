"""What every hardware component shares: its parameter dataclass refuses a bad value with an
InputError naming the field (and saying it), declares ``UNITS`` for every field and ``RANGES`` for
fields only, and its factory builds its versions by name and refuses an unknown one."""

import dataclasses

import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import Bridge, BridgeParams, IdealBridge, make_bridge
from virtual_lab.hardware.bridge_balance import (
    BridgeBalanceParams,
    BridgeBalanceUnit,
    IdealBridgeBalanceUnit,
    make_bridge_balance,
)
from virtual_lab.hardware.deflection import (
    DeflectionParams,
    DeflectionTransducer,
    IdealDeflectionTransducer,
    make_deflection_transducer,
)
from virtual_lab.hardware.galvanometer import GalvanometerParams
from virtual_lab.hardware.load_cell import IdealLoadCell, LoadCell, LoadCellParams, make_load_cell
from virtual_lab.hardware.reader import ReaderParams
from virtual_lab.hardware.timer import TimerParams

BAD_PARAMS = {
    BridgeParams: [
        ({"arm_resistance": (350.0, -350.0, 350.0, 350.0)}, "arm_resistance[1]"),
        ({"arm_resistance": (350.0, 350.0, 350.0)}, "arm_resistance"),
        ({"gauge_factor": 0.0}, "gauge_factor"),
        ({"gauge_factor": float("nan")}, "gauge_factor"),
        ({"lead_resistance": -1.0}, "lead_resistance"),
        ({"temperature_compensated": "yes"}, "temperature_compensated"),
    ],
    GalvanometerParams: [
        ({"damping_ratio": -0.1}, "damping_ratio"),
        ({"natural_frequency": 0.0}, "natural_frequency"),
        ({"natural_frequency": float("nan")}, "natural_frequency"),
        ({"current_sensitivity": 0.0}, "current_sensitivity"),
        ({"coil_resistance": -1.0}, "coil_resistance"),
        ({"damping_resistance": float("inf")}, "damping_resistance"),
    ],
    DeflectionParams: [
        ({"blade_thickness": -1e-3}, "blade_thickness"),
        ({"blade_length": 0.0}, "blade_length"),
        ({"gauge_position": 0.06}, "gauge_position"),
        ({"tip_fraction": 0.0}, "tip_fraction"),
        ({"youngs_modulus": float("nan")}, "youngs_modulus"),
    ],
    LoadCellParams: [
        ({"inner_diameter": 0.04}, "inner_diameter"),
        ({"youngs_modulus": -68.9e9}, "youngs_modulus"),
        ({"poisson_ratio": 0.6}, "poisson_ratio"),
        ({"gauge_resistance": 0.0}, "gauge_resistance"),
        ({"excitation": 0.0}, "excitation"),
        ({"outer_diameter": float("inf")}, "outer_diameter"),
    ],
    BridgeBalanceParams: [
        ({"attenuation": 3.0}, "attenuation"),
        ({"calibration_arm": 5}, "calibration_arm"),
        ({"calibration_arm": 1.5}, "calibration_arm"),
        ({"nominal_excitation": 0.0}, "nominal_excitation"),
        ({"calibration_resistance": -1.0}, "calibration_resistance"),
        ({"balance_resolution": 1e-2, "balance_range": 1e-3}, "balance_resolution"),
    ],
    ReaderParams: [
        ({"resolution": 0.0}, "resolution"),
        ({"error_sigma": -1e-4}, "error_sigma"),
        ({"pitch": 0.0}, "pitch"),
        ({"resolution": float("nan")}, "resolution"),
    ],
    TimerParams: [
        # the cam cannot hold a dwell outside 2 % to 98 % of the revolution
        *[({"dwell_fraction": dwell}, "dwell_fraction") for dwell in (0.0, 0.019, 0.981, 1.0, float("nan"))],
        ({"motor_speed": 0.0}, "motor_speed"),
        ({"gear_ratio": -1.0}, "gear_ratio"),
        ({"cam_phase": 1.0}, "cam_phase"),
        ({"switch_jitter": -1e-3}, "switch_jitter"),
    ],
}


@pytest.mark.parametrize("params, kwargs, field", [
    pytest.param(params, kwargs, field, id=f"{params.__name__}-{i}")
    for params, cases in BAD_PARAMS.items() for i, (kwargs, field) in enumerate(cases)])
def test_bad_params_name_the_field(params, kwargs, field):
    with pytest.raises(InputError) as exc:
        params(**kwargs)
    assert exc.value.field == field
    assert field in str(exc.value)


@pytest.mark.parametrize("params", list(BAD_PARAMS), ids=lambda params: params.__name__)
def test_units_for_every_field_and_ranges_for_fields_only(params):
    names = {f.name for f in dataclasses.fields(params)}
    assert set(params.UNITS) == names
    assert set(params.RANGES) <= names


#: factory, its full version, its ideal version, a name it does not know
FACTORIES = [
    (make_bridge, Bridge, IdealBridge, "perfect"),
    (make_load_cell, LoadCell, IdealLoadCell, "best"),
    (make_deflection_transducer, DeflectionTransducer, IdealDeflectionTransducer, "x"),
    (make_bridge_balance, BridgeBalanceUnit, IdealBridgeBalanceUnit, "real"),
]


@pytest.mark.parametrize("factory, full, ideal, unknown", FACTORIES, ids=lambda x: getattr(x, "__name__", x))
def test_fidelity_by_name(factory, full, ideal, unknown):
    assert isinstance(factory(fidelity="ideal"), ideal)
    assert type(factory()) is full
    assert type(factory(fidelity="full")) is full
    assert full.fidelity == "full" and ideal.fidelity == "ideal"
    with pytest.raises(InputError) as exc:
        factory(fidelity=unknown)
    assert exc.value.field == "fidelity"
