"""Physics check on the real MuJoCo biped: a real Bandai walk stays trackable, the same walk
with its thighs jerked +-60 degrees every frame does not."""

from __future__ import annotations

import dataclasses

import numpy as np

from motionlog.augment.motion import load_clip
from motionlog.augment.physics import MAX_MAE_DEG, track_on_biped


def test_real_walk_is_trackable_and_a_jerked_one_is_not(shared_data):
    clip = load_clip(shared_data / "bvh/bandai/dataset-2/dataset-2_walk_elderly_001.bvh")
    real = track_on_biped(clip.bvh, clip.name)
    assert real.trackable
    assert max(real.joint_mae_deg.values()) < MAX_MAE_DEG
    assert real.min_base_m > 0.3
    values = clip.bvh.values.copy()
    jerk = 60.0 * (-1.0) ** np.arange(len(values))
    for k, name in enumerate(clip.bvh.channel_names):
        if name in ("UpperLeg_R.Xrotation", "UpperLeg_L.Xrotation"):
            values[:, k] += jerk
    jerked = track_on_biped(dataclasses.replace(clip.bvh, values=values), "jerked")
    assert not jerked.trackable
    assert max(jerked.joint_mae_deg.values()) > max(real.joint_mae_deg.values())
