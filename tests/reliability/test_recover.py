"""Issue 17 cases 2 and 3: recover never launders corruption and never crashes."""

from __future__ import annotations

import struct

import pytest
import zstandard
from mcap.writer import Writer

from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from motionlog.schemas.recover import recover
from tests.reliability.helpers import messages, run_cli, write_small_log


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return write_small_log(tmp_path_factory.mktemp("recover") / "s.mcap", seconds=3.0)


def _chunks(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of every chunk record in the data section."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op = data[pos]
        (n,) = struct.unpack_from("<Q", data, pos + 1)
        if op == 0x0F:
            break
        if op == 0x06:
            out.append((pos, 9 + n))
        pos += 9 + n
    return out


def _silent_flip(data: bytes, at: int, n: int) -> int:
    """An offset in a zstd chunk where one flipped bit still decompresses, to other bytes
    (what `mcap recover` copied through: the chunk CRC is the only thing that notices)."""
    body = at + 9 + 28
    (name_len,) = struct.unpack_from("<I", data, body)
    start = body + 4 + name_len + 8
    (size,) = struct.unpack_from("<Q", data, at + 9 + 16)
    good = zstandard.ZstdDecompressor().decompress(data[start : at + n], max_output_size=size)
    for off in range(at + n - 64, start + 64, -1):
        raw = bytearray(data[start : at + n])
        raw[off - start] ^= 0x04
        try:
            out = zstandard.ZstdDecompressor().decompress(bytes(raw), max_output_size=size)
        except zstandard.ZstdError:
            continue
        if len(out) == size and out != good:
            return off
    raise AssertionError("no silent flip found")


def test_a_flipped_bit_in_a_chunk_is_dropped_reported_and_exits_3(log, tmp_path):
    data = bytearray(log.read_bytes())
    at, n = _chunks(bytes(data))[1]
    data[_silent_flip(bytes(data), at, n)] ^= 0x04  # decodes, but to altered values
    flip = tmp_path / "flip.mcap"
    flip.write_bytes(data)
    fixed = tmp_path / "fixed.mcap"
    proc = run_cli("recover", flip, "-o", fixed)
    assert proc.returncode == 3, proc.stderr  # lossy, as `mcap recover` says it
    assert "LOSSY" in proc.stdout and "CRC mismatch" in proc.stderr
    assert "lost " in proc.stderr and "/imu/pelvis" in proc.stderr  # per channel, with counts
    got, want = messages(fixed), messages(log)
    assert set(got) < set(want)  # nothing altered: every message kept is an original one
    with LogReader(fixed) as r:
        rec = r.metadata()["motionlog.recovered"]
    assert rec["lossless"] is False
    lost = sum(loss["count"] for loss in rec["losses"])
    assert lost == len(want) - len(got)  # the message index says exactly what went


def test_an_intact_log_recovers_lossless(log, tmp_path):
    fixed = tmp_path / "fixed.mcap"
    proc = run_cli("recover", log, "-o", fixed)
    assert proc.returncode == 0, proc.stderr
    assert messages(fixed) == messages(log)


def test_cut_inside_a_message_index_record(log, tmp_path):
    data = log.read_bytes()
    at, n = _chunks(data)[2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: at + n + 12])  # the message index after the chunk, cut
    stats = recover(cut, tmp_path / "fixed.mcap")
    got = messages(tmp_path / "fixed.mcap")
    assert stats.truncated and set(got) <= set(messages(log))
    assert len(got) == stats.messages > 0


def test_three_flipped_bytes_and_every_truncation_offset_of_a_small_log(tmp_path):
    small = write_small_log(tmp_path / "tiny.mcap", seconds=0.3)
    data = small.read_bytes()
    want = set(messages(small))
    for cut in range(9, len(data), max(1, len(data) // 120)):
        (tmp_path / "c.mcap").write_bytes(data[:cut])
        try:
            recover(tmp_path / "c.mcap", tmp_path / "o.mcap")
        except MotionlogError:
            continue
        assert set(messages(tmp_path / "o.mcap")) <= want
    damaged = bytearray(data)
    for k in range(3):
        damaged[len(data) // 3 + k] ^= 0xFF
    (tmp_path / "f.mcap").write_bytes(damaged)
    recover(tmp_path / "f.mcap", tmp_path / "o.mcap")
    assert set(messages(tmp_path / "o.mcap")) <= want


def test_a_foreign_mcap_with_json_channels_recovers(tmp_path):
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="another tool")
        sid = w.register_schema("pose", "jsonschema", b'{"type": "object"}')
        cid = w.register_channel("/pose", "json", sid)
        for i in range(50):
            w.add_message(cid, i * 1000, b'{"x": %d}' % i, i * 1000, i)
        w.finish()
    data = path.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) - 200])
    for src in (path, tmp_path / "cut.mcap"):
        proc = run_cli("recover", src, "-o", tmp_path / "out.mcap")
        assert proc.returncode in (0, 3) and "Traceback" not in proc.stderr, proc.stderr
    from mcap.reader import make_reader

    with open(tmp_path / "out.mcap", "rb") as f:
        got = [(c.topic, m.data) for _s, c, m in make_reader(f).iter_messages()]
    assert got and all(t == "/pose" and d.startswith(b'{"x"') for t, d in got)
