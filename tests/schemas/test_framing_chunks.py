"""Batched bus framing and the chunk-level write path (real MCAP files, mcap's reader)."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader

from motionlog.schemas import catalogue as c
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.framing import pack_records, unpack_records
from motionlog.schemas.log import LogReader, LogWriter, check_zstd_level
from motionlog.schemas.types import encode


def test_batch_framing_round_trip_and_bad_payloads():
    items = [(10, 5, 0, b"abc"), (-3, 2**62, 7, b""), (11, 6, 1, bytes(range(256)))]
    recs = unpack_records(pack_records(items))
    assert recs.rows() == items
    assert recs.sizes.tolist() == [3, 0, 256]
    assert recs.first_bytes.tolist() == [[97, 98], [0, 0], [0, 1]]  # 0 past a payload's end
    assert unpack_records(pack_records([])).rows() == []
    raw = pack_records(items)
    with pytest.raises(ValueError, match="payloads take 259 bytes, the sample has 258"):
        unpack_records(raw[:-1])
    with pytest.raises(ValueError, match="truncated batch: 3 headers"):
        unpack_records(raw[:10])
    with pytest.raises(ValueError, match="no count"):
        unpack_records(b"\x01")


def _messages(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    t = 1_000_000_000
    for _ in range(n):
        t += int(rng.integers(0, 9_000_000))
        topic = ("/imu/pelvis", "/imu/left_foot", "/insole/left")[int(rng.integers(3))]
        ty = c.INSOLE if topic == "/insole/left" else c.IMU
        row = {"stamp": t, "linear_acceleration": rng.normal(size=3)}
        if ty == c.INSOLE:
            row = {"stamp": t, "pressures": rng.random(8).astype(np.float32),
                   "cell_names": list(c.INSOLE_CELLS)}  # fmt: skip
        out.append((topic, ty, t, t - 5, encode(build(ty, row), ty)))
    return out


def _write(path, msgs, sizes, zstd_level=None):
    with LogWriter(path, flush_interval_s=float("inf"), chunk_size=20_000,
                   zstd_level=zstd_level) as w:  # fmt: skip
        ids = {}
        for topic, ty, *_ in msgs:
            if topic not in ids:
                ids[topic] = w.add_channel(topic, ty)
        i = 0
        for k in sizes:
            part = msgs[i : i + k]
            i += k
            if k == 1 and part:
                topic, _ty, lt, pt, d = part[0]
                w.write(ids[topic], lt, pt, d)
            elif part:
                w.write_batch([ids[m[0]] for m in part], [m[2] for m in part],
                              [m[3] for m in part], [m[4] for m in part])  # fmt: skip


def test_write_batch_gives_the_same_file_as_write(tmp_path):
    msgs = _messages(3000)
    ref = tmp_path / "one.mcap"
    _write(ref, msgs, [1] * len(msgs))
    rng = np.random.default_rng(1)
    for k in range(3):
        out = tmp_path / f"batch{k}.mcap"
        _write(out, msgs, rng.choice([1, 2, 7, 300, 4096], size=len(msgs)).tolist())
        assert out.read_bytes() == ref.read_bytes()
    with open(ref, "rb") as f:  # the mcap library reads it, CRCs checked
        reader = make_reader(f, validate_crcs=True)
        got = [(ch.topic, m.log_time, m.data) for _s, ch, m in reader.iter_messages()]
        summary = reader.get_summary()
    assert got == [(m[0], m[2], m[4]) for m in msgs]
    spans = [ci.message_end_time - ci.message_start_time for ci in summary.chunk_indexes]
    assert len(spans) > 3 and max(spans) < 1_000_000_000  # the <= 1 s chunk bound
    with LogReader(ref) as r:  # and our own fast reader
        assert r.channel("/imu/pelvis").log_time.tolist() == [
            m[2] for m in msgs if m[0] == "/imu/pelvis"
        ]


def test_a_killed_writer_keeps_its_closed_chunks(tmp_path):
    """Crash safety: each closed chunk is on disk; recover rewrites them into a valid log."""
    from motionlog.schemas.recover import recover

    msgs = _messages(2000)
    path = tmp_path / "killed.mcap"
    w = LogWriter(path, atomic=False, flush_interval_s=float("inf"), chunk_size=20_000)
    ids = {t: w.add_channel(t, ty) for t, ty, *_ in msgs}
    w.write_batch([ids[m[0]] for m in msgs], [m[2] for m in msgs], [m[3] for m in msgs],
                  [m[4] for m in msgs])  # fmt: skip
    w._file.flush()  # what a killed process leaves: no summary, the open chunk lost
    fixed = tmp_path / "fixed.mcap"
    recover(path, fixed)
    with LogReader(fixed) as r:
        n = r.message_count
    assert 0 < n < len(msgs) and n >= len(msgs) - 200  # at most the open chunk is lost


def test_zstd_level_of_the_output_changes_only_the_compressed_bytes(tmp_path):
    """``LogWriter(zstd_level=N)`` (replay outputs: level 1): at mcap's own level 3 the very
    same file as mcap's writer; at 1 the same messages, chunks and CRCs, read back by the
    mcap library and our fast reader."""
    msgs = _messages(3000)
    ref, same, fast = tmp_path / "ref.mcap", tmp_path / "l3.mcap", tmp_path / "l1.mcap"
    _write(ref, msgs, [300] * len(msgs))
    _write(same, msgs, [300] * len(msgs), zstd_level=3)
    _write(fast, msgs, [300] * len(msgs), zstd_level=1)
    assert same.read_bytes() == ref.read_bytes()
    assert fast.read_bytes() != ref.read_bytes()
    want = [(m[0], m[2], m[4]) for m in msgs]
    for path in (ref, fast):
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            got = [(ch.topic, m.log_time, m.data) for _s, ch, m in reader.iter_messages()]
            chunks = [(c.message_start_time, c.uncompressed_size, c.compression)
                      for c in reader.get_summary().chunk_indexes]  # fmt: skip
        assert got == want
        if path == ref:
            ref_chunks = chunks
    assert chunks == ref_chunks  # the same chunk boundaries and contents, zstd both
    with LogReader(fast) as r:
        assert [(m.topic, m.log_time, m.data) for m in r.raw_messages(log_time_order=True)] == (
            sorted(want, key=lambda m: m[1])
        )
    with pytest.raises(MotionlogError, match="--zstd-level must be -7..22, got 40"):
        check_zstd_level("replay", 40)
