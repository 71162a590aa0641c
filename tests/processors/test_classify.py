"""Motion classification (issue 15): features, HMM per class, training CLI, processor, sim tasks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motionlog.capture.recorder import record_session
from motionlog.capture.sim.tasks import PAIRS, simulate_tasks
from motionlog.classify_data import load_clips
from motionlog.processors.motion_classifier import MotionClassifier, load_model
from motionlog.processors.motion_features import MotionFeatureExtractor, SkeletonModel
from motionlog.processors.runtime import run_log
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.processors.contract import ProcessorContract

BANDAI2 = Path(__file__).resolve().parents[2] / "../shared/data/bvh/bandai/dataset-2"
BANDAI2 = BANDAI2.resolve()
needs_bandai = pytest.mark.skipif(not BANDAI2.is_dir(), reason="shared Bandai data not present")
MOTIONLOG = [sys.executable, "-m", "motionlog"]
HAND_ON_HIPS = {  # hips, two legs and a hand: positions only
    "up_axis": "y",
    "joints": [
        {
            "name": "Hips",
            "parent": None,
            "offset": [0, 1, 0],
            "channels": ["Xposition", "Yposition", "Zposition"],
        },
        {"name": "Leg_L", "parent": "Hips", "offset": [0.1, 0, 0], "channels": []},
        {"name": "Leg_R", "parent": "Hips", "offset": [-0.1, 0, 0], "channels": []},
        {
            "name": "Hand",
            "parent": "Hips",
            "offset": [0, 0.5, 0],
            "channels": ["Xposition", "Yposition", "Zposition"],
        },
    ],
}


def _hmm_sequences(means: np.ndarray, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Left-right sequences: each state held 8-20 frames, Gaussian noise around its mean."""
    out = []
    for _ in range(n):
        parts = [m + rng.normal(0, 0.5, (rng.integers(8, 20), means.shape[1])) for m in means]
        out.append(np.concatenate(parts))
    return out


def test_synthetic_hmm_sequences_are_recovered():
    rng = np.random.default_rng(0)
    # two classes visit the same three states in opposite orders: only the order differs
    states = rng.normal(0, 2, (3, 4))
    train = {"abc": _hmm_sequences(states, 12, rng), "cba": _hmm_sequences(states[::-1], 12, rng)}
    test = {"abc": _hmm_sequences(states, 10, rng), "cba": _hmm_sequences(states[::-1], 10, rng)}
    clf = MotionClassifier(n_states=3, projection="none", n_iter=10)
    clf.fit([s for v in train.values() for s in v], [k for k, v in train.items() for _ in v])
    pred = clf.predict([s for v in test.values() for s in v])
    truth = [k for k, v in test.items() for _ in v]
    assert np.mean(np.array(pred) == np.array(truth)) >= 0.95
    # the learnt state means are the generating ones, in left-right order
    means = clf.transform(states)  # standardised like the training frames
    got = clf.models_[clf.classes_.index("abc")].means_
    assert np.allclose(got, means, atol=0.4)


def test_features_ignore_heading_and_angle_wrap():
    doc = {
        "up_axis": "y",
        "joints": [
            {
                "name": "Hips",
                "parent": None,
                "offset": [0, 1, 0],
                "channels": [
                    "Xposition",
                    "Yposition",
                    "Zposition",
                    "Yrotation",
                    "Xrotation",
                    "Zrotation",
                ],
            },
            {"name": "Leg_L", "parent": "Hips", "offset": [0.1, 0, 0], "channels": ["Xrotation"]},
            {"name": "Leg_R", "parent": "Hips", "offset": [-0.1, 0, 0], "channels": ["Xrotation"]},
            {"name": "Spine", "parent": "Hips", "offset": [0, 0.2, 0], "channels": ["Zrotation"]},
        ],
    }
    skel = SkeletonModel.from_hierarchy(doc)
    names = skel.channel_names()
    t = np.arange(60) / 30.0
    v = np.zeros((60, len(names)))
    v[:, names.index("Leg_L.Xrotation")] = np.sin(2 * np.pi * t)
    v[:, names.index("Spine.Zrotation")] = np.radians(179.0) + 0.02 * np.arange(60)  # wraps
    fx = MotionFeatureExtractor(rate_hz=30.0, representation="6d")
    base, _ = fx.body(skel, names, v, t)
    turned = v.copy()
    turned[:, names.index("Hips.Yrotation")] += 1.3  # another heading
    turned[:, names.index("Hips.Xposition")] += 5.0  # another place
    wrapped = v.copy()
    spine = names.index("Spine.Zrotation")
    wrapped[:, spine] = np.angle(np.exp(1j * v[:, spine]))  # the same angles in -pi..pi
    assert np.allclose(fx.body(skel, names, turned, t)[0], base, atol=1e-9)
    assert np.allclose(fx.body(skel, names, wrapped, t)[0], base, atol=1e-9)
    assert np.all(np.abs(np.diff(base, axis=0)) < 1.0)  # no jump at +-180 deg


