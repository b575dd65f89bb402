"""ReductionMemo (reduction/pipeline.py): a reduction of a growing record that reuses the cycles
it reduced before is the reduction without it, bit for bit, and reuses only what it may.

The record is a run of the tti-1966 rig (every instrument modelled, so the reading grid is
pooled over the cycles and the section follows the burette): the memo is filled as the report
worker fills it, one prefix of the run at a time, each prefix with the readings published so far.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import virtual_lab
from virtual_lab.errors import InputError
from virtual_lab.records import Record, Truth, read_record
from virtual_lab.reduction import compare_with_truth, reduce_record
from virtual_lab.reduction.pipeline import ReductionMemo, prime
from virtual_lab.report.writer import write_report

ROOT = Path(__file__).resolve().parents[3]
PROTOCOL = ('specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"\n'
            'seat sigma3="3 psi"\n'
            'confine sigma3="10 psi"\n'
            'load deviator="30 psi" on="0.2 s" off="1.8 s" cycles=12 read=1,2,doubling record=last:5 label="a"\n'
            'confine sigma3="5 psi"\n'
            'load deviator="20 psi" on="0.2 s" off="1.8 s" cycles=6 read=1,3,6 record=last:3 label="b"\n')


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("memo")
    (tmp / "memo.protocol").write_text(PROTOCOL, encoding="utf-8")
    virtual_lab.run_protocol(str(tmp / "memo.protocol"), str(ROOT / "rigs" / "tti-1966.toml"), tmp / "memo.h5", seed=3)
    rec = read_record(tmp / "memo.h5")
    assert len(rec.cycles) == 8 and rec.truth is not None and len(rec.readings) >= 6
    return tmp, rec


def prefixes(rec):
    """The record as the worker sees it after each recorded cycle (with the readings before its
    next cycle), the same cycle objects throughout."""
    for k in range(1, len(rec.cycles) + 1):
        reps = rec.cycles[k - 1].repetition
        readings = [r for r in rec.readings if r.repetition <= reps]
        truth = Truth({i: t for i, t in rec.truth.cycles.items() if i < k}, rec.truth.metadata)
        yield Record(rec.start, rec.channels, cycles=rec.cycles[:k], readings=readings, events=[], truth=truth)


def same_reduction(a, b):
    for name in ("cycles", "curves", "history", "levels", "sequences"):
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name), check_exact=True)
    assert a.notes == b.notes and a.failure == b.failure and a.hypothesis == b.hypothesis
    assert a.universal == b.universal


def test_a_primed_memo_gives_the_same_reduction_and_comparison(run):
    tmp, rec = run
    memo = ReductionMemo()
    for part in prefixes(rec):
        prime(part, memo)
    hits, misses = memo.hits, memo.misses
    got = reduce_record(rec, memo=memo)
    ref = reduce_record(rec)
    same_reduction(got, ref)
    # the last cycles' readings were all published with them: nothing is reduced again
    assert memo.hits - hits == len(rec.cycles) and memo.misses == misses
    a, b = compare_with_truth(rec, got, memo=memo), compare_with_truth(rec, ref)
    pd.testing.assert_frame_equal(a.cycles, b.cycles, check_exact=True)
    pd.testing.assert_frame_equal(a.curves, b.curves, check_exact=True)
    assert a.summary == b.summary


def test_a_cycle_whose_inputs_changed_is_reduced_again(run):
    tmp, rec = run
    memo = ReductionMemo()
    reduce_record(rec, memo=memo)
    # fewer readings: the section of the cycles after the last one kept changes
    cut = Record(rec.start, rec.channels, cycles=rec.cycles, readings=rec.readings[:3], events=[], truth=rec.truth)
    before = memo.misses
    same_reduction(reduce_record(cut, memo=memo), reduce_record(cut))
    assert memo.misses > before
    # other options: another setup, every cycle again
    before = memo.misses
    same_reduction(reduce_record(rec, memo=memo, shunt="rescale"), reduce_record(rec, shunt="rescale"))
    assert memo.misses - before == len(rec.cycles)
    # equal cycles that are other objects (read again without the cache): reduced again
    again = read_record(tmp / "memo.h5")
    before = memo.hits
    same_reduction(reduce_record(again, memo=memo), reduce_record(rec))
    assert memo.hits == before


def test_the_report_with_a_memo_is_the_same_bytes(run, tmp_path):
    tmp, rec = run
    memo = ReductionMemo()
    for part in prefixes(rec):
        prime(part, memo)
    a = write_report(tmp / "memo.h5", tmp_path / "with", record=rec, memo=memo)
    b = write_report(tmp / "memo.h5", tmp_path / "without", record=rec)
    names = sorted(p.relative_to(tmp_path / "with") for p in a.files)
    assert names == sorted(p.relative_to(tmp_path / "without") for p in b.files)
    for name in names:
        assert (tmp_path / "with" / name).read_bytes() == (tmp_path / "without" / name).read_bytes(), name


def test_an_interrupted_priming_keeps_what_it_did(run):
    tmp, rec = run
    memo, asked = ReductionMemo(), []

    def interrupt():
        asked.append(1)
        return len(asked) > 3

    assert prime(rec, memo, interrupt=interrupt) is False
    assert memo.misses == 3  # the three cycles before it was told to stop
    hits = memo.hits
    same_reduction(reduce_record(rec, memo=memo), reduce_record(rec))
    assert memo.hits - hits == 3
    assert prime(rec, ReductionMemo(), interrupt=lambda: False) is True


def test_memo_must_be_a_reduction_memo(run):
    tmp, rec = run
    with pytest.raises(InputError, match="memo"):
        reduce_record(rec, memo={})
    with pytest.raises(InputError, match="memo"):
        prime(rec, {})
