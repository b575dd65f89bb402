"""reduction-validation study: a tiny configuration runs and writes its tables; the ideal rig
reduces exactly; one instrument switched on shows its error; bad input is refused."""

import pandas as pd
import pytest

from virtual_lab.studies import reduction_validation as RV

EXACT = ["resilient modulus", "deviator peak", "deviator cyclic", "resilient strain", "permanent strain", "curve error"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    # the step-down protocol at 3 cycles per level (6 recorded cycles); two components
    out = tmp_path_factory.mktemp("rv") / "study"
    files = RV.run(out, executor="serial", protocols=["tti_1966_stepdown"], components=["galvanometer", "reader"],
                   max_cycles=3)
    return out, files


def test_tiny_run_writes_its_tables(tiny):
    out, files = tiny
    assert files == ["validation_tti_1966_stepdown.csv", "validation_tti_1966_stepdown.md", "summary.md", "timings.md"]
    assert all((out / f).is_file() for f in files)
    df = pd.read_csv(out / "validation_tti_1966_stepdown.csv")
    assert list(df["component"]) == ["every component", "galvanometer", "galvanometer", "reader",
                                     "every component (tti-1966)"]
    assert (df["cycles"] == 6).all() and (df["reduced"] == 6).all()
    assert "cycles 50 -> 3" in (out / "summary.md").read_text()


def test_ideal_rig_row_is_exact(tiny):
    df = pd.read_csv(tiny[0] / "validation_tti_1966_stepdown.csv")
    ideal = df.iloc[0]
    assert ideal["level"] == "ideal"
    for col in EXACT:
        assert ideal[col] < 1e-6, col


def test_one_instrument_on_shows_its_error(tiny):
    df = pd.read_csv(tiny[0] / "validation_tti_1966_stepdown.csv").set_index(["component", "level"])
    # galvanometer dynamics on the ideal paper (the [fidelity] galvanometer is honoured with an ideal
    # visicorder): the deflection lags the load on the rise
    assert df.loc[("galvanometer", "full"), "curve error"] > 1e-3
    # the static gain is the null version's gain: no error
    assert df.loc[("galvanometer", "static"), "curve error"] < 1e-6
    # the reader's 0.01-in resolution and scatter: per-mille errors on the moduli
    assert df.loc[("reader", "full"), "resilient modulus"] > 1e-4
    assert df.loc[("every component (tti-1966)", "full"), "resilient modulus"] > 1e-4


def test_cap_cycles_says_what_it_capped():
    text = RV.PROTOCOLS["tti_1966_repetitive"].read_text()
    capped, notes = RV.cap_cycles(text, 2500)
    assert "cycles=2500" in capped and "cycles=1000000" not in capped
    assert "cycles=300" in capped  # the warm-up (dummy cell: simulated time only) is left alone
    assert len(notes) == 1 and "1000000 -> 2500" in notes[0]


def test_rows_cover_every_non_ideal_level():
    rows = RV.rig_variants()
    levels = [(c, lv.split(" ")[0]) for c, lv, _ in rows[1:-1]]
    assert ("galvanometer", "static") in levels and ("hydraulics", "full") in levels
    assert all(lv != "ideal" for _, lv in levels)
    assert rows[0][2] is not None and all(v == "ideal" for v in rows[0][2].values())
    assert rows[-1][2] is None  # the realistic rig: the file's own fidelity table
