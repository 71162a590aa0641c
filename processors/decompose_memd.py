"""``decompose.memd``: MEMD of any joint-angle channel, per frame, in replay.

Input: one JointState topic (parameter ``topic``; a retargeted humanoid, an imported BVH
skeleton's rotations, leg angles). Outputs, on a 60 Hz grid (:mod:`.memd_stream`: windows
of 240 frames, hop 120, stitched with Hann weights so they join without seams):

* ``/memd/<topic>/imfs`` (Decomposition): the IMFs with instantaneous amplitude and
  frequency, and the residue;
* ``/memd/<topic>/basic`` and ``/memd/<topic>/realistic`` (JointState): seed 000
  Algorithm 1's basic motion and realistic features (basic + realistic = input);
* ``/memd/<topic>/spectrum`` (HilbertSpectrum): the Hilbert spectrum, one time column per
  frame (amplitude summed over IMFs and channels, 0 to fs/4 Hz, log10 by default).

Outputs are stamped at their own frame time, up to one window (4 s) before the input
that completed them (``max_delay``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError

from .memd import warm_up
from .memd_stream import Frames, MemdStream
from .runtime import Context, Outputs, Param, Port, Processor

DECOMPOSITION = "motionlog_msgs/msg/Decomposition"
SPECTRUM = "motionlog_msgs/msg/HilbertSpectrum"
DEFAULT_TOPIC = "/robot/target_joint_states"


def output_topics(topic: str) -> dict[str, str]:
    """``/memd/<topic>/{imfs,basic,realistic,spectrum}`` for an input topic."""
    base = "/memd/" + topic.strip("/")
    return {k: f"{base}/{k}" for k in ("imfs", "basic", "realistic", "spectrum")}


class MemdDecomposer(Processor):
    name = "decompose.memd"
    version = "1"
    description = "MEMD of a joint-angle channel: IMFs, Hilbert spectrum, basic/realistic"
    parameters = (
        Param("topic", str, DEFAULT_TOPIC, "JointState input topic (angles, rad)"),
        Param("rate_hz", float, 60.0, "grid the input is resampled to, Hz"),
        Param("window", int, 240, "frames per MEMD window"),
        Param("hop", int, 120, "frames between window starts (half the window)"),
        Param("directions", int, 64, "MEMD projection directions"),
        Param("max_imfs", int, 6, "IMF slots per frame (the rest stays in the residue)"),
        Param("bins", int, 30, "Hilbert spectrum frequency bins from 0 to rate/4"),
        Param("log_spectrum", bool, True, "publish log10 of the spectrum amplitude"),
        Param("joints", list, [], "joint names to decompose (empty: all)"),
    )
    max_delay = 4.0

    def input_ports(self) -> list[Port]:
        return [Port(self.params["topic"], catalogue.JOINT_STATE)]

    def output_ports(self, inputs: Any = None) -> list[Port]:
        t = output_topics(self.params["topic"])
        return [
            Port(t["imfs"], DECOMPOSITION),
            Port(t["basic"], catalogue.JOINT_STATE),
            Port(t["realistic"], catalogue.JOINT_STATE),
            Port(t["spectrum"], SPECTRUM),
        ]

    def check(self) -> None:
        p = self.params
        if not str(p["topic"]).startswith("/"):
            raise MotionlogError(f"decompose.memd: topic={p['topic']!r} must start with /")
        if p["rate_hz"] <= 0:
            raise MotionlogError(f"decompose.memd: rate_hz={p['rate_hz']} must be > 0")
        if p["window"] < 16 or p["window"] % 2 or 2 * p["hop"] != p["window"]:
            raise MotionlogError(
                f"decompose.memd: window={p['window']}, hop={p['hop']}: need an even window "
                ">= 16 and hop = window / 2"
            )
        for k in ("directions", "max_imfs", "bins"):
            if p[k] < 1:
                raise MotionlogError(f"decompose.memd: {k}={p[k]} must be >= 1")

    def setup(self, ctx: Context) -> None:
        warm_up()  # MEMD's compiled kernels, before the first window
        self.reset()

    def reset(self) -> None:
        self.stream: MemdStream | None = None
        self.names: list[str] = []
        self.cols: np.ndarray | None = None
        self.frame_id = ""

    def _start(self, names: list[str]) -> None:
        wanted = list(self.params["joints"])
        if wanted:
            missing = [j for j in wanted if j not in names]
            if missing:
                raise MotionlogError(
                    f"decompose.memd: {self.params['topic']} has no joint {missing[0]!r}"
                )
            self.cols = np.array([names.index(j) for j in wanted])
            self.names = wanted
        else:
            self.cols = np.arange(len(names))
            self.names = list(names)
        p = self.params
        self.stream = MemdStream(len(self.names), p["rate_hz"], p["window"], p["hop"],
                                 p["directions"], p["max_imfs"], p["bins"],
                                 p["log_spectrum"])  # fmt: skip

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        names = [str(n) for n in msg.name]
        if self.stream is None:
            self.frame_id = str(msg.header.frame_id)
            self._start(names)
        pos = np.asarray(msg.position, dtype=np.float64)
        if len(pos) != len(names) or (self.cols is not None and self.cols.max() >= len(pos)):
            raise MotionlogError(
                f"decompose.memd: {topic}: message has {len(pos)} positions for {len(names)} names"
            )
        return self._outputs(self.stream.push(int(log_time), pos[self.cols]))

    def on_end(self) -> Outputs:
        if self.stream is None:
            return None
        return self._outputs(self.stream.finish())

    def _outputs(self, frames: Frames | None) -> Outputs:
        if frames is None:
            return None
        t = output_topics(self.params["topic"])
        m = self.stream.max_imfs
        bins = self.stream.bin_hz.tolist()
        out = []
        for i, stamp in enumerate(frames.time_ns.tolist()):
            head = {"stamp": stamp, "frame_id": self.frame_id}
            out.append((t["imfs"], build(DECOMPOSITION, {
                **head, "name": self.names, "imfs": m,
                "imf": frames.imfs[i].ravel(), "amplitude": frames.amplitude[i].ravel(),
                "frequency": frames.frequency[i].ravel(), "residue": frames.residue[i],
            }), stamp))  # fmt: skip
            for key, val in (("basic", frames.basic[i]), ("realistic", frames.realistic[i])):
                row = {**head, "name": self.names, "position": val}
                out.append((t[key], build(catalogue.JOINT_STATE, row), stamp))
            row = {**head, "bin_hz": bins, "amplitude": frames.spectrum[i],
                   "log": self.stream.log_spectrum}  # fmt: skip
            out.append((t["spectrum"], build(SPECTRUM, row), stamp))
        return out
