"""The biped drawn in Rerun from its MJCF: capsules and a box posed per frame, read back."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

from motionlog.processors.biped_model import FLEXION_SIGN, JOINTS, STAND_HEIGHT
from motionlog.processors.runtime import run_log
from motionlog.replay.view import convert
from motionlog.replay.view_robot import BIPED_OFFSET, RobotModel, geom_poses
from tests.processors.test_robot_biped import write_reference_log


def test_standing_biped_geometry() -> None:
    rm = RobotModel.for_frame("biped", {})
    names = ["base_x", "base_z", *JOINTS]
    pos, _ = geom_poses(rm, names, np.array([[0.0, STAND_HEIGHT, 0.0, 0.0, 0.0, 0.0]]))
    m = rm.model
    shank = [m.geom(f"{s}_shank").id for s in ("right", "left")]
    # a straight leg: the shank capsule's centre 0.1 m above its foot sphere's centre
    assert np.allclose(pos[0, shank, 2], 0.02 + 0.1, atol=1e-9)
    assert np.allclose(pos[0, m.geom("base").id], BIPED_OFFSET + [0, 0, STAND_HEIGHT])
    assert FLEXION_SIGN[0] == -1  # flexion is drawn forward: hinge = -flexion at the hip
    bent, _ = geom_poses(rm, names, np.array([[0.0, STAND_HEIGHT, 0.5, 0.0, 0.0, 0.0]]))
    thigh = m.geom("right_thigh").id
    # hip flexed: the thigh swings forward (+x)
    assert bent[0, thigh, 0] == pytest.approx(0.1 * np.sin(0.5))


def test_robot_channels_draw_links(tmp_path) -> None:
    log = write_reference_log(tmp_path / "ref.mcap", 2.0)
    out = tmp_path / "out.mcap"
    run_log(log, [("robot.biped_sim", {})], out=out)
    rrd = tmp_path / "out.rrd"
    convert(out, rrd, progress=False)
    rows: dict[str, int] = {}
    foot_z = []
    for chunk in rr.chunk.RrdReader(str(rrd)).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
        if chunk.entity_path.endswith("robot/links") and not chunk.is_static:
            rb = chunk.to_record_batch()
            col = rb.column("Capsules3D:translations").to_pylist()
            foot_z += [min(p[2] for p in frame) for frame in col]
    links = [e for e in rows if e.endswith("/robot/links")]
    assert links and rows[links[0]] >= 200  # one row per 10 ms frame (2 s)
    assert any(e.endswith("/robot/boxes") for e in rows)
    # the lowest capsule end is a foot sphere's centre: one foot radius above the floor
    assert abs(np.median(foot_z) - 0.02) < 0.003


def test_the_same_drawing_serves_the_humanoid() -> None:
    """robot.retarget's humanoid (frame_id = its profile) is posed from its own MJCF."""
    rm = RobotModel.for_frame("humanoid25", {})
    assert rm is not None
    m = rm.model
    fore = m.geom("l_forearm").id
    straight, _ = geom_poses(rm, ["l_elbow_bend"], np.array([[np.pi]]))
    bent, _ = geom_poses(rm, ["l_elbow_bend"], np.array([[np.pi / 2]]))
    elbow_to_centre = 0.13 / 2
    moved = np.linalg.norm(bent[0, fore] - straight[0, fore])
    assert moved == pytest.approx(np.sqrt(2) * elbow_to_centre, rel=1e-6)  # a 90 deg bend
    assert RobotModel.for_frame("no_such_robot", {}) is None
