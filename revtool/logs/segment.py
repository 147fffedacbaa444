"""Segmenting continuous motion into steps (docs/design.md, 'Topic maps for robot bags': real bags carry no discrete actions).

Both motion sources become a sequence of intervals between consecutive samples, each with
a signed forward motion ``ds`` and a heading change ``dθ``:

- **velocity commands** (``/cmd_vel``, zero-order hold: each command holds until the
  next): ``ds = v·dt``, ``dθ = w·dt`` — the *commanded* motion;
- **odometry**: ``ds`` = the displacement projected on the heading at the interval's middle
  (negative when driving backwards), ``dθ`` = the change of the unwrapped yaw — the
  *achieved* motion.

An interval is *moving* when its speed ``|ds|/dt`` (odometry: the length of the
displacement) exceeds ``still_speed`` or its turn rate ``|dθ|/dt`` exceeds
``still_turn_rate`` (a duplicate time stamp counts as the median sampling interval); for a
small robot each threshold shrinks to 2 % of the log's 99th-percentile rate when that is
lower (a Khepera's 1 cm/s is a tenth of its top speed). A
maximal run of moving intervals is one motion between two stationary periods; it is split
into steps where the **kind of motion** changes: each component's direction — forward /
none / backward and left / none / right, a component counting as none below a tenth of its
95th-percentile speed in the log (at least the still thresholds) — so a reversal, a switch
from an arc to a straight drive or from turning left to turning right starts a new step.
A change lasting less than ``min_piece_s`` is not a change (sensor noise, a command ramp),
nor is creeping below both dead bands (a controller's last approach to its target).
Then pieces longer than ``max_step_s`` (> 0) are cut into equal pieces of at most that.

A step's action is ``[m_trans, m_rot]`` = ``[Σ ds, Σ dθ]``: the **signed path length** and
the **heading change** over the step — for a translation its length, for a rotation its
angle, for an arc both (and for a reversal of an arc both negated, so "q = -p" stays the
undo rule). The same definition for both sources, so commanded and achieved motion compare.

Motions that touch the beginning or end of the log have no stationary period on that side:
the step at that end is dropped (``dropped_partial``), the others of the motion are kept.
Steps moving less than ``min_motion`` (in metres and radians) are dropped (``tiny``).

Bad samples are counted treatments (``treatments``): odometry or commands with a NaN/inf
value are dropped (``dropped_nan_odometry`` / ``dropped_nan_cmd_vel``: they would become NaN
actions snapped to an arbitrary action); odometry whose orientation is a zero (or
non-finite) quaternion is dropped (``dropped_zero_quaternion``: its yaw would read 0 and
every rotation would disappear; a log where every quaternion is zero is an error); samples
whose header stamp goes backwards (earlier than a previous sample's, although the log time
increases) are dropped (``dropped_backwards_odometry``). Samples are ordered by log time.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from revtool.core.errors import StepTableError


@dataclass(frozen=True)
class Segments:
    """Segmented steps: start/end times (int ns) and actions ``[m_trans, m_rot]``.

    ``still_since[i]`` .. ``start[i]`` and ``end[i]`` .. ``still_until[i]``: the stationary
    periods before and after the step (empty, ``== start`` / ``== end``, where the step
    starts or ends inside a motion); a scan from such a period shows the boundary's state.
    ``reason`` says, when there is no step, why — in terms of the data.
    """

    start: np.ndarray
    end: np.ndarray
    action: np.ndarray
    dropped_partial: int = 0
    dropped_tiny: int = 0
    split: int = 0  # steps that came from splitting a longer motion (beyond its first)
    still_since: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    still_until: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    treatments: Mapping[str, int] = field(default_factory=dict)
    reason: str = ""

    def __len__(self) -> int:
        return len(self.start)


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (exclusive) indices of the runs of True in ``mask``."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _still(rate: np.ndarray, configured: float) -> float:
    """``configured``, or STILL_FRACTION of the 99th-percentile rate when that is smaller."""
    top = float(np.quantile(rate, 0.99)) if len(rate) else 0.0
    return min(configured, STILL_FRACTION * top) if top > 0 else configured


def _direction(x: np.ndarray, moving: np.ndarray, still: float) -> np.ndarray:
    """-1/0/+1 per interval: the component's direction beyond its dead band."""
    ax = np.abs(x[moving])
    band = max(still, 0.1 * float(np.quantile(ax, 0.95))) if len(ax) else still
    return np.where(np.abs(x) > band, np.sign(x), 0.0).astype(np.int8)


