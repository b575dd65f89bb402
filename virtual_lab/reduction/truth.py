"""Reduced against true: the validation of the reduction on synthetic records.

The pipeline never reads ``record.truth``.  This module does, afterwards: for every cycle the
true quantities are computed with the *same definitions* (:func:`.cycle.branch_quantities`) from
the true deviator q = σ1 − σ3 and strain ε1, the pulse located in the true force by the same
detector (:func:`.signals.detect_pulse`), and compared with the reduced ones:

    relative error = (reduced − true) / |true|

(None where |true| is below 1e-9 of the cycle's true peak strain, for strains, or true peak
σ1, for stresses and moduli: a zero truth, such as the permanent strain of an elastic
specimen, has no relative error; its absolute error is given).

The loading branch is compared point by point at the same sample times, and at the same
deviator (the true strain interpolated on the true loading branch at the reduced q), which is
what a skew between the channels changes.  The true permanent strain is ε1 at rest after the
pulse (from the hydrostatic state, as the dial gives it).

References
----------
scikit-rf's embed-then-apply-calibration test (a known truth through a known error box,
recovered); DESIGN.md "Records" (synthetic records carry the truth, the reduction never reads it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from virtual_lab.errors import InputError
from virtual_lab.records import Record

from . import signals
from .quantities import BranchQuantities, Windows, branch_quantities, pulse_windows
from .result import Reduction, _plain, json_key

COMPARED = ["sigma3 [Pa]", "deviator peak [Pa]", "deviator rest [Pa]", "deviator cyclic [Pa]", "sigma1 peak [Pa]",
            "strain peak [-]", "resilient strain [-]", "permanent strain increment [-]", "permanent strain [-]",
            "resilient modulus [Pa]", "secant modulus [Pa]", "M_z [Pa]", "bulk stress [Pa]",
            "octahedral shear stress [Pa]"]


@dataclass
class TruthComparison:
    """``cycles``: per cycle, each compared quantity reduced, true (``"truth <q>"``), absolute
    (``"absolute error <q>"``) and relative (``"relative error <q>"``) error; ``curves``: the
    loading branch with the true strain at the same time and at the same deviator;
    ``summary``: the largest |relative error| of each quantity over the reduced cycles."""

    cycles: pd.DataFrame
    curves: pd.DataFrame
    summary: dict

    def json_cycles(self) -> list[dict]:
        """Per cycle ``{"cycle", "truth": {...}, "relative_error": {...}, "absolute_error": {...}}``."""
        out = []
        for row in self.cycles.to_dict("records"):  # the same values as iterrows, without a Series per row
            item = {"cycle": int(row["cycle"]), "truth": {}, "relative_error": {}, "absolute_error": {}}
            for q in COMPARED:
                k, _ = json_key(q)
                item["truth"][k] = _plain(row[f"truth {q}"])
                item["relative_error"][k] = _plain(row[f"relative error {q}"])
                item["absolute_error"][k] = _plain(row[f"absolute error {q}"])
            item["curve_max_abs_strain_error_same_time"] = _plain(row["curve max abs strain error [-]"])
            out.append(item)
        return out


#: the columns of ``TruthComparison.curves``
TRUTH_CURVE_COLUMNS = ["cycle", "point", "time [s]", "deviator [Pa]", "axial strain [-]", "truth deviator [Pa]",
                       "truth axial strain [-]", "truth axial strain at deviator [-]"]


def _curves_by_cycle(curves: pd.DataFrame) -> dict[int, tuple[np.ndarray, ...]]:
    """Cycle -> its loading branch's (time, point, deviator, axial strain) columns as arrays, in
    the table's order within the cycle (what ``curves.groupby("cycle")`` gives, without a frame
    per cycle)."""
    if curves.empty:
        return {}
    cycle = curves["cycle"].to_numpy()
    order = np.argsort(cycle, kind="stable")
    keys, starts = np.unique(cycle[order], return_index=True)
    bounds = list(starts[1:]) + [cycle.size]
    cols = [curves[k].to_numpy()[order] for k in ("time [s]", "point", "deviator [Pa]", "axial strain [-]")]
    return {int(k): tuple(col[a:b] for col in cols) for k, a, b in zip(keys, starts, bounds)}


def true_quantities(time, truth, settle: float) -> tuple[BranchQuantities | None, Windows | None]:
    """True per-cycle quantities of one cycle, ``values`` with the true ``"permanent strain [-]"``
    added, and the pulse's windows (None, None if its true force shows no pulse)."""
    t = np.asarray(time, float)
    n = t.size
    dt = float(np.median(np.diff(t))) if n > 1 else 0.0
    ns = int(math.ceil(settle / dt)) if dt > 0 else 0
    try:
        pulse = signals.detect_pulse(truth.force)
    except signals.PulseNotFound:
        return None, None
    w = pulse_windows(n, pulse, ns)
    if not w.rest_before.any() or not w.rest_after.any():
        return None, None
    q = truth.sigma1 - truth.sigma3
    s3 = float(np.median(truth.sigma3))
    branch = branch_quantities(q, truth.eps1, s3, w)
    branch.values["permanent strain [-]"] = float(np.median(truth.eps1[w.rest_after]))
    return branch, w


