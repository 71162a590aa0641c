"""BVH import: the shared walking file, forward kinematics, rotation orders, bad files."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from motionlog.capture.importers import import_files
from motionlog.capture.importers.bvh import forward_kinematics, import_bvh, parse_bvh
from motionlog.capture.importers.common import write_session
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG

WALK = "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh"

# Two joints, ZXY root with positions, a child with position channels and YXZ order.
SMALL = """HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Child
  {
    OFFSET 10 0 0
    CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
1 2 3 90 0 0 10 0 0 0 0 0
1 2 3 0 0 0 0 20 0 0 0 90
"""

# A CMU-conversion style hierarchy: root ZYX with positions, ZYX joints, zero-channel joint.
CMU_LIKE = """HIERARCHY
ROOT Hips
{
\tOFFSET 0.00000 0.00000 0.00000
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT LHipJoint
\t{
\t\tOFFSET 0 0 0
\t\tCHANNELS 0
\t\tJOINT LeftUpLeg
\t\t{
\t\t\tOFFSET 1.36306 -1.79463 0.83929
\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0.00000 -7.0 0.00000
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.008333
9.3722 17.8693 -17.3198 -3.4 -0.8 -5.6 11.2 -30.1 4.5
9.3800 17.8700 -17.3000 -3.5 -0.9 -5.7 11.9 -29.0 4.4
9.3900 17.8710 -17.2800 -3.6 -1.0 -5.8 12.5 -28.0 4.3
"""


def test_shared_walk_imports_every_frame(shared_data, tmp_path):
    out = tmp_path / "walk.mcap"
    write_session(import_files([shared_data / WALK]), out)
    bvh = parse_bvh(shared_data / WALK)
    with LogReader(out) as r:
        skel, joints = r.channel("/mocap/skeleton"), r.channel("/mocap/joints")
        hier = json.loads(r.attachments()["bvh/AV_8Walk_Meredith_HVHA_Rep1/hierarchy.json"][1])
        text = r.attachments()["bvh/AV_8Walk_Meredith_HVHA_Rep1/hierarchy.bvh"][1].decode()
        meta = r.metadata()["motionlog.import.AV_8Walk_Meredith_HVHA_Rep1"]
        segments = json.loads(r.attachments()["marker_set.json"][1])["segments"]
    assert ["LeftForeArm", "LeftHand"] in segments and len(segments) == len(hier["joints"]) - 1
    assert len(skel) == len(joints) == 1064
    names = list(skel.first("name"))
    assert len(names) == bvh.values.shape[1] and names[:4] == [
        "Hips.Xposition", "Hips.Yposition", "Hips.Zposition", "Hips.Xrotation"
    ]  # fmt: skip
    # state units: rotations in rad, lengths in the detected unit (inches -> m)
    assert meta["length_unit"] == "in" and meta["up_axis"] == "y"
    assert np.allclose(skel["position"][:, 3:], np.deg2rad(bvh.values[:, 3:]))
    assert np.allclose(skel["position"][:, :3], bvh.values[:, :3] * 0.0254)
    assert np.all(np.diff(skel.publish_time) == pytest.approx(8_333_000, abs=1))
    assert text.startswith("HIERARCHY") and "MOTION" not in text
    assert 1.3 < meta["rest_height_m"] < 2.0
    # forward kinematics: bone lengths are the hierarchy offsets in every frame
    pos = joints["positions"]  # (F, J, 3)
    order = list(joints.first("names"))
    by_name = {j["name"]: j for j in hier["joints"]}
    checked = 0
    for name, j in by_name.items():
        if j["parent"] is None or j["channels"][:1] == ["Xposition"]:
            continue
        k, p = order.index(name), order.index(j["parent"])
        length = np.linalg.norm(pos[:, k] - pos[:, p], axis=1)
        assert np.allclose(length, np.linalg.norm(j["offset_m"]), atol=1e-9), name
        checked += 1
    assert checked == len(order) - 1
    # the feet touch the ground of a y-up world
    assert abs(np.nanmin(pos[:, :, 1])) < 0.05


def test_rotation_orders_and_position_channels():
    bvh = parse_bvh("small.bvh", SMALL)
    assert [j.rotation_order for j in bvh.joints] == ["ZXY", "YXZ", ""]
    p = forward_kinematics(bvh)
    # frame 0: root at (1,2,3) turned 90 deg about z; child's own positions (10,0,0) replace
    # its offset, so it lies at root + Rz(90) (10,0,0) = (1,12,3); the end site is 5 up the
    # child's y axis, which Rz(90) turns to -x.
    assert np.allclose(p[0], [[1, 2, 3], [1, 12, 3], [-4, 12, 3]])
    # frame 1: no root rotation; child at its own position (0,20,0) turned 90 deg about z
    assert np.allclose(p[1], [[1, 2, 3], [1, 22, 3], [-4, 22, 3]])


def test_cmu_style_hierarchy(tmp_path):
    path = tmp_path / "01_01.bvh"
    path.write_text(CMU_LIKE)
    session = import_bvh(path)
    skel = session.streams[0]
    assert skel.static["name"][3:6] == ["Hips.Zrotation", "Hips.Yrotation", "Hips.Xrotation"]
    assert len(skel) == 3 and skel.columns["position"].shape == (3, 9)
    meta = session.metadata["motionlog.import.01_01"]
    assert meta["joints"] == 4  # Hips, LHipJoint (no channels), LeftUpLeg, its End Site


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (
            SMALL.replace("1 2 3 0 0 0 0 20 0 0 0 90\n", ""),
            "small.bvh:19: truncated BVH: ends after 1 of 2 frames",
        ),
        (SMALL.replace("0 20 0 0 0 90", "0 20 0 0"), "small.bvh:20: frame 1 has 10 values"),
        (SMALL.replace("CHANNELS 6 Xposition", "CHANNELS 6 Wposition"), "small.bvh:5"),
        (SMALL[: SMALL.index("MOTION")], "truncated BVH: no MOTION"),
        ("hello\n", "small.bvh:1: not a BVH file"),
    ],
)
def test_malformed_bvh_names_file_and_line(tmp_path, text, needle):
    path = tmp_path / "small.bvh"
    path.write_text(text)
    with pytest.raises(MotionlogError) as err:
        import_bvh(path)
    assert needle in str(err.value)


def test_cli_bad_bvh_exits_2_with_one_line_and_no_output(tmp_path):
    path = tmp_path / "cut.bvh"
    path.write_text(SMALL[: SMALL.rindex("1 2 3")] + "1 2 3 0 0")
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "import", str(path), "-o", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("motionlog: ") and "cut.bvh:20" in lines[0]
    assert not out.exists() and not list(tmp_path.glob("*.partial"))


def cmu_hierarchy() -> str:
    """A BVH in the layout of the CMU motion-capture conversions (names, ZYX order, zero
    offset helper joints, CMU length units); the offsets are round numbers of that scale."""
    tree = [
        ("LHipJoint", (0, 0, 0), [("LeftUpLeg", (1.8, -1.7, 0.8), [("LeftLeg", (2.4, -6.5, 0), [
            ("LeftFoot", (2.5, -7.0, 0), [("LeftToeBase", (0.2, -0.4, 1.9), [])])])])]),
        ("RHipJoint", (0, 0, 0), [("RightUpLeg", (-1.7, -1.7, 0.8), [("RightLeg", (-2.4, -6.7, 0),
            [("RightFoot", (-2.4, -6.7, 0), [("RightToeBase", (-0.2, -0.6, 2.0), [])])])])]),
        ("LowerBack", (0, 0, 0), [("Spine", (0, 2.2, 0), [("Spine1", (0, 2.2, -0.2), [
            ("Neck", (0, 0, 0), [("Neck1", (-0.1, 1.4, 0.3), [("Head", (0.2, 1.5, -0.3), [])])]),
            ("LeftShoulder", (0, 0, 0), [("LeftArm", (3.3, 0.9, 0), [("LeftForeArm", (5.0, 0, 0),
                [("LeftHand", (3.4, 0, 0), [])])])]),
            ("RightShoulder", (0, 0, 0), [("RightArm", (-3.2, 1.0, 0.3), [("RightForeArm",
                (-5.2, 0, 0), [("RightHand", (-3.4, 0, 0), [])])])]),
        ])])]),
    ]  # fmt: skip
    out = ["HIERARCHY", "ROOT Hips", "{", "\tOFFSET 0.00000 0.00000 0.00000",
           "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation "]  # fmt: skip

    def emit(node, depth):
        name, off, kids = node
        t = "\t" * depth
        out.extend([f"{t}JOINT {name}", f"{t}{{", f"{t}\tOFFSET {off[0]} {off[1]} {off[2]}",
                    f"{t}\tCHANNELS 3 Zrotation Yrotation Xrotation"])  # fmt: skip
        for k in kids:
            emit(k, depth + 1)
        if not kids:
            out.extend([f"{t}\tEnd Site", f"{t}\t{{", f"{t}\t\tOFFSET 0 1.0 0", f"{t}\t}}"])
        out.append(f"{t}}}")

    for node in tree:
        emit(node, 1)
    out.append("}")
    return "\n".join(out) + "\n"


def test_cmu_conversion_layout_units_and_retargeting(tmp_path):
    from motionlog.processors.retarget import HumanoidRetargeter

    text = cmu_hierarchy()
    n_channels = 6 + 3 * text.count("JOINT ")
    rng = np.random.default_rng(1)
    frames = rng.uniform(-20, 20, size=(5, n_channels))
    frames[:, :3] = [9.4, 17.9, -17.3]
    motion = "".join(" ".join(f"{v:.5f}" for v in row) + " \n" for row in frames)
    path = tmp_path / "02_01.bvh"
    path.write_text(text + f"MOTION\nFrames: 5\nFrame Time: 0.008333\n{motion}")
    session = import_bvh(path)
    meta = session.metadata["motionlog.import.02_01"]
    assert meta["length_unit"] == "cmu" and meta["length_unit_from"] == "rest-pose height"
    assert 1.2 < meta["rest_height_m"] < 2.2
    skel = session.streams[0]
    hier = json.loads(dict((n, d) for n, _t, d in session.attachments)["bvh/02_01/hierarchy.json"])
    rt = HumanoidRetargeter("humanoid25", hierarchy=hier)
    out = rt.process({"name": skel.static["name"], "position": skel.columns["position"]})
    assert out["position"].shape == (5, 25)
    assert rt.report()["human_joints"]["neck"] == "Neck"
