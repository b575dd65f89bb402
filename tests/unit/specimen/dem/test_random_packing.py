"""Random packings by isotropic compression from a gas, and the DEM specimen on one.

60 uniform spheres (d = 0.2 in, E = 10e6 psi, ν = 0.2, f = 0.5, σ3 = 30 psi): the smallest
packing the generator settles reliably; a test-sized stand-in for the 500–8,000-sphere
packings of docs/dem.md.
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.dem.generate import gas, random_packing
from virtual_lab.specimen.dem.packing import load_packing, parse_psd, sample_radii, save_packing

PSI = 6894.757293168


def test_gas_has_no_overlap_and_is_seeded():
    radii = sample_radii(parse_psd("sand-20-40"), 300, np.random.default_rng(5))
    pos, box = gas(radii, 0.3, np.random.default_rng(5))
    d = pos[:, None, :] - pos[None, :, :]
    d -= box * np.round(d / box)
    dist = np.linalg.norm(d, axis=-1) + np.eye(radii.size) * 1e9
    assert np.all(dist >= radii[:, None] + radii[None, :])
    assert np.sum(4 / 3 * np.pi * radii**3) / np.prod(box) == pytest.approx(0.3)
    again, _ = gas(radii, 0.3, np.random.default_rng(5))
    assert np.array_equal(pos, again)


@pytest.mark.parametrize("kwargs", [{"particles": 10}, {"seed": -1}, {"sigma3": 0.0}, {"psd": "gravel"}])
def test_bad_generation_input(kwargs):
    args = {"psd": "uniform", "particles": 60, "seed": 1, "sigma3": 30 * PSI, **kwargs}
    with pytest.raises(InputError):
        random_packing(args["psd"], args["particles"], args["seed"], modulus=10e6 * PSI, poisson=0.2,
                       friction=0.5, sigma3=args["sigma3"])


pytest.importorskip("lammps")


@pytest.fixture(scope="module")
def packing(tmp_path_factory):
    pk = random_packing("uniform", 60, 3, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI)
    path = save_packing(pk, tmp_path_factory.mktemp("dem") / "u60.npz")
    return load_packing(path)


def test_random_packing_is_settled_at_sigma3(packing):
    meta = packing.metadata
    report = meta["servo"][-1]
    assert report["converged"]
    np.testing.assert_allclose(report["stress"], 30 * PSI, rtol=1e-3)
    d = meta["description"]
    # a random loose packing: solid fraction between random loose (0.55) and random close
    # (0.64) packing, mechanical coordination between isostatic frictional (4) and frictionless (6)
    assert 0.5 < d["solid_fraction"] < 0.64
    assert 4.0 <= d["mechanical_coordination"] <= 6.0
    assert abs(d["fabric_anisotropy"]) < 0.1  # isotropic compression
    assert packing.restart is not None and meta["seed"] == 3
    assert "servo_gain" not in meta  # auto is servo at gain 1.0, as every packing made before


def test_dem_specimen_on_a_random_packing(packing):
    from virtual_lab.specimen import drivers
    from virtual_lab.specimen.factory import make_specimen

    model = make_specimen("dem", packing=packing)
    assert model.collapse_halvings == 4  # a random packing's collapse to 1/16 of the step (drivers._halvings)
    curve = drivers.run_test(model, "triaxial", 30 * PSI, np.array([1.0]) * PSI)
    assert curve.state_names()[0] in ("elastic", "slipping")
    assert 0 < curve.eps1[0, 0] < 1e-3  # stiffer than 1000 psi, softer than the spheres
    report = model.reports[-1]
    assert report["converged"] and report["stress_error"] <= 1e-3 and report["unbalanced"] <= 1e-3


# --------------------------------------------------------------------------- dense preparation
def _dense(seed=1):
    # seed 1: with the servo gain 1.0 of the first overcompression its servo at 16 sigma3 went
    # into a limit cycle (moves alternating in sign, 9.5-22.5 sigma3) and never settled in
    # 2,000,000 steps; at generate.SERVO_GAIN["overcompress"] = 0.25 it settles in 43,138 steps
    return random_packing("uniform", 60, seed, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                          prep_friction=0.0, method="overcompress")


@pytest.fixture(scope="module")
def dense():
    return _dense()


def test_dense_packing_reaches_sigma3_to_the_servo_criterion(dense):
    """The dense preparation (jammed frictionless at 16 sigma3, unloaded, friction given, servo):
    the three stresses within the servo's 1e-3 of sigma3 and the unbalanced force within its
    1e-4, read back from the restart by a fresh engine, not only from the servo's report."""
    import os

    from virtual_lab.specimen.dem.engine import LammpsEngine

    meta = dense.metadata
    assert meta["method"] == "overcompress" and meta["jam_factor"] == 16.0 and meta["prep_friction"] == 0.0
    assert meta["servo_gain"] == 0.25
    jam, final = meta["servo"]
    np.testing.assert_allclose(jam["stress"], 16 * 30 * PSI, rtol=1e-2)
    assert final["converged"] and abs(meta["unloading"]["pressure"] - 1.0) <= 0.02
    engine = LammpsEngine(dense.positions, dense.radii, dense.box, modulus=10e6 * PSI, poisson=0.2, friction=0.5)
    try:
        path = os.path.join(engine.workdir, "dense.restart")
        with open(path, "wb") as fh:
            fh.write(dense.restart)
        engine.load_state(path)
        state = engine.measure()
    finally:
        engine.close()
    np.testing.assert_allclose(state["stress"], 30 * PSI, rtol=1e-3)
    assert state["unbalanced"] <= 1e-4
    d = meta["description"]
    # denser than the loose packing of the same 60 spheres compressed with friction (above), near
    # random close packing (0.64) and the frictionless isostatic Z = 6 (with a few rattlers)
    assert 0.62 < d["solid_fraction"] < 0.65 and d["mechanical_coordination"] >= 5.5
    assert abs(d["fabric_anisotropy"]) < 0.1


