"""Tiny real trainings on a short simulated session: they learn, refuse bad input, repeat."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import torch

from motionlog.processors.gaitml.modelfile import GaitModel, to_bytes
from motionlog.processors.gaitml.session import load_session
from motionlog.processors.gaitml.training import TrainOptions, train
from motionlog.schemas.errors import MotionlogError
from tests.conftest import MOTIONLOG

LABELS = "channels"
TINY_ENCODER = {"hidden": 16, "dense": [32, 16]}
TINY_DECODER = {"widths": [64, 32, 16]}


@pytest.fixture(scope="module")
def session(sim_session):
    torch.set_num_threads(1)
    return load_session(sim_session, ("phase", "velocity", "joints"), labels=LABELS)


def test_encoder_beats_the_mean_by_a_wide_margin(session):
    doc = train("encoder", [session], TINY_ENCODER, TrainOptions(epochs=4, lr=3e-3, progress=False))
    r = doc["report"]
    test, mean = r["test"], r["baseline_mean_validation"]
    assert test["phase_mae"] < 0.5 * mean["phase_mae"]
    assert test["vz_mae"] < 0.5 * mean["vz_mae"]
    assert test["vx_mae"] < 0.5 * mean["vx_mae"]
    assert doc["labels"]["phase"] and "truth" not in str(doc["labels"])
    assert doc["sessions"][0]["sha256"] == session.sha256


def test_decoder_beats_the_mean_and_carries_the_fourier_table(session):
    doc = train("decoder", [session], TINY_DECODER, TrainOptions(epochs=4, lr=3e-3, progress=False))
    test = doc["report"]["test"]["joint_mae_deg"]
    mean = doc["report"]["baseline_mean_validation"]["joint_mae_deg"]
    for joint in test:
        assert test[joint] < 0.5 * mean[joint], joint
    assert doc["fourier"]["n_strides"] >= 3


def test_same_seed_same_bytes_other_seed_other_bytes(session):
    opts = TrainOptions(epochs=1, progress=False, seed=3, max_train=600)
    a = to_bytes(train("encoder", [session], TINY_ENCODER, opts))
    b = to_bytes(train("encoder", [session], TINY_ENCODER, opts))
    c = to_bytes(
        train(
            "encoder",
            [session],
            TINY_ENCODER,
            TrainOptions(epochs=1, progress=False, seed=4, max_train=600),
        )
    )
    assert a == b
    assert a != c


def test_cli_trains_writes_model_png_report_and_the_model_loads(sim_session, tmp_path):
    out = tmp_path / "enc.pt"
    res = subprocess.run(
        [
            *MOTIONLOG,
            "train",
            "encoder",
            str(sim_session),
            "-o",
            str(out),
            "--epochs",
            "1",
            "--hidden",
            "8",
            "--max-windows",
            "500",
            "--labels",
            LABELS,
            "--no-progress",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert out.with_name("enc_loss.png").read_bytes()[:4] == b"\x89PNG"
    assert out.with_suffix(".json").is_file()
    model = GaitModel.load(out, "encoder")
    x = np.zeros((3, 10, 6), np.float32)
    vel, raw = model.forward_raw(x)
    assert vel.shape == (3, 2)


def test_refuses_a_session_without_the_label_channels(sim_synced, tmp_path):
    with pytest.raises(MotionlogError, match="no /gait/phase channel"):
        load_session(sim_synced, labels="channels")
    res = subprocess.run(
        [
            *MOTIONLOG,
            "train",
            "decoder",
            str(sim_synced),
            "-o",
            str(tmp_path / "m.pt"),
            "--labels",
            "channels",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "/gait/phase" in res.stderr
    assert not (tmp_path / "m.pt").exists()


def test_refuses_a_log_without_the_pelvis_imu(tmp_path):
    from motionlog.schemas.log import LogWriter

    path = tmp_path / "empty.mcap"
    with LogWriter(path):
        pass
    with pytest.raises(MotionlogError, match="no /imu/pelvis channel"):
        load_session(path)


def test_subject_split_needs_three_subjects(session):
    with pytest.raises(MotionlogError, match="3 subjects"):
        train("encoder", [session], TINY_ENCODER, TrainOptions(split="subject", progress=False))
