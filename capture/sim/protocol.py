"""The walking protocol of seed 003: stand, stamp, walk 6 m, stand, stamp, turn 180 deg, pause.

The plan is a list of segments in true time. A walk is laid out in gait phase (0 = right
toe-off, one unit per stride) with a stride period and stride length that may change
mid-walk; ``WalkPlan.time_of`` maps phase to true time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LINE_LENGTH_M = 6.0

# (name, speed m/s, stride period s): the three paces the subject picks between.
PACES = (("slow", 0.7, 1.3), ("medium", 1.1, 1.08), ("fast", 1.5, 0.95))

PHASE_START = -0.3  # walk starts (pelvis begins to move) this far before the first toe-off
PHASE_STEP = 1.0 / 4000.0


def smoothstep5(x: np.ndarray) -> np.ndarray:
    """C2 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


@dataclass
class WalkPlan:
    """One straight walk: ``n_strides`` strides, a pace that may change at ``change_phase``."""

    n_strides: int
    period_s: tuple[float, float]  # stride period before / after the change
    stride_m: tuple[float, float]  # stride length before / after (before distance scaling)
    change_phase: float  # phase where the pace starts changing (blend over one stride)
    distance_m: float
    paces: tuple[str, str]
    scale: float = 1.0  # stride-length factor that makes the pelvis cover distance_m
    phase_step: float = PHASE_STEP
    stretch: float = 1.0  # the stride-length factor that would end exactly at distance_m
    jitter: tuple[float, ...] = ()  # per-stride period factors (stride-to-stride variability)
    phase: np.ndarray = field(init=False, repr=False)
    t_rel: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        end = self.n_strides + 0.5
        step = self.phase_step
        self.phase = np.arange(PHASE_START, end + step / 2, step)
        period = self.period_at(self.phase)
        self.t_rel = np.concatenate([[0.0], np.cumsum(0.5 * (period[1:] + period[:-1]) * step)])
        # stretch the strides a little to end at the line's end; the rest is a shorter or
        # longer walk (the next walk heads for the other end again)
        self.stretch = self.distance_m / float(self._progress_grid()[-1])
        self.scale = float(np.clip(self.stretch, 0.93, 1.07))
        del self._u  # recomputed with the scale applied

    @property
    def duration_s(self) -> float:
        return float(self.t_rel[-1])

    def blend(self, phi: np.ndarray) -> np.ndarray:
        return smoothstep5(phi - self.change_phase)

    def period_at(self, phi: np.ndarray) -> np.ndarray:
        b = self.blend(phi)
        period = self.period_s[0] * (1 - b) + self.period_s[1] * b
        if self.jitter:  # one factor per stride, joined smoothly at the stride centres
            k = np.arange(len(self.jitter)) + 0.5 + PHASE_START
            period = period * np.interp(phi, k, np.asarray(self.jitter))
        return period

    def stride_at(self, phi: np.ndarray) -> np.ndarray:
        b = self.blend(phi)
        return self.scale * (self.stride_m[0] * (1 - b) + self.stride_m[1] * b)

    def envelope(self, phi: np.ndarray) -> np.ndarray:
        """0 standing, 1 in steady walking: start-up and slow-down ramps."""
        up = smoothstep5((phi - PHASE_START) / 1.3)
        down = 1.0 - smoothstep5((phi - (self.n_strides - 0.45)) / 0.95)
        return up * down

    def speed_at(self, phi: np.ndarray) -> np.ndarray:
        """Mean speed of the stride (m/s) times the start/stop envelope."""
        return self.envelope(phi) * self.stride_at(phi) / self.period_at(phi)

    def surge(self, phi: np.ndarray) -> np.ndarray:
        """Relative forward-velocity ripple: two cycles per stride, fastest in double support."""
        v = self.stride_at(phi) / self.period_at(phi)
        return (0.04 + 0.06 * v / 1.5) * np.cos(4 * np.pi * (phi - 0.45))

    def progress(self, phi: np.ndarray) -> np.ndarray:
        """Pelvis forward displacement (m) along the walk at phase ``phi``."""
        u = self._progress_grid()
        return np.interp(phi, self.phase, u)

    def _progress_grid(self) -> np.ndarray:
        if not hasattr(self, "_u"):
            f = (
                self.envelope(self.phase)
                * self.stride_at(self.phase)
                * (1 + self.surge(self.phase))
            )
            self._u = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * self.phase_step)])
        return self._u

    def time_of(self, phi) -> np.ndarray:
        """True time (s, from walk start) of phase ``phi``."""
        return np.interp(phi, self.phase, self.t_rel)

    def phase_of(self, t_rel) -> np.ndarray:
        return np.interp(t_rel, self.t_rel, self.phase)


