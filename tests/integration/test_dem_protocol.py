"""protocols/dem_lattice_surrogate.protocol on the ideal rig: the DEM specimen (LAMMPS, a
32-sphere fcc packing) on the recorded cycles, its calibrated surrogate (the interpolation table,
the default) on the others, the surrogate's measured error in the run file (issue 14, item 4).
About 10 s of CPU.

Expectations:

* the scene decisions, counted in DEM servo points: after the calibration, four for the
  hydrostatic state at 3 psi, the rig's rest deviator there, the seat's and the confinement's
  pressures (``Rig.set_confining``), then each recorded cycle's ``specimen_points`` solves
  (``rig.loading``: half on the loading, half on the unloading branch; the ideal hydraulics
  need no load-path table) and one solve bringing the DEM back to the present stresses before
  the second record — and none for the eight unrecorded cycles between, which the surrogate
  carries;
* the recorded cycles are the DEM's: the resilient modulus reduced from the ideal rig's record
  equals the DEM's own secant modulus at Δσ1 = 20 psi on the calibration curve at σ3 = 20 psi
  (held out of the fit) within 1e-3 — the rig's cyclic deviator is 20.005 psi over a rest
  level of the piston weight (2.5e-4 of it) and the servo's stress tolerance is 1e-4 — and
  not the surrogate's, which differs from it by the held-out error written in the file;
* the held-out errors are the measured ones (docs/dem.md "Surrogate"): the table's largest
  7.14e-4 (eps1) and 4.64e-3 (eps3), the hypothesis' (measured on the same points) 0.1297 and
  0.1409.  The run is deterministic (the same figures on every run here); the tolerance 2e-4
  (absolute, on errors relative to the largest strain) allows the servo's own tolerance (1e-4 of
  stress, so about 1e-4 of each strain) on another build of LAMMPS, twice over; the table's
  hydrostatic strain at the held-out 20 psi is the DEM's within 2e-4 (measured 1.3e-5);
* the DEM servo's report of every point of the recorded cycles is in the run file's events
  (``dem_servo_point``): the one bringing the DEM back before cycle 10 and each cycle's
  ``specimen_points``, all converged within the lattice criterion (1e-4, ``ServoSettings``).
"""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lammps")

from virtual_lab.protocols.engine import run_protocol  # noqa: E402
from virtual_lab.protocols.parser import load_protocol  # noqa: E402
from virtual_lab.protocols.scene import SURROGATE_KEY, servo_points  # noqa: E402
from virtual_lab.records import read_record  # noqa: E402
from virtual_lab.reduction import reduce_file  # noqa: E402
from virtual_lab.rig.rigfile import load_rig  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PSI = 6894.757293168


def test_dem_protocol_runs_dem_where_it_records(tmp_path, monkeypatch):
    from virtual_lab.specimen.dem.model import DemSpecimen

    solves = []
    original = DemSpecimen._to_target

    def counted(self, s1, s3):
        solves.append((s1, s3))
        return original(self, s1, s3)

    monkeypatch.setattr(DemSpecimen, "_to_target", counted)
    spec = load_rig(ROOT / "rigs" / "ideal.toml")
    out = tmp_path / "dem.h5"
    summary = run_protocol(load_protocol(ROOT / "protocols" / "dem_lattice_surrogate.protocol"), spec, out, seed=7)
    assert summary.exit_status == "success" and summary.recorded == 2 and summary.repetitions == 10
    rec = read_record(out)
    sur = rec.start.metadata[SURROGATE_KEY]
    points = int(spec.params["rig"].specimen_points)
    assert len(solves) == sur["dem_points"] + 4 + 2 * points + 1
    err = sur["held_out_error"]
    assert sur["surrogate"] == "table" and rec.start.fidelity["specimen.surrogate"] == "table"
    assert err["points"] == 2 * 3 + 6  # the odd deviators at 10 and 30 psi, every one at 20 psi
    assert err["eps1_max"] == pytest.approx(7.14e-4, abs=2e-4) and err["eps3_max"] == pytest.approx(4.64e-3, abs=2e-4)
    other = sur["other surrogates' held-out error"]["hypothesis"]
    assert other["eps1_max"] == pytest.approx(0.1297, abs=2e-4) and other["eps3_max"] == pytest.approx(0.1409, abs=2e-4)
    assert sur["hydrostatic held-out error"] < 2e-4  # measured 1.3e-5; the servo: 1e-4 of stress
    assert "specimen.surrogate error" in rec.start.fidelity and "DEM" in rec.start.fidelity["specimen.recorded cycles"]
    assert not [e for e in rec.events if e.kind.startswith("surrogate_")]  # the table was never left
    servo = servo_points(rec)
    assert len(servo) == 2 * points + 1 and {p["repetition"] for p in servo} == {1, 10}
    assert all(p["converged"] and p["stress_error"] <= 1e-4 and p["unbalanced"] <= 1e-4 and p["steps"] >= 0
               for p in servo)
    held = np.array(sur["held-out samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]"])
    at20 = held[np.isclose(held[:, 0], 20 * PSI) & np.isclose(held[:, 1], 20 * PSI)][0]
    dem_modulus = at20[1] / at20[2]
    moduli = reduce_file(out).cycles["resilient modulus [Pa]"].to_numpy(float)
    np.testing.assert_allclose(moduli, dem_modulus, rtol=1e-3)
    # the surrogate's own modulus there: the table's, within its held-out error of the DEM's
    from virtual_lab.specimen.dem.table import TableFit

    table = TableFit.from_dict(sur["constants"])
    d1, _ = table.predict(20 * PSI, 20 * PSI)
    assert abs((20 * PSI / d1) / dem_modulus - 1) < 2 * err["eps1_max"]
    # surrogate=auto on the same DEM points (hybrid.from_samples replays the calibration without
    # LAMMPS): every other held-out point chooses, the others measure; the table is chosen, its
    # test error is of the size of its held-out error above, Eq 1.1's stays at 15-17 %
    from virtual_lab.specimen.dem.hybrid import from_samples

    hydro = {s: tuple(h) for s, *h in sur["hydrostatic [sigma3 Pa, eps1, eps3]"]}
    auto = from_samples(sur["fitted samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]"], held, hydro, "auto")
    assert isinstance(auto["fit"], TableFit) and len(auto["selection"]) == len(auto["held"]) == 6

    def largest(e):
        return e["eps1_max"], e["eps3_max"]

    sel = dict(auto["selection_errors"])
    assert largest(sel["table"]) == pytest.approx((7.14e-4, 4.64e-3), abs=2e-4)
    assert largest(sel["hypothesis"]) == pytest.approx((0.1297, 0.1376), abs=2e-4)
    assert auto["held_out"]["points"] == 6 and largest(auto["held_out"]) == pytest.approx((4.96e-4, 1.04e-3), abs=2e-4)
    assert largest(dict(auto["alternatives"])["hypothesis"]) == pytest.approx((0.1532, 0.1724), abs=2e-4)
