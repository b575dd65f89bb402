"""What a report holds: the kind of test, the rig's changes, the factorial curves."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from report_runs import PROTOCOLS, ROOT

from virtual_lab.protocols.parser import load_protocol, parse_protocol
from virtual_lab.records import read_record
from virtual_lab.reduction import reduce_record
from virtual_lab.report.content import compare_rig, factorial_curves, parse_protocol_text, run_kinds

PROTOCOL_DIR = ROOT / "protocols"


@pytest.mark.parametrize("name, expected", [
    ("tti_1966_repetitive", {"repetitive"}), ("tti_1966_stepdown", {"stepdown"}),
    ("aashto_t307_base", {"t307"}), ("aashto_t307_subgrade", {"t307"}), ("parametric_factorials", {"factorial"})])
def test_the_shipped_protocols_choose_their_plots(name, expected):
    kinds = run_kinds(load_protocol(PROTOCOL_DIR / f"{name}.protocol"), None, None)
    on = {k for k in ("repetitive", "stepdown", "t307", "factorial") if getattr(kinds, k)}
    assert on == expected and kinds.source == "protocol steps"


def test_a_record_without_protocol_is_classified_by_its_records(runs):
    rec = read_record(runs["stepdown"])
    bare = dataclasses.replace(rec, start=dataclasses.replace(rec.start, protocol_text=""))
    protocol, why = parse_protocol_text(bare.start.protocol_text, "x")
    assert protocol is None and "no protocol text" in why
    kinds = run_kinds(None, reduce_record(bare), bare)
    assert kinds.stepdown and not kinds.t307 and not kinds.repetitive and kinds.source.startswith("the record")
    rec = read_record(runs["t307"])
    kinds = run_kinds(None, reduce_record(rec), rec)
    assert kinds.t307 and not kinds.stepdown


def test_a_protocol_text_that_no_longer_parses_is_said_so():
    protocol, why = parse_protocol_text("frobnicate sigma3=3\n", "old")
    assert protocol is None and "does not parse" in why and "frobnicate" in why


def test_rig_identical_to_the_shipped_file():
    text = (ROOT / "rigs" / "tti-1966.toml").read_text(encoding="utf-8")
    cmp = compare_rig(text, "tti-1966")
    assert cmp.shipped == "tti-1966.toml" and cmp.changes == [] and "identical" in cmp.note


def test_rig_changes_are_listed_and_sources_are_not_values():
    text = (ROOT / "rigs" / "tti-1966.toml").read_text(encoding="utf-8")
    changed = text.replace('paper_speed = { value = 1.0, unit = "in/s"', 'paper_speed = { value = 2.0, unit = "in/s"')
    assert changed != text
    cmp = compare_rig(changed, "tti-1966")
    assert cmp.changes == [("visicorder.paper_speed", "1.0 in/s", "2.0 in/s")]
    sourced = text.replace('source = "assumed: 0.01-s timing lines (Fig 4.10)"', 'source = "measured"')
    assert sourced != text
    cmp = compare_rig(sourced, "tti-1966")
    assert cmp.changes == [] and "same values" in cmp.note


def test_rig_without_a_shipped_file_or_text(tmp_path):
    cmp = compare_rig('name = "my-rig"\n[timer]\ngear_ratio = { value = 2.0, unit = "" }\n', "my-rig")
    assert cmp.shipped is None and "not determinable" in cmp.note
    assert "no rig text" in compare_rig("", "x").note
    assert "not TOML" in compare_rig("= = =", "x").note


def test_factorial_curves_are_the_engines(tmp_path):
    """The report recomputes the curves the run file does not hold: the same grid and driver
    as the replay engine, so the same numbers, bit for bit."""
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.rig.rigfile import load_rig

    rig, text = PROTOCOLS["factorial"]
    proto = parse_protocol(text, "tiny.protocol")
    summary = run_protocol(proto, load_rig(rig), tmp_path / "tiny.h5")
    mine = factorial_curves(proto)
    assert len(mine) == len(summary.factorial_rows) == 2 * 1 * 2 * 2 * 5
    engine_eps = np.array([math.nan if r["eps1 [-]"] is None else r["eps1 [-]"] for r in summary.factorial_rows])
    np.testing.assert_array_equal(mine["eps1 [-]"].to_numpy(), engine_eps)
    assert list(mine["dsigma1 [Pa]"] / 6894.757293168) == pytest.approx([r["dsigma1 [psi]"] for r in summary.factorial_rows],
                                                                        rel=1e-12)
    assert set(mine["factorial"]) == {"tiny fan"}
