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
            "--condition",
            "body",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert out.with_name("enc_loss.png").read_bytes()[:4] == b"\x89PNG"
    assert out.with_suffix(".json").is_file()
    model = GaitModel.load(out, "encoder")
    assert model.conditioned
    x = np.zeros((3, 10, 6), np.float32)
    vel, raw = model.forward_raw(x, model.condition_of(np.full(6, 0.4), "s"))
    assert vel.shape == (3, 2)


def test_refuses_a_session_without_the_label_channels(sim_synced, tmp_path):
    with pytest.raises(MotionlogError, match="no /gait/phase channel"):
        load_session(sim_synced, labels="channels")
    _assert_train_refuses(
        ["decoder", str(sim_synced), "--labels", "channels"], tmp_path / "m.pt", "/gait/phase"
    )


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


@pytest.fixture(scope="module")
def tiny_models(session, tmp_path_factory):
    """A tiny encoder and decoder, conditioned on the body record, trained on the session."""
    folder = tmp_path_factory.mktemp("tiny")
    opts = TrainOptions(epochs=2, lr=3e-3, progress=False, max_train=3000)
    paths = {}
    for kind, cfg in (("encoder", TINY_ENCODER), ("decoder", TINY_DECODER)):
        doc = train(kind, [session], {**cfg, "condition": "body"}, opts)
        assert len(doc["norm"]["c_mean"]) == 6
        paths[kind] = folder / f"{kind}.pt"
        paths[kind].write_bytes(to_bytes(doc))
    return paths


def test_body_conditioned_model_takes_the_record_and_needs_it(session, tiny_models):
    assert session.body is not None and session.body.shape == (6,)  # skeleton.json segments
    model = GaitModel.load(tiny_models["decoder"], "decoder")
    x = np.zeros((2, 10, 4), np.float32)
    (own,) = model.forward_raw(x, model.condition_of(session.body, "s"))
    (taller,) = model.forward_raw(x, model.condition_of(1.1 * session.body, "s"))
    assert not np.allclose(own, taller)  # the body record moves the output
    with pytest.raises(MotionlogError, match="skeleton.json"):
        model.condition_of(None, "log.mcap")


def test_calibration_measures_a_subjects_own_style_and_speed_scale(session, tiny_models):
    import copy

    from motionlog.processors.gaitml.calibration import fit_calibration

    enc = GaitModel.load(tiny_models["encoder"], "encoder")
    dec = GaitModel.load(tiny_models["decoder"], "decoder")
    base = fit_calibration(session, enc, dec, span_s=40.0)
    styled = copy.copy(session)  # this "subject" bends the right knee 5 deg more mid-swing
    styled.joints = session.joints.copy()
    styled.joints[:, 1] += np.radians(5.0) * np.cos(2 * np.pi * session.phase)
    cal = fit_calibration(styled, enc, dec, span_s=40.0)
    grid = np.linspace(0, 1, 50, endpoint=False)
    extra = np.degrees(cal.joint_correction(grid) - base.joint_correction(grid))
    assert np.abs(extra[:, 1] - 5.0 * np.cos(2 * np.pi * grid)).max() < 0.3
    assert np.abs(extra[:, [0, 2, 3]]).max() < 0.3
    faster = copy.copy(session)  # this one's markers say 10 % faster than the IMU suggests
    faster.velocity = session.velocity * np.array([1.1, 1.0])
    v = np.array([[0.6, 0.0], [1.4, 0.05]])
    fast = fit_calibration(faster, enc, dec, span_s=40.0)
    assert fast.velocity(v)[:, 0] == pytest.approx(1.1 * base.velocity(v)[:, 0], rel=0.01)
    assert 30.0 > cal.walking_s > 5.0  # labelled walking inside the 40 s span
    with pytest.raises(MotionlogError, match="calibration needs"):
        fit_calibration(session, enc, dec, span_s=2.0)


