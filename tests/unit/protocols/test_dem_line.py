"""``specimen model=dem`` in a protocol (parsing only: no LAMMPS needed) and the stresses the
DEM's surrogate is calibrated at (protocols.scene.surrogate_calibration)."""

import pytest

from virtual_lab.protocols.parser import ProtocolError, parse_protocol
from virtual_lab.protocols.program import compile_protocol
from virtual_lab.protocols.scene import surrogate_calibration
from virtual_lab.protocols.steps import DemSpecimenStep

PSI = 6894.757293168
LOAD = 'seat sigma3=3\nconfine sigma3=10\nload deviator=15 cycles=5 record=5\nconfine sigma3=30\nload deviator=20 cycles=5 record=5\n'


def step(line):
    proto = parse_protocol(line + "\n" + LOAD, "t.protocol")
    return proto, proto.specimen()


def test_a_lattice_line():
    proto, s = step('specimen model=dem lattice=fcc cells=3 friction=0.5 stress_tol=1e-5')
    assert isinstance(s, DemSpecimenStep) and s.kind == "specimen"
    opts = s.factory_options()
    assert opts["model"] == "dem" and opts["packing"]["lattice"] == "fcc" and opts["packing"]["cells"] == 3
    assert opts["friction"] == 0.5 and opts["modulus"] == pytest.approx(10e6 * PSI, rel=1e-12)  # the array defaults
    assert opts["servo"].stress_tol == 1e-5 and opts["servo"].force_tol == 1e-5
    # calibrated at every sigma3 the protocol cycles at, up to its largest deviator
    cal = surrogate_calibration(compile_protocol(proto), s)
    assert cal["sigma3"] == pytest.approx((10 * PSI, 30 * PSI), rel=1e-12)
    assert cal["deviator"] == pytest.approx(20 * PSI, rel=1e-12) and cal["levels"] == 3 and cal["held_out_sigma3"] == ()
    # the default surrogate: auto (the smaller error on selection points), extended outside
    assert (cal["surrogate"], cal["outside"]) == ("auto", "extend") and "selection points" in s.describe()
    assert "selection_sigma3" not in cal  # the selection points: every other held-out point


def test_the_surrogate_is_chosen_on_the_line():
    proto, s = step("specimen model=dem lattice=fcc surrogate=hypothesis")
    cal = surrogate_calibration(compile_protocol(proto), s)
    assert cal["surrogate"] == "hypothesis" and "Eq 1.1" in s.describe()
    proto, s = step("specimen model=dem lattice=fcc surrogate=table outside=refuse")
    assert surrogate_calibration(compile_protocol(proto), s)["outside"] == "refuse"
    assert "interpolation table" in s.describe()
    proto, s = step('specimen model=dem lattice=fcc surrogate=auto select="15,20 psi"')
    cal = surrogate_calibration(compile_protocol(proto), s)
    assert cal["surrogate"] == "auto" and cal["selection_sigma3"] == pytest.approx((15 * PSI, 20 * PSI), rel=1e-12)


def test_a_packing_file_keeps_its_material(tmp_path):
    (tmp_path / "p.npz").write_bytes(b"")
    proto = parse_protocol("specimen model=dem packing=p.npz calibrate=5,30 held_out=20\n" + LOAD,
                           str(tmp_path / "t.protocol"))
    s = proto.specimen()
    assert s.packing == str(tmp_path / "p.npz")  # relative to the protocol file
    assert (s.modulus, s.poisson, s.friction) == (None, None, None)
    cal = surrogate_calibration(compile_protocol(proto), s)
    assert cal["sigma3"] == pytest.approx((5 * PSI, 30 * PSI)) and cal["held_out_sigma3"] == pytest.approx((20 * PSI,))


def test_random_packing_parameters():
    _, s = step("specimen model=dem particles=200 psd=sand-20-40 seed=4")
    assert s.factory_options()["packing"] == {"particles": 200, "psd": "sand-20-40", "seed": 4,
                                               "sigma3": pytest.approx(30 * PSI)}


@pytest.mark.parametrize("line, key", [
    ("specimen model=dem", "packing"),
    ("specimen model=dem lattice=fcc particles=100 psd=uniform seed=1", "packing"),
    ("specimen model=dem lattice=bcc", "lattice"),
    ("specimen model=dem particles=0 psd=uniform seed=1", "particles"),
    ("specimen model=dem particles=100 psd=gravel seed=1", "psd"),
    ("specimen model=dem particles=100 psd=uniform", "seed"),
    ("specimen model=dem lattice=fcc seed=3", "seed"),
    ("specimen model=dem lattice=fcc levels=1", "levels"),
    ("specimen model=dem lattice=fcc cells=1", "cells"),
    ("specimen model=dem lattice=fcc array=fcc", "array"),
    ("specimen model=dem lattice=fcc surrogate=spline", "surrogate"),
    ("specimen model=dem lattice=fcc outside=clamp", "outside"),
    ("specimen model=dem lattice=fcc surrogate=table select=15", "select"),
    ("specimen model=dem lattice=fcc select=-1", "select"),
])
def test_bad_dem_lines_name_the_option(line, key):
    with pytest.raises(ProtocolError) as info:
        step(line)
    assert info.value.field.endswith(f"specimen.{key}"), info.value.field


def test_a_bad_surrogate_is_one_line_naming_the_allowed_values():
    with pytest.raises(ProtocolError) as info:
        step("specimen model=dem lattice=fcc surrogate=spline")
    text = str(info.value)
    assert "\n" not in text and "spline" in text and "auto, table, hypothesis" in text


def test_no_surrogate_when_every_cycle_is_recorded():
    proto = parse_protocol("specimen model=dem lattice=fcc\nconfine sigma3=10\nload deviator=5 cycles=2 record=1,2\n",
                           "t.protocol")
    assert surrogate_calibration(compile_protocol(proto), proto.specimen()) is None