def test_dense_packing_is_deterministic(dense):
    again = _dense()
    assert np.array_equal(again.positions, dense.positions) and np.array_equal(again.box, dense.box)
    assert again.metadata["steps"] == dense.metadata["steps"]
    assert again.metadata["servo"] == dense.metadata["servo"]


@pytest.mark.parametrize("kwargs", [{"method": "fast"}, {"method": "overcompress", "prep_friction": 0.5},
                                    {"jam_factor": 1.0}])
def test_bad_dense_input(kwargs):
    with pytest.raises(InputError):
        random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI, **kwargs)


@pytest.mark.parametrize("gain", [0.0, -0.25, 1.5, float("nan"), float("inf"), "0.25"])
def test_bad_servo_gain_is_refused_naming_it(gain):
    with pytest.raises(InputError) as err:
        random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                       prep_friction=0.0, method="overcompress", servo_gain=gain)
    assert "servo_gain" in str(err.value) and "0 < gain <= 1" in str(err.value)


def test_servo_gain_and_settings_together_are_refused():
    from virtual_lab.specimen.dem.servo import ServoSettings

    with pytest.raises(InputError) as err:
        random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                       servo_gain=0.5, settings=ServoSettings(path="continuous"))
    assert "servo_gain" in str(err.value)


def test_dense_packing_unloaded_with_friction(dense):
    """The overcompressed packing given the material friction before its unloading (``unload_friction``,
    with the jammed state settled to ``jam_force_tol`` 1e-2: the preparation that made 8,000 spheres,
    docs/dem.md "Dense packings of 8,000 spheres"): at sigma3 to the servo's criterion, as dense,
    but with fewer contacts than the packing unloaded frictionless — the friction holds the contacts'
    tangential forces while the unloading opens contacts, where the frictionless packing rearranges to
    stay isostatic (Z = 6).  Measured: here (60 spheres) phi 0.6363 and Z_m 4.66 against 0.6365 and
    6.07; Z_m 4.56-4.58 against 6.17-6.22 at 500 spheres (the margin 0.5 is a third of the difference)."""
    pk = random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                        prep_friction=0.0, method="overcompress", jam_force_tol=1e-2, jam_stress_tol=0.03,
                        unload_friction=True)
    meta = pk.metadata
    assert meta["unload_friction"] is True and meta["jam_force_tol"] == 1e-2
    assert "unload_friction" not in dense.metadata and "jam_force_tol" not in dense.metadata
    final = meta["servo"][-1]
    assert final["converged"] and final["unbalanced"] <= 1e-4
    np.testing.assert_allclose(final["stress"], 30 * PSI, rtol=1e-3)
    d, d0 = meta["description"], dense.metadata["description"]
    assert abs(d["solid_fraction"] - d0["solid_fraction"]) < 0.01
    assert d["mechanical_coordination"] < d0["mechanical_coordination"] - 0.5, (d, d0)


@pytest.mark.parametrize("kwargs, name", [
    ({"jam_force_tol": 0.0}, "jam_force_tol"), ({"jam_force_tol": 0.5}, "jam_force_tol"),
    ({"jam_force_tol": float("nan")}, "jam_force_tol"), ({"unload_friction": "yes"}, "unload_friction"),
    ({"unload_friction": True, "method": "servo"}, "unload_friction")])
def test_bad_dense_preparation_options_are_refused_naming_them(kwargs, name):
    kwargs = {"method": "overcompress", **kwargs}
    with pytest.raises(InputError) as err:
        random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                       prep_friction=0.0, **kwargs)
    assert name in str(err.value)
