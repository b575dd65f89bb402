"""dem-vs-arrays study, reduced: the simple cubic array and one dense random packing (200 spheres
of the 20-40 mesh sand PSD, seed 1, prepared without friction at 30 psi: the file in data/, made
by the study itself and kept, so the test does not pay the minutes a packing takes to make) on the
ideal rig at σ3 = 30 and 10 psi.

Physics of the expectations:

* a regular array of Hertz–Mindlin contacts under a deviator proportional to σ3 keeps every
  contact's T/fN, so all its compliances scale as N^(-1/3) (Hertz: a ∝ N^(1/3); Mindlin's
  tangential stiffness 8Ga/(2−ν) times a function of T/fN; K. L. Johnson, Contact Mechanics,
  1985, §3.4 and §7.2): M_R ∝ σ3^(1/3).  The ideal rig adds a rest deviator of the piston
  (0.005 psi, not proportional), so n = 1/3 within 1e-2;
* a random packing's contacts change with the pressure, so its exponent lies above the
  constant-coordination 1/3 (Goddard 1990, Proc. R. Soc. A 430, 105; Makse et al. 1999, Phys.
  Rev. Lett. 83, 5070, find about 1/2 for packings compressed to each pressure).  This one is
  unloaded from the 30 psi it was made at and measured over a deviator of 0.2 σ3: the study
  measured n = 0.82 (docs/dem.md).  The test asserts 0.4 < n < 1 (well above 1/3; a modulus
  rising more slowly than the pressure itself).
"""

import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("lammps")

from virtual_lab.errors import InputError  # noqa: E402
from virtual_lab.studies import dem_vs_arrays as DVA  # noqa: E402


DATA = Path(__file__).parent / "data"
PACKING = "sand-20-40-200-seed1.npz"


def test_reduced_study(tmp_path):
    (tmp_path / "packings").mkdir()
    shutil.copy(DATA / PACKING, tmp_path / "packings" / PACKING)
    out = tmp_path / "study"
    files = DVA.run(out, executor="serial", particles=200, seeds=(1,), sigma3=(30.0, 10.0), rigs=["ideal"],
                    specimens=["simple cubic array", "random graded"], packings_dir=tmp_path / "packings",
                    points_check=False)
    assert files == ["dem_vs_arrays.csv", "exponents.csv", "fabric.csv", "dem_vs_arrays.png", "summary.md"]
    df = pd.read_csv(out / "dem_vs_arrays.csv")
    assert len(df) == 4 and (df["resilient modulus [psi]"] > 0).all()
    # the coordination at each sigma3 is the fabric path's confined state, not the packing as made
    fab = pd.read_csv(out / "fabric.csv")
    assert list(fab["state"]) == ["confined", "peak", "confined", "peak"] and fab["converged"].all()
    conf = fab[fab["state"] == "confined"].set_index("sigma3 [psi]")
    rnd = df[df["specimen"] == "random graded"].set_index("sigma3 [psi]")
    for s3 in (30.0, 10.0):
        assert rnd.loc[s3, "coordination Z"] == conf.loc[s3, "coordination Z"]
        assert conf.loc[s3, "coordination Z"] == pytest.approx(2 * conf.loc[s3, "contacts"] / 200, rel=1e-12)
    # at the pressure it was made at, the confined state is the packing as made (already at 30 psi)
    made = DVA.packing_task(str(tmp_path / "packings" / PACKING), "sand-20-40", 200, 1, 30 * 6894.757293168)
    assert conf.loc[30.0, "coordination Z"] == pytest.approx(made["coordination"], abs=0.05)
    # unloaded to a third of the pressure, Hertzian overlaps shrink to 0.48 of theirs: contacts open
    assert conf.loc[10.0, "contacts"] < conf.loc[30.0, "contacts"]
    sc = df[df["specimen"] == "simple cubic array"]
    assert (sc["coordination Z"] == 6.0).all() and (sc["rattlers"] == 0).all()
    ex = pd.read_csv(out / "exponents.csv").set_index("specimen")
    assert ex.loc["simple cubic array", "exponent n"] == pytest.approx(1 / 3, abs=1e-2)
    n = ex.loc["random graded", "exponent n"]
    assert 0.4 < n < 1.0, n
    # the packing kept is reused, not made again
    assert made["made"] is False and made["particles"] == 200 and 5 < made["coordination"] < 7
    assert "Power law" in (out / "summary.md").read_text() and math.isfinite(n)


def test_a_saved_packing_is_reused_only_if_made_the_same_way():
    """packing_task's reuse check: every field that makes the packing counts, the preparation
    method included (an overcompressed dense packing is a different preparation: docs/dem.md)."""
    s3 = 30 * 6894.757293168
    meta = {"seed": 1, "psd_spec": "uniform", "material": {"friction": DVA.MATERIAL["friction"]}, "sigma3": s3,
            "prep_friction": 0.0}
    args = ("uniform", 200, 1, s3, 0.0)
    assert DVA.reusable(meta, 200, *args)  # a file from before the method field: servo
    assert DVA.reusable({**meta, "method": "servo"}, 200, *args)
    assert not DVA.reusable({**meta, "method": "overcompress"}, 200, *args)
    assert not DVA.reusable(meta, 199, *args)
    assert not DVA.reusable({**meta, "seed": 2}, 200, *args)
    assert not DVA.reusable({**meta, "prep_friction": 0.5}, 200, *args)
    assert not DVA.reusable({**meta, "sigma3": 2 * s3}, 200, *args)
    assert not DVA.reusable({**meta, "material": None}, 200, *args)


def test_seed_scatter():
    """Mean and sample standard deviation over the seeds, per specimen, rig and sigma3; the arrays
    (no seed) are left out, one seed gives sd 0."""
    df = pd.DataFrame({"specimen": ["r"] * 6 + ["fcc array", "q"], "seed": [1, 2, 3, 1, 2, 3, "", 1],
                       "rig": ["ideal"] * 8, "sigma3 [psi]": [30.0, 30.0, 30.0, 5.0, 5.0, 5.0, 30.0, 30.0],
                       "resilient modulus [psi]": [90.0, 100.0, 110.0, 20.0, 24.0, 28.0, 200.0, 50.0]})
    sc = DVA.seed_scatter(df).set_index(["specimen", "sigma3 [psi]"])
    assert len(sc) == 3
    assert sc.loc[("r", 30.0), "M_R mean [psi]"] == pytest.approx(100.0)
    assert sc.loc[("r", 30.0), "M_R sd [psi]"] == pytest.approx(10.0)
    assert sc.loc[("r", 5.0), "sd / mean [-]"] == pytest.approx(4.0 / 24.0)
    assert sc.loc[("q", 30.0), "seeds"] == 1 and sc.loc[("q", 30.0), "M_R sd [psi]"] == 0.0


@pytest.mark.parametrize("kwargs", [{"sigma3": (10.0, 30.0)}, {"ratio": 0.0}, {"rigs": ["moon"]},
                                    {"specimens": ["bcc array"]}, {"seeds": ()}])
def test_bad_input(kwargs, tmp_path):
    with pytest.raises(InputError):
        DVA.run(tmp_path / "x", executor="serial", **kwargs)
