"""Reading a trace: its rest level, the load pulse and the shunt-calibration step.

Everything is found from the trace itself, never from the times the rig used: a digitised 1966
record has no such times, and the rig's timer jitters.

Noise.  ``robust_noise`` estimates the sample-to-sample scatter of a trace as
1.4826 MAD(Δx)/√2 (the median absolute deviation of the first differences; pulse edges are few
and do not move the median).

Time, not samples.  A digitiser reads densely where the trace changes (every 1 ms on the pulse)
and sparsely at rest (every 20 ms); the record model allows any increasing times.  When the
intervals are not uniform (beyond 1 % of their median) every statistic of a rest level is taken
over time — each sample weighing the time it stands for (:func:`sample_weights`) — so that the
densely read pulse does not outvote the rest.  Uniformly sampled traces (every synthetic record,
a reading at the timing lines) use the plain statistics.

Excursions.  With b0 the median of the trace over time (a rest level: the trace is at rest most
of the time of a cycle, 1.8 s of 2 s in report 99-1 — of the time, whatever the number of
samples) and A the largest rise above it, the samples with
x − b0 > max(k σ_n, f A) form runs ("excursions"; k = ``noise_factor``, f =
``min_pulse_fraction``); runs closer than ``merge_gap`` samples are merged, single-sample runs
(glitches) are dropped when longer ones exist.  When shunt steps are found (below) and other
runs exist, A is taken again outside the shunt steps and the runs found again, so that a shunt
step much larger than the pulse does not hide it.

Which run is the pulse.  A run whose plateau (median of its central half) is within 25 % of the
calibration's shunt step and flat (10–90 % spread of the central half below 5 % of the
plateau) is a shunt-calibration step; of the other runs the pulse is the one with the largest
area (Σ (x − b0)) (if every run looks like the shunt step, the largest is taken and the pulse
is marked ``ambiguous``); a downward excursion (not a shunt step) of more than ten times its area
means a reversed trace: no pulse.  Its *foot* is the last sample before the run within a band
max(3 σ_n, 1 % of the pulse height) of b0, its *end* the first sample after it back in the
band, its *peak* the largest sample in between.

Shunt step.  ``detect_step`` looks, outside the pulse, for a flat run of height near the
expected step ``s``: |x − b| > s/2 with b the median of the allowed samples; the step is the
plateau minus the median of the neighbouring rest samples, and the run whose |step|/s is
closest to 1 (within 50 %) is taken.

References
----------
Report 99-1, Ch. IV "Repetitive Testing Procedures" (0.2 s load, 1.8 s rest) and Figure 4.10
(a typical load-deflection oscillograph); Hampel (1974) for the MAD scale 1.4826.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAD_SCALE = 1.4826  # MAD -> standard deviation for normal scatter
SHUNT_MATCH = 0.25  # plateau within 25 % of the expected shunt step: a shunt-cal step
SHUNT_FLAT = 0.05  # 10-90 % spread of the plateau below 5 % of its height: flat
STEP_ACCEPT = 0.5  # detect_step accepts a step within 50 % of the expected height
UNIFORM_SAMPLING = 0.01  # intervals within 1 % of their median: uniform sampling, samples weigh the same


class PulseNotFound(Exception):
    """No load pulse in a trace; ``str(exc)`` says why (becomes a ``no_pulse`` flag)."""


@dataclass(frozen=True)
class Pulse:
    """A load pulse found in a trace (sample indices into the trace).

    foot      : last rest sample before the rise
    peak      : sample of the largest value between foot and end
    end       : first rest sample after the fall
    baseline  : median of the trace (b0), over time when weighted [trace units]
    height    : x[peak] − b0 [trace units]
    threshold : excursion threshold used [trace units]
    noise     : robust sample-to-sample noise σ_n [trace units]
    others    : the other excursions, (start, stop) pairs (stop exclusive)
    shunt     : the excursion taken for a shunt step, or None
    ambiguous : every excursion looked like the shunt step: the largest was taken for the pulse
    """

    foot: int
    peak: int
    end: int
    baseline: float
    height: float
    threshold: float
    noise: float
    others: tuple[tuple[int, int], ...] = ()
    shunt: tuple[int, int] | None = None
    ambiguous: bool = False


@dataclass(frozen=True)
class Step:
    """A shunt-calibration step found in a trace.

    start, stop : sample range of the step (stop exclusive)
    level       : plateau (median of the central half) [trace units]
    baseline    : rest level around it [trace units]
    step        : level − baseline [trace units] (signed)
    ratio       : |step| / expected [-]
    """

    start: int
    stop: int
    level: float
    baseline: float
    step: float
    ratio: float


def median(a: np.ndarray) -> float:
    """Median of a non-empty 1-D array of finite numbers (as ``np.median``, without its overhead:
    the reduction takes a dozen medians of a few hundred samples per cycle)."""
    s = np.sort(a)
    m = s.size // 2
    return float(s[m]) if s.size % 2 else float((s[m - 1] + s[m]) / 2)


def sample_weights(t: np.ndarray, uniform: float = UNIFORM_SAMPLING) -> np.ndarray | None:
    """The time each sample stands for [s] — half the intervals on either side (the trapezoid
    rule) — or None when the sampling is uniform (every interval within ``uniform`` of the
    median interval: then every sample counts the same and the plain statistics are used).

    A digitiser reads densely where the trace changes (every 1 ms on the pulse) and sparsely at
    rest (every 20 ms): a statistic over samples then counts the pulse twenty times over, a
    statistic over time does not."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return None
    dt = np.diff(t)
    m = median(dt)
    if not m > 0 or np.all(np.abs(dt - m) <= uniform * m):
        return None
    w = np.empty(t.size)
    w[0], w[-1] = dt[0] / 2.0, dt[-1] / 2.0
    w[1:-1] = (dt[:-1] + dt[1:]) / 2.0
    return w


