"""robot.retarget through the processor runtime (skips until processors/runtime.py is here)."""

from __future__ import annotations

import importlib.util
import subprocess

import numpy as np
import pytest

from motionlog.capture.importers import import_files
from motionlog.capture.importers.common import write_session
from motionlog.processors.retarget import OUTPUT_TOPIC, HumanoidRetargeter
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


pytestmark = pytest.mark.skipif(
    not _has("motionlog.processors.runtime"),
    reason="processors/runtime.py (replay branch) not merged yet",
)
WALK = "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh"
SPEC = "motionlog.processors.robot_retarget:RetargetProcessor"


@pytest.fixture(scope="module")
def walk_log(tmp_path_factory, request):
    from tests.conftest import SHARED_DATA

    if not SHARED_DATA.is_dir():
        pytest.skip(f"real recordings not found at {SHARED_DATA}")
    path = tmp_path_factory.mktemp("retarget") / "walk.mcap"
    write_session(import_files([SHARED_DATA / WALK]), path)
    return path


def test_processor_matches_the_batch_retargeter(walk_log):
    from motionlog.processors.robot_retarget import REPORT_TOPIC, RetargetProcessor
    from motionlog.processors.runtime import make_context

    proc = RetargetProcessor({})
    proc.setup(make_context(proc))
    proc.reset()
    got, stamps = [], []
    with LogReader(walk_log) as r:
        skel = r.channel("/mocap/skeleton")
        for m, msg in r.messages(["/mocap/skeleton"]):
            (topic, out), (btopic, bodies) = proc.on_message(m.topic, msg, m.log_time)
            assert topic == OUTPUT_TOPIC and btopic == "/robot/bodies"
            got.append(out.position)
            pos = dict(zip(bodies.names, bodies.positions.reshape(-1, 3), strict=True))
            # shoulder-to-wrist distance in MuJoCo follows the elbow angle Omega (law of
            # cosines over the 0.15 m upper arm and 0.13 m forearm of the MJCF)
            omega = out.position[list(out.name).index("l_elbow_bend")]
            reach = np.sqrt(0.15**2 + 0.13**2 - 2 * 0.15 * 0.13 * np.cos(omega))
            assert np.linalg.norm(pos["l_hand"] - pos["l_upper_arm"]) == pytest.approx(reach)
            stamps.append(out.header.stamp.sec * 1_000_000_000 + out.header.stamp.nanosec)
    expect = HumanoidRetargeter().process(skel.columns)["position"]
    assert np.allclose(np.array(got), expect)
    assert np.array_equal(stamps, skel.publish_time)
    ((topic, report),) = proc.on_end()
    assert topic == REPORT_TOPIC and len(report.values) == 25
    assert report.values.sum() == HumanoidRetargeter().process(skel.columns)["clamped"].sum()


def test_unknown_profile_is_one_line():
    from motionlog.processors.robot_retarget import RetargetProcessor

    with pytest.raises(MotionlogError, match="no profile 'nao'"):
        RetargetProcessor({"profile": "nao"})


@pytest.mark.skipif(not _has("motionlog.cmd_replay"), reason="motionlog replay not merged yet")
def test_replay_over_the_bus_writes_target_joint_states(walk_log, tmp_path):
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "replay", str(walk_log), "-o", str(out), "--processors", SPEC, "--max"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    with LogReader(out) as r:
        js, skel = r.channel(OUTPUT_TOPIC), r.channel("/mocap/skeleton")
        bodies = r.channel("/robot/bodies")
    assert len(js) == 1064 and np.array_equal(js.log_time, skel.log_time)
    assert len(bodies) == 1064 and bodies["positions"].shape[1:] == (len(bodies.first("names")), 3)
    assert np.allclose(js["position"], HumanoidRetargeter().process(skel.columns)["position"])
