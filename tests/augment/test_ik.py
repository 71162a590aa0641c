"""Damped least-squares IK: reaches a reachable target within 1 mm, keeps the joint limits;
the seed's target propagation; the keyframe augmentation on real Bandai clips."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.augment.ik import ChainIK, propagate_targets
from motionlog.augment.keyframe import KeyframeIKAugmenter, load_regions
from motionlog.schemas.errors import MotionlogError
from tests.augment.clips import wave_clip

CHAIN = ["Shoulder_L", "UpperArm_L", "LowerArm_L"]
LIMITS = {
    "Shoulder_L": [[-30, 30], [-30, 30], [-30, 30]],
    "UpperArm_L": [[-90, 90], [-60, 60], [-90, 90]],
    "LowerArm_L": [[-10, 10], [-10, 10], [-140, 5]],
}


def test_ik_reaches_reachable_targets_within_1mm_inside_limits():
    clip = wave_clip(0, frames=40, amplitude=5.0)
    bvh = clip.bvh
    ik = ChainIK("Hand_L", CHAIN, LIMITS)
    ik._layout(bvh)
    cols = np.array(ik.cols_)
    rng = np.random.default_rng(0)
    goal = bvh.values.copy()  # a random pose inside the limits gives a reachable target
    goal[:, cols] = rng.uniform(ik.lo_ * 0.8, ik.hi_ * 0.8, size=(len(goal), len(cols)))
    targets = ik.effector_positions(bvh, goal)
    start = ik.effector_positions(bvh, bvh.values)
    assert np.linalg.norm(targets - start, axis=1).mean() > 0.05  # a real move (m)
    res = ik.solve(bvh, targets)
    assert res.error_m.max() < 1e-3
    # the full forward kinematics of the result agrees (not just the solver's own chain FK)
    assert np.linalg.norm(ik.effector_positions(bvh, res.values) - targets, axis=1).max() < 1e-3
    assert np.all(res.values[:, cols] >= ik.lo_ - 1e-9)
    assert np.all(res.values[:, cols] <= ik.hi_ + 1e-9)
    others = np.setdiff1d(np.arange(bvh.values.shape[1]), cols)
    assert np.array_equal(res.values[:, others], bvh.values[:, others])


def test_ik_stops_at_the_limits_for_an_unreachable_target():
    clip = wave_clip(1, frames=10, amplitude=5.0)
    ik = ChainIK("Hand_L", CHAIN, LIMITS, max_iter=100)
    far = ik.effector_positions(clip.bvh, clip.bvh.values) + [0.0, 5.0, 0.0]  # 5 m up
    res = ik.solve(clip.bvh, far)
    cols = np.array(ik.cols_)
    assert res.error_m.min() > 1.0
    assert np.all(res.values[:, cols] >= ik.lo_ - 1e-9)
    assert np.all(res.values[:, cols] <= ik.hi_ + 1e-9)


def test_ik_rejects_a_chain_that_does_not_lead_to_the_effector():
    clip = wave_clip(2, frames=5)
    with pytest.raises(MotionlogError, match="not an ancestor"):
        ChainIK("Hand_L", ["UpperLeg_L"]).solve(clip.bvh, np.zeros((5, 3)))


def test_propagation_is_full_at_the_keyframe_and_zero_at_the_ends():
    pos = np.zeros((11, 3))
    out = propagate_targets(pos, 4, np.array([1.0, 2.0, 0.0]))
    assert np.allclose(out[4], [1, 2, 0])
    assert np.allclose(out[0], 0) and np.allclose(out[10], 0)
    assert np.allclose(out[2], [0.5, 1.0, 0])  # linear: t / t_key
    assert np.allclose(out[7], [0.5, 1.0, 0])  # (n - t) / (n - t_key)


def test_keyframe_augmentation_on_bandai_clips(shared_data):
    from motionlog.augment.motion import load_clip

    folder = shared_data / "bvh/bandai/dataset-2"
    clips = [load_clip(folder / f"dataset-2_raise-up-both-hands_normal_00{k}.bvh") for k in (1, 2)]
    aug = KeyframeIKAugmenter("raise-up-both-hands").fit(clips)
    res = aug.augment(clips[0], np.random.default_rng(0))
    assert res.bvh.values.shape == clips[0].bvh.values.shape
    assert not np.allclose(res.bvh.values, clips[0].bvh.values)
    for e in res.provenance["effectors"]:
        assert e["effector"] in ("Hand_L", "Hand_R")
        assert 0 <= e["keyframe"] < clips[0].frames
    with pytest.raises(MotionlogError, match="no region for class 'juggle'"):
        KeyframeIKAugmenter("juggle").fit(clips)


def test_regions_file_errors_name_the_field(tmp_path):
    bad = tmp_path / "r.toml"
    bad.write_text('[[walk.effector]]\njoint = "Foot_L"\nchain = ["UpperLeg_L"]\n'
                   "forward = [0.1, -0.1]\nup = [0, 0]\nleft = [0, 0]\n")  # fmt: skip
    with pytest.raises(MotionlogError, match="walk.Foot_L.forward"):
        load_regions(bad)
    assert "walk" in load_regions()
