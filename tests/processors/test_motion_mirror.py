"""Left-right mirroring of BVH motion (realism augmentation, issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.importers.bvh import BvhMotion, forward_kinematics, parse_bvh
from motionlog.processors.motion_mirror import mirror_bvh, mirror_frames
from motionlog.schemas.errors import MotionlogError

WALK = "bvh/bandai/dataset-1/dataset-1_walk_normal_001.bvh"


def _legs_bvh(order: str, right_leg: float = -10.0, frames: int = 30) -> str:
    """Hips with two legs, all frames aligned with the world (x = left), random angles."""
    rot = " ".join(f"{a}rotation" for a in order)
    lines = ["HIERARCHY", "ROOT Hips", "{", "  OFFSET 0 0 0",
             f"  CHANNELS 6 Xposition Yposition Zposition {rot}"]  # fmt: skip
    for side, x in (("Left", 10.0), ("Right", right_leg)):
        lines += [f"  JOINT {side}UpLeg", "  {", f"    OFFSET {x} 0 0", f"    CHANNELS 3 {rot}",
                  f"    JOINT {side}Leg", "    {", "      OFFSET 0 -40 0",
                  f"      CHANNELS 3 {rot}", "      End Site", "      {",
                  "        OFFSET 0 -40 0", "      }", "    }", "  }"]  # fmt: skip
    lines += ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.0166667"]
    rng = np.random.default_rng(3)
    for _ in range(frames):
        v = np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-20, 20, 15)])
        lines.append(" ".join(f"{x:.6f}" for x in v))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("order", ["XYZ", "ZXY", "YZX"])
def test_aligned_frames_mirror_keeps_x_angles_and_negates_the_others(tmp_path, order):
    bvh = parse_bvh(tmp_path / "legs.bvh", _legs_bvh(order))
    m, frames, twin = mirror_frames(bvh)
    assert np.array_equal(m, np.diag([-1.0, 1, 1]))
    assert np.array_equal(frames[:5], np.broadcast_to(m, (5, 3, 3)))
    names = [j.name for j in bvh.joints]
    assert names[twin[names.index("LeftLeg")]] == "RightLeg"
    out = mirror_bvh(bvh)
    # in a skeleton whose frames are the world's, the textbook rule holds in any order:
    # swap left and right, keep the rotation about x, negate those about y and z, x -> -x
    sign = np.array([1.0 if a == "X" else -1.0 for a in order])
    v, w = bvh.values, out.values
    assert np.allclose(w[:, :3], v[:, :3] * [-1, 1, 1])
    for a, b in ((3, 3), (6, 12), (9, 15), (12, 6), (15, 9)):  # hips, L <-> R legs
        assert np.allclose(((w[:, a : a + 3] - v[:, b : b + 3] * sign + 180) % 360) - 180, 0,
                           atol=1e-9)  # fmt: skip


def test_asymmetric_skeleton_is_one_clear_error(tmp_path):
    bvh = parse_bvh(tmp_path / "legs.bvh", _legs_bvh("ZXY", right_leg=-25.0))
    with pytest.raises(MotionlogError, match="not symmetric at (Left|Right)UpLeg"):
        mirror_bvh(bvh)


def test_bandai_walk_mirrored_twice_is_itself_and_left_is_the_right_reflected(shared_data):
    """The Bandai skeleton bakes joint orientations in (frames differ along the body), so
    this checks the per-joint frames, not just sign flips."""
    bvh = parse_bvh(shared_data / WALK)
    m, frames, twin = mirror_frames(bvh)
    names = [j.name for j in bvh.joints]
    hips, leg = names.index("Hips"), names.index("UpperLeg_L")
    assert not np.array_equal(frames[hips], frames[leg])  # not one global sign rule
    once = mirror_bvh(bvh)
    twice = mirror_bvh(once)
    assert np.abs(((twice.values - bvh.values + 180) % 360) - 180).max() < 1e-9
    p, q = forward_kinematics(bvh), forward_kinematics(once)
    assert np.abs(q - p[:, twin] * np.diag(m)).max() < 1e-6  # every joint, cm
    right = [names.index(n) for n in ("UpperLeg_R", "LowerLeg_R", "Foot_R")]
    left = [names.index(n) for n in ("UpperLeg_L", "LowerLeg_L", "Foot_L")]
    assert np.allclose(q[:, left], p[:, right] * np.diag(m), atol=1e-6)
    assert np.ptp(p[:, right, 1]) > 5  # the right leg really moves in the walk
    # retargeted: the mirrored left knee / elbow bend are the original right ones
    from motionlog.capture.importers.bvh import hierarchy_json, skeleton_columns
    from motionlog.processors.retarget import HumanoidRetargeter

    def robot(b):
        r = HumanoidRetargeter("humanoid25", hierarchy_json(b, "cm"))
        out = r.process({"name": b.channel_names, "position": skeleton_columns(b, "cm")})
        return out["position"], out["name"]

    (x, n), (y, _) = robot(bvh), robot(once)
    for a, b in (("l_knee_bend", "r_knee_bend"), ("l_elbow_bend", "r_elbow_bend")):
        assert np.allclose(y[:, n.index(a)], x[:, n.index(b)], atol=1e-9)
        assert np.ptp(x[:, n.index(b)]) > 0.1


def test_a_clip_far_from_symmetric_is_mirrored_with_its_skeletons_reference_frames(
    shared_data,
):
    """Waving one hand all clip long hides the arm's frames (one clear refusal); the frames
    of the same skeleton found on another clip mirror it exactly."""
    from motionlog.capture.importers.bvh import hierarchy_json, skeleton_columns
    from motionlog.processors.motion_mirror import reference_frames, skeleton_key
    from motionlog.processors.retarget import HumanoidRetargeter

    bye = parse_bvh(shared_data / "bvh/bandai/dataset-1/dataset-1_bye_giant_001.bvh")
    walk = parse_bvh(shared_data / WALK)
    with pytest.raises(MotionlogError, match="mirror: "):
        mirror_frames(bye)
    ref = reference_frames([bye, walk])  # the first clip that shows them: the walk
    assert list(ref) == [skeleton_key(bye)] and skeleton_key(walk) == skeleton_key(bye)
    m, _, twin = ref[skeleton_key(bye)]
    once = mirror_bvh(bye, ref[skeleton_key(bye)])
    p, q = forward_kinematics(bye), forward_kinematics(once)
    assert np.abs(q - p[:, twin] * np.diag(m)).max() < 1e-6  # every joint, cm
    twice = mirror_bvh(once, ref[skeleton_key(bye)])
    assert np.abs(((twice.values - bye.values + 180) % 360) - 180).max() < 1e-9

    def robot(b):
        r = HumanoidRetargeter("humanoid25", hierarchy_json(b, "cm"))
        out = r.process({"name": b.channel_names, "position": skeleton_columns(b, "cm")})
        return out["position"], list(out["name"])

    (x, n), (y, _) = robot(bye), robot(once)
    for a, b in (("l_elbow_bend", "r_elbow_bend"), ("l_shoulder_roll", "r_shoulder_roll"),
                 ("l_knee_bend", "r_knee_bend")):  # fmt: skip
        assert np.allclose(y[:, n.index(a)], x[:, n.index(b)], atol=1e-6)
    assert (
        np.ptp(x[:, n.index("r_elbow_bend")]) > 0.3 or np.ptp(x[:, n.index("l_elbow_bend")]) > 0.3
    )
    three = BvhMotion(walk.joints[:3], walk.frame_time, walk.values[:, :18], "")
    with pytest.raises(MotionlogError, match="another skeleton"):
        mirror_bvh(three, ref[skeleton_key(bye)])