STILL_FRACTION = 0.02
SLOW = 4  # the label of a motion below both dead bands (a creep): never a step of its own


def _debounced(label: np.ndarray, moving: np.ndarray, dt: np.ndarray, min_piece_s: float) -> np.ndarray:
    """Labels with changes shorter than ``min_piece_s`` (or creeping below both dead bands)
    merged into the motion's previous kept label (its next one at the motion's start); a
    motion without any kept label takes the label of its longest part (one step)."""
    lab = np.where(moving, label, -1).astype(np.int64)  # still intervals: -1, never merged
    starts = np.concatenate([[0], np.flatnonzero(np.diff(lab)) + 1])
    ends = np.concatenate([starts[1:], [len(lab)]])
    run_lab = lab[starts]
    cum = np.concatenate([[0.0], np.cumsum(dt)])
    dur = cum[ends] - cum[starts]
    still = run_lab < 0
    motion = np.cumsum(still)  # runs of one motion share an id (still runs stand apart)
    anchor = ~still & (dur >= min_piece_s) & (run_lab != SLOW)
    r = len(starts)
    idx = np.arange(r)
    # Motions without an anchor: their longest run becomes one.
    has = np.zeros(int(motion.max()) + 2, bool)
    has[motion[anchor]] = True
    cand = ~still & ~has[motion]
    if cand.any():
        order = np.lexsort((dur[cand], motion[cand]))  # by motion, then duration
        ci = idx[cand][order]
        last = np.concatenate([motion[ci][1:] != motion[ci][:-1], [True]])
        anchor[ci[last]] = True
    prev = np.maximum.accumulate(np.where(anchor, idx, -1))
    nxt = np.minimum.accumulate(np.where(anchor, idx, r)[::-1])[::-1]
    src = idx.copy()
    use_prev = ~anchor & ~still & (prev >= 0) & (motion[np.clip(prev, 0, r - 1)] == motion)
    src[use_prev] = prev[use_prev]
    use_next = ~anchor & ~still & ~use_prev & (nxt < r) & (motion[np.clip(nxt, 0, r - 1)] == motion)
    src[use_next] = nxt[use_next]
    return np.repeat(run_lab[src], ends - starts)


