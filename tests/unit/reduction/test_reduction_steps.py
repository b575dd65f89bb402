"""Each reduction step on hand-made numbers with closed-form answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from virtual_lab.errors import InputError
from virtual_lab.records import Reading
from virtual_lab.reduction import (
    CellCalibration, CellCompliance, MaterialProperties, ReductionConfig, fit_compliance, fit_hypothesis,
    fit_universal, modulus_levels, t307_summary,
)
from virtual_lab.reduction import calibration as K
from virtual_lab.reduction import state as SS
from virtual_lab.reduction import stresses as ST
from virtual_lab.reduction.calibration_record import read_compliance_file
from virtual_lab.reduction.config import PA

IN = 0.0254
LBF = 4.4482216152605


# --------------------------------------------------------------------------- calibration
def test_trace_to_quantity_inverts_the_calibration_sheet():
    x = np.array([0.0254, 0.0354])
    assert K.trace_to_quantity(x, 8e-6, 0.0254).tolist() == pytest.approx([0.0, 1250.0])
    assert K.trace_to_quantity(x, 8e-6, 0.0254, offset=10.0)[0] == 10.0
    for bad in (0.0, -1e-6, math.nan):
        with pytest.raises(InputError, match="sensitivity"):
            K.trace_to_quantity(x, bad, 0.0)


def test_shunt_ratio_and_galvanometer_delay():
    assert K.shunt_ratio(0.0502, 0.05) == pytest.approx(1.004)
    with pytest.raises(InputError):
        K.shunt_ratio(0.05, 0.0)
    # tau = 2 zeta / omega_n: 100 Hz, zeta 0.64 -> 2.037 ms
    assert K.galvanometer_delay(100.0, 0.64) == pytest.approx(2 * 0.64 / (2 * math.pi * 100.0))
    assert K.galvanometer_delay(None, 0.64) == 0.0


def test_advance_reads_a_ramp_later():
    t = np.arange(100) * 1e-3
    x = 2.0 * t
    assert K.advance(t, x, 5e-3)[:90] == pytest.approx(2.0 * (t[:90] + 5e-3))


def test_delay_matches_the_phase_of_a_second_order_galvanometer():
    """A slow sine through H = wn^2/(wn^2 - w^2 + 2j z wn w) lags by ~ 2 z / wn."""
    wn, z, w = 2 * math.pi * 40.0, 0.64, 2 * math.pi * 1.0
    phase = math.atan2(2 * z * wn * w, wn**2 - w**2)
    assert phase / w == pytest.approx(K.galvanometer_delay(40.0, 0.64), rel=2e-3)


# --------------------------------------------------------------------------- stresses
def test_deviator_force_piston_corrections():
    cell = CellCalibration(piston_area=math.pi * IN**2 / 4, head_weight=24.9, friction=2.0,
                           friction_velocity_band=1e-4)
    s3 = 20 * LBF / IN**2
    uplift = s3 * cell.piston_area
    F_ram = np.array([100.0, 2000.0, 2000.0, 2000.0])
    v = np.array([0.0, 1e-3, -1e-3, 5e-5])
    Ff = ST.friction_force(cell, s3, head_velocity=v)
    assert Ff.tolist() == pytest.approx([0.0, -2.0, 2.0, -1.0])
    F = ST.deviator_force(F_ram, s3, cell, Ff)
    assert F.tolist() == pytest.approx([max(100 + 24.9 - uplift, 0), 2000 + 24.9 - uplift - 2, 2000 + 24.9 - uplift + 2,
                                        2000 + 24.9 - uplift - 1])
    assert ST.deviator_force(np.array([0.0]), s3, cell)[0] == 0.0  # the piston cannot pull
    branch = ST.friction_force(cell, s3, branch=np.array([0, 1, -1]))
    assert branch.tolist() == [0.0, -2.0, 2.0]
    assert ST.friction_force(CellCalibration.none(), s3, head_velocity=v) == 0.0


def test_stresses_strains_invariants():
    assert ST.deviator_stress(np.array([1000.0]), 0.01)[0] == 1e5
    assert ST.axial_strain(np.array([3e-4]), 1e-4, 0.2)[0] == pytest.approx(1e-3)
    th, tau = ST.invariants(300e3, 100e3)
    assert th == 500e3 and tau == pytest.approx(math.sqrt(2) / 3 * 200e3)


def test_cell_calibration_from_keyed_units_and_errors():
    c = CellCalibration.from_mapping({"piston diameter [in]": 1.0, "piston head weight [lbf]": 5.6,
                                      "friction force [lbf]": 0.45})
    assert c.piston_area == pytest.approx(math.pi * IN**2 / 4)
    assert c.head_weight == pytest.approx(5.6 * LBF) and c.friction == pytest.approx(0.45 * LBF)
    assert CellCalibration.from_mapping({"piston area [in^2]": 0.5}).piston_area == pytest.approx(0.5 * IN**2)
    with pytest.raises(InputError, match="misspelt"):
        CellCalibration.from_mapping({"piston diametre [in]": 1.0})
    with pytest.raises(InputError, match="brackets"):
        CellCalibration.from_mapping({"piston diameter": 1.0})
    with pytest.raises(InputError, match="length unit"):
        CellCalibration.from_mapping({"piston diameter [lb]": 1.0})
    with pytest.raises(InputError, match="head_weight"):
        CellCalibration(head_weight=-1.0)
    with pytest.raises(InputError, match="inconsistent units"):
        CellCalibration(piston_area=1.0)


# --------------------------------------------------------------------------- compliance
def test_compliance_forms():
    F = np.array([0.0, 100.0, 1000.0])
    assert CellCompliance.linear(1e-8).deflection_at(F).tolist() == pytest.approx([0, 1e-6, 1e-5])
    s = CellCompliance.seating_law(1e-8, 2.54e-5, 200.0)
    assert s.deflection_at(np.array([200.0]))[0] == pytest.approx(2e-6 + 2.54e-5 / 2)
    t = CellCompliance.table([0.0, 1000.0, 2000.0], [0.0, 2e-5, 3e-5])
    assert t.deflection_at(np.array([500.0, 1500.0, 3000.0, -1000.0])).tolist() == pytest.approx(
        [1e-5, 2.5e-5, 4e-5, -2e-5])  # interpolated, continued with the end slopes
    assert s.correction(np.array([300.0]), 100.0)[0] == pytest.approx(
        s.deflection_at(np.array([300.0]))[0] - s.deflection_at(np.array([100.0]))[0])
    assert CellCompliance.none().correction(F, 10.0).tolist() == [0, 0, 0]


def test_fit_recovers_a_known_compliance_line_and_seating_law():
    F = np.linspace(0, 3000, 13)
    line = fit_compliance(F, 3e-6 + 1.2e-8 * F, model="linear")
    assert line.model == "linear" and line.compliance == pytest.approx(1.2e-8, rel=1e-9)
    law = CellCompliance.seating_law(1e-8, 2.54e-5, 200.0)
    fit = fit_compliance(F, law.deflection_at(F) + 1e-6, model="seating")
    assert fit.model == "seating"
    assert (fit.compliance, fit.seating, fit.seating_force) == pytest.approx((1e-8, 2.54e-5, 200.0), rel=1e-4)
    few = fit_compliance([0.0, 100.0, 200.0], [0.0, 1e-6, 2e-6], model="seating")
    assert few.model == "linear"  # fewer than four forces
    with pytest.raises(InputError):
        fit_compliance([1.0], [1.0])


def test_compliance_files(tmp_path):
    p = tmp_path / "cal.csv"
    p.write_text("force_lbf,deflection_in\n0,0\n500,0.001\n1000,0.0015\n")
    c = read_compliance_file(p)
    assert c.model == "table"
    assert c.deflection_at(np.array([250 * LBF]))[0] == pytest.approx(0.0005 * IN)
    (tmp_path / "bad.csv").write_text("force_lbf,deflection_in\n0,0\n500,abc\n")
    with pytest.raises(InputError, match="line 3"):
        read_compliance_file(tmp_path / "bad.csv")
    (tmp_path / "c.toml").write_text('model = "linear"\n"compliance [in/lbf]" = 1e-6\n')
    assert read_compliance_file(tmp_path / "c.toml").compliance == pytest.approx(1e-6 * IN / LBF)
    with pytest.raises(InputError, match="--compliance"):
        read_compliance_file(tmp_path / "cal.txt")


# --------------------------------------------------------------------------- readings -> state
def _basis(**kw):
    args = dict(height=0.3, diameter=0.15, dry_mass=10.0, specific_gravity=2.65, water_content=0.07,
                water_density=1000.0, gravity=9.80665)
    args.update(kw)
    return SS.SpecimenBasis(**args)


def test_history_closed_forms():
    b = _basis()
    readings = [Reading(0, 1e-6, 0.0, 0.3, "zero"), Reading(100, 21e-6, 1e-6, 0.297, ""),
                Reading(1000, None, None, 0.294, "")]
    h, table = SS.history(readings, b)
    V0 = math.pi * 0.15**2 / 4 * 0.3
    dV = 20e-6 + 1e-6  # water and air since the zero reading
    row = h.iloc[1]
    assert row["volume change [m^3]"] == pytest.approx(dV)
    assert row["area [m^2]"] == pytest.approx((V0 - dV) / 0.297)
    assert row["permanent strain [-]"] == pytest.approx(0.01)
    Vs = 10.0 / 2650.0
    w = 0.07 - 1000.0 * 20e-6 / 10.0
    assert row["degree of saturation [-]"] == pytest.approx(w * 10.0 / 1000.0 / (V0 - dV - Vs))
    assert row["dry unit weight [N/m^3]"] == pytest.approx(10.0 * 9.80665 / (V0 - dV))
    assert row["unit weight [N/m^3]"] == pytest.approx(10.0 * (1 + w) * 9.80665 / (V0 - dV))
    # the last reading has no burette values: its volume change is held from repetition 100
    assert h.iloc[2]["volume change [m^3]"] == pytest.approx(dV)
    H, dv, how = table.at(550)
    assert (H, how) == (pytest.approx(0.297 + (0.294 - 0.297) * 450 / 900), "interpolated")
    assert table.at(100)[2] == "reading" and table.at(5000)[2] == "held"


def test_history_without_dry_mass_or_water_content_and_bad_units():
    h, _ = SS.history([Reading(10, 1e-6, None, 0.299)], _basis(dry_mass=None))
    assert h["dry unit weight [N/m^3]"].isna().all()
    h, _ = SS.history([Reading(10, 1e-6, None, 0.299)], _basis(water_content=None))
    assert np.isfinite(h["dry unit weight [N/m^3]"]).all() and h["degree of saturation [-]"].isna().all()
    with pytest.raises(InputError, match="dial_height"):
        SS.history([Reading(10, None, None, 11.8)], _basis())  # inches read as metres
    with pytest.raises(InputError, match="burette_water"):
        SS.history([Reading(10, 0.01, None, None)], _basis())


def test_failure_at_five_percent_is_interpolated():
    h = pd.DataFrame({"repetition": [0, 1000, 2000, 4000], "permanent strain [-]": [0.0, 0.02, 0.04, 0.06]})
    f = SS.failure(h, 0.05)
    assert f["failed"] and f["repetition"] == pytest.approx(3000.0)
    assert not SS.failure(h, 0.1)["failed"]


# --------------------------------------------------------------------------- fits
def _cycles(s3, q, Mr, Ms=None, eps_p=None, labels=None):
    n = len(s3)
    s3 = np.asarray(s3, float)
    q = np.broadcast_to(np.asarray(q, float), (n,))
    Mr = np.asarray(Mr, float)
    s1 = s3 + q
    return pd.DataFrame({
        "reduced": True, "label": labels or [""] * n, "sigma3 [Pa]": s3, "deviator cyclic [Pa]": q,
        "deviator rest [Pa]": 0.0, "deviator peak [Pa]": q, "resilient strain [-]": q / Mr,
        "resilient modulus [Pa]": Mr, "secant modulus [Pa]": Mr if Ms is None else Ms, "M_z [Pa]": s1 / (q / Mr),
        "permanent strain [-]": np.nan if eps_p is None else eps_p,
        "bulk stress [Pa]": s1 + 2 * s3, "octahedral shear stress [Pa]": math.sqrt(2) / 3 * q})


def test_eq_1_1_constants_from_a_step_down():
    K1, K2, K3 = 0.2, 60e6, 400.0
    s3 = np.array([30, 25, 20, 15, 10, 5]) * LBF / IN**2
    M = K2 + 2 * K3 * s3
    eps_rest = 1e-3 + (1 - 2 * K1) * s3 / M  # dial heights at rest follow Eq F3
    levels = modulus_levels(_cycles(s3, 100e3, M, eps_p=eps_rest), 0.01)
    assert len(levels) == 6
    fit = fit_hypothesis(levels)
    assert (fit.K1, fit.K2, fit.K3) == pytest.approx((K1, K2, K3), rel=1e-9)
    no_dial = fit_hypothesis(modulus_levels(_cycles(s3, 100e3, M), 0.01))
    assert no_dial.K1 is None and any("not identifiable" in n for n in no_dial.notes)
    one = fit_hypothesis(modulus_levels(_cycles(s3[:1], 100e3, M[:1]), 0.01))
    assert one.K2 is None


def test_universal_model_recovered_from_its_own_moduli():
    k1, k2, k3 = 900.0, 0.6, -0.2
    s3 = np.repeat(np.array([20.7, 34.5, 68.9, 103.4, 137.9]) * 1e3, 3)
    q = np.tile([0.1, 0.2, 0.3], 5) * 3 * s3
    th = 3 * s3 + q
    tau = math.sqrt(2) / 3 * q
    Mr = k1 * PA * (th / PA) ** k2 * (tau / PA + 1) ** k3
    fit = fit_universal(_cycles(s3, q, Mr))
    assert (fit.k1, fit.k2, fit.k3) == pytest.approx((k1, k2, k3), rel=1e-8)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.predict(th, tau) == pytest.approx(Mr, rel=1e-8)
    # one deviator at one sigma3: no exponent identifiable
    flat = fit_universal(_cycles(s3[:1].repeat(3), q[:1].repeat(3), Mr[:1].repeat(3)))
    assert flat.k2 is None and flat.k3 is None and len(flat.notes) == 2


def test_t307_means_of_the_last_five_cycles_of_each_sequence():
    labels = [f"Sequence {k}" for k in (0, 1, 2) for _ in range(7)]
    Mr = np.arange(21, dtype=float) * 1e6 + 50e6
    c = _cycles(np.repeat([103e3, 20.7e3, 20.7e3], 7), np.repeat([93e3, 18.6e3, 37.3e3], 7), Mr, labels=labels)
    s = t307_summary(c, last=5)
    assert s["sequence"].tolist() == [0, 1, 2]
    assert s["resilient modulus [Pa]"].tolist() == pytest.approx([Mr[2:7].mean(), Mr[9:14].mean(), Mr[16:21].mean()])
    assert (s["cycles"] == 5).all()
    assert t307_summary(_cycles([1e5], 1e5, [1e8])).empty


# --------------------------------------------------------------------------- config
def test_config_from_toml(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("""
[cell]
"piston diameter [in]" = 1.0
"piston head weight [lbf]" = 5.6
[compliance]
model = "linear"
"compliance [m/N]" = 1e-8
[confining]
"confining pressure [psi]" = { "stepdown 30 psi" = 30, "stepdown 25 psi" = 25 }
[material]
"dry mass [lb]" = 30.0
"water content [-]" = 0.068
[options]
shunt = "rescale"
"settle [s]" = 0.04
"pulse window [s]" = [0.05, 0.6]
""")
    cfg = ReductionConfig.from_toml(p)
    assert cfg.cell.head_weight == pytest.approx(5.6 * LBF)
    assert cfg.compliance.compliance == 1e-8
    assert cfg.sigma3["stepdown 25 psi"] == pytest.approx(25 * LBF / IN**2)
    assert cfg.material.dry_mass == pytest.approx(30.0 * 0.45359237)
    assert (cfg.shunt, cfg.settle, cfg.pulse_window) == ("rescale", 0.04, (0.05, 0.6))
    p.write_text('[options]\nshunt = "always"\n')
    with pytest.raises(InputError, match="shunt"):
        ReductionConfig.from_toml(p)
    p.write_text('[cells]\n')
    with pytest.raises(InputError, match="cells"):
        ReductionConfig.from_toml(p)
    with pytest.raises(InputError, match="water_content"):
        MaterialProperties(water_content=6.8)  # a percentage given as a ratio
    with pytest.raises(InputError, match="pulse_window"):
        ReductionConfig(pulse_window=(0.5, 0.1))
