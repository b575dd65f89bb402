"""The registry of component versions (virtual_lab.hardware.registry) and the shared input checks
(virtual_lab.hardware.validation)."""

from pathlib import Path

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware import registry, validation
from virtual_lab.rig.rigfile import SCHEMA, parse_rig_text

TTI = Path(__file__).resolve().parents[3] / "rigs" / "tti-1966.toml"


def _public(obj) -> set[str]:
    return {n for n in dir(obj) if not n.startswith("_") and callable(getattr(obj, n))}


def test_every_component_has_a_full_and_an_ideal_version():
    for component, versions in registry.COMPONENTS.items():
        assert "full" in versions and "ideal" in versions, component
        assert registry.versions(component) == tuple(versions)


def test_every_version_builds_with_the_same_interface_as_the_full_one():
    """Each version is built from its parameters (None: the defaults) and has the full version's
    public methods, so the rig uses any of them without asking which it is."""
    for component, versions in registry.COMPONENTS.items():
        full = registry.build(component, "full")
        for version in versions:
            part = registry.build(component, version)
            missing = _public(full) - _public(part)
            assert not missing, (component, version, missing)


def test_the_rig_file_accepts_exactly_the_registry_versions():
    text = TTI.read_text(encoding="utf-8")
    head, _ = text.split("[fidelity]")
    for component, versions in registry.COMPONENTS.items():
        for version in versions:
            spec = parse_rig_text(head + f'[fidelity]\n{component} = "{version}"\n', "tti.toml")
            assert spec.fidelity[component] == version
        with pytest.raises(InputError) as info:
            parse_rig_text(head + f'[fidelity]\n{component} = "best"\n', "tti.toml")
        assert info.value.field == f"fidelity.{component}"
        assert ", ".join(versions) in str(info.value)
    with pytest.raises(InputError) as info:
        parse_rig_text(head + '[fidelity]\nlamp = "full"\n', "tti.toml")
    assert info.value.field == "fidelity.lamp"
    # every component has its parameters in the rig file, every parameter table is a component or a setting
    tables = {t.split(".")[0] for t in SCHEMA}
    assert set(registry.COMPONENTS) <= tables and tables - set(registry.COMPONENTS) == {"rig", "trace"}


def test_build_refuses_unknown_names():
    with pytest.raises(InputError) as info:
        registry.build("galvanometer", "quick")
    assert info.value.field == "fidelity.galvanometer"
    with pytest.raises(InputError) as info:
        registry.versions("lamp")
    assert info.value.field == "fidelity.lamp"


# ----------------------------------------------------------------------------- validation helpers
def test_check_range_names_the_field_the_value_and_the_range():
    assert validation.check_range("x", 2.0, 0.0, 3.0, "m") == 2.0
    for bad in (-1.0, 4.0, float("nan"), float("inf")):
        with pytest.raises(InputError) as info:
            validation.check_range("x", bad, 0.0, 3.0, "m")
        assert info.value.field == "x" and info.value.allowed == "[0.0, 3.0] m"
    for bad in (True, "2", None):
        with pytest.raises(InputError) as info:
            validation.check_range("x", bad, 0.0, None)
        assert info.value.allowed == "a real number in [0.0, inf]"


def test_check_ranges_of_a_parameter_dataclass():
    from virtual_lab.hardware.reader import ReaderParams

    ReaderParams(pitch=None)  # an optional field may be None
    with pytest.raises(InputError) as info:
        ReaderParams(error_sigma=-1e-3)
    assert info.value.field == "error_sigma" and "[0.0, 0.01] m" in str(info.value)


def test_check_finite():
    np.testing.assert_array_equal(validation.check_finite("a", [1, 2]), [1.0, 2.0])
    for bad, positive in (([1.0, np.nan], False), ([np.inf], False), ("x", False), ([0.0], True)):
        with pytest.raises(InputError) as info:
            validation.check_finite("a", bad, positive=positive)
        assert info.value.field == "a"


def test_as_generator():
    g = np.random.default_rng(1)
    assert validation.as_generator(g) is g
    assert validation.as_generator(3).random() == np.random.default_rng(3).random()
    for bad in (-1, 1.5, True, None):
        with pytest.raises(InputError) as info:
            validation.as_generator(bad, needed_for="a test")
        assert info.value.field == "rng" and "a test" in str(info.value)