def _segment(t: np.ndarray, ds: np.ndarray, dth: np.ndarray, *, dist: np.ndarray | None = None,
             commands: tuple[np.ndarray, np.ndarray] | None = None, ends_still: bool = False, still_speed: float,
             still_turn_rate: float, max_step_s: float, min_motion: float, min_piece_s: float,
             what: str, treatments: dict[str, int]) -> Segments:  # fmt: skip
    """Steps from per-interval motion ``ds``, ``dth`` between sample times ``t`` (K+1,).

    Odometry: rates are ``ds``, ``dist`` (the displacement's length) and ``dth`` over the
    interval's duration; ``commands``: the commanded ``(v, w)`` of each interval themselves.
    ``ends_still``: the last sample itself is stationary (a final zero command), so a motion
    up to it is complete."""
    empty = np.zeros(0, np.int64)
    if len(t) < 2:
        return Segments(empty, empty, np.zeros((0, 2)), treatments=treatments,
                        reason=f"{len(t)} usable {what} sample(s): no interval to move in")  # fmt: skip
    dt = np.diff(t) * 1e-9
    pos = dt[dt > 0]
    dt_eff = np.maximum(dt, float(np.median(pos)) if len(pos) else 1.0)
    if commands is not None:
        v, w = commands
        sp = np.abs(v)
    else:
        v, w = ds / dt_eff, dth / dt_eff
        sp = (np.abs(ds) if dist is None else dist) / dt_eff
    # Small robots: the still thresholds shrink to STILL_FRACTION of the log's top speeds.
    still_speed = _still(sp, still_speed)
    still_turn_rate = _still(np.abs(w), still_turn_rate)
    moving = (sp > still_speed) | (np.abs(w) > still_turn_rate)
    if not moving.any():
        return Segments(empty, empty, np.zeros((0, 2)), treatments=treatments,
                        reason=f"no motion in {len(t)} {what} samples (always below {still_speed} m/s and {still_turn_rate} rad/s)")  # fmt: skip
    label = 3 * _direction(v, moving, still_speed).astype(np.int64) + _direction(w, moving, still_turn_rate) + SLOW
    label = _debounced(label, moving, dt, min_piece_s)
    run_start, run_stop = _runs(moving)
    n_int = len(moving)
    cum_s = np.concatenate([[0.0], np.cumsum(ds)])
    cum_r = np.concatenate([[0.0], np.cumsum(dth)])
    max_ns = int(max_step_s * 1e9)
    starts: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    rest_a: list[np.ndarray] = []
    rest_b: list[np.ndarray] = []
    partial = split = 0
    for r, (a, b) in enumerate(zip(run_start, run_stop, strict=True)):
        # Intervals a..b-1 move: sample a is the last still one, sample b the first still again.
        cut = np.flatnonzero(np.diff(label[a:b])) + a + 1
        bounds = np.concatenate([[a], cut, [b]])
        if max_ns > 0:
            pieces = [bounds[:1]]
            for i, j in itertools.pairwise(bounds):
                k = int(np.ceil((t[j] - t[i]) / max_ns)) if t[j] > t[i] else 1
                if k > 1:
                    tq = np.rint(np.linspace(t[i], t[j], k + 1)[1:-1]).astype(np.int64)
                    inner = np.unique(np.clip(np.searchsorted(t, tq), i + 1, j - 1))
                    pieces.append(inner)
                pieces.append(np.array([j]))
            bounds = np.unique(np.concatenate(pieces))
        lo, hi = bounds[:-1], bounds[1:]
        ra = t[lo].copy()
        rb = t[hi].copy()
        ra[0] = t[run_stop[r - 1]] if r > 0 else t[0]
        rb[-1] = t[run_start[r + 1]] if r + 1 < len(run_start) else t[-1]
        keep = np.ones(len(lo), bool)
        if a == 0:
            keep[0] = False
        if b == n_int and not ends_still:
            keep[-1] = False
        partial += int((~keep).sum())
        split += max(int(keep.sum()) - 1, 0)
        starts.append(lo[keep])
        ends.append(hi[keep])
        rest_a.append(ra[keep])
        rest_b.append(rb[keep])
    i0 = np.concatenate(starts) if starts else empty
    i1 = np.concatenate(ends) if ends else empty
    act = np.stack([cum_s[i1] - cum_s[i0], cum_r[i1] - cum_r[i0]], axis=1) if len(i0) else np.zeros((0, 2))
    tiny = ~((np.abs(act[:, 0]) >= min_motion) | (np.abs(act[:, 1]) >= min_motion)) if len(i0) else np.zeros(0, bool)
    keep = ~tiny
    seg = Segments(
        t[i0][keep], t[i1][keep], act[keep], partial, int(tiny.sum()), split,
        np.concatenate(rest_a)[keep] if rest_a else empty,
        np.concatenate(rest_b)[keep] if rest_b else empty, treatments,
    )  # fmt: skip
    if len(seg) == 0:
        n_runs = len(run_start)
        if partial and not tiny.any():
            sides = []
            if run_start[0] == 0:
                sides.append(f"the first {what} sample already moves (no stationary period before the motion)")
            if run_stop[-1] == n_int and not ends_still:
                sides.append(f"the motion runs into the log's last {what} sample (no stationary period after it)")
            reason = f"{n_runs} motion(s), each touching the start or end of the log: " + "; ".join(sides)
        else:
            reason = f"{len(act)} step(s) found, all moving less than min_motion = {min_motion} (m and rad)"
        seg = Segments(seg.start, seg.end, seg.action, partial, int(tiny.sum()), split, seg.still_since,
                       seg.still_until, treatments, reason)  # fmt: skip
    return seg


def _drop(mask: np.ndarray, key: str, treatments: dict[str, int]) -> None:
    n = int(np.count_nonzero(mask))
    if n:
        treatments[key] = treatments.get(key, 0) + n


