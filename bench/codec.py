"""CDR encode + decode cost per message: rosbags vs mcap-ros2-support vs our fixed layout.

This is how the CDR library was chosen (README, "Choosing the CDR library"). Prints a
table in microseconds per message; ``--json`` ends with one JSON object.

    python bench/codec.py [--n 5000] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from motionlog.schemas import catalogue as c
from motionlog.schemas.columns import build
from motionlog.schemas.layout import decode_fixed, encode_fixed
from motionlog.schemas.types import decode, encode, schema_text


def cases(n: int, rng: np.random.Generator) -> dict[str, tuple[str, list[dict]]]:
    stamps = 1_767_225_600_000_000_000 + np.arange(n) * 10_000_000
    markers = [f"M{i:02d}" for i in range(35)]
    return {
        "Imu": (c.IMU, [{"stamp": int(s), "frame_id": "pelvis_imu",
                         "linear_acceleration": rng.normal(size=3),
                         "angular_velocity": rng.normal(size=3),
                         "orientation": (0.0, 0.0, 0.0, 1.0)} for s in stamps]),
        "JointState(22)": (c.JOINT_STATE, [{"stamp": int(s), "name": list(c.GLOVE_JOINTS),
                                            "position": rng.normal(size=22)} for s in stamps]),
        "MarkerSet(35)": (c.MARKERS, [{"stamp": int(s), "names": markers,
                                       "positions": rng.normal(size=105),
                                       "visible": rng.random(35) > 0.05} for s in stamps]),
    }  # fmt: skip


def _ros2_dict(msg) -> dict:
    """A message object as the nested dict of plain lists that mcap_ros2's encoder wants."""
    out = {}
    for k in msg.__dataclass_fields__:
        if k == "__msgtype__":
            continue
        v = getattr(msg, k)
        if hasattr(v, "__dataclass_fields__"):
            out[k] = _ros2_dict(v)
        elif isinstance(v, np.ndarray):
            out[k] = v.tolist()
        else:
            out[k] = v
    return out


def per_message_us(fn, items) -> float:
    t = time.perf_counter()
    for x in items:
        fn(x)
    return (time.perf_counter() - t) / len(items) * 1e6


def run(n: int) -> dict:
    rng = np.random.default_rng(0)
    out = {}
    for label, (typename, rows) in cases(n, rng).items():
        msgs = [build(typename, r) for r in rows]
        payloads = [encode(m, typename) for m in msgs]
        ros2_enc = serialize_dynamic(typename, schema_text(typename))[typename]
        ros2_dec = generate_dynamic(typename, schema_text(typename))[typename]
        dicts = [_ros2_dict(m) for m in msgs]
        assert bytes(ros2_enc(dicts[0])) == payloads[0], "libraries disagree on the bytes"
        cols = {k: np.asarray([r[k] for r in rows]) for k in rows[0] if k not in
                ("frame_id", "name", "names")}  # fmt: skip
        t = time.perf_counter()
        fixed = encode_fixed(payloads[0], typename, cols, n)
        fixed_enc = (time.perf_counter() - t) / n * 1e6
        assert [bytes(p) for p in fixed[:10]] == payloads[:10]
        t = time.perf_counter()
        decode_fixed(payloads, typename)
        fixed_dec = (time.perf_counter() - t) / n * 1e6
        out[label] = {
            "rosbags_encode_us": per_message_us(lambda m, t=typename: encode(m, t), msgs),
            "rosbags_decode_us": per_message_us(lambda p, t=typename: decode(p, t), payloads),
            "mcap_ros2_encode_us": per_message_us(ros2_enc, dicts),
            "mcap_ros2_decode_us": per_message_us(ros2_dec, payloads),
            "fixed_layout_encode_us": fixed_enc,
            "fixed_layout_decode_us": fixed_dec,
            "bytes": len(payloads[0]),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000, help="messages per type")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = run(args.n)
    cols = ("rosbags", "mcap_ros2", "fixed_layout")
    print(f"{'µs/message':16}" + "".join(f"{c + ' enc':>17}{c + ' dec':>17}" for c in cols))
    for label, r in res.items():
        cells = "".join(f"{r[c + '_encode_us']:17.2f}{r[c + '_decode_us']:17.2f}" for c in cols)
        print(f"{label:16}{cells}")
    for label, r in res.items():
        enc = r["mcap_ros2_encode_us"] / r["rosbags_encode_us"]
        dec = r["mcap_ros2_decode_us"] / r["rosbags_decode_us"]
        print(f"{label}: rosbags is {enc:.1f}x faster to encode, {dec:.1f}x to decode")
    if args.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