def test_invariant_features_ignore_tempo_and_size():
    """A hand path performed slower or larger gives the same speed-normalised velocity,
    shape and direction features (at the same phase of the motion)."""
    skel = SkeletonModel.from_hierarchy(HAND_ON_HIPS)
    names = skel.channel_names()
    fx = MotionFeatureExtractor(speed_normalise=True, shape=True, direction=True, speed_floor=1e-3)

    def hand_path(duration: float, size: float) -> np.ndarray:
        t = np.arange(int(round(duration * 30)) + 1) / 30.0
        phase = t / duration
        v = np.zeros((len(t), len(names)))
        v[:, names.index("Hips.Yposition")] = 1.0
        v[:, names.index("Hand.Xposition")] = size * np.sin(2 * np.pi * 3 * phase)  # a wave
        v[:, names.index("Hand.Yposition")] = 0.5 + size * phase  # while rising
        return fx.body(skel, names, v, t)[0]

    base = hand_path(2.0, 1.0)
    slow = hand_path(4.0, 1.0)[::2]  # twice as long, compared at the same phases
    large = hand_path(2.0, 2.0)
    # columns: pose (3 joints x 3 + 6 tilt), root velocity (3), heading rate (1), pose
    # velocity (15), energy (3), turning (4), shape (9), straightness (2 x 3), direction (9)
    pose_vel = slice(19, 28)
    shape = slice(41, 50)
    direction = slice(56, 65)
    keep = slice(6, -6)  # away from the ends, where the moving averages shrink
    assert base.shape[1] == 65
    # (a 5-frame moving average smooths a slower motion less: within 10 %)
    assert (
        np.abs(slow[keep, pose_vel] - base[keep, pose_vel]).max()
        < 0.1 * np.abs(base[keep, pose_vel]).max()
    )
    assert np.allclose(slow[keep, shape], base[keep, shape], atol=0.02)
    assert np.allclose(large[:, shape], base[:, shape], atol=0.05)  # 5 cm floor
    assert np.allclose(large[:, direction], base[:, direction], atol=0.01)
    assert np.allclose(large[:, pose_vel], base[:, pose_vel], atol=1e-3)
    assert np.ptp(base[:, direction]) > 1.0  # and the features do move


@needs_bandai
def test_two_bandai_contents_are_separated():
    files = {
        c: sorted(BANDAI2.glob(f"dataset-2_{c}_*_00[1-3].bvh")) for c in ("walk", "wave-both-hands")
    }
    clips = load_clips([str(p) for v in files.values() for p in v], "bandai")
    fx = MotionFeatureExtractor()
    train = [c for c in clips if c.groups["style"] != "elderly"]
    test = [c for c in clips if c.groups["style"] == "elderly"]  # a style never trained on
    clf = MotionClassifier(n_states=4, n_iter=5).fit(
        [c.features(fx, False) for c in train], [c.label for c in train]
    )
    assert clf.predict([c.features(fx, False) for c in test]) == [c.label for c in test]
    assert len(test) == 6


@pytest.fixture(scope="module")
def task_logs(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("tasks")
    paths = []
    for seed in (1, 2, 3):
        p = d / f"s{seed}.mcap"
        record_session(simulate_tasks(40.0, seed), p, progress=False)
        paths.append(p)
    return paths


def test_sim_tasks_labels_and_channels(task_logs):
    with LogReader(task_logs[0]) as log:
        assert {
            "/mocap/skeleton",
            "/glove/left",
            "/glove/right",
            "/annotations/task",
            "/truth/task",
        } <= set(log.topics)
        ann = list(log.channel("/annotations/task").columns["text"])
        truth = log.metadata()["motionlog.truth"]["tasks"]
    assert ann[0].startswith("begin ") and len(ann) == 2 * len(truth) >= 12
    assert ann == [f"{w} {s['task']}" for s in truth for w in ("begin", "end")]


def test_fingers_tell_a_task_pair_apart(task_logs):
    """Drinking from a mug vs from a bottle: the arm moves alike, the grasp differs."""
    pair = PAIRS[0]
    clips = [
        c
        for c in load_clips([str(p) for p in task_logs], "annotation:/annotations/task")
        if c.label in pair
    ]
    fx = MotionFeatureExtractor(representation="6d")
    acc = {}
    for fingers in (False, True):
        ok = n = 0
        for held in {c.groups["subject"] for c in clips}:
            tr = [c for c in clips if c.groups["subject"] != held]
            te = [c for c in clips if c.groups["subject"] == held]
            clf = MotionClassifier(n_states=4, n_iter=5).fit(
                [c.features(fx, fingers) for c in tr], [c.label for c in tr]
            )
            pred = clf.predict([c.features(fx, fingers) for c in te])
            ok += sum(p == c.label for p, c in zip(pred, te, strict=True))
            n += len(te)
        acc[fingers] = ok / n
    assert acc[True] >= 0.9
    assert acc[True] - acc[False] >= 0.2, acc


def _run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*MOTIONLOG, *args], capture_output=True, text=True, timeout=120)


