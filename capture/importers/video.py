"""Video files (PyAV): every frame as a CompressedImage (JPEG) at its presentation time.

Timestamps come from the packets' presentation times, read once without decoding; frames are
decoded lazily while the recorder writes them, so a long video never sits in memory. MJPEG
streams are copied packet by packet (no re-encoding); other codecs are decoded and encoded
as JPEG.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Device, Session, StreamSamples
from .common import device_name, seconds_to_ns, topic_name

JPEG_QUALITY = 90


def _open(path: Path) -> Any:
    import av

    try:
        container = av.open(str(path))
    except (av.error.FFmpegError, OSError) as exc:
        raise MotionlogError(f"{path}: unreadable video ({exc})") from None
    if not container.streams.video:
        container.close()
        raise MotionlogError(f"{path}: no video stream")
    return container


def frame_pts(path: Path) -> tuple[np.ndarray, float, str, tuple[int, int]]:
    """Presentation times (s, sorted) of every frame, the nominal rate, codec and size."""
    container = _open(path)
    try:
        stream = container.streams.video[0]
        tb = float(stream.time_base)
        pts = [p.pts for p in container.demux(stream) if p.pts is not None and p.size > 0]
        rate = float(stream.average_rate or stream.guessed_rate or 0)
        codec = stream.codec_context.name
        size = (stream.codec_context.width, stream.codec_context.height)
    finally:
        container.close()
    if not pts:
        raise MotionlogError(f"{path}: video without frames")
    return np.sort(np.asarray(pts, dtype=np.float64)) * tb, rate, codec, size


class FrameReader:
    """Frame ``i`` as JPEG bytes, decoding sequentially (reopens when asked to go back)."""

    def __init__(self, path: Path, copy_jpeg: bool, frames: int) -> None:
        self.path = path
        self.frames = frames
        self.copy_jpeg = copy_jpeg
        self._iter: Any = None
        self._container: Any = None
        self._next = 0

    def _restart(self) -> None:
        self.close()
        self._container = _open(self.path)
        stream = self._container.streams.video[0]
        if self.copy_jpeg:
            packets = (p for p in self._container.demux(stream) if p.pts is not None and p.size)
            self._iter = iter(sorted(packets, key=lambda p: p.pts))
        else:
            self._iter = self._container.decode(stream)
        self._next = 0

    def jpeg(self, i: int) -> bytes:
        if self._iter is None or i < self._next:
            self._restart()
        item = None
        while self._next <= i:
            try:
                item = next(self._iter)
            except StopIteration:
                raise MotionlogError(f"{self.path}: frame {i} could not be decoded") from None
            self._next += 1
        if self.copy_jpeg:
            data = bytes(item)
        else:
            buf = io.BytesIO()
            item.to_image().save(buf, format="JPEG", quality=JPEG_QUALITY)
            data = buf.getvalue()
        if i == self.frames - 1:
            self.close()
        return data

    def close(self) -> None:
        if self._container is not None:
            self._container.close()
        self._container = None
        self._iter = None


def import_video(path: str | Path, device: str | None = None) -> Session:
    """A session from one video file: ``/camera/<device>/image/compressed``, one device."""
    path = Path(path)
    times, rate, codec, (width, height) = frame_pts(path)
    times = times - min(times[0], 0.0)
    t = seconds_to_ns(times)
    dev = device_name(path, device)
    reader = FrameReader(path, codec == "mjpeg", len(t))
    stream = StreamSamples(
        f"/camera/{topic_name(dev)}/image/compressed",
        catalogue.COMPRESSED_IMAGE,
        dev,
        t,
        t.copy(),
        static={"format": "jpeg", "frame_id": dev},
        render=lambda i: {"data": reader.jpeg(i)},
    )
    return Session(
        streams=[stream],
        devices=[
            Device(
                dev, "camera", [stream.topic], rate or None, clock="video presentation timestamps"
            )
        ],  # fmt: skip
        metadata={
            f"motionlog.import.{dev}": {
                "file": str(path),
                "format": "video",
                "device": dev,
                "frames": len(t),
                "codec": codec,
                "width": width,
                "height": height,
                "rate_hz": rate,
                "jpeg": "copied" if codec == "mjpeg" else f"re-encoded, quality {JPEG_QUALITY}",
            }
        },
    )
