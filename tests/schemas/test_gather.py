"""Payload segments of the replay's hot path: compiled and Python give the same bytes."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.schemas import gather as gathermod
from motionlog.schemas.chunks import ChunkColumns


def _segments(seed: int = 0, n: int = 500):
    rng = np.random.default_rng(seed)
    buf = rng.integers(0, 256, 20_000, dtype=np.uint8).tobytes()
    sizes = rng.integers(0, 60, n)
    starts = rng.integers(0, len(buf) - 60, n)
    return buf, starts, sizes


def test_extension_is_built():
    # the test extras install with a compiler at hand (README); the fallback is tested below
    assert gathermod.COMPILED


def _sliced(buf, starts, sizes):
    return [buf[a : a + k] for a, k in zip(starts.tolist(), sizes.tolist(), strict=True)]


@pytest.mark.parametrize("compiled", [True, False])
def test_joined_equals_slicing(monkeypatch, compiled):
    if not compiled:
        monkeypatch.setattr(gathermod, "_compiled", None)
    buf, starts, sizes = _segments()
    one = gathermod.Segments.of(buf, starts, sizes)
    assert one.split() == _sliced(buf, starts, sizes)
    assert one.joined() == b"".join(_sliced(buf, starts, sizes))
    buf2, starts2, sizes2 = _segments(1)
    two = gathermod.Segments.concat([one, gathermod.Segments.of(buf2, starts2, sizes2)])
    want = _sliced(buf, starts, sizes) + _sliced(buf2, starts2, sizes2)
    order = np.random.default_rng(2).permutation(len(two))
    assert list(two[order]) == [want[i] for i in order.tolist()]
    assert two[order].joined() == b"".join(want[i] for i in order.tolist())
    assert one[:0].joined() == b""


@pytest.mark.parametrize("compiled", [True, False])
def test_segments_outside_their_buffer_are_refused(monkeypatch, compiled):
    if not compiled:
        monkeypatch.setattr(gathermod, "_compiled", None)
    buf = bytes(100)
    for starts, sizes in (([90], [11]), ([-1], [2]), ([0], [-1])):
        with pytest.raises(ValueError):
            gathermod.Segments.of(buf, np.array(starts), np.array(sizes)).joined()
    with pytest.raises(ValueError):  # a header too few
        gathermod.Segments.of(buf, np.array([0, 1]), np.array([1, 1])).records(b"ab", 2)


def test_chunk_columns_from_segments_match_a_list():
    """concat, take and payloads give the same messages whether the payloads are segments of
    one buffer (as the reader makes them) or a list."""
    parts_buf, parts_list = [], []
    for seed in range(3):
        buf, starts, sizes = _segments(seed, 200)
        cols = [np.arange(200, dtype=np.int64) * 3 + seed, np.arange(200) % 4,
                np.arange(200), np.arange(200) + 7]  # fmt: skip
        parts_buf.append(ChunkColumns(*cols, segments=gathermod.Segments.of(buf, starts, sizes)))
        parts_list.append(ChunkColumns(*cols, _sliced(buf, starts, sizes)))
    a, b = ChunkColumns.concat(parts_buf), ChunkColumns.concat(parts_list)
    assert a.segments is not None and b.segments is None
    order = np.argsort(a.log_time, kind="stable")
    a, b = a.take(order), b.take(order)
    assert a.rows() == b.rows()
    sel = np.flatnonzero(a.channel == 2)
    got, want = a.payloads(sel), b.payloads(sel)
    assert got[0] == want[0] and np.array_equal(got[1], want[1])
    mixed = ChunkColumns.concat([parts_buf[0], parts_list[1]])
    assert mixed.data == parts_list[0].data + parts_list[1].data
    with pytest.raises(ValueError):
        ChunkColumns(*cols)


@pytest.mark.parametrize("compiled", [True, False])
def test_segment_store_hands_back_messages_across_samples(monkeypatch, compiled):
    """Numbers from several samples (and a single message), released interleaved, come
    back as those payloads; MCAP-style records interleave headers and payloads; a sample
    is let go once its last message is taken."""
    if not compiled:
        monkeypatch.setattr(gathermod, "_compiled", None)
    store = gathermod.SegmentStore()
    want: dict[int, bytes] = {}
    for seed in range(3):
        buf, starts, sizes = _segments(seed, 50)
        for k, p in zip(store.add(buf, starts, sizes), _sliced(buf, starts, sizes), strict=True):
            want[k] = p
    one = store.add_one(b"single")
    want[one] = b"single"
    numbers = list(want)
    rng = np.random.default_rng(1)
    first = [numbers[i] for i in rng.permutation(len(numbers))[:90].tolist()]
    segs = store.take(first)
    assert list(segs) == [want[k] for k in first]
    assert np.array_equal(segs.sizes, [len(want[k]) for k in first])
    heads = bytes(range(len(first))) * 3  # 3-byte headers
    recs = segs[2:7].records(heads[6:21], 3)
    assert recs == b"".join(heads[6 + 3 * i : 9 + 3 * i] + want[k] for i, k in
                            enumerate(first[2:7]))  # fmt: skip
    rest = [k for k in numbers if k not in set(first)]
    assert list(store.take(rest)) == [want[k] for k in rest]
    assert len(store) == 0
    with pytest.raises(KeyError):
        store.take(first[:1])