def weighted_median(a: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Median of ``a`` with each value counting its weight (the time it stands for); the plain
    :func:`median` when ``weights`` is None."""
    if weights is None:
        return median(a)
    order = np.argsort(a, kind="stable")
    s, c = np.asarray(a, float)[order], np.cumsum(np.asarray(weights, float)[order])
    half = c[-1] / 2.0
    i = int(np.searchsorted(c, half))
    if i + 1 < s.size and c[i] == half:  # the half falls between two values
        return float((s[i] + s[i + 1]) / 2)
    return float(s[min(i, s.size - 1)])


def rest_level(a: np.ndarray, trim: float = 0.25, weights: np.ndarray | None = None) -> float:
    """Level of a trace at rest: the mean of the samples between its ``trim`` and 1 − ``trim``
    quantiles (a trimmed mean; the default is Tukey's midmean, the interquartile mean).  Unlike the median it is not stuck on the reading grid of
    a hand-read trace (readings scattered over two neighbouring steps average to between them),
    and unlike the mean it ignores isolated blips and most of a slow settling tail (the quartile
    trim keeps an exponential recovery at the start of the rest window out of the level).

    ``weights`` (the time each sample stands for, :func:`sample_weights`): the quantiles and the
    mean are taken over time, not over samples, so that densely read stretches (the foot of the
    pulse) do not outweigh the sparsely read rest; None: every sample counts the same."""
    if weights is not None:
        return _weighted_trimmed_mean(np.asarray(a, dtype=float), np.asarray(weights, dtype=float), trim)
    s = np.sort(np.asarray(a, dtype=float))
    k = int(trim * s.size)
    core = s[k:s.size - k] if s.size - 2 * k > 0 else s
    return float(np.mean(core))


def _weighted_trimmed_mean(a: np.ndarray, w: np.ndarray, trim: float) -> float:
    """Mean over the part of the total weight between the ``trim`` and 1 − ``trim`` quantiles
    (values straddling a cut count with the part of their weight inside it)."""
    order = np.argsort(a, kind="stable")
    s, w = a[order], w[order]
    total = float(np.sum(w))
    if not total > 0:
        return float(np.mean(s))
    hi = np.cumsum(w)
    lo = hi - w
    inside = np.clip(np.minimum(hi, (1.0 - trim) * total) - np.maximum(lo, trim * total), 0.0, None)
    if not np.sum(inside) > 0:
        return weighted_median(s, w)
    return float(np.sum(s * inside) / np.sum(inside))


def _quantiles(a: np.ndarray, ps) -> list[float]:
    """Quantiles of a non-empty array, linear interpolation (numpy's default method)."""
    s = np.sort(a)
    out = []
    for p in ps:
        h = (s.size - 1) * p
        lo = int(np.floor(h))
        hi = min(lo + 1, s.size - 1)
        out.append(float(s[lo] + (h - lo) * (s[hi] - s[lo])))
    return out


def robust_noise(x: np.ndarray) -> float:
    """Sample-to-sample noise σ_n = 1.4826 MAD(Δx) / √2 of a trace (NaNs ignored)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 3:
        return 0.0
    d = np.diff(x)
    return float(MAD_SCALE * median(np.abs(d - median(d))) / np.sqrt(2.0))


@dataclass(frozen=True)
class ReadingGrid:
    """The lattice a trace (or several traces of one channel) was read on: every reading is
    ``offset + k step`` (k integer), each trace with its own offset (its zero line).

    step      : the pitch [units of x]; 0.0 when the readings are on no lattice (continuous)
    levels    : distinct readings on the lattice
    off       : readings off it (mistyped values), as a count of samples
    span      : the lattice steps between the lowest and highest reading of each trace, summed
    """

    step: float
    levels: int = 0
    off: int = 0
    span: int = 0


NO_GRID = ReadingGrid(0.0)


def _levels(traces) -> list[tuple[np.ndarray, np.ndarray]]:
    """(distinct finite values, their counts) of each trace (a 1-D array or a list of them)."""
    if isinstance(traces, np.ndarray) and traces.ndim == 1:
        traces = [traces]
    out = []
    for x in traces:
        x = np.asarray(x, dtype=float)
        u, counts = np.unique(x[np.isfinite(x)], return_counts=True)
        if u.size:
            out.append((u, counts))
    return out


def _on_lattice(levels, q: np.ndarray, tol: float, offsets) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """For candidate pitches ``q`` (1-D): samples on, samples off, distinct levels off, and per
    trace the lattice index of each level (the lattice through the trace's ``offsets`` value)."""
    on = np.zeros(q.size)
    off = np.zeros(q.size)
    off_levels = np.zeros(q.size)
    ks = []
    for (u, counts), z in zip(levels, offsets):
        r = (u[None, :] - z) / q[:, None]
        k = np.rint(r)
        hit = np.abs(r - k) <= tol
        on += (hit * counts).sum(axis=1)
        off += (~hit * counts).sum(axis=1)
        off_levels += (~hit).sum(axis=1)
        ks.append((k, hit))
    return on, off, off_levels, ks


def reading_grid(traces, *, pitch: float | None = None, tol: float = 1e-6, max_levels: int = 100_000,
                 off_share: float = 0.01, max_divisor: int = 12, gaps_tried: int = 8) -> ReadingGrid:
    """The reading grid of a trace, or of several traces of one channel (each on its own zero
    line), found by testing the hypothesis itself (docs/reduction.md "Digitised records").

    H1: every reading lies on one lattice ``z + k q`` (z the trace's most common reading, k an
    integer) to within ``tol`` q (the rounding of a decimal converted to SI);
    H0: no lattice — the fractional lattice coordinates of the readings are uniform on
    [−1/2, 1/2), so each distinct reading lands within ``tol`` q of a lattice point by chance
    with probability 2 ``tol``.

    Candidate pitches are the smallest ``gaps_tried`` gaps between neighbouring distinct
    readings divided by 1 … ``max_divisor`` (a read pulse skips levels; a mistyped reading makes
    a small gap that is not a step).  A candidate is accepted when the readings off its lattice
    are at most ``off_share`` of the samples and at most max(1, ``off_share`` of the distinct
    readings) — mistyped values — and either at least four distinct readings are on it (two
    beyond the two that fix z and q: H0 would put them there with probability (2 tol)^2 per
    candidate, ~1e-10 over all candidates) or the traces hold at most three distinct readings
    at all, each read twice on average (a trace stepping over two or three levels is visibly
    quantised: no continuous trace repeats its values).  The largest accepted pitch wins (every divisor of the true
    pitch is a lattice too), refined over the readings on it: q = (highest − lowest)/(their
    steps), per trace, summed.  A lattice of more than ``max_levels`` steps across the
    readings is a continuous trace (an ideal reading, a fine digitiser): 0.0.

    ``pitch``: test this pitch only (the channel's grid found on other cycles): the grid of
    these traces on it, refined, or :data:`NO_GRID` if they are not on it.
    """
    levels = _levels(traces)
    n_levels = sum(u.size for u, _ in levels)
    samples = sum(int(c.sum()) for _, c in levels)
    if not levels or n_levels - len(levels) < 1:
        return NO_GRID
    if pitch is not None:
        if not pitch > 0:
            return NO_GRID
        cands = np.array([float(pitch)])
    else:
        gaps = np.sort(np.concatenate([np.diff(u) for u, _ in levels if u.size > 1]))
        gaps = gaps[gaps > 0]
        distinct = gaps[np.concatenate(([True], np.diff(gaps) > tol * gaps[1:]))][:gaps_tried]
        cands = np.unique((distinct[:, None] / np.arange(1, max_divisor + 1)[None, :]).ravel())[::-1]
    widest = max(float(u[-1] - u[0]) for u, _ in levels)
    cands = cands[widest / cands <= max_levels]
    offsets = [float(u[int(np.argmax(c))]) for u, c in levels]  # each trace's most common reading
    budget = max(1.0, off_share * n_levels)
    if cands.size > 1 and n_levels > 64:
        # prune on every k-th level first: a candidate with more levels off among them than the
        # whole may have off cannot pass (the cheap test that makes a continuous trace cheap)
        sub = [(u[::max(1, u.size // 16)], c[::max(1, u.size // 16)]) for u, c in levels]
        cands = cands[_on_lattice(sub, cands, tol, offsets)[2] <= budget]
    if not cands.size:
        return NO_GRID
    on, off, off_levels, ks = _on_lattice(levels, cands, tol, offsets)
    on_levels = n_levels - off_levels
    allowed = (off <= off_share * samples) & (off_levels <= budget)
    if pitch is None:
        enough = (on_levels >= 4) | ((n_levels - len(levels) <= 2) & (samples >= 2 * n_levels))
    else:  # the pitch is the hypothesis of the channel's other cycles: these need only agree
        enough = np.ones(cands.size, bool)
    ok = np.flatnonzero(allowed & enough)
    if not ok.size:
        return NO_GRID
    j = int(ok[0])  # candidates are in decreasing order: the largest pitch accepted
    rise = steps = 0.0
    for (u, _), (k, hit) in zip(levels, ks):
        kk, uu = k[j][hit[j]], u[hit[j]]
        if kk.size > 1:
            lo, hi = int(np.argmin(kk)), int(np.argmax(kk))
            rise += float(uu[hi] - uu[lo])
            steps += float(kk[hi] - kk[lo])
    q = rise / steps if steps > 0 else float(cands[j])
    return ReadingGrid(q, int(on_levels[j]), int(off[j]), int(steps))


def reading_step(traces, tol: float = 1e-6, max_levels: int = 100_000) -> float:
    """The reading resolution a trace (or several traces of one channel) was read to [units of
    x], or 0.0 if it is not on a grid: ``reading_grid(traces).step`` (see :func:`reading_grid`).
    Pool a record's traces of one channel: one short pulse may skip every other level, many will
    not.  A continuous trace gives 0.0: its readings are taken as exact."""
    return reading_grid(traces, tol=tol, max_levels=max_levels).step


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (exclusive) indices of the runs of True in a boolean array."""
    m = np.concatenate(([False], np.asarray(mask, bool), [False])).view(np.int8)
    d = np.diff(m)
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def merge_runs(starts: np.ndarray, stops: np.ndarray, gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Merge runs separated by at most ``gap`` samples."""
    if starts.size <= 1:
        return starts, stops
    keep = (starts[1:] - stops[:-1]) > gap
    return starts[np.r_[True, keep]], stops[np.r_[keep, True]]


def _plateau(seg: np.ndarray) -> tuple[float, float]:
    """(median of the central half, 10-90 % spread of the central half) of a run."""
    n = seg.size
    central = seg[n // 4: n - n // 4] if n >= 4 else seg
    q10, q50, q90 = _quantiles(central, (0.1, 0.5, 0.9))
    return q50, q90 - q10


def detect_pulse(x: np.ndarray, *, expected_step: float | None = None, search: np.ndarray | None = None,
                 min_fraction: float = 0.05, noise_factor: float = 6.0, merge_gap: int = 2,
                 weights: np.ndarray | None = None) -> Pulse:
    """Find the load pulse (a rise above the rest level) in a trace; see the module docstring.

    x             : trace [any unit], NaN = unreadable sample
    expected_step : the calibration's shunt step [same unit], None if no shunt cal
    search        : boolean mask of the samples to search (None: all)
    weights       : the time each sample stands for (:func:`sample_weights`; None: uniform
                    sampling): b0 is then the median over time, not over samples
    Raises :class:`PulseNotFound` with the reason.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    valid = np.isfinite(x)
    if search is not None:
        valid &= np.asarray(search, bool)
    if int(valid.sum()) < 5:
        raise PulseNotFound(f"only {int(valid.sum())} readable samples (need at least 5)")
    xv = x[valid]
    b0 = weighted_median(xv, None if weights is None else np.asarray(weights, float)[valid])
    noise = robust_noise(xv)
    dev = np.where(valid, x - b0, -np.inf)
    A = float(np.max(dev))
    floor = noise_factor * noise + 1e-13 * max(1.0, abs(b0))
    if A <= floor:
        low = float(np.min(xv) - b0)
        why = "the trace never rises above its rest level"
        if -low > floor:
            why += f" (it falls by {-low:.4g}: reversed polarity?)"
        raise PulseNotFound(why)
    def excursions(A_ref, d=dev):
        thr_ = max(noise_factor * noise, min_fraction * A_ref, floor)
        st, sp = merge_runs(*runs(d > thr_), merge_gap)
        ln = sp - st
        if np.any(ln > 1):
            st, sp = st[ln > 1], sp[ln > 1]
        like = np.zeros(st.size, bool)
        mt = np.full(st.size, np.inf)
        ar = np.empty(st.size)
        for j, (s_, e_) in enumerate(zip(st, sp)):
            seg = d[s_:e_]
            seg = seg[np.isfinite(seg)]  # a run merged across unreadable samples
            ar[j] = float(np.sum(seg))
            if expected_step:
                level, spread = _plateau(seg)
                mt[j] = abs(level / expected_step - 1.0)
                like[j] = mt[j] <= SHUNT_MATCH and spread <= SHUNT_FLAT * abs(level)
        return thr_, st, sp, like, mt, ar

    thr, starts, stops, shunt_like, match, area = excursions(A)
    if shunt_like.any():
        # a shunt step much larger than the pulse must not set the threshold: again, relative to
        # the largest rise outside the shunt steps
        keep = valid.copy()
        for s_, e_ in zip(starts[shunt_like], stops[shunt_like]):
            keep[max(s_ - 2, 0):e_ + 2] = False
        A2 = float(np.max(dev[keep])) if keep.any() else 0.0
        if floor < A2 < A:
            # search the rest of the trace with the shunt steps masked out (a lower threshold
            # must not merge small blips into a step and hide it), then put the steps back
            sh = shunt_like
            sh_st, sh_sp, sh_mt, sh_ar = starts[sh], stops[sh], match[sh], area[sh]
            thr, starts, stops, shunt_like, match, area = excursions(A2, np.where(keep, dev, -np.inf))
            order = np.argsort(np.r_[starts, sh_st], kind="stable")
            starts = np.r_[starts, sh_st][order]
            stops = np.r_[stops, sh_sp][order]
            shunt_like = np.r_[shunt_like, np.ones(sh_st.size, bool)][order]
            match = np.r_[match, sh_mt][order]
            area = np.r_[area, sh_ar][order]
    candidates = np.flatnonzero(~shunt_like)
    ambiguous = False
    if candidates.size == 0:
        if starts.size < 2:
            raise PulseNotFound(f"the only excursion (samples {starts[0]}-{stops[0] - 1}) matches the "
                                f"shunt-calibration step")
        # every excursion looks like the shunt step: the largest is taken for the pulse
        candidates = np.arange(starts.size)
        ambiguous = True
    jp = int(candidates[np.argmax(area[candidates])])
    s, e = int(starts[jp]), int(stops[jp])
    if not np.all(valid[s:e]):
        raise PulseNotFound("unreadable samples inside the pulse")
    # a fall much larger than the rise (not a shunt step) is a pulse of the wrong sign
    neg = np.where(valid, b0 - x, -np.inf)
    A_neg = float(np.max(neg))
    if A_neg > floor and A_neg * n > 10.0 * area[jp]:  # (A_neg n bounds the area of any fall)
        _, _, _, n_like, _, n_area = excursions(A_neg, neg)
        if n_area.size and (~n_like).any() and float(np.max(n_area[~n_like])) > 10.0 * area[jp]:
            raise PulseNotFound(f"the trace falls by {A_neg:.4g}, far more than it rises: reversed polarity?")
    s, e = int(starts[jp]), int(stops[jp])
    height = float(np.max(dev[s:e]))
    band = max(3.0 * noise, 0.01 * height)
    i = s
    while i > 0 and valid[i - 1] and dev[i - 1] > band:
        i -= 1
    if i == 0:
        raise PulseNotFound("the pulse starts at the first sample: no rest level before it")
    if not valid[i - 1]:
        raise PulseNotFound(f"unreadable samples at the foot of the pulse (sample {i - 1})")
    foot = i - 1
    i = e
    while i < n and valid[i] and dev[i] > band:
        i += 1
    if i >= n:
        raise PulseNotFound("the pulse lasts to the last sample: no rest level after it")
    if not valid[i]:
        raise PulseNotFound(f"unreadable samples at the end of the pulse (sample {i})")
    end = i
    window = x[foot:end + 1]
    if not np.all(np.isfinite(window)):
        raise PulseNotFound("unreadable samples inside the pulse")
    peak = foot + int(np.argmax(window))
    others = tuple((int(a), int(b)) for j, (a, b) in enumerate(zip(starts, stops)) if j != jp)
    shunt = None
    if expected_step and shunt_like.any():
        order = [j for j in np.argsort(match) if j != jp and shunt_like[j]]
        if order:
            shunt = (int(starts[order[0]]), int(stops[order[0]]))
    return Pulse(foot, peak, end, b0, height, thr, noise, others, shunt, ambiguous)


def quiet_mask(n: int, ranges, settle: int) -> np.ndarray:
    """True where a trace of ``n`` samples is at rest: outside every (start, stop) range, each
    widened by one sample before and ``settle`` samples after."""
    q = np.ones(n, bool)
    for a, b in ranges:
        q[max(a - 1, 0):min(b + settle, n)] = False
    return q


def detect_step(x: np.ndarray, expected: float, allowed: np.ndarray, *, settle: int = 0,
                min_length: int = 3) -> Step | None:
    """Find a shunt-calibration step of height near ``expected`` among the ``allowed`` samples.

    x        : trace [any unit]
    expected : expected step height (> 0) [same unit]
    allowed  : boolean mask (the rest of the cycle: outside the pulse)
    settle   : samples after the step skipped before its baseline is read
    Returns None when no run within 50 % of the expected height is found.
    """
    x = np.asarray(x, dtype=float)
    ok = np.asarray(allowed, bool) & np.isfinite(x)
    if not expected or ok.sum() < min_length + 2:
        return None
    b = median(x[ok])
    starts, stops = runs(ok & (np.abs(x - b) > 0.5 * expected))
    best = None
    n = x.size
    for s, e in zip(starts, stops):
        L = int(e - s)
        if L < min_length:
            continue
        level, _ = _plateau(x[s:e])
        around = np.zeros(n, bool)
        around[max(s - L, 0):max(s - 1, 0)] = True
        around[min(e + settle, n):min(e + settle + L, n)] = True
        around &= ok
        around[s:e] = False
        base = median(x[around]) if around.any() else b
        step = level - base
        ratio = abs(step) / expected
        if abs(ratio - 1.0) <= STEP_ACCEPT and (best is None or abs(ratio - 1.0) < abs(best.ratio - 1.0)):
            best = Step(int(s), int(e), level, base, step, ratio)
    return best