def test_cli_calibration_feeds_the_processors_and_refuses_another_model(
    sim_session, tiny_models, tmp_path
):
    from motionlog.processors.runtime import run_log

    out = tmp_path / "subject.json"
    models = ["--encoder", str(tiny_models["encoder"]), "--decoder", str(tiny_models["decoder"])]
    cmd = [*MOTIONLOG, "train", "gait-calibration", str(sim_session), "-o", str(out)]
    res = subprocess.run([*cmd, *models, "--span", "40"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    chain = [
        ("gait.encoder", {"model": str(tiny_models["encoder"]), "calibration": str(out)}),
        ("synth.decoder", {"model": str(tiny_models["decoder"]), "calibration": str(out)}),
    ]
    plain = [(name, {"model": p["model"]}) for name, p in chain]
    a = run_log(sim_session, chain, include=["/imu/pelvis"]).columns("/synth/joint_states")
    b = run_log(sim_session, plain, include=["/imu/pelvis"]).columns("/synth/joint_states")
    assert a["position"].shape == b["position"].shape  # conditioned models run in replay
    assert np.isfinite(a["position"]).all()
    assert not np.allclose(a["position"], b["position"])  # the corrections apply
    with pytest.raises(MotionlogError, match="another encoder"):  # the shipped one
        run_log(sim_session, [("gait.encoder", {"calibration": str(out)})], include=["/imu/pelvis"])


def test_augmentation_is_off_by_default_and_shapes_its_noise():
    from motionlog.processors.gaitml.training import ENCODER_DEFAULTS, Augment

    x_std = np.array([2.0, 2.0, 2.0, 0.5, 0.5, 0.5])
    x = torch.zeros((4000, 10, 6))
    c = torch.zeros((4000, 6))
    off = Augment("encoder", dict(ENCODER_DEFAULTS), x_std, torch.Generator().manual_seed(0))
    x0, c0 = off(x, c)
    assert torch.equal(x0, x) and torch.equal(c0, c)
    cfg = {**ENCODER_DEFAULTS, "bias_noise": [0.04, 0.004], "condition_noise": 0.1}
    xa, ca = Augment("encoder", cfg, x_std, torch.Generator().manual_seed(0))(x, c)
    # one constant offset per window and axis (a sensor bias), in normalised units
    assert torch.equal(xa, xa[:, :1].expand_as(xa))
    std = xa[:, 0].std(dim=0).numpy()
    np.testing.assert_allclose(std, [0.02] * 3 + [0.008] * 3, rtol=0.1)
    assert float(ca.std()) == pytest.approx(0.1, rel=0.1)
    with pytest.raises(MotionlogError, match="encoder option"):
        Augment("decoder", {"bias_noise": [0.1, 0.0]}, np.ones(4), torch.Generator())
    with pytest.raises(MotionlogError, match=">= 0"):
        Augment("encoder", {"condition_noise": -1.0}, x_std, torch.Generator())


def test_augmented_training_is_recorded_and_repeats(session):
    cfg = {**TINY_ENCODER, "condition": "body", "condition_noise": 0.2}
    cfg["bias_noise"] = [0.04, 0.004]
    opts = TrainOptions(epochs=1, progress=False, seed=3, max_train=600)
    a = train("encoder", [session], cfg, opts)
    assert a["config"]["bias_noise"] == [0.04, 0.004] and a["config"]["condition_noise"] == 0.2
    assert to_bytes(a) == to_bytes(train("encoder", [session], cfg, opts))
    plain = train("encoder", [session], {**cfg, "condition_noise": 0.0, "bias_noise": None}, opts)
    assert to_bytes(plain) != to_bytes(a)  # the noise reached the weights


def test_cli_refuses_negative_noise_in_one_line(sim_session, tmp_path):
    _assert_train_refuses(
        ["encoder", str(sim_session), "--bias-noise", "0.1", "-0.01"],
        tmp_path / "m.pt",
        "--bias-noise",
    )


def test_decoder_scoring_skips_windows_whose_inputs_are_missing(session, tiny_models):
    from motionlog.processors.gaitml.evaluation import decoder_errors
    from motionlog.processors.gaitml.session import Truth

    dec = GaitModel.load(tiny_models["decoder"], "decoder")
    n = len(session)
    walk = session.walking.copy()
    truth = Truth(
        session.phase, walk, session.velocity, session.velocity[:, 0], session.joints, session.delta
    )  # the labels as the "truth": finite where the labels are
    ok = walk & np.isfinite(session.phase) & np.isfinite(session.velocity).all(axis=1)
    ok &= np.isfinite(session.joints).all(axis=1) & np.isfinite(session.delta).all(axis=1)
    truth.walking = ok.copy()
    v, p = np.nan_to_num(session.velocity), np.nan_to_num(session.phase)
    every = np.arange(n)
    full = decoder_errors(dec, v, p, truth, every, session.body, "s", None, ok)
    assert full["scored_share"] > 0.9  # only each walk's first frames lack a whole window
    # the inputs go missing over the second half: those windows are skipped, not scored
    # on zeros, and scoring equals scoring the first half alone
    gone = ok.copy()
    gone[n // 2 :] = False
    v2, p2 = v.copy(), p.copy()
    v2[n // 2 :], p2[n // 2 :] = 0.0, 0.0
    half = decoder_errors(dec, v2, p2, truth, every, session.body, "s", None, gone)
    first = Truth(
        *(
            np.asarray(a).copy()
            for a in (
                truth.phase,
                truth.walking,
                truth.velocity,
                truth.speed,
                truth.joints,
                truth.delta,
            )
        )
    )
    first.walking[n // 2 :] = False
    ref = decoder_errors(dec, v, p, first, every, session.body, "s", None, ok)
    assert half["joint_mae_deg"] == pytest.approx(ref["joint_mae_deg"])
    assert half["scored_share"] < 0.6 * full["scored_share"]
    unmasked = decoder_errors(dec, v2, p2, truth, every, session.body, "s", None)
    assert unmasked["joint_mae_deg"]["right_knee"] > half["joint_mae_deg"]["right_knee"]


def _assert_train_refuses(args: list[str], out, needle: str) -> None:
    """`motionlog train ARGS -o OUT` exits 2 with one line naming ``needle``, writing nothing."""
    res = subprocess.run(
        [*MOTIONLOG, "train", *args, "-o", str(out)], capture_output=True, text=True
    )
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and needle in res.stderr
    assert not out.exists()