def test_train_classify_cli_model_report_and_processor(task_logs, tmp_path):
    model = tmp_path / "tasks.pkl"
    r = _run(
        "train",
        "classify",
        *map(str, task_logs),
        "--labels",
        "annotation:/annotations/task",
        "--group",
        "subject",
        "--states",
        "4",
        "--iterations",
        "5",
        "--folds",
        "2",
        "-o",
        str(model),
    )
    assert r.returncode == 0, r.stderr
    assert "hmm body+fingers: accuracy" in r.stderr
    m = load_model(model)
    assert m["fingers"] and set(m["classes"]) == {t for p in PAIRS for t in p}
    rep = m["metadata"]["report"]
    assert rep["hmm body+fingers"]["accuracy"] > rep["hmm body"]["accuracy"]
    assert (tmp_path / "tasks.confusion.png").stat().st_size > 1000
    assert (tmp_path / "tasks.report.json").is_file()
    # the processor labels another subject's session
    other = tmp_path / "s9.mcap"
    record_session(simulate_tasks(20.0, 9), other, progress=False)
    labelled = tmp_path / "s9_out.mcap"
    res = run_log(other, [("classify.motion", {"model": str(model), "stride": 1.0})], out=labelled)
    cols = res.columns("/classify/motion")
    assert len(cols["log_time"]) >= 15
    assert cols["log_likelihood"].shape[1] == 6 and np.all(cols["margin"] >= 0)
    with LogReader(other) as log:
        truth = log.metadata()["motionlog.truth"]["tasks"]
        t0 = log.start_time
    ok = n = 0
    for t, lab in zip((cols["log_time"] - t0) / 1e9, cols["label"], strict=True):
        for seg in truth:
            if seg["start_s"] + 1.5 <= t <= seg["end_s"]:  # window mostly inside the task
                n += 1
                ok += lab == seg["task"]
    assert n >= 5 and ok / n >= 0.6
    # the viewer: the class as a text track, the likelihoods and the margin as plots
    import rerun as rr

    from motionlog.replay.view import convert

    rrd = tmp_path / "s9.rrd"
    convert(labelled, rrd, progress=False)
    rows: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(rrd).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    n_windows = len(cols["log_time"])
    assert rows["/classify/motion/label"] == n_windows
    assert rows["/classify/motion/log_likelihood"] >= n_windows
    assert rows["/classify/motion/margin"] >= n_windows


@pytest.mark.parametrize(
    "labels, expect",
    [
        ("name:dataset-(?P<content>.+)", "has no (?P<label>...) group"),
        ("name:nomatch_(?P<label>x)", "file name does not match"),
        ("glob:*", "expected name:REGEX"),
        ("annotation:/annotations/none", "no annotation channel /annotations/none"),
    ],
)
def test_train_refuses_bad_labels_in_one_line(task_logs, tmp_path, labels, expect):
    r = _run(
        "train", "classify", str(task_logs[0]), "--labels", labels, "-o", str(tmp_path / "m.pkl")
    )
    assert r.returncode == 2
    assert expect in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "m.pkl").exists()


def test_train_refuses_unknown_invariant_block_in_one_line(task_logs, tmp_path):
    r = _run(
        "train",
        "classify",
        str(task_logs[0]),
        "--labels",
        "annotation:/annotations/task",
        "--invariant",
        "speed,tempo",
        "-o",
        str(tmp_path / "m.pkl"),
    )
    assert r.returncode == 2
    assert "--invariant 'tempo'" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "m.pkl").exists()


def test_train_refuses_empty_class_in_one_line(task_logs, tmp_path):
    csv = tmp_path / "segments.csv"
    csv.write_text(
        f"file,start_s,end_s,label\n{task_logs[0].name},2,5,reach\n"
        f"{task_logs[0].name},500,510,wave\n"
    )

    def train():
        return _run("train", "classify", str(task_logs[0]), "--labels", f"csv:{csv}",
                    "-o", str(tmp_path / "m.pkl"))  # fmt: skip

    r = train()
    assert r.returncode == 2
    assert "no body frames" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    csv.write_text(f"file,start_s,end_s,label\n{task_logs[0].name},2,5,\n")
    r = train()
    assert r.returncode == 2 and "empty label" in r.stderr


def test_model_file_refused_in_one_line(tmp_path):
    bad = tmp_path / "bad.pkl"
    bad.write_bytes(b"not a pickle")
    with pytest.raises(MotionlogError, match="not a motionlog classify model"):
        load_model(bad)


def _bandai_log(tmp: Path) -> Path:
    out = tmp / "walk.mcap"
    src = BANDAI2 / "dataset-2_walk-turn-left_normal_001.bvh"
    r = _run("import", str(src), "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


@needs_bandai
class TestClassifyMotionContract(ProcessorContract):
    processor = "classify.motion"
    params = {"window": 1.5, "stride": 0.5}
    log = staticmethod(_bandai_log)
