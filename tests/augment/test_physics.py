"""Physics check on the real MuJoCo biped: a real Bandai walk stays trackable and steps, the
same walk with its thighs jerked +-60 degrees every frame is not trackable, and with its legs
frozen in the first frame's pose it is trackable but does not step (no walk)."""

from __future__ import annotations

import dataclasses

import numpy as np

from motionlog.augment.motion import load_clip
from motionlog.augment.physics import MAX_MAE_DEG, MIN_HIP_RANGE_DEG, track_on_biped

LEGS = ("UpperLeg_R", "UpperLeg_L", "LowerLeg_R", "LowerLeg_L")


def test_real_walk_is_trackable_and_a_jerked_one_is_not(shared_data):
    clip = load_clip(shared_data / "bvh/bandai/dataset-2/dataset-2_walk_elderly_001.bvh")
    real = track_on_biped(clip.bvh, clip.name)
    assert real.trackable
    assert max(real.joint_mae_deg.values()) < MAX_MAE_DEG
    assert real.min_base_m > 0.3
    assert real.steps and real.walks
    assert real.hip_range_deg > MIN_HIP_RANGE_DEG
    values = clip.bvh.values.copy()
    jerk = 60.0 * (-1.0) ** np.arange(len(values))
    for k, name in enumerate(clip.bvh.channel_names):
        if name in ("UpperLeg_R.Xrotation", "UpperLeg_L.Xrotation"):
            values[:, k] += jerk
    jerked = track_on_biped(dataclasses.replace(clip.bvh, values=values), "jerked")
    assert not jerked.trackable
    assert max(jerked.joint_mae_deg.values()) > max(real.joint_mae_deg.values())


def test_a_walk_with_frozen_legs_is_trackable_but_no_walk(shared_data):
    clip = load_clip(shared_data / "bvh/bandai/dataset-2/dataset-2_walk_elderly_001.bvh")
    values = clip.bvh.values.copy()
    for k, name in enumerate(clip.bvh.channel_names):
        if name.split(".")[0] in LEGS:
            values[:, k] = values[0, k]
    frozen = track_on_biped(dataclasses.replace(clip.bvh, values=values), "frozen")
    assert frozen.trackable
    assert frozen.hip_range_deg < 1.0
    assert not frozen.steps and not frozen.walks
