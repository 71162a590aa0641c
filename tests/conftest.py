"""Shared test helpers: paths to the real recordings, a small synthetic session."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
MOTIONLOG = [sys.executable, "-m", "motionlog"]


@pytest.fixture(scope="session", autouse=True)
def fork_server():
    """The replays this process runs fork their processes from one warm server, started
    now (replay/forkserver.py: this process opens Zenoh sessions of its own, so it cannot
    be forked for one later); a CLI test's `motionlog replay` forks its own."""
    from motionlog.replay import forkserver

    return forkserver.start()


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real recordings not found at {SHARED_DATA}")
    return SHARED_DATA


def small_session(seconds: float = 5.0, seed: int = 0):
    """A hand-made session (no simulator): one IMU, one insole, markers, glove, camera."""
    from motionlog.capture.samples import Device, Session, StreamSamples
    from motionlog.schemas import catalogue as c

    rng = np.random.default_rng(seed)
    epoch = 1_767_225_600_000_000_000

    def times(rate: float, offset_s: float) -> tuple[np.ndarray, np.ndarray]:
        n = int(seconds * rate)
        true = np.arange(n) * int(1e9 / rate)
        return epoch + true + 2_000_000, true + int(offset_s * 1e9)

    h, d = times(100, 10)
    imu = StreamSamples(
        "/imu/pelvis", c.IMU, "pelvis_imu", h, d,
        {"linear_acceleration": rng.normal(size=(len(h), 3)) + [0, 0, 9.81],
         "angular_velocity": rng.normal(size=(len(h), 3))},
        {"frame_id": "pelvis_imu", "orientation_covariance": np.r_[-1.0, np.zeros(8)]},
    )  # fmt: skip
    h, d = times(100, 20)
    insole = StreamSamples(
        "/insole/left", c.INSOLE, "left_insole", h, d,
        {"pressures": rng.random((len(h), 8)).astype(np.float32) * 300},
        {"cell_names": list(c.INSOLE_CELLS)},
    )  # fmt: skip
    h, d = times(120, 30)
    pos = rng.normal(size=(len(h), 16, 3))
    vis = rng.random((len(h), 16)) > 0.1
    pos[~vis] = np.nan
    markers = StreamSamples(
        "/mocap/markers", c.MARKERS, "mocap", h, d,
        {"positions": pos.reshape(len(h), -1), "visible": vis},
        {"names": list(c.LOWER_BODY_MARKERS)},
    )  # fmt: skip
    h, d = times(100, 40)
    glove = StreamSamples(
        "/glove/left", c.JOINT_STATE, "left_glove", h, d,
        {"position": rng.normal(size=(len(h), 22))}, {"name": list(c.GLOVE_JOINTS)},
    )  # fmt: skip
    h, d = times(30, 50)
    jpeg = _jpeg()
    camera = StreamSamples(
        "/camera/side/image/compressed", c.COMPRESSED_IMAGE, "side_camera", h, d,
        static={"format": "jpeg"}, render=lambda i: {"data": jpeg},
    )  # fmt: skip
    streams = [imu, insole, markers, glove, camera]
    devices = [Device(s.device, s.device.split("_")[-1], [s.topic], 100.0) for s in streams]
    return Session(
        streams,
        devices,
        metadata={"motionlog.session": {"subject": "test", "source": "hand-made"}},
        attachments=[("marker_set.json", "application/json", b'{"names": []}')],
    )


def _jpeg() -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (32, 24), (200, 30, 30)).save(buf, format="JPEG")
    return buf.getvalue()
