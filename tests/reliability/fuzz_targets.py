"""Fuzz targets shared by the bounded CI suite (test_fuzz.py) and the long run (bench/fuzz.py).

Each target takes an original input plus mutations (a cut offset, flipped bytes) and checks
the one promise that holds for *any* input: the code raises nothing but
:class:`MotionlogError`, and whatever it emits is consistent (``recover`` keeps only
original messages; an import yields finite times). A violation raises ``AssertionError`` or
the unexpected exception itself, which hypothesis then shrinks.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError

Mutation = tuple[int | None, list[tuple[int, int]]]  # cut offset (None: none), (offset, xor)


def mutate(data: bytes, cut: int | None, flips: list[tuple[int, int]]) -> bytes:
    """``data`` cut at ``cut`` (mod its length) with bytes XOR-ed at ``flips``."""
    buf = bytearray(data)
    for off, mask in flips:
        if buf:
            buf[off % len(buf)] ^= mask or 1
    if cut is not None and buf:
        buf = buf[: cut % (len(buf) + 1)]
    return bytes(buf)


@dataclass
class Target:
    """One fuzzed entry point: a seed input and a check run on each mutated copy."""

    name: str
    seed: Callable[[Path], bytes]
    check: Callable[[bytes, Path, bytes], None]  # (mutated, work folder, original)
    suffix: str = ""


# -- MCAP: the reader and recover ------------------------------------------------------------
def _small_log(work: Path) -> bytes:
    from motionlog.capture.recorder import record_session
    from tests.conftest import small_session

    path = work / "seed.mcap"
    if not path.exists():
        record_session(small_session(0.4), path, progress=False)
    return path.read_bytes()


_ORIGINAL: dict[bytes, set] = {}


def _messages_of(data: bytes, work: Path) -> set:
    key = data[:64] + len(data).to_bytes(8, "little")
    if key not in _ORIGINAL:
        from motionlog.schemas.log import LogReader

        path = work / "orig.mcap"
        path.write_bytes(data)
        with LogReader(path) as log:
            _ORIGINAL[key] = {(m.topic, m.log_time, m.sequence, m.data) for m in log.raw_messages()}
    return _ORIGINAL[key]


def check_recover(data: bytes, work: Path, original: bytes) -> None:
    """recover: only MotionlogError; every kept message is an original; lossless => all."""
    from motionlog.schemas.log import LogReader
    from motionlog.schemas.recover import recover

    src, dst = work / "in.mcap", work / "out.mcap"
    src.write_bytes(data)
    dst.unlink(missing_ok=True)
    try:
        stats = recover(src, dst)
    except MotionlogError:
        assert not dst.exists()
        return
    want = _messages_of(original, work)
    with LogReader(dst) as log:
        got = {(m.topic, m.log_time, m.sequence, m.data) for m in log.raw_messages()}
    assert got <= want, "recover emitted a message that is not in the original"
    if stats.lossless and data == original:
        assert got == want


def check_reader(data: bytes, work: Path, original: bytes) -> None:
    """LogReader: opening, listing, reading every channel: only MotionlogError."""
    from motionlog.schemas.log import LogReader

    src = work / "read.mcap"
    src.write_bytes(data)
    try:
        with LogReader(src) as log:
            log.metadata()
            log.attachments()
            for topic in log.topics:
                log.channel(topic)
            for _m in log.raw_messages():
                pass
    except MotionlogError:
        pass


# -- importers ----------------------------------------------------------------------------------
def _text_seed(text: str) -> Callable[[Path], bytes]:
    return lambda _work: text.encode()


def _trc_text() -> str:
    rows = "".join(
        f"{i + 1}\t{i / 60:.4f}\t{0.1 + i * 1e-3:.4f}\t1.0\t0.2\t-0.1\t1.0\t{0.2 + i * 1e-3:.4f}\n"
        for i in range(12)
    )
    return (
        "PathFileType\t4\t(X/Y/Z)\twalk.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames\n60\t60\t12\t2\tm\t60\t1\t12\nFrame#\tTime\tLASI\t\t\tRASI\t\t\n"
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n" + rows
    )


def _c3d_seed(work: Path) -> bytes:
    path = work / "seed.c3d"
    if not path.exists():
        import ezc3d

        rng = np.random.default_rng(2)
        c = ezc3d.c3d()
        c["parameters"]["POINT"]["RATE"]["value"] = [50]
        c["parameters"]["POINT"]["LABELS"]["value"] = ("LHEE", "RHEE")
        c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
        pts = rng.uniform(0, 1000, size=(4, 2, 20))
        pts[3] = 1
        c["data"]["points"] = pts
        c.write(str(path))
    return path.read_bytes()


def _xdf_seed(_work: Path) -> bytes:
    from tests.conftest import SHARED_DATA

    path = SHARED_DATA / "xdf" / "minimal.xdf"
    return path.read_bytes() if path.exists() else b""


def _importer(suffix: str, mapping: str | None = None):
    def check(data: bytes, work: Path, original: bytes) -> None:
        from motionlog.capture.importers import import_files

        path = work / f"in{suffix}"
        path.write_bytes(data)
        map_path = None
        if mapping is not None:
            map_path = work / "map.toml"
            map_path.write_text(mapping)
        try:
            session = import_files([path], None, map_path, "cm")
        except MotionlogError:
            return
        for s in session.streams:
            for t in (s.host_time, s.device_time):
                assert np.asarray(t).dtype.kind in "iu", f"{s.topic}: times not integer ns"
            if "visible" in s.columns and "positions" in s.columns:
                pos = np.asarray(s.columns["positions"], float).reshape(len(s), -1, 3)
                vis = np.asarray(s.columns["visible"], bool)
                assert np.isfinite(pos[vis]).all(), f"{s.topic}: a visible marker is not finite"

    return check


# -- the bus attachment parser and the collector's guard ---------------------------------------
def check_attachment(data: bytes, work: Path, original: bytes) -> None:
    """parse_stamp and SampleGuard.check: any bytes give a stamp or a reason, nothing else."""
    from motionlog.schemas.bus_guard import SampleGuard, parse_stamp

    parse_stamp(data)
    guard = SampleGuard(["/imu/pelvis"])
    for att in (data, data[:25], None):
        checked = guard.check("/imu/pelvis", att, data[25:])
        assert checked is None or len(checked[0]) == 4
    assert guard.check("/not/ours", data[:25], data) is None


def _stamp_seed(_work: Path) -> bytes:
    from motionlog.schemas.bus import STAMP

    return STAMP.pack(1_000_000_000, 5, 7, 0) + b"\x00\x01\x00\x00" + bytes(range(40))


def targets() -> list[Target]:
    from tests.capture.test_import_bvh import SMALL
    from tests.capture.test_import_csv_video import XSENS, XSENS_MAP

    return [
        Target("recover", _small_log, check_recover),
        Target("mcap_reader", _small_log, check_reader),
        Target("bvh", _text_seed(SMALL), _importer(".bvh")),
        Target("trc", _text_seed(_trc_text()), _importer(".trc")),
        Target("csv", _text_seed(XSENS), _importer(".csv", XSENS_MAP)),
        Target("c3d", _c3d_seed, _importer(".c3d")),
        Target("xdf", _xdf_seed, _importer(".xdf")),
        Target("bus_attachment", _stamp_seed, check_attachment),
    ]


def work_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="motionlog-fuzz-"))
