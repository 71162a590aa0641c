"""A short synthetic session log with every channel kind the viewer knows, plus unknown ones.

Used by the viewer tests (and by bench/view.py when the simulator is absent) until the
simulated rig writes real sessions. Values are smooth, plausible signals; what matters to
the viewer is the channel mix, the rates and the message layout.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from PIL import Image

from motionlog.schemas import catalogue as cat
from motionlog.schemas.columns import build
from motionlog.schemas.log import LogWriter
from motionlog.schemas.types import encode

UNKNOWN_ARRAY_TOPIC = (
    "/lab/force_plate"  # std_msgs/Float64MultiArray: a type the viewer has no converter for
)
UNKNOWN_SCALARS_TOPIC = "/lab/notes_scalars"  # our Scalars on a topic the catalogue does not know
FLOAT_ARRAY = "std_msgs/msg/Float64MultiArray"
START_NS = 1_765_000_000_000_000_000  # an epoch-like host clock, as in a raw recording


def _times(duration_s: float, rate_hz: float, offset_ns: int, jitter_ns: int, rng) -> np.ndarray:
    n = int(duration_s * rate_hz)
    t = START_NS + offset_ns + (np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    return t + rng.integers(0, jitter_ns + 1, n)


def _frames(count: int, width: int, height: int) -> list[bytes]:
    out = []
    for i in range(count):
        x = np.linspace(0, 1, width)[None, :, None]
        y = np.linspace(0, 1, height)[:, None, None]
        rgb = np.concatenate([x + 0 * y, y + 0 * x, np.full_like(x + y, i / count)], axis=2)
        img = Image.fromarray((rgb * 255).astype(np.uint8))
        buf = io.BytesIO()
        img.save(buf, format="JPEG", quality=70)
        out.append(buf.getvalue())
    return out


def write_session(
    path: str | Path,
    duration_s: float = 6.0,
    *,
    video: bool = True,
    frame_size: tuple[int, int] = (160, 120),
    seed: int = 0,
    segments_attachment: bool = True,
) -> Path:
    """Write a raw-log-like session of ``duration_s`` seconds to ``path``; returns the path."""
    rng = np.random.default_rng(seed)
    path = Path(path)
    events: list[tuple[int, int, str, bytes]] = []  # (log_time, publish_time, topic, cdr)
    types: dict[str, str] = {}

    def add(topic: str, typename: str, host: np.ndarray, device: np.ndarray, rows) -> None:
        types[topic] = typename
        for h, d, row in zip(host, device, rows, strict=True):
            row = dict(row)
            row.setdefault("stamp", int(d))
            events.append((int(h), int(d), topic, encode(build(typename, row), typename)))

    for k, topic in enumerate(("/imu/pelvis", "/imu/left_foot", "/imu/right_foot")):
        host = _times(duration_s, 100.0, k * 1_000_000, 2_000_000, rng)
        dev = host - START_NS + 5_000_000_000 * (k + 1)
        s = (host - START_NS) / 1e9
        acc = np.stack([np.sin(6 * s), np.cos(6 * s), 9.81 + 0.5 * np.sin(12 * s)], axis=1)
        gyr = np.stack([0.2 * np.sin(3 * s), 0.1 * np.cos(3 * s), 0.05 * s], axis=1)
        add(
            topic,
            cat.IMU,
            host,
            dev,
            (
                {
                    "linear_acceleration": a,
                    "angular_velocity": g,
                    "frame_id": topic[5:],
                    "orientation": (0.0, 0.0, 0.0, 1.0),
                }
                for a, g in zip(acc, gyr, strict=True)
            ),
        )

    for k, topic in enumerate(("/insole/left", "/insole/right")):
        host = _times(duration_s, 100.0, 3_000_000 + k * 500_000, 2_000_000, rng)
        dev = host - START_NS + 7_000_000_000
        s = (host - START_NS) / 1e9
        phase = np.clip(np.sin(2 * np.pi * s + k * np.pi), 0, None)
        p = (phase[:, None] * np.linspace(120, 20, 8)[None, :]).astype(np.float32)
        add(
            topic,
            cat.INSOLE,
            host,
            dev,
            ({"cell_names": list(cat.INSOLE_CELLS), "pressures": r} for r in p),
        )

    host = _times(duration_s, 120.0, 500_000, 1_000_000, rng)
    s = (host - START_NS) / 1e9
    base = rng.uniform(-0.3, 0.3, (16, 3)) + np.array([0, 0, 0.6])
    pos = base[None] + 0.05 * np.sin(2 * np.pi * s)[:, None, None]
    pos[:, :, 0] += 1.2 * s[:, None]
    visible = np.ones(pos.shape[:2], dtype=bool)
    visible[len(s) // 3 : len(s) // 3 + 30, 8] = False  # an occluded knee marker
    pos[~visible] = np.nan
    add(
        "/mocap/markers",
        cat.MARKERS,
        host,
        host - START_NS,
        (
            {"names": list(cat.LOWER_BODY_MARKERS), "positions": p.reshape(-1), "visible": v}
            for p, v in zip(pos, visible, strict=True)
        ),
    )

    for k, topic in enumerate(("/glove/left", "/glove/right")):
        host = _times(duration_s, 100.0, 4_000_000 + k * 300_000, 2_000_000, rng)
        s = (host - START_NS) / 1e9
        ang = 0.5 + 0.4 * np.sin(s[:, None] * 2 + np.arange(22)[None, :] / 5)
        add(
            topic,
            cat.JOINT_STATE,
            host,
            host - START_NS + 1_000_000_000,
            (
                {"name": list(cat.GLOVE_JOINTS), "position": a, "velocity": [], "effort": []}
                for a in ang
            ),
        )

    if video:
        host = _times(duration_s, 30.0, 6_000_000, 3_000_000, rng)
        frames = _frames(30, *frame_size)
        add(
            "/camera/side/image/compressed",
            cat.COMPRESSED_IMAGE,
            host,
            host - START_NS,
            (
                {"format": "jpeg", "data": frames[i % len(frames)], "frame_id": "side_camera"}
                for i in range(len(host))
            ),
        )

    stamp_times = START_NS + (np.arange(1, 4) * 1.5e9).astype(np.int64)
    stamp_times = stamp_times[stamp_times < START_NS + duration_s * 1e9]
    for topic, devices in (
        ("/sync/stamps", ("imu_pelvis", "insole_left")),
        ("/truth/stamps", ("truth",)),
    ):
        rows, hosts = [], []
        for i, t in enumerate(stamp_times):
            for dev in devices:
                hosts.append(t)
                rows.append(
                    {
                        "device": dev,
                        "device_time": int(t - START_NS),
                        "stamp_index": i,
                        "confidence": 0.9,
                    }
                )
        hosts_arr = np.asarray(hosts, dtype=np.int64)
        add(topic, cat.STAMP_EVENT, hosts_arr, hosts_arr, rows)

    host = _times(duration_s, 100.0, 0, 0, rng)
    s = (host - START_NS) / 1e9
    add(
        "/truth/gait",
        cat.GAIT_STATE,
        host,
        host,
        (
            {
                "phase": float(x % 1.0),
                "speed": 1.2,
                "pelvis_velocity": (1.2, 0.0, 0.05 * np.sin(6 * x)),
                "pelvis_position": (1.2 * x, 0.0, 0.9),
                "heading": 0.0,
                "left_stance": (x % 1) < 0.6,
                "right_stance": (x % 1) > 0.4,
                "walking": True,
            }
            for x in s
        ),
    )
    add(
        "/truth/joint_states",
        cat.JOINT_STATE,
        host,
        host,
        (
            {"name": list(cat.LEG_JOINTS), "position": 0.3 * np.sin(2 * np.pi * x + np.arange(6))}
            for x in s
        ),
    )

    host = _times(duration_s, 50.0, 8_000_000, 1_000_000, rng)
    add(
        UNKNOWN_ARRAY_TOPIC,
        FLOAT_ARRAY,
        host,
        host,
        ({"data": np.array([600 + 100 * np.sin(t / 1e9), 5.0, -3.0])} for t in host),
    )
    host = _times(duration_s, 10.0, 9_000_000, 1_000_000, rng)
    add(
        UNKNOWN_SCALARS_TOPIC,
        cat.SCALARS,
        host,
        host,
        ({"names": ["a", "b"], "values": np.array([1.0, float(i)])} for i in range(len(host))),
    )

    events.sort(key=lambda e: e[0])
    with LogWriter(path) as log:
        ids = {topic: log.add_channel(topic, typename) for topic, typename in types.items()}
        log.add_metadata("motionlog.session", {"subject": "synthetic", "duration_s": duration_s})
        if segments_attachment:
            log.add_attachment(
                "marker_set.json",
                "application/json",
                json.dumps(
                    {
                        "markers": list(cat.LOWER_BODY_MARKERS),
                        "segments": [["LASI", "RASI"], ["LKNE", "LANK"]],
                    }
                ).encode(),
            )
        for log_time, publish_time, topic, data in events:
            log.write(ids[topic], log_time, publish_time, data)
    return path
