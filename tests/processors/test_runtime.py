"""Processor runtime pieces without the bus: ordering, windows, frames, parameters, binding."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionlog.processors.registry import lookup
from motionlog.processors.runtime import AlignedFrames, Param, Port, SlidingWindow, bind
from motionlog.schemas import catalogue as c
from motionlog.schemas.bus import KeyMap, OrderedMerge, StreamEnd, pack_stamp, unpack_stamp
from motionlog.schemas.errors import MotionlogError

from ..replay.logs import motionlog


def streams(rng, topics=("/a", "/b", "/c"), n=200):
    """Per topic a non-decreasing time series with ties inside and across topics."""
    out = {}
    for t in topics:
        times = np.sort(rng.integers(0, n * 3, n)) * 10
        out[t] = [(int(x), f"{t}#{i}") for i, x in enumerate(times)]
    return out


def merged(data, rng, watermarks: bool, batches: bool = False):
    """Feed the streams to OrderedMerge in a random interleaving (``batches``: runs of
    1-29 messages as columns, publish time = log time + 1); return the release order."""
    merge = OrderedMerge(list(data))
    pos = dict.fromkeys(data, 0)
    out = []
    while not merge.done:
        live = [t for t in data if t not in merge.ends]
        t = live[rng.integers(len(live))]
        msgs = data[t][pos[t] : pos[t] + (int(rng.integers(1, 30)) if batches else 1)]
        if not msgs:
            merge.end(t, StreamEnd(True, "", 0))
        elif len(msgs) == 1:
            merge.push(t, msgs[0][0], msgs[0][1], publish_time=msgs[0][0] + 1)
        else:
            lts = np.array([m[0] for m in msgs], np.int64)
            merge.push_columns(t, lts, lts + 1, [m[1] for m in msgs])
        pos[t] += len(msgs)
        if watermarks and msgs and pos[t] < len(data[t]) and rng.random() < 0.3:
            merge.advance(t, data[t][pos[t]][0])  # the next one is not earlier
        lt, _rank, pt, items = merge.ready_columns()
        assert (pt == lt + 1).all() and np.all(np.diff(lt) >= 0)
        out += items
    return out


def test_ordered_merge_is_independent_of_interleaving():
    data = streams(np.random.default_rng(0))
    expect = [
        x[3]
        for x in sorted(
            (lt, t, i, item) for t, msgs in data.items() for i, (lt, item) in enumerate(msgs)
        )
    ]
    for seed in range(20):
        rng = np.random.default_rng(seed + 1)
        assert merged(data, rng, watermarks=bool(seed % 2)) == expect


def test_ordered_merge_of_column_batches_matches_single_pushes():
    """Batches (push_columns) of random sizes mixed with single messages release the same
    order as single pushes, each publish time still beside its message."""
    data = streams(np.random.default_rng(0))
    expect = merged(data, np.random.default_rng(1), watermarks=False)
    for seed in range(10):
        rng = np.random.default_rng(seed + 100)
        assert merged(data, rng, watermarks=bool(seed % 2), batches=True) == expect


def test_ordered_merge_waits_for_a_silent_input_until_it_advances():
    m = OrderedMerge(["/a", "/b"])
    m.push("/a", 10, "a10")
    assert list(m.ready()) == []  # /b could still send something at 5
    m.advance("/b", 10)
    assert [x[2] for x in m.ready()] == ["a10"]  # (10, /a) < (10, /b): nothing on /b sorts first
    m.push("/b", 10, "b10")
    assert list(m.ready()) == []  # /a could still send at 10
    m.end("/a", StreamEnd(True, "", 0))
    assert [x[2] for x in m.ready()] == ["b10"]


def test_stamp_and_keys():
    assert unpack_stamp(pack_stamp(-5, 2**62, 7, 2)) == (-5, 2**62, 7, 2)
    keys = KeyMap("lab/run1")
    assert keys.key("/imu/pelvis") == "lab/run1/imu/pelvis"
    assert keys.topic("lab/run1/imu/pelvis") == "/imu/pelvis"
    for bad in ("imu", "/a//b", "/a/*", "/a/"):
        with pytest.raises(MotionlogError):
            keys.key(bad)
    with pytest.raises(MotionlogError):
        KeyMap("/bad")


def test_sliding_window_is_chronological():
    w = SlidingWindow(3, 1)
    got = [w.push([float(i)]).ravel().tolist() for i in range(6)]
    assert got == [[0], [0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5]]
    assert w.full


def test_aligned_frames_hold_latest_per_input():
    f = AlignedFrames(["/a", "/b"], primary="/a", max_age_ns=15)
    assert f.push("/a", 0, "a0") is None  # /b not seen yet
    assert f.push("/b", 5, "b5") is None  # not the primary
    assert f.push("/a", 10, "a10") == {"/a": "a10", "/b": "b5"}
    assert f.push("/a", 30, "a30") is None  # /b is 25 ns old


def test_params_and_binding():
    echo = lookup("echo")
    with pytest.raises(MotionlogError, match="unknown parameter 'x'"):
        echo({"x": "1"})
    assert Param("on", bool, False).parse("yes", "p") is True
    with pytest.raises(MotionlogError, match="is not a float"):
        Param("k", float, 1.0).parse("abc", "p")
    wm = lookup("window_mean")({"window": "3"})
    assert wm.params["window"] == 3
    b = bind(wm, {"/imu/pelvis": c.IMU, "/insole/left": c.INSOLE})
    assert [p.topic for p in b.inputs] == ["/imu/pelvis"]
    assert b.outputs == [Port("/window_mean/imu/pelvis", c.IMU)]
    with pytest.raises(MotionlogError, match="is motionlog_msgs/msg/InsolePressure in x"):
        bind(echo({"topics": "/imu/pelvis"}), {"/imu/pelvis": c.INSOLE}, "x")
    with pytest.raises(MotionlogError, match="unknown processor 'nope'"):
        lookup("nope")


def test_processors_command_lists_the_registry():
    res = motionlog("processors", "--json")
    assert res.returncode == 0, res.stderr
    docs = {d["name"]: d for d in json.loads(res.stdout)}
    assert set(docs) >= {"echo", "window_mean"}
    wm = docs["window_mean"]
    assert wm["parameters"] == [
        {"name": "window", "type": "int", "default": 10, "help": "samples in the window"}
    ]
    assert [p["topic"] for p in wm["outputs"]][0] == "/window_mean/imu/pelvis"
    text = motionlog("processors").stdout
    assert "window_mean (v1)" in text and "param window: int = 10" in text
