"""Motion timing of the simulated controller: GRBL's look-ahead planner in miniature.

Each block is a straight move with a nominal speed and an acceleration limited per axis.
Junction speeds follow GRBL's junction-deviation rule; a backward and a forward pass keep
every block's entry speed reachable, and each block runs as a trapezoid (or triangle).
The executing block's speeds are frozen when it starts, as a real controller commits them.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

MIN_JUNCTION_SPEED = 0.0  # mm/s


@dataclass
class Block:
    """One planned move (units: mm, mm/s, mm/s², seconds)."""

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    length: float
    unit: tuple[float, float, float]
    nominal: float          # requested speed, already limited by axis max rates
    accel: float
    line_id: int            # sim's own line counter, for reports
    rapid: bool = False
    max_junction: float = 0.0
    entry: float = 0.0
    exit: float = 0.0       # frozen when the block starts
    t_start: float = -1.0   # < 0: not started
    added: float = 0.0      # time the block entered the planner
    profile: tuple = (0.0, 0.0, 0.0, 0.0)   # peak speed, accel, cruise, decel times
    duration: float = 0.0

    @property
    def started(self) -> bool:
        return self.t_start >= 0.0


def axis_limited(unit, values: dict, default: float) -> float:
    """The largest scalar s with ``s*|unit_i| <= values[i]`` for every moving axis."""
    best = math.inf
    for u, ax in zip(unit, "xyz"):
        if abs(u) > 1e-12:
            best = min(best, values.get(ax, default) / abs(u))
    return default if best == math.inf else best


def trapezoid(length: float, v0: float, v1: float, vc: float, a: float) -> tuple[float, float, float, float]:
    """Profile of one move: (peak speed, accel time, cruise time, decel time).

    Starts at v0, ends at v1, cruises at most at vc, accelerates at a (mm, mm/s, mm/s²).
    Speeds the move cannot reach are lowered so the profile always covers ``length``.
    """
    if length <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    vc = max(vc, 1e-9)
    v0 = min(v0, vc)
    v1 = min(v1, vc)
    da = (vc * vc - v0 * v0) / (2 * a)
    dd = (vc * vc - v1 * v1) / (2 * a)
    if da + dd <= length:
        return vc, (vc - v0) / a, (length - da - dd) / vc, (vc - v1) / a
    vp = math.sqrt(max((2 * a * length + v0 * v0 + v1 * v1) / 2.0, 0.0))
    if vp < max(v0, v1):
        # the planner promised an entry/exit the move cannot honour: ramp straight through
        vp = max(v0, v1)
        t = 2 * length / max(v0 + v1, 1e-9)
        return (vp, t, 0.0, 0.0) if v1 >= v0 else (vp, 0.0, 0.0, t)
    return vp, (vp - v0) / a, 0.0, (vp - v1) / a


def trapezoid_time(length: float, v0: float, v1: float, vc: float, a: float) -> float:
    """Seconds to cover ``length`` (see :func:`trapezoid`)."""
    _, ta, tc, td = trapezoid(length, v0, v1, vc, a)
    return ta + tc + td


class Planner:
    """A fixed-depth queue of blocks executed against an external clock.

    Parameters
    ----------
    depth : int
        Number of blocks the planner holds (GRBL: 15 usable).
    junction_deviation : float
        GRBL ``$11`` (mm).
    instant : bool
        Moves take no time (the queue never holds a block after :meth:`run_until`).
    """

    def __init__(self, depth: int, *, junction_deviation: float = 0.01, instant: bool = True):
        self.depth = depth
        self.jd = junction_deviation
        self.instant = instant
        self.blocks: deque[Block] = deque()
        self.busy_until = 0.0     # time the last started block ends
        self.feed_ov = 1.0
        self.rapid_ov = 1.0
        self.completed = 0
        #: per-axis acceleration limits (mm/s², keys x, y, z) for junction speeds
        self.axis_accel: dict = {}

    # ---------------------------------------------------------------- queue
    @property
    def free(self) -> int:
        return self.depth - len(self.blocks)

    @property
    def empty(self) -> bool:
        return not self.blocks

    def clear(self) -> None:
        self.blocks.clear()

    def add(self, block: Block, now: float) -> None:
        if len(self.blocks) >= self.depth:
            raise RuntimeError("planner full")
        prev = self.blocks[-1] if self.blocks and not self.instant else None
        if prev is not None:
            block.max_junction = self._junction_limit(prev, block)
        else:
            block.max_junction = 0.0
        self.blocks.append(block)
        if not self.instant:
            self._replan()

    def _junction_limit(self, a: Block, b: Block) -> float:
        # GRBL: v = sqrt(acc * jd * sin(theta/2) / (1 - sin(theta/2))), theta = angle between moves
        cos_t = -sum(x * y for x, y in zip(a.unit, b.unit))
        if cos_t > 0.999999:
            return MIN_JUNCTION_SPEED
        if cos_t < -0.999999:
            return min(a.nominal, b.nominal)
        sin_half = math.sqrt(0.5 * (1.0 - cos_t))
        # GRBL 1.1: the acceleration along the junction direction, limited per axis
        ju = [y - x for x, y in zip(a.unit, b.unit)]
        nj = math.sqrt(sum(v * v for v in ju))
        acc = min(a.accel, b.accel)
        if self.axis_accel and nj > 1e-12:
            acc = axis_limited([v / nj for v in ju], self.axis_accel, acc)
        v = math.sqrt(acc * self.jd * sin_half / max(1.0 - sin_half, 1e-12))
        return min(v, a.nominal, b.nominal)

    def _replan(self) -> None:
        blocks = self.blocks
        n = len(blocks)
        if n == 0:
            return
        # backward pass: the last block must be able to stop
        nxt_entry = 0.0
        for i in range(n - 1, -1, -1):
            b = blocks[i]
            if b.started:
                break
            reach = math.sqrt(nxt_entry * nxt_entry + 2 * b.accel * b.length)
            b.entry = min(b.max_junction, reach)
            nxt_entry = b.entry
        # forward pass: entries reachable from the previous block's entry
        prev = None
        for b in blocks:
            if prev is not None and not b.started:
                if prev.started:
                    b.entry = min(b.entry, prev.exit)
                else:
                    b.entry = min(b.entry, math.sqrt(prev.entry ** 2 + 2 * prev.accel * prev.length))
            prev = b

    # ---------------------------------------------------------------- time
    def _start(self, b: Block, t: float) -> None:
        nxt = self.blocks[1] if len(self.blocks) > 1 else None
        b.exit = nxt.entry if nxt is not None else 0.0
        ov = self.rapid_ov if b.rapid else self.feed_ov
        vc = b.nominal * ov
        b.profile = trapezoid(b.length, b.entry, b.exit, vc, b.accel)
        b.duration = sum(b.profile[1:])
        b.t_start = t
        self.busy_until = t + b.duration

    def run_until(self, now: float, *, paused: bool = False) -> list[Block]:
        """Complete every block that ends by ``now``; return them in order."""
        done: list[Block] = []
        if paused:
            return done
        if self.instant:
            while self.blocks:
                done.append(self.blocks.popleft())
            self.completed += len(done)
            return done
        while self.blocks:
            b = self.blocks[0]
            if not b.started:
                t0 = max(self.busy_until, b.added)
                if t0 > now:
                    break
                self._start(b, t0)
            if b.t_start + b.duration > now:
                break
            done.append(self.blocks.popleft())
            self.completed += 1
            if self.blocks:
                nb = self.blocks[0]
                nb.entry = min(nb.entry, b.exit)
        return done

    def shift(self, dt: float) -> None:
        """Delay everything still to run by ``dt`` seconds (feed hold)."""
        for b in self.blocks:
            if b.started:
                b.t_start += dt
        self.busy_until += dt

    def _progress(self, b: Block, now: float) -> tuple[float, float]:
        """(distance travelled, speed) of a started block at ``now``."""
        vp, ta, tc, td = b.profile
        t = min(max(now - b.t_start, 0.0), b.duration)
        v0, v1 = min(b.entry, vp), min(b.exit, vp)
        if t <= ta:
            acc = (vp - v0) / ta if ta > 0 else 0.0
            return v0 * t + 0.5 * acc * t * t, v0 + acc * t
        s_a = 0.5 * (v0 + vp) * ta
        if t <= ta + tc:
            return s_a + vp * (t - ta), vp
        u = t - ta - tc
        dec = (vp - v1) / td if td > 0 else 0.0
        return min(s_a + vp * tc + vp * u - 0.5 * dec * u * u, b.length), vp - dec * u

    def position(self, now: float, rest: tuple[float, float, float]) -> tuple[float, float, float]:
        """Machine position at ``now`` (``rest`` when nothing runs)."""
        if not self.blocks or not self.blocks[0].started:
            return rest
        b = self.blocks[0]
        s, _ = self._progress(b, now)
        f = min(max(s / b.length, 0.0), 1.0)
        return tuple(p + (q - p) * f for p, q in zip(b.start, b.target))

    def current_speed(self, now: float) -> float:
        """Speed along the path at ``now`` (mm/s)."""
        if not self.blocks or not self.blocks[0].started:
            return 0.0
        return max(self._progress(self.blocks[0], now)[1], 0.0)

    def next_event(self) -> float:
        """When the head block will start or finish (inf when the queue is empty or instant)."""
        if self.instant or not self.blocks:
            return math.inf
        b = self.blocks[0]
        if b.started:
            return b.t_start + b.duration
        return max(self.busy_until, b.added)
