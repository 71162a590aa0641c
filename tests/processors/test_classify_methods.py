"""Motion classification beside the HMM (issue 15): DTW nearest neighbour, the oscillation
features, nested cross-validation's choice."""

from __future__ import annotations

import numpy as np

from motionlog.classify_eval import nested_cross_validate
from motionlog.processors.motion_dtw import DTWNearestNeighbour, dtw_matrix
from motionlog.processors.motion_features import MotionFeatureExtractor, SkeletonModel
from tests.processors.test_classify import HAND_ON_HIPS


def _dtw_naive(a: np.ndarray, b: np.ndarray, w: int) -> float:
    t = len(a)
    acc = np.full((t + 1, t + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, t + 1):
        for j in range(1, t + 1):
            if abs(i - j) > w:
                continue
            c = np.linalg.norm(a[i - 1] - b[j - 1])
            acc[i, j] = c + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return acc[t, t] / (2 * t)


def test_dtw_matrix_is_the_dynamic_programme_and_absorbs_a_warp():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(3, 12, 2)), rng.normal(size=(4, 12, 2))
    got = dtw_matrix(a, b, band=0.25)
    want = np.array([[_dtw_naive(x, y, 3) for y in b] for x in a])
    assert np.allclose(got, want)
    # a time-warped copy is nearer under DTW than by frame-to-frame distance
    t = np.linspace(0, 1, 40)
    x = np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)], 1)
    warped = np.stack([np.sin(2 * np.pi * t**1.3), np.cos(2 * np.pi * t**1.3)], 1)
    d = dtw_matrix(x[None], warped[None], band=0.3)[0, 0]
    assert d < 0.5 * np.linalg.norm(x - warped, axis=1).mean() / 2


def test_dtw_nearest_neighbour_labels_warped_sequences():
    rng = np.random.default_rng(1)

    def clip(kind: str) -> np.ndarray:
        n = int(rng.integers(30, 90))  # any tempo
        p = np.linspace(0, 1, n) ** rng.uniform(0.7, 1.4)  # any warp
        core = np.sin(2 * np.pi * p) if kind == "up-down" else np.sin(2 * np.pi * 3 * p)
        return np.stack([core, rng.normal(0, 0.3, n), p], 1)

    kinds = ["up-down", "wave"]
    train = [(clip(k), k) for k in kinds for _ in range(8)]
    test = [(clip(k), k) for k in kinds for _ in range(10)]
    clf = DTWNearestNeighbour(n_frames=32, n_components=None, k=3)
    clf.fit([x for x, _ in train], [k for _, k in train])
    assert clf.predict([x for x, _ in test]) == [k for _, k in test]


def test_oscillation_counts_reversals_whatever_the_size():
    skel = SkeletonModel.from_hierarchy(HAND_ON_HIPS)
    names = skel.channel_names()
    fx = MotionFeatureExtractor(oscillation=True)
    t = np.arange(121) / 30.0

    def hand(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        v = np.zeros((len(t), len(names)))
        v[:, names.index("Hips.Yposition")] = 1.0
        v[:, names.index("Hand.Xposition")] = x
        v[:, names.index("Hand.Yposition")] = 0.5 + y
        osc = fx.body(skel, names, v, t)[0][:, -9:]  # 3 joints x 3 heading axes
        assert np.ptp(osc, axis=0).max() == 0  # one value per sequence
        return np.expm1(osc[0]).reshape(3, 3)[2]  # the hand: forward, lateral, up

    lift = 0.4 * (1 - np.cos(np.pi * t / t[-1])) / 2  # a raise: up once
    wave = 0.1 * np.sin(2 * np.pi * 1.5 * t)  # 1.5 Hz for 4 s: 12 reversals
    assert list(hand(0 * t, lift)) == [0, 0, 0]
    assert list(hand(wave, lift)) == [0, 12, 0]  # skeleton x is the heading frame's lateral
    assert list(hand(2 * wave, 2 * lift)) == [0, 12, 0]  # size does not count


def test_nested_choice_never_looks_at_the_held_out_group():
    """Candidate `leak` is right on group g0 and noise elsewhere; `fair` is right on every
    group but g0, where its sign is flipped. For g0, the inner CV on the other groups must
    choose `fair` (and so miss all of g0), where choosing by g0's own accuracy would pick
    `leak`."""
    groups = [g for g in ("g0", "g1", "g2", "g3", "g4") for _ in range(4)]
    labels = ["a", "b"] * 10
    noise = [1, 1, -1, -1] * 5  # uncorrelated with the labels within every group

    def feats(sign) -> list[np.ndarray]:
        return [
            np.full((3, 1), (1.0 if lab == "a" else -1.0) * sign(g, i))
            for i, (g, lab) in enumerate(zip(groups, labels, strict=True))
        ]

    cand = {
        "leak": feats(lambda g, i: 1 if g == "g0" else noise[i]),
        "fair": feats(lambda g, i: -1 if g == "g0" else 1),
    }

    def nearest_mean(trx, tr_y, tex):
        m = {c: np.mean([x.mean() for x, y in zip(trx, tr_y, strict=True) if y == c]) for c in "ab"}
        return [min(m, key=lambda c: abs(x.mean() - m[c])) for x in tex]

    for inner in (None, 2):
        r = nested_cross_validate(cand, labels, groups, nearest_mean, inner_folds=inner)
        assert r["chosen"]["g0"] == "fair"
        assert all(r["pred"][i] != labels[i] for i in range(4))  # g0: all wrong, honestly
        assert r["inner_accuracy"]["g0"] == {"leak": 0.5, "fair": 1.0}
