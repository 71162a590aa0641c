"""min-DTW and MMD: zero on identical data, growing with an offset or a shift; the MMD^2
permutation test and bootstrap tell a real shift from the estimator's noise."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.augment import metrics
from motionlog.schemas.errors import MotionlogError


def smooth_motion(rng: np.random.Generator, frames: int = 80, dim: int = 12) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, frames)[:, None]
    return np.sin(t * rng.uniform(0.5, 2.0, dim) + rng.uniform(0, 6, dim)) * rng.uniform(
        0.5, 1.5, dim
    )


def brute_dtw(a: np.ndarray, b: np.ndarray) -> float:
    n, m = len(a), len(b)
    d = np.full((n + 1, m + 1), np.inf)
    d[0, 0] = 0.0
    for i in range(n):
        for j in range(m):
            c = np.linalg.norm(a[i] - b[j])
            d[i + 1, j + 1] = c + min(d[i, j], d[i, j + 1], d[i + 1, j])
    return d[n, m] / n


def test_dtw_self_is_zero_and_grows_with_offset():
    rng = np.random.default_rng(0)
    x = smooth_motion(rng)
    assert metrics.dtw_distance(x, x) == 0.0
    dists = [metrics.dtw_distance(x, x + off) for off in (0.01, 0.1, 0.5, 2.0)]
    assert all(d > 0 for d in dists)
    assert np.all(np.diff(dists) > 0)
    # a constant offset c on every one of d features moves every frame by c * sqrt(d)
    assert dists[-1] == pytest.approx(2.0 * np.sqrt(x.shape[1]), rel=1e-9)


def test_dtw_matches_the_textbook_recurrence_and_warps_time():
    rng = np.random.default_rng(1)
    a, b = smooth_motion(rng, 30, 4), smooth_motion(rng, 45, 4)
    assert metrics.dtw_distance(a, b) == pytest.approx(brute_dtw(a, b), rel=1e-12)
    batch = metrics.dtw_batch(a, [b, a, b[:10]])
    assert batch == pytest.approx([brute_dtw(a, b), 0.0, brute_dtw(a, b[:10])], rel=1e-12)
    # the same motion played at another speed is far closer under DTW than frame by frame
    slow = metrics.resample(a, 60)
    assert metrics.dtw_distance(a, slow) < 0.2 * np.linalg.norm(a - a[::-1], axis=1).mean()


def test_min_dtw_finds_the_closest_generated_motion():
    rng = np.random.default_rng(2)
    test = [smooth_motion(rng) for _ in range(3)]
    far = [m + 3.0 for m in test]
    assert metrics.min_dtw(test, far + test[:1]) < metrics.min_dtw(test, far)
    assert metrics.min_dtw(test, test) == 0.0


def test_mmd_near_zero_for_one_distribution_and_grows_with_shift():
    rng = np.random.default_rng(3)
    base = [smooth_motion(rng, 40, 6) for _ in range(60)]
    other = [smooth_motion(rng, 40, 6) for _ in range(60)]
    h2 = metrics.median_bandwidth(metrics.flatten_set(base + other))
    same = metrics.mmd(base, other, h2=h2)
    shifted = [metrics.mmd(base, [m + s for m in other], h2=h2) for s in (0.1, 0.3, 1.0)]
    assert abs(same) < 0.02
    assert shifted[0] > same
    assert np.all(np.diff(shifted) > 0)
    assert shifted[-1] > 20 * max(abs(same), 1e-3)
    # the median heuristic (no bandwidth given) agrees on the ordering
    assert metrics.mmd(base, [m + 1.0 for m in other]) > metrics.mmd(base, other)


def test_mmd_permutation_test_and_bootstrap_separate_a_shift_from_noise():
    rng = np.random.default_rng(5)

    def motions(n: int) -> np.ndarray:
        return metrics.flatten_set([smooth_motion(rng, 40, 6) for _ in range(n)])

    # the benchmark's sizes: 14 test motions against 60 generated ones; under "one
    # distribution" the p-values are spread over (0, 1], with a shift they are tiny
    p_same, p_shift = [], []
    for _ in range(20):
        test, same = motions(14), motions(60)
        h2 = metrics.median_bandwidth(test, same)
        value, p = metrics.mmd2_test(test, same, h2, 300, rng=0)
        assert value == metrics.mmd2_vectors(test, same, h2)
        p_same.append(p)
        p_shift.append(metrics.mmd2_test(test, same + 0.5, h2, 300, rng=0)[1])
    assert np.mean(np.array(p_same) < 0.05) <= 0.2 and np.median(p_same) > 0.2
    assert max(p_shift) < 0.01
    null = metrics.mmd2_permutation_null(test, same, h2, 500, rng=0)
    assert abs(np.mean(null)) < 0.01 and np.std(null) > 0  # re-splits centre on 0
    boot = metrics.mmd2_bootstrap(test, [same, same + 0.5], h2, 1000, rng=0)
    assert boot.shape == (1000, 2)
    lo, hi = np.percentile(boot, [2.5, 97.5], axis=0)
    shift_value = metrics.mmd2_vectors(test, same + 0.5, h2)
    assert lo[0] < value < hi[0]
    assert lo[1] < shift_value < hi[1] and lo[1] > hi[0] > 0 > lo[0]
    # paired: the difference of the two columns is positive in (almost) every resample
    assert np.percentile(boot[:, 1] - boot[:, 0], 2.5) > 0


def test_metrics_reject_empty_or_mismatched_sets():
    x = np.zeros((10, 3))
    with pytest.raises(MotionlogError, match="non-empty"):
        metrics.min_dtw([], [x])
    with pytest.raises(MotionlogError, match="feature counts"):
        metrics.dtw_distance(x, np.zeros((10, 4)))
    with pytest.raises(MotionlogError, match="at least 2"):
        metrics.mmd([x], [x, x])
