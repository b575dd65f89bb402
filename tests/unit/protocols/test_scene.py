"""The scene's fidelity as one typed object: written into a run file's start block by
``SceneFidelity.to_start`` and read back by ``scene_fidelity_of`` (through HDF5 as well), and
the shakedown detector the dispatcher uses."""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.protocols.scene import SHAKEDOWN_TOL, SceneFidelity, Shakedown, scene_fidelity_of
from virtual_lab.records import Calibration, Channel, RecordWriter, Start, read_record

COMPONENTS = {"timer": "full", "galvanometer": "static", "reader": "ideal"}


def test_policies():
    auto, full = SceneFidelity.for_policy("auto", COMPONENTS), SceneFidelity.for_policy("full", COMPONENTS)
    assert (auto.specimen_only_unrecorded, auto.jump) == (True, True)
    assert (full.specimen_only_unrecorded, full.jump) == (False, False)
    assert auto.shakedown_tolerance == SHAKEDOWN_TOL == 1e-13 and auto.shakedown_cycles == 2
    assert dict(auto.components) == COMPONENTS


def test_round_trip_through_the_run_file(tmp_path):
    scene = SceneFidelity.for_policy("full", COMPONENTS)
    start = scene.to_start(Start(seed=3, metadata={"protocol": "p"}))
    # the readable entries of Start.fidelity, and the typed record in the metadata
    assert start.fidelity["run"] == "full" and start.fidelity["component.galvanometer"] == "static"
    assert start.fidelity["scene.shaken-down cycles"] == "simulated"
    assert start.metadata["protocol"] == "p" and start.metadata["scene fidelity"]["policy"] == "full"
    assert scene_fidelity_of(start) == scene
    path = tmp_path / "r.h5"
    RecordWriter(path, start, {"load": Channel("load", "force", Calibration(1.0))}).close("success")
    back = scene_fidelity_of(read_record(path).start)
    assert back == scene and isinstance(back.shakedown_tolerance, float)


def test_differences_name_each_choice():
    a = SceneFidelity.for_policy("auto", COMPONENTS)
    b = SceneFidelity.for_policy("full", {**COMPONENTS, "reader": "full"})
    diff = a.differences(b)
    assert [d.split()[0] for d in diff] == ["policy", "specimen_only_unrecorded", "jump", "components"]
    assert "'auto' -> 'full'" in diff[0]
    assert a.differences(SceneFidelity.for_policy("auto", dict(COMPONENTS))) == []


def test_files_without_the_typed_record():
    # engines before the typed record wrote only the readable entries: the policy's choices
    old = Start(fidelity={"component.timer": "full", "scene.unrecorded cycles": "specimen only", "run": "auto"})
    assert scene_fidelity_of(old) == SceneFidelity.for_policy("auto", {"timer": "full"})
    assert scene_fidelity_of(Start()) is None  # not written by the replay engine
    with pytest.raises(InputError) as info:
        scene_fidelity_of(Start(metadata={"scene fidelity": {"policy": "fast"}}))
    assert info.value.field == "start.metadata.scene fidelity"


@pytest.mark.parametrize("kwargs, field", [({"policy": "fast"}, "--fidelity"),
                                           ({"shakedown_tolerance": float("nan")}, "scene.shakedown_tolerance"),
                                           ({"shakedown_tolerance": -1.0}, "scene.shakedown_tolerance"),
                                           ({"shakedown_cycles": 0}, "scene.shakedown_cycles")])
def test_bad_scene(kwargs, field):
    with pytest.raises(InputError) as info:
        SceneFidelity(**kwargs)
    assert info.value.field == field


def test_shakedown_needs_repeats_within_the_tolerance():
    s = Shakedown(SceneFidelity())
    key = np.array([1e-3, -2e-4])
    for k in range(2):
        s.observe(key.copy())
        assert not s.shaken_down
    s.observe(key.copy())
    assert s.shaken_down  # two consecutive repeats
    s.observe(key * (1 + 2e-13))  # a relative change above 1e-13 of the largest strain
    assert not s.shaken_down
    s.observe(key * (1 + 2e-13) + 5e-17)  # 5e-17 < 1e-13 x 1e-3
    s.observe(key * (1 + 2e-13) + 5e-17)
    assert s.shaken_down
    s.reset()
    assert not s.shaken_down