@dataclass
class Segment:
    """One part of the protocol in true time (seconds from session start)."""

    kind: str  # stand, stamp, walk, turn
    t0: float
    t1: float
    heading: float  # rad, pelvis heading at the start
    x0: float  # pelvis position at the start
    y0: float
    foot: str = ""  # stamp: which foot; turn: which foot steps first
    t_impact: float = 0.0  # stamp: the instant the foot hits the floor
    lift_m: float = 0.0  # stamp: how high the foot goes
    turn: float = 0.0  # turn: signed angle (rad)
    walk: WalkPlan | None = None


def _walk_plan(
    rng: np.random.Generator, distance: float, style=None, leg_m: float = 0.86
) -> WalkPlan:
    i = int(rng.integers(len(PACES)))
    j = int(rng.integers(len(PACES))) if rng.random() < 0.5 else i
    names = (PACES[i][0], PACES[j][0])
    periods, strides = [], []
    for k in (i, j):
        _, speed, period = PACES[k]
        period *= rng.uniform(0.93, 1.07)
        speed *= rng.uniform(0.92, 1.08)
        if style is not None:  # the subject's own speed and cadence at this pace
            period /= style.cadence
            speed *= style.speed
        periods.append(period)
        # stride length varies too, up to what the leg manages without crouching (1.45 m
        # for a 0.86 m leg)
        strides.append(min(speed * period * rng.uniform(0.95, 1.05), 1.45 * leg_m / 0.86))
    if j == i:
        periods[1], strides[1] = periods[0], strides[0]
    where = float(rng.random())

    var = 0.0 if style is None else style.variability
    jitter = tuple(1.0 + np.clip(rng.normal(0.0, var, 64), -3 * var, 3 * var)) if var else ()

    def plan(n: int, step: float) -> WalkPlan:
        change = 1.0 + where * (max(1.2, n - 2.0) - 1.0) if j != i else 1e9
        return WalkPlan(n, (periods[0], periods[1]), (strides[0], strides[1]), change, distance,
                        names, phase_step=step, jitter=jitter[: n + 3])  # fmt: skip

    # the stride count that needs the least stretching of the strides (coarse search)
    guess = int(round(distance / (0.5 * (strides[0] + strides[1])) + 0.3))
    n = min(range(max(2, guess - 2), guess + 3), key=lambda k: abs(np.log(plan(k, 1 / 50).stretch)))
    return plan(n, PHASE_STEP)


def plan_protocol(
    duration_s: float, rng: np.random.Generator, style=None, leg_m: float = 0.86
) -> list[Segment]:
    """Segments covering ``[0, duration_s]`` and a little beyond; ``style`` (a
    :class:`~.subjects.GaitStyle`) and ``leg_m`` shape the walks of a subject."""
    segs: list[Segment] = []
    t, x, heading = 0.0, 0.0, 0.0
    end_x = 0.0

    def add(kind: str, dur: float, **kw) -> Segment:
        nonlocal t
        seg = Segment(kind, t, t + dur, heading, x, 0.0, **kw)
        segs.append(seg)
        t += dur
        return seg

    last_foot = ["left" if rng.random() < 0.5 else "right"]

    def stamp() -> None:
        # the feet take turns (now and then the same foot twice), so each insole sees stamps
        other = "left" if last_foot[0] == "right" else "right"
        foot = last_foot[0] if rng.random() < 0.15 else other
        last_foot[0] = foot
        lift_start = 0.3
        rise, fall = rng.uniform(0.26, 0.34), rng.uniform(0.10, 0.13)
        dur = lift_start + rise + fall + rng.uniform(0.35, 0.5)
        add(
            "stamp",
            dur,
            foot=foot,
            t_impact=t + lift_start + rise + fall,
            lift_m=float(rng.uniform(0.11, 0.16)),
        )

    add("stand", rng.uniform(2.0, 3.0))
    stamp()
    while t < duration_s + 1.0:
        add("stand", rng.uniform(1.0, 1.5))
        end_x = LINE_LENGTH_M if np.cos(heading) > 0 else 0.0
        dist = abs(end_x - x) + rng.uniform(-0.1, 0.1)
        plan = _walk_plan(rng, dist, style, leg_m)
        add("walk", plan.duration_s, walk=plan)
        x += np.cos(heading) * float(plan.progress(plan.phase[-1]))
        add("stand", rng.uniform(2.0, 3.0))
        stamp()
        add("stand", rng.uniform(0.4, 0.7))
        turn = np.pi if rng.random() < 0.5 else -np.pi
        add("turn", rng.uniform(2.0, 2.6), turn=turn, foot="left" if turn > 0 else "right")
        heading += turn
    return segs


def describe() -> str:
    """The protocol in words (for the session metadata)."""
    paces = ", ".join(f"{n} ~{v} m/s / {p} s stride" for n, v, p in PACES)
    return (
        f"walk back and forth on a {LINE_LENGTH_M:g} m line: stand 2-3 s, stamp a foot, walk "
        f"({paces}; pace and stride length vary between walks and may change mid-walk), "
        "stop, stand 2-3 s, stamp, turn 180 deg in four steps, pause, walk back; repeat"
    )