def clean_odometry(t: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, qnorm: np.ndarray | None = None,
                   stamp: np.ndarray | None = None, *, source: str = "odometry"
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:  # fmt: skip
    """Odometry samples sorted by log time without the bad ones (module docstring).

    Returns ``(t, x, y, yaw_unwrapped, treatments)``; raises :class:`StepTableError` when
    every orientation is a zero quaternion.
    """
    treatments: dict[str, int] = {}
    order = np.argsort(t, kind="stable")
    t, x, y, yaw = t[order], x[order], y[order], yaw[order]
    bad_nan = ~(np.isfinite(x) & np.isfinite(y) & np.isfinite(yaw))
    _drop(bad_nan, "dropped_nan_odometry", treatments)
    bad_q = np.zeros(len(t), bool)
    if qnorm is not None:
        q = np.asarray(qnorm)[order]
        bad_q = ~bad_nan & ~(np.isfinite(q) & (q > 1e-6))
        if len(q) and bad_q.sum() == (~bad_nan).sum() and bad_q.any():
            raise StepTableError(
                f"{source}: every orientation is a zero quaternion ({int(bad_q.sum())} messages): the odometry "
                "has no heading, so no rotation can be measured"
            )
        _drop(bad_q, "dropped_zero_quaternion", treatments)
    ok = ~(bad_nan | bad_q)
    if stamp is not None and len(stamp):
        s = np.asarray(stamp, np.int64)[order]
        s_ok = np.where(ok, s, np.iinfo(np.int64).min)
        prev_max = np.concatenate([[np.iinfo(np.int64).min], np.maximum.accumulate(s_ok)[:-1]])
        back = ok & (s < prev_max)
        _drop(back, "dropped_backwards_odometry", treatments)
        ok &= ~back
    return t[ok], x[ok], y[ok], np.unwrap(yaw[ok]), treatments


def from_odometry(
    t: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, *,
    still_speed: float, still_turn_rate: float, max_step_s: float = 0.0, min_motion: float = 0.0,
    min_piece_s: float = 0.3, qnorm: np.ndarray | None = None, stamp: np.ndarray | None = None,
    source: str = "odometry",
) -> Segments:  # fmt: skip
    """Steps from odometry samples (times int ns); see the module docstring."""
    t, x, y, yu, treatments = clean_odometry(t, x, y, yaw, qnorm, stamp, source=source)
    ds, dth, dist = odometry_intervals(x, y, yu)
    return _segment(t, ds, dth, dist=dist, still_speed=still_speed, still_turn_rate=still_turn_rate, max_step_s=max_step_s,
                    min_motion=min_motion, min_piece_s=min_piece_s, what="odometry", treatments=treatments)  # fmt: skip


def odometry_intervals(x: np.ndarray, y: np.ndarray, yaw_u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per interval: signed forward motion (projection on the middle heading), heading
    change, and the displacement's length."""
    dx, dy = np.diff(x), np.diff(y)
    mid = 0.5 * (yaw_u[1:] + yaw_u[:-1])
    return dx * np.cos(mid) + dy * np.sin(mid), np.diff(yaw_u), np.hypot(dx, dy)


def clean_cmd_vel(t: np.ndarray, v: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """Commands sorted by log time, those with a NaN/inf dropped (counted)."""
    treatments: dict[str, int] = {}
    order = np.argsort(t, kind="stable")
    t, v, w = t[order], v[order], w[order]
    bad = ~(np.isfinite(v) & np.isfinite(w))
    _drop(bad, "dropped_nan_cmd_vel", treatments)
    return t[~bad], v[~bad], w[~bad], treatments


def from_cmd_vel(
    t: np.ndarray, v: np.ndarray, w: np.ndarray, *,
    still_speed: float, still_turn_rate: float, max_step_s: float = 0.0, min_motion: float = 0.0,
    min_piece_s: float = 0.3,
) -> Segments:  # fmt: skip
    """Steps from velocity commands (times int ns), each held until the next one.

    >>> seg = from_cmd_vel(np.array([0, 1, 3, 4]) * 10**9, np.array([0, 0.5, 0, 0]), np.zeros(4),
    ...                    still_speed=0.01, still_turn_rate=0.02)
    >>> seg.action.tolist(), int(seg.start[0]), int(seg.end[0])
    ([[1.0, 0.0]], 1000000000, 3000000000)
    """
    t, v, w, treatments = clean_cmd_vel(t, v, w)
    dt = np.diff(t) * 1e-9
    ds, dth = v[:-1] * dt, w[:-1] * dt
    # The commands themselves say whether the robot is to move (also at repeated time stamps).
    last_still = bool(len(v)) and abs(float(v[-1])) <= still_speed and abs(float(w[-1])) <= still_turn_rate
    return _segment(t, ds, dth, commands=(v[:-1], w[:-1]), ends_still=last_still, still_speed=still_speed, still_turn_rate=still_turn_rate,
                    max_step_s=max_step_s, min_motion=min_motion, min_piece_s=min_piece_s, what="cmd_vel",
                    treatments=treatments)  # fmt: skip


def _cumulative_at(t: np.ndarray, cum: np.ndarray, rate: np.ndarray | None, tq: np.ndarray) -> np.ndarray:
    """A cumulative quantity at query times: linear between samples (rate None) or
    zero-order hold of ``rate`` after the last sample at or before each query."""
    if rate is None:
        out: np.ndarray = np.interp(tq.astype(np.float64), t.astype(np.float64), cum)
        return out
    k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 1)
    held: np.ndarray = cum[k] + rate[k] * np.maximum(tq - t[k], 0) * 1e-9
    return held


def commanded_motion(t: np.ndarray, v: np.ndarray, w: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(N, 2) commanded ``[∫v dt, ∫w dt]`` over each step (zero-order hold of the commands)."""
    t, v, w, _ = clean_cmd_vel(t, v, w)
    if len(t) == 0:
        return np.full((len(start), 2), np.nan)
    dt = np.diff(t) * 1e-9
    cv = np.concatenate([[0.0], np.cumsum(v[:-1] * dt)])
    cw = np.concatenate([[0.0], np.cumsum(w[:-1] * dt)])
    out = np.stack([_cumulative_at(t, cv, v, end) - _cumulative_at(t, cv, v, start),
                    _cumulative_at(t, cw, w, end) - _cumulative_at(t, cw, w, start)], axis=1)  # fmt: skip
    before = start < t[0]
    out[before] = np.nan  # no command known yet
    return out


def achieved_motion(t: np.ndarray, x: np.ndarray, y: np.ndarray, yaw_u: np.ndarray, start: np.ndarray,
                    end: np.ndarray) -> np.ndarray:  # fmt: skip
    """(N, 2) odometry ``[signed path length, heading change]`` over each step (cleaned
    samples, :func:`clean_odometry`; linear between samples)."""
    if len(t) < 2:
        return np.full((len(start), 2), np.nan)
    ds, dth, _ = odometry_intervals(x, y, yaw_u)
    cs = np.concatenate([[0.0], np.cumsum(ds)])
    cr = np.concatenate([[0.0], np.cumsum(dth)])
    out = np.stack([_cumulative_at(t, cs, None, end) - _cumulative_at(t, cs, None, start),
                    _cumulative_at(t, cr, None, end) - _cumulative_at(t, cr, None, start)], axis=1)  # fmt: skip
    out[(start < t[0]) | (end > t[-1])] = np.nan
    return out


def snap(actions: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest action of ``vectors`` (A, 2) for each measured action (N, 2).

    Components are compared relative to the action set's largest magnitude per component
    (metres and radians are not commensurable). Returns ``(ids, relative error)``.
    """
    scale = np.max(np.abs(vectors), axis=0)
    scale[scale == 0] = 1.0
    d = np.abs((actions[:, None, :] - vectors[None, :, :]) / scale).sum(axis=2)
    ids = np.argmin(d, axis=1) if len(vectors) else np.full(len(actions), -1)
    err = d[np.arange(len(actions)), ids] if len(actions) and len(vectors) else np.zeros(len(actions))
    return ids.astype(np.int64), err


__all__ = ["Segments", "achieved_motion", "clean_cmd_vel", "clean_odometry", "commanded_motion", "from_cmd_vel",
           "from_odometry", "odometry_intervals", "snap"]
