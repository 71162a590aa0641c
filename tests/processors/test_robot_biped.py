"""robot.biped_sim through the runtime: the contract, outputs on real MuJoCo, gaps, bad input.

The reference channel of these logs holds a simulated session's leg joint angles (its
``/truth/joint_states``) on ``/gait/joint_angles_mocap``: a stand-in reference input for the
robot (what the marker joint-angle processor will publish), not a label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motionlog.capture.sim.rig import simulate
from motionlog.processors.biped_model import JOINTS, STAND_HEIGHT, load_biped
from motionlog.processors.runtime import run_log
from motionlog.schemas import catalogue as cat
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader, LogWriter
from motionlog.schemas.types import encode
from tests.processors.contract import ProcessorContract

EPOCH = 1_767_225_600_000_000_000
REF = "/gait/joint_angles_mocap"
PELVIS = "/gait/pelvis_test"


def write_reference_log(path: Path, seconds: float = 6.0, seed: int = 4, drop=()) -> Path:
    """A log with the reference joint angles (and a pelvis path) of a simulated session;
    ``drop``: (start, end) s stretches left out (gaps)."""
    s = simulate(seconds, seed, video=False)
    js = next(x for x in s.streams if x.topic == "/truth/joint_states")
    gait = next(x for x in s.streams if x.topic == "/truth/gait")
    t = js.device_time
    keep = np.ones(len(t), dtype=bool)
    for a, b in drop:
        keep &= ~((t >= a * 1e9) & (t < b * 1e9))
    with LogWriter(path) as w:
        cj = w.add_channel(REF, cat.JOINT_STATE)
        cp = w.add_channel(PELVIS, cat.GAIT_STATE)
        for i in np.flatnonzero(keep):
            lt = EPOCH + int(t[i])
            m = build(cat.JOINT_STATE, {"stamp": lt, "name": list(cat.LEG_JOINTS),
                                        "position": js.columns["position"][i]})  # fmt: skip
            w.write(cj, lt, lt, encode(m, cat.JOINT_STATE))
            g = build(cat.GAIT_STATE, {"stamp": lt, "pelvis_position": gait.columns[
                "pelvis_position"][i], "heading": float(gait.columns["heading"][i])})  # fmt: skip
            w.write(cp, lt, lt, encode(g, cat.GAIT_STATE))
    return path


class TestBipedContract(ProcessorContract):
    processor = "robot.biped_sim"
    params = {}
    log = staticmethod(lambda tmp: write_reference_log(tmp / "ref.mcap", 4.0))


class TestBipedSeedContract(ProcessorContract):
    processor = "robot.biped_sim"
    params = {"controller": "seed", "pelvis": PELVIS}
    log = staticmethod(lambda tmp: write_reference_log(tmp / "ref.mcap", 4.0))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    log = write_reference_log(tmp_path_factory.mktemp("biped") / "ref.mcap", 20.0, seed=6)
    out = log.with_name("out.mcap")
    res = run_log(log, [("robot.biped_sim", {})], out=out)
    return res, out


def test_walks_the_reference(walk) -> None:
    res, _ = walk
    js = res.columns("/robot/joint_states")
    pos = np.asarray(js["position"], dtype=float)
    eff = np.asarray(js["effort"], dtype=float)
    assert list(js["name"][0]) == ["base_x", "base_z", *JOINTS]
    assert len(pos) == pytest.approx(2001, abs=2)  # 20 s on the 100 Hz grid
    assert np.all(np.diff(js["log_time"]) == 10_000_000)
    assert pos[:, 1].min() > 0.75 * STAND_HEIGHT  # upright: the base never sinks
    assert pos[-1, 0] - pos[0, 0] > 1.0  # advances
    assert np.abs(eff).max() <= load_biped().torque_limit.max() + 1e-9
    err = np.degrees(np.abs(np.asarray(res.columns("/robot/tracking_error")["values"])[:, :4]))
    assert err.mean(axis=0).max() < 1.0
    contacts = np.asarray(res.columns("/robot/contacts")["values"], dtype=float)
    assert contacts[:, :2].sum(axis=1).mean() == pytest.approx(1.75 * 9.81, rel=0.15)
    pose = res.columns("/robot/base_pose")
    assert np.allclose(np.asarray(pose["pose.position"])[:, [0, 2]], pos[:, :2])


def test_output_log_carries_the_model(walk) -> None:
    _, out = walk
    with LogReader(out) as log:
        record = log.metadata()["motionlog.processor.robot.biped_sim"]
        assert record["model"]["file"] == "biped.xml"
        assert record["model"]["sha256"] == load_biped().sha256
        assert {"/robot/joint_states", "/robot/contacts"} <= set(log.topics)
        assert log.attachments()["biped.xml"][1] == load_biped().xml


def test_gaps_and_pauses(tmp_path) -> None:
    log = write_reference_log(tmp_path / "gaps.mcap", 10.0, seed=8, drop=[(2.0, 2.8), (5.0, 7.5)])
    res = run_log(log, [("robot.biped_sim", {})])
    t = (np.asarray(res.columns("/robot/joint_states")["log_time"]) - EPOCH) / 1e9
    assert not np.any((t > 5.05) & (t < 7.45))  # no outputs inside the long gap
    assert np.any((t > 2.05) & (t < 2.75))  # the short one is bridged
    pos = np.asarray(res.columns("/robot/joint_states")["position"], dtype=float)
    assert np.isfinite(pos).all() and pos[:, 1].min() > 0.75 * STAND_HEIGHT


def test_bad_parameters_are_one_line() -> None:
    from motionlog.processors.robot_biped import BipedSimProcessor

    with pytest.raises(MotionlogError, match="base=pelvis"):
        BipedSimProcessor({"base": "pelvis"})
    with pytest.raises(MotionlogError, match="controller"):
        BipedSimProcessor({"controller": "pid"})


def test_missing_reference_channel(tmp_path) -> None:
    log = write_reference_log(tmp_path / "r.mcap", 1.0)
    with pytest.raises(MotionlogError, match="/synth/joint_states"):
        run_log(log, [("robot.biped_sim", {"reference": "/synth/joint_states"})])


def test_sim_command_mode2(tmp_path) -> None:
    import subprocess

    from motionlog.cmd_record import record_sim
    from tests.conftest import MOTIONLOG

    session = tmp_path / "s.mcap"
    record_sim(session, 15.0, 3, video=False)
    robot = tmp_path / "robot.mcap"
    cmd = [*MOTIONLOG, "sim", "--period", "1.2", "--duration", "4", "-o", str(robot)]
    done = subprocess.run([*cmd, "--reference", str(session)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "joint MAE" in done.stdout
    with LogReader(robot) as log:
        assert "biped.xml" in log.attachments()
        js = log.channel("/robot/joint_states")
        assert len(js) == 401
        ref = log.channel("/synth/joint_states")
        hip = np.asarray(ref["position"], dtype=float)[100:, 0]
        f = np.fft.rfftfreq(len(hip), 0.01)[np.argmax(np.abs(np.fft.rfft(hip - hip.mean())))]
        assert f == pytest.approx(1 / 1.2, abs=0.2)
    bad = subprocess.run(cmd + ["-o", str(tmp_path / "x.mcap")], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "--reference" in bad.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_walks_a_real_bvh_skeleton(shared_data, tmp_path) -> None:
    """Real optical mocap (PyMO's walking BVH, 120 Hz): the joint centres of the import drive
    the biped; it walks the 8.9 s upright and forward."""
    from motionlog.capture.importers import import_files
    from motionlog.capture.recorder import record_session

    log = tmp_path / "walk.mcap"
    record_session(import_files([shared_data / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"]), log)
    res = run_log(log, [("robot.biped_sim", {"reference": "/mocap/joints"})])
    pos = np.asarray(res.columns("/robot/joint_states")["position"], dtype=float)
    assert len(pos) > 800
    assert pos[:, 1].min() > 0.75 * STAND_HEIGHT and pos[-1, 0] > 2.0
    err = np.degrees(np.abs(np.asarray(res.columns("/robot/tracking_error")["values"])[:, :4]))
    assert np.median(err) < 1.0 and err.mean() < 5.0


def test_bus_replay_matches_in_process(tmp_path) -> None:
    """Over Zenoh (its own process, real loopback) paced at 3x real time: the robot's channels
    are byte-identical to the in-process run (which the contract runs at batch sizes 1, 7
    and 4096)."""
    from motionlog.replay.orchestrator import ReplayRequest, replay
    from motionlog.replay.player import PlayOptions

    log = write_reference_log(tmp_path / "ref.mcap", 3.0)
    local = run_log(log, [("robot.biped_sim", {})])
    for rate in (3.0,):
        out = tmp_path / f"bus_{rate}.mcap"
        replay(ReplayRequest(source=str(log), out=str(out), processors=["robot.biped_sim"],
                             play=PlayOptions(rate=rate), progress=False))  # fmt: skip
        with LogReader(out) as rd:
            assert rd.attachments()["biped.xml"][1] == load_biped().xml
            for topic in ("/robot/joint_states", "/robot/contacts", "/robot/tracking_error"):
                got = [(m.log_time, bytes(m.data)) for m in rd.raw_messages([topic])]
                want = [(t, bytes(d)) for t, _p, d in local.outputs[topic]]
                assert got == want, topic