def compare_with_truth(record: Record, reduction: Reduction, *, memo=None) -> TruthComparison:
    """Compare a reduction of a synthetic record with the record's truth (module docstring).

    ``memo``: a :class:`~.pipeline.ReductionMemo` of the same growing record: each cycle's true
    quantities are computed again only if its time base, its truth or the settle time changed."""
    if record.truth is None or not record.is_synthetic:
        raise InputError("--against-truth", record.start.source,
                         "a synthetic record with a truth block (digitised records have no truth)")
    if len(reduction.cycles) != len(record.cycles):
        raise InputError("reduction", len(reduction.cycles),
                         f"a reduction of this record ({len(record.cycles)} cycles)")
    settle = reduction.config.settle
    rows, curve_parts = [], []
    by_cycle = _curves_by_cycle(reduction.curves)
    reduced_rows = reduction.cycles.to_dict("records")  # plain values: the row lookups below cost less
    for i, c in enumerate(record.cycles):
        red = reduced_rows[i]
        tc = record.truth.cycles.get(i)
        row = {"cycle": i, "repetition": int(c.repetition), "reduced": bool(red["reduced"])}
        if tc is None:
            branch, w = None, None
        elif memo is not None:
            kept = memo.truth.get(i)
            if kept is not None and kept[0] is c and kept[1] is tc and kept[2] == settle:
                branch, w = kept[3]
            else:
                branch, w = true_quantities(c.time, tc, settle)
                memo.truth[i] = (c, tc, settle, (branch, w))
        else:
            branch, w = true_quantities(c.time, tc, settle)
        tv = branch.values if branch is not None else None
        for q in COMPARED:
            r = float(red[q]) if red[q] is not None else math.nan
            tq = float(tv[q]) if tv is not None else math.nan
            scale = (abs(tv["strain peak [-]"]) if q.endswith("[-]") else abs(tv["sigma1 peak [Pa]"])) if tv else 0.0
            if q.endswith("modulus [Pa]") or q == "M_z [Pa]":
                scale = 0.0  # moduli are never ~0 when defined
            row[q] = r
            row[f"truth {q}"] = tq
            row[f"absolute error {q}"] = r - tq
            meaningful = math.isfinite(tq) and tq != 0 and abs(tq) > 1e-9 * scale
            row[f"relative error {q}"] = (r - tq) / abs(tq) if meaningful else math.nan
        row["curve max abs strain error [-]"] = math.nan
        g = by_cycle.get(i)
        if tv is not None and g is not None:
            t_red, point, q_red, e_red = g
            idx = np.searchsorted(c.time, t_red)
            e_t = branch.strain
            q_t = tc.sigma1 - tc.sigma3
            i_pk = branch.peak
            qb = np.maximum.accumulate(q_t[w.foot:i_pk + 1])
            eb = e_t[w.foot:i_pk + 1]
            qb_u, first = np.unique(qb, return_index=True)
            e_same_q = np.interp(q_red, qb_u, eb[first]) if qb_u.size > 1 else np.full(q_red.size, np.nan)
            e_t_idx = e_t[idx]
            curve_parts.append((np.full(point.size, i, dtype=np.int64), point, t_red, q_red, e_red, q_t[idx],
                                e_t_idx, e_same_q))
            # the largest |difference| over the points, NaN points skipped (as pandas' max does)
            diff = np.abs(np.asarray(e_red, float) - np.asarray(e_t_idx, float))
            diff = diff[~np.isnan(diff)]
            row["curve max abs strain error [-]"] = float(diff.max()) if diff.size else math.nan
        rows.append(row)
    cyc = pd.DataFrame({k: [r[k] for r in rows] for k in rows[0]}) if rows else pd.DataFrame()
    if curve_parts:
        cur = pd.DataFrame({name: np.concatenate([part[k] for part in curve_parts])
                            for k, name in enumerate(TRUTH_CURVE_COLUMNS)})
    else:
        cur = pd.DataFrame(columns=TRUTH_CURVE_COLUMNS)
    summary = {}
    good = cyc[cyc["reduced"]] if not cyc.empty else cyc
    for q in COMPARED:
        v = good[f"relative error {q}"].to_numpy(dtype=float) if not good.empty else np.zeros(0)
        v = v[np.isfinite(v)]
        summary[json_key(q)[0]] = float(np.max(np.abs(v))) if v.size else None
    return TruthComparison(cyc, cur, summary)
