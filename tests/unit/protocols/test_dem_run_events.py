"""What a DEM run writes into its run file besides the cycles (no LAMMPS: a Hertzian stand-in
plays the DEM specimen, as in tests/unit/specimen/dem/test_table.py): the DEM servo's report of
every point of the recorded cycles (events ``dem_servo_point``, read back with
``protocols.scene.servo_points``) and the table surrogate's extrapolation on an unrecorded cycle
whose deviator (22 psi) is beyond its DEM points (20 psi): one ``surrogate_extrapolated`` event,
excursion 0.1 — the rig's peak deviator is the protocol's to round-off on the ideal rig."""

from pathlib import Path

import numpy as np
import pytest

from virtual_lab.protocols import engine
from virtual_lab.protocols.parser import parse_protocol
from virtual_lab.protocols.scene import SURROGATE_KEY, servo_points
from virtual_lab.records import read_record
from virtual_lab.rig.rigfile import load_rig
from virtual_lab.specimen.dem.hybrid import DemWithSurrogate, calibrate
from virtual_lab.specimen.dem.table import TableSurrogate, fit_table

ROOT = Path(__file__).resolve().parents[3]
PSI = 6894.757293168


class HertzStandIn(TableSurrogate):
    """An isotropic secant law with E ∝ p^(1/3) in the DEM's place; each solve a 'servo point'."""

    def __init__(self):
        super().__init__(fit_table([(1.0, 1.0, 0.0, 0.0)]))
        self.reports = []

    def _commit(self, s1, s3):
        E = 150e3 * PSI * (((s1 + 2 * s3) / 3) / (20 * PSI)) ** (1 / 3)
        self.reports.append({"steps": 10 + len(self.reports), "moves": 1, "converged": True, "stress_error": 1e-6,
                             "unbalanced": 2e-6, "target_sigma1": s1, "target_sigma3": s3, "reason": ""})
        self.eps[0] = ((s1 - 0.3 * s3) / E, (s3 - 0.15 * (s1 + s3)) / E)
        self.s[0] = (s1, s3)
        return True

    def close(self):
        """Nothing to release (a DemSpecimen closes its LAMMPS instance here)."""


PROTOCOL = ("specimen model=dem lattice=fcc\nconfine sigma3=20\n"
            "load deviator=20 cycles=1 record=1 label=a\nload deviator=22 cycles=2 record=2 label=b\n")


def test_servo_reports_and_extrapolation_are_in_the_run_file(tmp_path, monkeypatch):
    def stand_in(program):
        dem = HertzStandIn()
        return DemWithSurrogate(dem, calibrate(dem, [10 * PSI, 30 * PSI], 20 * PSI))

    monkeypatch.setattr(engine, "_specimen", stand_in)
    spec = load_rig(ROOT / "rigs" / "ideal.toml")
    out = tmp_path / "run.h5"
    summary = engine.run_protocol(parse_protocol(PROTOCOL, "t.protocol"), spec, out, seed=1)
    assert summary.exit_status == "success"
    rec = read_record(out)
    sur = rec.start.metadata[SURROGATE_KEY]
    # surrogate=auto (the default): the choice, both candidates' selection errors and the chosen
    # one's error on the test points are in the run file, typed and readable
    assert sur["surrogate"] == "table" and sur["surrogate requested"] == "auto"
    assert set(sur["selection error"]) == {"table", "hypothesis"} and sur["held_out_error"]["points"] == 3
    choice = rec.start.fidelity["specimen.surrogate choice"]
    assert choice.startswith("auto") and "3 selection DEM points" in choice and "hypothesis eps1" in choice
    assert "test DEM points (held out of the fit and of the choice): 3" in rec.start.fidelity["specimen.surrogate error"]
    extrapolated = [e for e in rec.events if e.kind == "surrogate_extrapolated"]
    assert len(extrapolated) == 1 and extrapolated[0].values["excursion"] == pytest.approx(0.1, rel=1e-9)
    assert extrapolated[0].step == 2  # the unrecorded cycle 2 of the second load step
    assert [e.kind for e in summary.events].count("surrogate_extrapolated") == 1  # the user is told
    points = servo_points(rec)
    points_per_cycle = int(spec.params["rig"].specimen_points)
    # cycle 1: its own points; cycle 3: the one bringing the DEM back, then its own
    assert [p["repetition"] for p in points] == [1] * points_per_cycle + [3] * (points_per_cycle + 1)
    assert all(p["converged"] and p["stress_error"] == 1e-6 for p in points)
    assert {p["cycle label"] for p in points} == {"a", "b"}
    assert not [e for e in summary.events if e.kind == "dem_servo_point"]  # the file's, not the summary's
    peak = max(p["target_sigma1"] - p["target_sigma3"] for p in points)
    assert peak == pytest.approx(22 * PSI, rel=1e-9)
    assert np.isfinite(rec.cycles[-1].traces[next(iter(rec.cycles[-1].traces))]).all()


class Closing(DemWithSurrogate):
    closed = 0

    def close(self):
        type(self).closed += 1
        super().close()


@pytest.mark.parametrize("fail", [False, True])
def test_the_run_closes_its_specimen_however_it_ends(tmp_path, monkeypatch, fail):
    """A DEM specimen holds a LAMMPS instance and a scratch folder until it is closed; the engine
    closes the specimen it made when the run ends, also when the run fails (left to the garbage
    collector, the scratch folder's finaliser warned in whichever later test it ran)."""
    def stand_in(program):
        dem = HertzStandIn()
        return Closing(dem, calibrate(dem, [10 * PSI, 30 * PSI], 20 * PSI))

    def boom(self, *args, **kwargs):
        raise RuntimeError("stop")

    Closing.closed = 0
    monkeypatch.setattr(engine, "_specimen", stand_in)
    if fail:
        monkeypatch.setattr(engine.Dispatcher, "run", boom)
    spec = load_rig(ROOT / "rigs" / "ideal.toml")
    if fail:
        with pytest.raises(RuntimeError, match="stop"):
            engine.run_protocol(parse_protocol(PROTOCOL, "t.protocol"), spec, tmp_path / "run.h5", seed=1)
    else:
        assert engine.run_protocol(parse_protocol(PROTOCOL, "t.protocol"), spec, tmp_path / "run.h5",
                                   seed=1).exit_status == "success"
    assert Closing.closed == 1
