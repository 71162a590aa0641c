"""decompose.memd as a processor: outputs, exactness, errors, and the viewer routes."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.decompose_memd import DECOMPOSITION, SPECTRUM, output_topics
from motionlog.processors.registry import lookup
from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from tests.processors.contract import ProcessorContract

TOPIC = "/robot/target_joint_states"
JOINTS = ["l_knee_bend", "r_knee_bend", "l_hip_pitch"]


def joint_messages(seconds: float = 6.0, rate: float = 120.0):
    t = np.arange(int(seconds * rate)) / rate
    w = 2 * np.pi * t
    x = np.stack([2.5 + 0.5 * np.sin(0.7 * w), 2.5 + 0.5 * np.sin(0.7 * w + 3),
                  0.3 * np.sin(0.35 * w)], axis=1)  # fmt: skip
    x += 0.02 * np.sin(2 * np.pi * 6.0 * t)[:, None]  # a small fast feature
    msgs = []
    for ti, row in zip(t, x, strict=True):
        stamp = 1_000_000_000 + int(round(ti * 1e9))
        row = {"stamp": stamp, "frame_id": "humanoid25", "name": JOINTS, "position": row}
        msgs.append((stamp, build(catalogue.JOINT_STATE, row)))
    return x, msgs


def run(proc, msgs):
    from motionlog.processors.runtime import make_context

    proc.setup(make_context(proc))
    proc.reset()
    out = []
    for stamp, msg in msgs:
        out += list(proc.on_message(TOPIC, msg, stamp) or [])
    out += list(proc.on_end() or [])
    return out


def test_decompose_memd_outputs_every_frame_exactly():
    proc = lookup("decompose.memd")({"topic": TOPIC, "directions": 16, "max_imfs": 4})
    ports = {p.topic: p.type for p in proc.output_ports(proc.input_ports())}
    topics = output_topics(TOPIC)
    assert ports[topics["imfs"]] == DECOMPOSITION and ports[topics["spectrum"]] == SPECTRUM
    x, msgs = joint_messages()
    out = run(proc, msgs)
    by_topic: dict[str, list] = {}
    for topic, msg, stamp in out:
        assert topic in ports
        by_topic.setdefault(topic, []).append((stamp, msg))
    grid = x[::2]  # 60 Hz grid on every other 120 Hz sample
    for topic in topics.values():
        stamps = [s for s, _ in by_topic[topic]]
        assert len(stamps) == len(grid) and np.all(np.diff(stamps) > 0)
    basic = np.array([m.position for _, m in by_topic[topics["basic"]]])
    real = np.array([m.position for _, m in by_topic[topics["realistic"]]])
    assert np.abs(basic + real - grid).max() < 1e-10
    dec = [m for _, m in by_topic[topics["imfs"]]]
    imf = np.array([np.asarray(m.imf).reshape(m.imfs, -1) for m in dec])
    res = np.array([m.residue for m in dec])
    assert np.abs(imf.sum(1) + res - grid).max() < 1e-10
    # the 6 Hz feature is in the realistic part, the slow motion in the basic one
    inner = slice(30, -30)
    assert (
        np.abs(
            basic[inner]
            - (
                grid[inner]
                - 0.02 * np.sin(2 * np.pi * 6.0 * np.arange(len(grid))[inner, None] / 60)
            )
        ).max()
        < 0.03
    )


@pytest.mark.parametrize(("params", "match"), [({"window": 100, "hop": 20}, "hop = window / 2"),
                                               ({"topic": "robot"}, "must start with /"),
                                               ({"directions": 0}, "directions=0")])  # fmt: skip
def test_bad_parameters_are_one_line(params, match):
    with pytest.raises(MotionlogError, match=match):
        lookup("decompose.memd")(params)


def test_unknown_joint_is_named():
    proc = lookup("decompose.memd")({"topic": TOPIC, "joints": "l_knee_bend,nose"})
    _, msgs = joint_messages(1.0)
    with pytest.raises(MotionlogError, match="no joint 'nose'"):
        run(proc, msgs[:1])


def test_viewer_shows_imfs_per_dof_and_a_spectrum_image(tmp_path):
    import rerun as rr

    from motionlog.replay.view import convert
    from motionlog.schemas.log import LogWriter

    proc = lookup("decompose.memd")({"topic": TOPIC, "directions": 16, "max_imfs": 4})
    ports = {p.topic: p.type for p in proc.output_ports(proc.input_ports())}
    _, msgs = joint_messages()
    out = run(proc, msgs)
    log = tmp_path / "memd.mcap"
    with LogWriter(log) as w:
        for topic, msg, stamp in sorted(out, key=lambda o: o[2]):
            w.write_message(topic, ports[topic], msg, stamp, stamp)
    rrd = tmp_path / "memd.rrd"
    convert(log, rrd, progress=False)
    rows: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(rrd)).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    base = "/memd/robot/target_joint_states"
    for j in JOINTS:
        assert rows.get(f"{base}/imfs/{j}", 0) == 360 + 1  # a row per frame + the series names
    assert rows.get(f"{base}/spectrum/image", 0) >= 5  # one image per second


def write_joint_log(folder, seconds: float = 6.0):
    from motionlog.schemas.log import LogWriter

    _, msgs = joint_messages(seconds)
    path = folder / "joints.mcap"
    with LogWriter(path) as w:
        for stamp, msg in msgs:
            w.write_message(TOPIC, catalogue.JOINT_STATE, msg, stamp, stamp)
    return path


class TestMemdContract(ProcessorContract):
    processor = "decompose.memd"
    params = {"topic": TOPIC, "directions": 8, "max_imfs": 3}
    log = staticmethod(write_joint_log)
