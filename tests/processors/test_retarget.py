"""robot.retarget: seed 001's mapping formulas, the 45 -> 25 reduction, limits, MuJoCo model."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionlog.capture.importers.bvh import import_bvh
from motionlog.processors.retarget import (
    MODEL_DIR,
    HumanoidRetargeter,
    KinematicPlayback,
    bend_angle,
    euler_zyx,
    load_profile,
)
from motionlog.schemas.errors import MotionlogError

DEG = np.pi / 180
UPPER = ["Head", "LeftArm", "LeftForeArm", "RightArm", "RightForeArm"]


def _skeleton(angles: dict[str, tuple[float, float, float]], order: str = "ZYX"):
    """Columns of a /mocap/skeleton frame: every joint of UPPER with rotations in ``order``."""
    names, values = [], []
    for joint in UPPER:
        a = dict(zip(order, angles.get(joint, (0.0, 0.0, 0.0)), strict=True))
        for axis in order:
            names.append(f"{joint}.{axis}rotation")
            values.append(a[axis] * DEG)
    return {"name": names, "position": np.array([values])}


def test_euler_zyx_inverts_rz_ry_rx():
    rng = np.random.default_rng(0)
    ang = np.c_[rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50)]
    r = Rotation.from_euler("ZYX", ang).as_matrix()  # intrinsic Z-Y-X = Rz @ Ry @ Rx
    assert np.allclose(euler_zyx(r), ang)


def test_elbow_omega_hand_computed():
    # phi = 30, theta = 45: Omega = 180 - arccos(cos 30 cos 45) = 180 - 52.2388 = 127.7612 deg
    r = Rotation.from_euler("ZYX", [[30, 45, 0], [30, 45, 70]], degrees=True).as_matrix()
    omega = bend_angle(r, [1, 0, 0])
    assert np.rad2deg(omega) == pytest.approx([127.7612, 127.7612], abs=1e-4)  # psi: no effect
    assert bend_angle(np.eye(3)[None], [1, 0, 0])[0] == pytest.approx(np.pi)  # straight arm
    # a knee bent 40 deg about x with its bone along -y: Omega = 140 deg; axis x would miss it
    knee = Rotation.from_euler("X", [[40]], degrees=True).as_matrix()
    assert np.rad2deg(bend_angle(knee, [0, -1, 0]))[0] == pytest.approx(140.0)
    assert np.rad2deg(bend_angle(knee, [1, 0, 0]))[0] == pytest.approx(180.0)


def test_inmoov_shoulder_3_to_3_elbow_2_to_1_neck_3_to_2():
    rt = HumanoidRetargeter("inmoov_arms")
    frame = _skeleton({"LeftArm": (20, -35, 50), "LeftForeArm": (30, 45, 10),
                       "Head": (12, -7, 33)})  # fmt: skip
    out = rt.process(frame)
    got = dict(zip(out["name"], np.rad2deg(out["position"][0]), strict=True))
    assert [got[f"l_shoulder_{c}"] for c in ("alpha", "beta", "gamma")] == pytest.approx(
        [20, -35, 50]
    )  # alpha = phi, beta = theta, gamma = psi
    assert got["l_elbow_omega"] == pytest.approx(127.7612, abs=1e-4)
    assert [got["neck_alpha"], got["neck_beta"]] == pytest.approx([12, -7])  # psi dropped
    assert got["r_elbow_omega"] == pytest.approx(180.0)  # untouched right arm: straight
    assert not out["clamped"].any()


def test_any_bvh_rotation_order_gives_the_same_robot_angles():
    zyx = {"LeftArm": (20, -35, 50), "LeftForeArm": (30, 45, 10), "Head": (12, -7, 33)}
    # the same physical rotations written as X-Y-Z channels
    xyz = {
        j: tuple(Rotation.from_euler("ZYX", a, degrees=True).as_euler("XYZ", degrees=True))
        for j, a in zyx.items()
    }
    a = HumanoidRetargeter("inmoov_arms").process(_skeleton(zyx, "ZYX"))["position"]
    b = HumanoidRetargeter("inmoov_arms").process(_skeleton(xyz, "XYZ"))["position"]
    assert np.allclose(a, b)


def test_limits_are_clamped_and_reported():
    rt = HumanoidRetargeter("inmoov_arms")
    frames = [_skeleton({"LeftArm": (0, beta, 0)})["position"][0] for beta in (10, 85, 89.9)]
    frames.append(_skeleton({"LeftArm": (170, 0, 0)})["position"][0])  # inside +-180
    frames.append(_skeleton({"Head": (75, 0, 0)})["position"][0])  # neck alpha limit is 60
    names = _skeleton({})["name"]
    out = rt.process({"name": names, "position": np.array(frames)})
    got = dict(zip(out["name"], range(len(out["name"])), strict=True))
    alpha = out["position"][:, got["neck_alpha"]]
    assert np.rad2deg(alpha[-1]) == pytest.approx(60.0) and out["clamped"][-1, got["neck_alpha"]]
    assert out["clamped"].sum() == 1
    rep = rt.report()
    assert rep["frames"] == 5 and list(rep["clamped"]) == ["neck_alpha"]
    assert rep["clamped"]["neck_alpha"]["frames"] == 1
    assert rep["clamped"]["neck_alpha"]["max_excess_deg"] == pytest.approx(15.0)


def test_45_to_25_dof_on_the_shared_walk(shared_data):
    session = import_bvh(shared_data / "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh")
    hierarchy = json.loads(dict((n, d) for n, _t, d in session.attachments)[
        "bvh/AV_8Walk_Meredith_HVHA_Rep1/hierarchy.json"])  # fmt: skip
    skel = session.streams[0]
    rt = HumanoidRetargeter("humanoid25", hierarchy=hierarchy)
    out = rt.process({"name": skel.static["name"], "position": skel.columns["position"]})
    rep = rt.report()
    assert out["position"].shape == (1064, 25)
    assert rep["human_dof"] == 45 and rep["robot_dof"] == 25
    assert rep["human_joints"]["neck"] == "Head" and rep["human_joints"]["left_knee"] == "LeftLeg"
    assert np.all(out["position"] >= rt.lower) and np.all(out["position"] <= rt.upper)
    assert [j.name for j in load_profile()["joints"]] == out["name"]
    names = out["name"]
    knee = np.rad2deg(out["position"][:, names.index("l_knee_bend")])
    assert knee.max() > 170 and knee.min() < 130  # near straight in stance, bent in swing
    elbow = np.rad2deg(out["position"][:, names.index("l_elbow_bend")])
    assert elbow.min() > 60  # walking arms never fold fully


def test_missing_joint_is_named():
    with pytest.raises(MotionlogError, match=r"no rotations for left_hand \(looked for LeftHand, "):
        HumanoidRetargeter("humanoid25").process(_skeleton({}))


def test_mjcf_matches_the_model_file_and_plays_back():
    import mujoco

    spec = tomllib.loads((MODEL_DIR / "humanoid.toml").read_text())["profiles"]["humanoid25"]
    model = mujoco.MjModel.from_xml_string((MODEL_DIR / spec["mjcf"]).read_text())
    assert model.njnt == len(spec["joints"]) == 25
    for j in spec["joints"]:
        lo, hi = np.rad2deg(model.jnt_range[model.joint(j["name"]).id])
        assert (lo, hi) == pytest.approx((j["lower"], j["upper"])), j["name"]
    play = KinematicPlayback()
    names = [j["name"] for j in spec["joints"]]
    q = np.zeros((2, 25))
    k = names.index("l_elbow_bend")
    q[:, names.index("r_elbow_bend")] = np.pi
    q[:, names.index("l_knee_bend")] = q[:, names.index("r_knee_bend")] = np.pi
    q[0, k], q[1, k] = np.pi, np.pi / 2  # straight, then bent 90 deg
    pos = play.body_positions(names, q)
    bodies = play.body_names()
    sh, el, hand = (bodies.index(b) for b in ("l_upper_arm", "l_forearm", "l_hand"))
    upper = pos[:, el] - pos[:, sh]
    fore = pos[:, hand] - pos[:, el]
    cos = (
        np.einsum("ij,ij->i", upper, fore)
        / np.linalg.norm(upper, axis=1)
        / np.linalg.norm(fore, axis=1)
    )
    assert cos == pytest.approx([1.0, 0.0], abs=1e-9)  # Omega = 180: straight; 90: square


def test_target_joint_states_channel_from_an_imported_log(shared_data, tmp_path):
    from motionlog.capture.importers import import_files
    from motionlog.capture.importers.common import write_session
    from motionlog.capture.recorder import record_session
    from motionlog.capture.samples import Device, Session, StreamSamples
    from motionlog.processors.retarget import OUTPUT_TOPIC
    from motionlog.schemas import catalogue
    from motionlog.schemas.log import LogReader

    raw = tmp_path / "walk.mcap"
    write_session(import_files([shared_data / "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh"]), raw)
    with LogReader(raw) as r:
        skel = r.channel("/mocap/skeleton")
        hier = json.loads(r.attachments()["bvh/AV_8Walk_Meredith_HVHA_Rep1/hierarchy.json"][1])
    rt = HumanoidRetargeter(hierarchy=hier)
    targets = rt.process(skel.columns)  # each output keeps its frame's log and device time
    stream = StreamSamples(
        OUTPUT_TOPIC, catalogue.JOINT_STATE, "robot.retarget", skel.log_time, skel.publish_time,
        columns={"position": targets["position"]}, static={"name": targets["name"]},
    )  # fmt: skip
    out = tmp_path / "robot.mcap"
    record_session(Session([stream], [Device("robot.retarget", "processor", [OUTPUT_TOPIC],
                                             None)]), out, progress=False)  # fmt: skip
    with LogReader(out) as r:
        js = r.channel(OUTPUT_TOPIC)
    assert len(js) == 1064 and list(js.first("name")) == rt.joint_names
    assert np.array_equal(js.log_time, skel.log_time)
    assert np.allclose(js["position"], rt.process(skel.columns)["position"])


def test_bone_axes_from_the_model_match_the_hierarchy_on_the_walk(shared_data):
    """Without the hierarchy (a processor on the bus) the model's T-pose axes give the same
    bends on this skeleton, whose arms lie along +-x and legs along -y."""
    session = import_bvh(shared_data / "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh")
    hierarchy = json.loads(dict((n, d) for n, _t, d in session.attachments)[
        "bvh/AV_8Walk_Meredith_HVHA_Rep1/hierarchy.json"])  # fmt: skip
    cols = {"name": session.streams[0].static["name"],
            "position": session.streams[0].columns["position"]}  # fmt: skip
    with_h = HumanoidRetargeter(hierarchy=hierarchy).process(cols)["position"]
    without = HumanoidRetargeter().process(cols)["position"]
    assert np.allclose(with_h, without, atol=1e-9)
