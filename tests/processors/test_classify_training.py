"""Motion classification (issue 15): training-only clips of another dataset, the DTW model
file, and the window labels classify.motion gives (what the window evaluation measures)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.classify_data import load_clips, training_only_clips
from motionlog.classify_eval import (
    Extra,
    cross_validate,
    nested_cross_validate,
    window_cuts,
    window_features,
    window_labels,
)
from motionlog.processors.motion_classifier import load_model
from motionlog.processors.motion_dtw import DTWNearestNeighbour
from motionlog.processors.motion_features import MotionFeatureExtractor, SkeletonModel
from motionlog.processors.runtime import run_log
from motionlog.schemas.errors import MotionlogError
from tests.processors.test_classify import BANDAI2, HAND_ON_HIPS, _run, needs_bandai

BANDAI1 = BANDAI2.parent / "dataset-1"


def test_extra_clips_of_the_held_out_group_never_train_its_fold():
    """Every fit sees the extra clips of the groups it does not test and none of those it
    tests (plain and nested CV). Values encode the group: main clips -1..-4, extra clips
    +1 (group a), +2 (b), +3 (a group of the extra data only)."""
    names = ("a", "b", "c", "d")
    groups = [g for g in names for _ in range(2)]
    labels = ["x", "y"] * 4
    feats = [np.full((3, 1), -1.0 - names.index(g)) for g in groups]
    extra = Extra([np.full((3, 1), v) for v in (1.0, 2.0, 3.0)], ["x", "y", "x"], ["a", "b", "e"])
    fits: list[tuple[set[str], set[float]]] = []

    def fit_predict(trx, tr_y, tex):
        tested = {names[int(-x[0, 0]) - 1] for x in tex}
        fits.append((tested, {float(x[0, 0]) for x in trx if x[0, 0] > 0}))
        return ["x"] * len(tex)

    def expected(tested: set[str]) -> set[float]:
        return {v for v, g in ((1.0, "a"), (2.0, "b"), (3.0, "e")) if g not in tested}

    cross_validate(feats, labels, groups, fit_predict, extra=extra)
    assert len(fits) == 4 and all(used == expected(tested) for tested, used in fits)
    fits.clear()
    nested_cross_validate({"with": feats}, labels, groups, fit_predict, extra={"with": extra})
    assert len(fits) == 4 + 6  # each group alone, then every pair (the inner folds)
    assert all(used == expected(tested) for tested, used in fits)
    assert sum(1.0 not in used for _, used in fits) == 1 + 3  # a alone; a with b, c or d


@needs_bandai
def test_dataset1_training_clips_are_dataset2_contents_under_dataset2_styles():
    d2 = {"walk", "run", "wave-left-hand", "walk-turn-left"}
    clips = training_only_clips([str(BANDAI1)], "bandai", d2, "style")
    assert {c.label for c in clips} == {"walk", "run"}  # walk-left, bye, dash...: dropped
    assert len(clips) == 45
    styles = {c.groups["style"] for c in clips}
    assert {"elderly", "exhausted", "masculine", "youthful", "feminine"} <= styles
    assert not styles & {"old", "tired", "masculinity", "childish"}
    with pytest.raises(MotionlogError, match="no clip of the training classes"):
        training_only_clips([str(BANDAI1)], "bandai", {"wave-left-hand"}, "style")


def test_oscillation_rate_is_the_same_in_a_window_and_its_clip():
    skel = SkeletonModel.from_hierarchy(HAND_ON_HIPS)
    names = skel.channel_names()
    t = np.arange(241) / 30.0  # 8 s of a 1.5 Hz wave: 24 reversals
    v = np.zeros((len(t), len(names)))
    v[:, names.index("Hips.Yposition")] = 1.0
    v[:, names.index("Hand.Xposition")] = 0.1 * np.sin(2 * np.pi * 1.5 * t)
    v[:, names.index("Hand.Yposition")] = 0.5

    def hand_rate(fx, keep) -> float:
        osc = fx.body(skel, names, v[keep], t[keep] - t[keep][0])[0][0, -9:]
        return round(float(np.expm1(osc).reshape(3, 3)[2, 1]), 6)  # the hand, lateral

    whole, window = np.arange(len(t)), np.arange(60, 121)  # all, and 2 s of it
    per_clip = MotionFeatureExtractor(oscillation=True)
    per_s = MotionFeatureExtractor(oscillation=True, oscillation_rate=True)
    assert hand_rate(per_clip, whole) == 24 and hand_rate(per_clip, window) == 6
    assert hand_rate(per_s, whole) == pytest.approx(3.0, rel=0.02)
    assert hand_rate(per_s, window) == pytest.approx(3.0, rel=0.05)


def test_window_cuts_follow_the_processor():
    t = np.arange(151) / 30.0  # 5 s
    cuts = window_cuts(t, 2.0, 0.5)
    assert len(cuts) == 7  # windows end at 2.0, 2.5, ..., 5.0 s
    assert all(len(k) == 61 for k in cuts)
    assert t[cuts[0][0]] == 0.0 and t[cuts[-1][-1]] == pytest.approx(5.0)
    assert window_cuts(t[:45], 2.0, 0.5) == []  # shorter than a window: none


def test_dtw_window_scores_are_minus_the_nearest_distance_per_class():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 1, 40)
    seqs = [np.stack([np.sin(2 * np.pi * f * t), rng.normal(0, 0.1, 40)], 1) for f in (1, 3)]
    clf = DTWNearestNeighbour(n_frames=24, n_components=None, k=1).fit(seqs * 2, ["a", "b"] * 2)
    assert clf.templates_.dtype == np.float32
    label, score = clf.classify_window(seqs[1] + 0.01)
    assert label == "b" and clf.classes_ == ["a", "b"]
    assert score[1] > score[0] and score[1] == pytest.approx(-clf.distances([seqs[1] + 0.01])[0][1])


@needs_bandai
def test_window_labels_are_what_the_processor_writes(tmp_path):
    """classify.motion on an imported Bandai clip writes the labels window_labels predicts
    offline (the window evaluation of bench/classify.py measures the processor)."""
    src = BANDAI2 / "dataset-2_wave-left-hand_feminine_003.bvh"
    raw, out = tmp_path / "clip.mcap", tmp_path / "out.mcap"
    assert _run("import", str(src), "-o", str(raw)).returncode == 0
    files = sorted(BANDAI2.glob("dataset-2_wave-left-hand_*_00[12].bvh"))
    files += sorted(BANDAI2.glob("dataset-2_raise-up-left-hand_*_00[12].bvh"))
    train = load_clips([str(p) for p in files], "bandai")
    fx = MotionFeatureExtractor(oscillation=True, oscillation_rate=True)
    clf = DTWNearestNeighbour().fit(
        [c.features(fx, False) for c in train], [c.label for c in train]
    )
    model = tmp_path / "m.pkl"
    import pickle

    from motionlog.processors.motion_classifier import MODEL_FORMAT

    doc = {"format": MODEL_FORMAT, "classifier": clf, "features": fx.params(), "fingers": False}
    model.write_bytes(pickle.dumps(doc | {"skeleton": train[0].skeleton, "classes": clf.classes_}))
    res = run_log(raw, [("classify.motion", {"model": str(model)})], out=out)
    got = list(res.columns("/classify/motion")["label"])
    # load_clips wants two classes: load the clip beside a training one, keep the clip
    clip = next(c for c in load_clips([str(src), str(files[-1])], "bandai") if c.source == str(src))
    assert got == window_labels(clf, fx, clip, False, 2.0, 0.5)
    assert len(got) >= 3 and len(set(got)) >= 1


# labels from Bandai file names, folds by style, the shipped model's clip features
BANDAI_STYLE_ARGS = ("--labels", "bandai", "--group", "style",
                     "--invariant", "speed,shape,direction,oscillation")  # fmt: skip
TINY_HMM = ("--states", "4", "--iterations", "3")  # seconds, not minutes, per model


@needs_bandai
def test_train_classify_dtw_with_training_only_clips(tmp_path):
    files = sorted(BANDAI2.glob("dataset-2_walk_*_001.bvh")) + sorted(
        BANDAI2.glob("dataset-2_run_*_001.bvh")
    )
    model = tmp_path / "wr.pkl"
    r = _run(
        "train",
        "classify",
        *map(str, files),
        *BANDAI_STYLE_ARGS,
        "--method",
        "dtw",
        "--extra",
        str(BANDAI1),
        *TINY_HMM,
        "-o",
        str(model),
    )
    assert r.returncode == 0, r.stderr
    assert "45 training-only clips (run, walk)" in r.stderr
    m = load_model(model)
    clf = m["classifier"]
    assert isinstance(clf, DTWNearestNeighbour) and len(clf.templates_) == 14 + 45
    assert clf.templates_.dtype == np.float32 and clf.templates_.shape[1] == 48
    meta = m["metadata"]
    assert meta["method"] == "dtw" and meta["licence"] == "CC BY-NC 4.0"
    assert meta["training_data"]["training_only"]["clips_per_class"] == {"run": 15, "walk": 30}
    assert set(meta["report"]) == {"hmm body", "dtw body"}
    assert meta["report"]["dtw body"]["n"] == 14  # extra clips are never tested


def test_invariant_oscillation_rate_block():
    from motionlog.cmd_train_classify import invariant_blocks

    got = invariant_blocks("speed,oscillation-rate")
    assert got == {"speed_normalise": True, "oscillation": True, "oscillation_rate": True}
    fx = MotionFeatureExtractor(**got)
    assert fx.params()["oscillation_rate"] is True  # a model file rebuilds the same extractor
    assert "oscillation_rate" not in invariant_blocks("oscillation")
    with pytest.raises(MotionlogError, match="--invariant 'rate'"):
        invariant_blocks("oscillation,rate")


@needs_bandai
def test_window_model_is_what_classify_motion_runs(tmp_path):
    """--window-invariant stores a second model (reversals per second) beside the clip
    model; classify.motion labels its windows with that one, bench --data uses the first."""
    files = [
        str(p)
        for c in ("wave-left-hand", "raise-up-left-hand")
        for p in sorted(BANDAI2.glob(f"dataset-2_{c}_*_00[12].bvh"))
    ]
    model = tmp_path / "m.pkl"
    r = _run(
        "train",
        "classify",
        *files,
        *BANDAI_STYLE_ARGS,
        "--folds",
        "2",
        "--window-invariant",
        "speed,shape,direction,oscillation-rate",
        *TINY_HMM,
        "-o",
        str(model),
    )
    assert r.returncode == 0, r.stderr
    m = load_model(model)
    assert m["features"]["oscillation"] and not m["features"]["oscillation_rate"]
    win = m["window"]
    assert win["features"]["oscillation_rate"] and win["classifier"] is not m["classifier"]
    assert win["classifier"].classes_ == m["classifier"].classes_
    src = BANDAI2 / "dataset-2_wave-left-hand_feminine_003.bvh"
    raw, out = tmp_path / "clip.mcap", tmp_path / "out.mcap"
    assert _run("import", str(src), "-o", str(raw)).returncode == 0
    res = run_log(raw, [("classify.motion", {"model": str(model)})], out=out)
    got = list(res.columns("/classify/motion")["label"])
    clip = next(c for c in load_clips([str(src), files[-1]], "bandai") if c.source == str(src))
    fx_w = MotionFeatureExtractor(**win["features"])
    assert got == window_labels(win["classifier"], fx_w, clip, False, 2.0, 0.5)
    # the window model's own per-window log-likelihoods, not the clip model's
    x = window_features(fx_w, clip, False, 2.0, 0.5)[0]
    ll = res.columns("/classify/motion")["log_likelihood"][0]
    assert np.allclose(ll, win["classifier"].classify_window(x)[1])


def test_nested_cv_in_shards_is_the_nested_cv():
    """Fits run in shards (any split) and handed back give the same choice and
    predictions as one run; handed-back fits are not refitted."""
    rng = np.random.default_rng(3)
    groups = [g for g in "abcd" for _ in range(6)]
    labels = ["x", "y", "z"] * 8
    feats = {
        k: [rng.normal(labels.index(y) * s, 1.0, (5, 2)) for y in labels]
        for k, s in (("weak", 0.2), ("strong", 3.0))
    }
    calls = []

    def fit_predict(trx, tr_y, tex):  # nearest class mean of the first frame
        calls.append(1)
        means = {
            c: np.mean([x[0] for x, y in zip(trx, tr_y, strict=True) if y == c], 0)
            for c in set(tr_y)
        }
        return [min(means, key=lambda c: np.linalg.norm(x[0] - means[c])) for x in tex]

    whole = nested_cross_validate(feats, labels, groups, fit_predict)
    n_fits = len(calls)
    fits = {}
    for i in range(3):
        fits |= nested_cross_validate(feats, labels, groups, fit_predict, shard=(i, 3))["fits"]
    assert len(fits) == n_fits and len(calls) == 2 * n_fits
    again = nested_cross_validate(feats, labels, groups, fit_predict, fitted=fits)
    assert len(calls) == 2 * n_fits  # nothing refitted
    assert again["chosen"] == whole["chosen"] and again["pred"] == whole["pred"]
    assert set(whole["chosen"].values()) == {"strong"}
