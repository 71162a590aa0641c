"""The simulator walks like a person at every pace, for subjects that differ.

One straight walk per subject and pace (the subject's own speed and cadence at that pace),
rendered on the simulator's body grid; per steady stride of the right leg (heel strike to
the next heel strike) the stance knee and the pelvis height against what gait labs measure
(Perry & Burnfield 2010; Winter 2009): the knee near-extended at heel strike and again at
mid-stance (about 5-10 deg), a loading-response peak of about 15-20 deg between, and a pelvis
that rises and falls a few centimetres per step, more at a faster pace, and never drops
much below its standing height (the old model's 0.85 m of 0.93 m at the fast pace).
"""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sim.body import build_motion
from motionlog.capture.sim.kinematics import pose_at
from motionlog.capture.sim.protocol import PACES, Segment, WalkPlan
from motionlog.capture.sim.subjects import DEFAULT_SUBJECT, subject

SUBJECTS = (1, 5, 4, 24)  # nominal 1.78 m; 1.51 m and slowest; 1.91 m; 1.57 m
N_STRIDES = 8


def _steady_strides(k: int, pace: str) -> dict[str, np.ndarray]:
    """Per steady right stride: knee at heel strike, loading peak, mid-stance minimum (deg);
    pelvis lowest and highest (m); and the subject's standing pelvis height (m)."""
    subj = subject(k)
    style = None if k == DEFAULT_SUBJECT else subj.style
    body = subj.body
    _, speed, period = next(p for p in PACES if p[0] == pace)
    if style is not None:
        period, speed = period / style.cadence, speed * style.speed
    stride = min(speed * period, 1.45 * (body.thigh + body.shank) / 0.86)
    plan = WalkPlan(
        N_STRIDES, (period, period), (stride, stride), 1e9, N_STRIDES * stride, (pace, pace)
    )
    t_walk, t_end = 1.5, 1.5 + plan.duration_s
    x_end = float(plan.progress(plan.phase[-1]))
    segments = [
        Segment("stand", 0.0, t_walk, 0.0, 0.0, 0.0),
        Segment("walk", t_walk, t_end, 0.0, 0.0, 0.0, walk=plan),
        Segment("stand", t_end, t_end + 2.0, 0.0, x_end, 0.0),
    ]
    motion = build_motion(segments, t_end + 2.0, np.random.default_rng(k), body, style)
    knee = np.degrees(pose_at(motion, motion.t).legs["right"].knee_flex)
    rows = []
    for s in range(1, N_STRIDES - 1):
        p_hs, p_to = s - 0.6, float(s)  # right heel strike, then its toe-off
        if plan.envelope(np.array([p_hs, p_hs + 1.0])).min() < 0.999:
            continue  # starting up or slowing down
        t_hs, t_to, t_next = t_walk + plan.time_of(np.array([p_hs, p_to, p_hs + 1.0]))
        stance = (motion.t >= t_hs) & (motion.t <= t_to)
        share = (motion.t[stance] - t_hs) / (t_to - t_hs)
        k_st = knee[stance]
        z = motion.pelvis[(motion.t >= t_hs) & (motion.t < t_next), 2]
        rows.append(
            (
                k_st[0],
                k_st[share < 0.4].max(),
                k_st[(share > 0.3) & (share < 0.7)].min(),
                z.min(),
                z.max(),
            )
        )
    assert len(rows) >= 3, (k, pace)
    r = np.array(rows)
    return {
        "heel_strike": r[:, 0],
        "loading": r[:, 1],
        "mid_stance": r[:, 2],
        "z_min": r[:, 3],
        "z_max": r[:, 4],
        "stand": np.full(len(r), body.stand_height),
    }


@pytest.mark.parametrize("k", SUBJECTS)
def test_stance_knee_straightens_and_pelvis_stays_up_at_every_pace(k):
    ranges = {}
    for pace in ("slow", "fast"):
        s = _steady_strides(k, pace)
        # the stance knee: near-extended at heel strike and at mid-stance, flexed between
        assert np.all(s["heel_strike"] < 15.0), (k, pace, s["heel_strike"])
        assert np.all((s["mid_stance"] > 3.0) & (s["mid_stance"] < 12.0)), (k, pace, s)
        assert np.all((s["loading"] > 10.0) & (s["loading"] < 25.0)), (k, pace, s["loading"])
        assert np.all(s["loading"] > s["mid_stance"] + 5.0), (k, pace)
        # the pelvis: within a few cm of standing height, rising and falling each step
        assert np.all(s["z_min"] > 0.93 * s["stand"]), (k, pace, s["z_min"], s["stand"])
        assert np.all(s["z_max"] < s["stand"] + 0.01), (k, pace, s["z_max"], s["stand"])
        rng_cm = 100.0 * (s["z_max"] - s["z_min"])
        assert np.all((rng_cm > 0.5) & (rng_cm < 5.0)), (k, pace, rng_cm)
        ranges[pace] = float(np.median(rng_cm))
    assert ranges["fast"] > ranges["slow"] + 0.3, (k, ranges)  # more excursion when faster
