"""synth.realism in replay: keyframes in, keyframes + speed-limited realistic features out."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from motionlog.processors.realism_model import save_model, train
from motionlog.processors.runtime import run_log
from motionlog.processors.synth_realism import (
    FEATURES_TOPIC,
    KEYFRAME_TOPIC,
    OUTPUT_TOPIC,
    default_model_path,
)
from motionlog.schemas.errors import MotionlogError
from tests.processors.contract import ProcessorContract
from tests.processors.test_realism import synthetic_windows

SQUAT = "processors/models/squat_keyframes.toml"


SHORT = """interpolation = "linear"
[[pose]]
time = 0.0
[[pose]]
time = 2.0
l_knee_bend = 80
r_knee_bend = 80
l_hip_pitch = -60
r_hip_pitch = -60
[[pose]]
time = 4.5
"""


def keyframe_log(folder, text: str = SHORT):
    """A 4.5 s squat (the shipped example's shape, shorter) as /synth/keyframes."""
    from motionlog.cmd_keyframes import keyframes

    src = folder / "squat.toml"
    src.write_text(text)
    out = folder / "squat.mcap"
    keyframes(argparse.Namespace(file=str(src), out=str(out), rate=60.0, profile="humanoid25"))
    return out


def test_shipped_squat_keyframes_load(tmp_path):
    from motionlog.schemas.log import LogReader

    with LogReader(keyframe_log(tmp_path, open(SQUAT).read())) as r:
        kf = r.channel(KEYFRAME_TOPIC)
    assert len(kf) == 361 and kf["position"].shape == (361, 25)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    """A tiny 25-DOF model (hidden 8, 1 epoch) with the humanoid's joint names."""
    import torch

    from motionlog.cmd_keyframes import neutral_pose

    torch.set_num_threads(1)
    names, _ = neutral_pose("humanoid25")
    w = synthetic_windows(n_clips=4, per_clip=1, dof=25)
    w.joint_names = names
    res = train(w, epochs=1, batch_size=2, test_fraction=0.25, hidden=8)
    path = tmp_path_factory.mktemp("model") / "tiny.pt"
    save_model(path, res, names, {"licence": "synthetic test data"})
    return path


def test_gain_zero_is_the_keyframes_and_gain_adds_limited_features(tmp_path, tiny_model):
    log = keyframe_log(tmp_path)
    base = {"model": str(tiny_model), "directions": 8, "bodies": False}
    zero = run_log(log, [("synth.realism", {**base, "gain": 0.0})])
    from motionlog.schemas.log import LogReader

    with LogReader(log) as r:
        kf = r.channel(KEYFRAME_TOPIC)
    out0 = zero.columns(OUTPUT_TOPIC)
    assert len(out0["log_time"]) == len(kf) and np.array_equal(out0["log_time"], kf.log_time)
    assert np.abs(out0["position"] - kf["position"]).max() < 1e-9
    one = run_log(log, [("synth.realism", {**base, "gain": 2.0, "speed_limit": 1.5})])
    feats = one.columns(FEATURES_TOPIC)["position"]
    out1 = one.columns(OUTPUT_TOPIC)["position"]
    assert np.abs(feats).max() > 0
    assert np.allclose(out1, kf["position"] + 2.0 * feats)
    # every kept component was slower than the limit; their sum stays within a few limits
    speed = np.abs(np.gradient(feats, axis=0)) * 60.0
    assert speed[30:-30].max() < 3 * 1.5


def test_bad_speed_limits_are_one_line(tiny_model):
    from motionlog.processors.registry import lookup
    from motionlog.processors.runtime import make_context

    proc = lookup("synth.realism")({"model": str(tiny_model), "speed_limits": "nose=3"})
    with pytest.raises(MotionlogError, match="unknown joint 'nose'"):
        proc.setup(make_context(proc))
    with pytest.raises(MotionlogError, match="speed_limit"):
        lookup("synth.realism")({"speed_limit": -1.0})


@pytest.mark.skipif(not default_model_path().is_file(), reason="shipped model not built")
class TestRealismContract(ProcessorContract):
    processor = "synth.realism"
    params = {"directions": 8, "bodies": True}
    log = staticmethod(keyframe_log)
