"""Recording throughput: our write path vs the raw mcap Writer, and end-to-end recording.

1. Write path: the same already-encoded 200 B messages through ``LogWriter.write`` and through
   ``mcap.writer.Writer.add_message`` (zstd, 1 MiB chunks), ratio measured in this run.
2. End to end: a simulated session (default 10 min) generated, encoded and written, with and
   without video, as a multiple of real time.
3. Encode/decode µs per message type (bench/codec.py).

    python bench/record.py [--messages 200000] [--minutes 10] [--json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from motionlog.capture.recorder import record_session
from motionlog.schemas.log import LogWriter

TOPICS = [f"/imu/bench_{i}" for i in range(9)]


def _payloads(n: int) -> tuple[list[bytes], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    blobs = [rng.bytes(200) for _ in range(256)]
    payloads = [blobs[i % 256] for i in range(n)]
    log_time = 1_767_225_600_000_000_000 + np.arange(n, dtype=np.int64) * 1_111_111  # 900 msg/s
    channel = np.arange(n) % len(TOPICS)
    return payloads, log_time, channel


def raw_writer(path: Path, payloads, log_time, channel) -> float:
    t = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", b"")
        cids = [w.register_channel(tp, "cdr", sid) for tp in TOPICS]
        seq = 0
        for data, lt, ch in zip(payloads, log_time.tolist(), channel.tolist(), strict=True):
            w.add_message(cids[ch], lt, data, lt, seq)
            seq += 1
        w.finish()
    return time.perf_counter() - t


def our_writer(path: Path, payloads, log_time, channel) -> float:
    t = time.perf_counter()
    with LogWriter(path) as w:
        cids = [w.add_channel(tp, "sensor_msgs/msg/Imu") for tp in TOPICS]
        for data, lt, ch in zip(payloads, log_time.tolist(), channel.tolist(), strict=True):
            w.write(cids[ch], lt, lt, data)
    return time.perf_counter() - t


def end_to_end(path: Path, minutes: float, video: bool) -> dict:
    from motionlog.capture.sim import simulate

    t = time.perf_counter()
    session = simulate(minutes * 60, seed=7, video=video)
    sim_s = time.perf_counter() - t
    stats = record_session(session, path, progress=False)
    wall = time.perf_counter() - t
    return {
        "seconds_recorded": minutes * 60,
        "wall_s": round(wall, 2),
        "simulate_s": round(sim_s, 2),
        "x_real_time": round(minutes * 60 / wall, 1),
        "messages_per_s": round(stats.messages / wall),
        "mb_per_s": round(path.stat().st_size / 1e6 / wall, 2),
        "file_mb": round(path.stat().st_size / 1e6, 1),
    }


def codec_figures() -> dict:
    spec = importlib.util.spec_from_file_location("codec", Path(__file__).with_name("codec.py"))
    codec = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(codec)
    return codec.run(2000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict = {}
    payloads, log_time, channel = _payloads(args.messages)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        raw = min(raw_writer(tmp / "raw.mcap", payloads, log_time, channel) for _ in range(2))
        ours = min(our_writer(tmp / "ours.mcap", payloads, log_time, channel) for _ in range(2))
        mb = args.messages * 200 / 1e6
        out["write_path"] = {
            "raw_writer_msgs_per_s": round(args.messages / raw),
            "motionlog_msgs_per_s": round(args.messages / ours),
            "raw_writer_mb_per_s": round(mb / raw, 1),
            "motionlog_mb_per_s": round(mb / ours, 1),
            "ratio": round(raw / ours, 3),
        }
        w = out["write_path"]
        print(f"write path, {args.messages} x 200 B pre-encoded messages, zstd:")
        for name, key in (("raw mcap Writer", "raw_writer"), ("motionlog writer", "motionlog")):
            print(f"  {name:17} {w[key + '_msgs_per_s']:>9} msg/s {w[key + '_mb_per_s']:>6} MB/s")
        print(f"  ratio {w['ratio']:.2f} (goal >= 0.8)")
        for video in (False, True):
            key = "end_to_end_video" if video else "end_to_end_no_video"
            out[key] = e = end_to_end(tmp / f"{key}.mcap", args.minutes, video)
            goal = 10 if video else 40
            print(
                f"{args.minutes:g} min simulated session {'with' if video else 'without'} video: "
                f"{e['wall_s']} s ({e['x_real_time']}x real time, goal >= {goal}x; simulate "
                f"{e['simulate_s']} s), {e['messages_per_s']} msg/s, {e['file_mb']} MB"
            )
    out["codec_us"] = codec_figures()
    for label, r in out["codec_us"].items():
        print(
            f"{label:15} encode {r['fixed_layout_encode_us']:.2f} µs (fixed layout) / "
            f"{r['rosbags_encode_us']:.1f} µs (rosbags); decode {r['fixed_layout_decode_us']:.2f}"
            f" / {r['rosbags_decode_us']:.1f} µs"
        )
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
