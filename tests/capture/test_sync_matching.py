"""Stamp matching: large offsets, missed and spurious stamps, periodic ambiguity."""

from __future__ import annotations

import numpy as np

from motionlog.capture.sync.matching import match_stamps

NS = 1_000_000_000


def _stamps(n: int, rng: np.random.Generator) -> np.ndarray:
    gaps = rng.uniform(3.0, 9.0, n)  # stamps come at irregular intervals (walks vary)
    return np.rint(np.cumsum(gaps) * NS).astype(np.int64) + 100 * NS


def test_matches_through_a_30s_offset_with_missed_and_spurious_stamps():
    rng = np.random.default_rng(0)
    ref = _stamps(20, rng)
    dev = ref - np.int64(31.7 * NS) + rng.normal(0, 2e6, len(ref)).astype(np.int64)
    dev = np.delete(dev, [4, 11])  # the device missed two stamps
    dev = np.sort(np.append(dev, [dev[6] + 2 * NS, dev[15] + 1 * NS]))  # and saw two spikes
    m = match_stamps(ref, dev, max_offset_s=60)
    assert len(m.device_index) == 18
    pairs = dict(zip(m.device_index.tolist(), m.reference_index.tolist(), strict=True))
    for k, r in pairs.items():
        assert abs(int(ref[r]) - int(dev[k]) - 31.7 * NS) < 10e6
    assert abs(m.offset_ns - 31.7 * NS) < 20e6
    assert not m.ambiguous


def test_drift_over_ten_minutes_is_followed():
    rng = np.random.default_rng(1)
    ref = _stamps(80, rng)
    t = (ref - ref[0]).astype(np.float64)
    dev = ref + np.rint(0.5e9 + 200e-6 * t).astype(np.int64)  # 200 ppm: 0.12 s over 600 s
    m = match_stamps(ref, dev)
    assert len(m.device_index) == 80
    assert np.array_equal(m.device_index, m.reference_index)


def test_nothing_to_match():
    ref = np.array([1, 2, 3], dtype=np.int64) * NS
    m = match_stamps(ref, np.zeros(0, np.int64))
    assert len(m.device_index) == 0
    m = match_stamps(ref, ref + 500 * NS, max_offset_s=60)  # beyond the search range
    assert len(m.device_index) == 0


def test_periodic_stamps_are_flagged_ambiguous():
    ref = np.arange(10, dtype=np.int64) * 5 * NS + 50 * NS
    dev = ref[2:8] + 3 * NS  # 6 stamps, regular spacing: shifts of +-5 s fit as well
    m = match_stamps(ref, dev)
    assert m.ambiguous
    # without any other information the smallest correction wins
    assert abs(m.offset_ns + 3 * NS) < 1e6 or abs(m.offset_ns - 2 * NS) < 1e6
