"""One session's pelvis IMU and its labels, on the IMU's clock, as numpy columns.

Inputs come from ``/imu/pelvis``; labels from the channels the gait-label processors write
(issue 11): ``/gait/phase`` (insoles), ``/gait/velocity_mocap`` and
``/gait/joint_angles_mocap`` (markers). Labels are interpolated onto the IMU samples (phase
circularly). ``/truth`` is read only by :func:`load_truth`, for evaluation.
The lab's body record of the subject comes from the log's ``skeleton.json`` attachment
(segment lengths the lab measures and enters for its marker model), for models that
condition on the subject's body.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader

IMU_TOPIC = "/imu/pelvis"
PHASE_TOPIC = "/gait/phase"
VELOCITY_TOPIC = "/gait/velocity_mocap"
JOINTS_TOPIC = "/gait/joint_angles_mocap"
DECODER_JOINTS = ("right_hip", "right_knee", "left_hip", "left_knee")
MAX_LABEL_GAP_NS = 50_000_000  # a label sample farther than this from an IMU sample: no label
# The gait-label processors (issue 11) that write the label channels, run in-process when a
# log lacks them: phase from the insoles, velocity and joint angles from the markers.
LABEL_CHAIN = (
    ("gait.phase", {"source": "insole"}),
    ("gait.pelvis_velocity", {}),
    ("gait.joint_angles", {}),
)
LABEL_MODES = ("auto", "channels", "processors", "provisional")
BODY_RECORD = "skeleton.json"
# the lab's body record (m) a model may condition on, in this order
BODY_FIELDS = ("thigh", "shank", "foot", "ankle_height", "pelvis_width", "trunk")


@dataclass
class SessionData:
    """Pelvis IMU samples of one log and the labels at those samples (NaN where none)."""

    path: str
    sha256: str
    subject: str
    seed: int | None
    t_ns: np.ndarray  # IMU log_time (N,)
    imu: np.ndarray  # (N, 6): acceleration m/s^2, angular velocity rad/s, sensor frame
    quat: np.ndarray  # (N, 4) x, y, z, w: the IMU's own orientation estimate
    phase: np.ndarray  # (N,) 0..1
    walking: np.ndarray  # (N,) bool: the phase label says walking
    velocity: np.ndarray  # (N, 2) v_x along the walk, v_z up, m/s
    joints: np.ndarray  # (N, 4) rad, DECODER_JOINTS order
    delta: np.ndarray  # (N, 2) pelvis displacement since the previous IMU sample, m
    body: np.ndarray | None = None  # (len(BODY_FIELDS),) m: the lab's record, None if absent
    sources: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_ns)


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def interp_phase(t_src: np.ndarray, phase: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Phase (0..1 sawtooth) at times ``t``, interpolated without blurring the wraps."""
    unwrapped = np.unwrap(phase * 2 * np.pi) / (2 * np.pi)
    return np.mod(np.interp(t, t_src, unwrapped), 1.0)


def _near(t_src: np.ndarray, t: np.ndarray, gap_ns: int = MAX_LABEL_GAP_NS) -> np.ndarray:
    """Whether a source sample lies within ``gap_ns`` of each time in ``t``."""
    if len(t_src) == 0:
        return np.zeros(len(t), dtype=bool)
    k = (
        np.clip(np.searchsorted(t_src, t), 1, len(t_src) - 1)
        if len(t_src) > 1
        else np.zeros(len(t), dtype=int)
    )
    d = np.minimum(np.abs(t - t_src[k - 1 if len(t_src) > 1 else 0]), np.abs(t_src[k] - t))
    return d <= gap_ns


def _hold(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Nearest-sample value of ``x`` at ``t``."""
    k = np.clip(np.searchsorted(t_src, t), 0, len(t_src) - 1)
    k0 = np.clip(k - 1, 0, len(t_src) - 1)
    pick = np.where(np.abs(t_src[k0] - t) < np.abs(t_src[k] - t), k0, k)
    return x[pick]


def _interp_cols(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float).reshape(len(t_src), -1)
    return np.stack([np.interp(t, t_src, x[:, k]) for k in range(x.shape[1])], axis=1)


def body_vector(attachments: dict, where: str) -> np.ndarray | None:
    """The lab's body record (``skeleton.json`` segments, :data:`BODY_FIELDS` order), or
    None when the log carries no such attachment."""
    raw = attachments.get(BODY_RECORD)
    if raw is None:
        return None
    try:
        seg = json.loads(raw)["segments"]
        return np.array([float(seg[k]) for k in BODY_FIELDS])
    except (ValueError, KeyError, TypeError) as exc:
        raise MotionlogError(f"{where}: {BODY_RECORD} has no segment {exc}") from None


def _require(log, path: str, topic: str, hint: str) -> None:
    if topic not in log.topics:
        raise MotionlogError(f"{path}: no {topic} channel ({hint})")


def _channel(log, path: str, topic: str):
    ch = log.channel(topic)
    if len(ch.log_time) == 0:
        raise MotionlogError(f"{path}: {topic} has no messages (no labels to train on)")
    return ch


class _Columns:
    """A channel-like view (``log_time``, ``[field]``, ``first``) of run_log output columns."""

    def __init__(self, cols: dict[str, np.ndarray]) -> None:
        self.cols = cols
        self.log_time = np.asarray(cols["log_time"], dtype=np.int64)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.cols[name]

    def first(self, name: str):
        return self.cols[name][0]


class _LabelSource:
    """The label channels of a log, or of the label processors run over it in-process."""

    def __init__(self, log: LogReader, path: str, run: bool) -> None:
        self.log, self.path, self.res = log, path, None
        if run:
            from motionlog.processors.runtime import run_log

            try:
                self.res = run_log(path, list(LABEL_CHAIN))
            except MotionlogError as exc:
                raise MotionlogError(f"{path}: label processors failed: {exc}") from None
        self.topics = set(self.res.types) if self.res is not None else set(log.topics)

    def channel(self, topic: str):
        if self.res is not None:
            return _Columns(self.res.columns(topic))
        return self.log.channel(topic)


def load_session(
    path: str | Path, need: tuple[str, ...] = ("phase", "velocity"), labels: str = "auto"
) -> SessionData:
    """Read ``path``: the pelvis IMU and the labels in ``need`` (phase, velocity, joints).

    ``labels``: ``"channels"`` reads the label channels of the log (an error naming the
    missing one); ``"processors"`` runs the gait-label processors over the log in-process
    (:data:`LABEL_CHAIN`); ``"auto"`` the channels if the log has ``/gait/phase``, else the
    processors; ``"provisional"`` rough labels from the insoles and markers
    (:mod:`.provisional_labels`; development only).
    """
    if labels not in LABEL_MODES:
        raise MotionlogError(f"labels must be one of {', '.join(LABEL_MODES)}, got {labels!r}")
    path = str(path)
    if not Path(path).is_file():
        raise MotionlogError(f"{path}: no such file")
    with LogReader(path) as log:
        _require(log, path, IMU_TOPIC, "the encoder's input is the pelvis IMU")
        imu = log.channel(IMU_TOPIC)
        t = imu.log_time.astype(np.int64)
        meta = log.metadata().get("motionlog.session", {})
        n = len(t)
        out = SessionData(
            path=path,
            sha256=file_sha256(path),
            subject=str(meta.get("subject", "unknown")),
            seed=meta.get("seed"),
            t_ns=t,
            imu=np.concatenate([imu["linear_acceleration"], imu["angular_velocity"]], axis=1),
            quat=np.asarray(imu["orientation"], dtype=float),
            phase=np.full(n, np.nan),
            walking=np.zeros(n, dtype=bool),
            velocity=np.full((n, 2), np.nan),
            joints=np.full((n, 4), np.nan),
            delta=np.full((n, 2), np.nan),
            body=body_vector({k: v for k, (_m, v) in log.attachments().items()}, path),
        )
        if labels == "provisional":
            _provisional(log, path, out, need)
        else:
            run = labels == "processors" or (labels == "auto" and PHASE_TOPIC not in log.topics)
            _from_channels(_LabelSource(log, path, run), path, out, need)
            out.sources = {
                k: v + (" (gait label processors, in-process)" if run else "")
                for k, v in out.sources.items()
            }
    return out


def _from_channels(log, path: str, out: SessionData, need) -> None:
    t = out.t_ns
    hint = "run the gait label processors first: gait.phase, gait.pelvis_velocity, ..."
    # phase and the walking mask come with every dataset (walking segments only)
    _require(log, path, PHASE_TOPIC, hint)
    ph = _channel(log, path, PHASE_TOPIC)
    near = _near(ph.log_time, t)
    out.phase = np.where(near, interp_phase(ph.log_time, ph["phase"].astype(float), t), np.nan)
    out.walking = near & _hold(ph.log_time, ph["walking"].astype(bool), t)
    out.sources["phase"] = PHASE_TOPIC
    if "velocity" in need or "joints" in need:
        _require(
            log, path, VELOCITY_TOPIC, "pelvis velocity from the markers: gait.pelvis_velocity"
        )
        v = _channel(log, path, VELOCITY_TOPIC)
        near = _near(v.log_time, t)
        vel = _interp_cols(v.log_time, v["pelvis_velocity"][:, [0, 2]], t)
        out.velocity = np.where(near[:, None], vel, np.nan)
        pos = _interp_cols(v.log_time, v["pelvis_position"], t)
        out.delta = _walk_delta(pos, out.velocity, t)
        out.delta[~near] = np.nan
        out.sources["velocity"] = VELOCITY_TOPIC
    if "joints" in need:
        _require(log, path, JOINTS_TOPIC, "joint angles from the markers: gait.joint_angles")
        j = _channel(log, path, JOINTS_TOPIC)
        names = [str(x) for x in j.first("name")]
        missing = [n for n in DECODER_JOINTS if n not in names]
        if missing:
            raise MotionlogError(f"{path}: {JOINTS_TOPIC} has no joint {missing[0]!r}")
        cols = j["position"][:, [names.index(n) for n in DECODER_JOINTS]]
        near = _near(j.log_time, t)
        out.joints = np.where(near[:, None], _interp_cols(j.log_time, cols, t), np.nan)
        out.sources["joints"] = JOINTS_TOPIC


def _walk_delta(pos: np.ndarray, vel: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Pelvis displacement per IMU sample: along the walk (horizontal) and up."""
    d = np.diff(pos, axis=0, prepend=pos[:1])
    horiz = np.linalg.norm(d[:, :2], axis=1)
    sign = np.sign(np.nan_to_num(vel[:, 0], nan=1.0))
    return np.stack([sign * horiz, d[:, 2]], axis=1)


def _provisional(log: LogReader, path: str, out: SessionData, need) -> None:
    from . import provisional_labels as pl

    t = out.t_ns
    for topic in ("/insole/left", "/insole/right"):
        _require(log, path, topic, "provisional phase labels come from both insoles")
    left, right = log.channel("/insole/left"), log.channel("/insole/right")
    tr, phase, walking = pl.phase_from_insoles(
        left.log_time, left["pressures"], right.log_time, right["pressures"]
    )
    near = _near(tr, t)
    out.phase = np.where(near, interp_phase(tr, phase, t), np.nan)
    out.walking = near & _hold(tr, walking, t)
    out.sources["phase"] = "provisional: right-insole toe-offs"
    if "velocity" in need or "joints" in need:
        _require(log, path, "/mocap/markers", "provisional velocity comes from the markers")
        mk = log.channel("/mocap/markers")
        cols = pl.velocity_and_joints_from_markers(
            mk.log_time, mk["positions"], mk["visible"], mk.first("names")
        )
        near = _near(mk.log_time, t)
        out.velocity = np.where(
            near[:, None], _interp_cols(mk.log_time, cols["velocity"], t), np.nan
        )
        pos = _interp_cols(mk.log_time, cols["position"], t)
        out.delta = _walk_delta(pos, out.velocity, t)
        out.joints = np.where(near[:, None], _interp_cols(mk.log_time, cols["joints"], t), np.nan)
        out.sources["velocity"] = "provisional: pelvis markers"
        out.sources["joints"] = "provisional: marker geometry"


@dataclass
class Truth:
    """Simulator truth at the IMU samples (evaluation only)."""

    phase: np.ndarray
    walking: np.ndarray
    velocity: np.ndarray  # (N, 2) along the walk, up
    speed: np.ndarray
    joints: np.ndarray  # (N, 4) DECODER_JOINTS
    delta: np.ndarray  # (N, 2)


def load_truth(path: str | Path, t_ns: np.ndarray) -> Truth:
    """``/truth/gait`` and ``/truth/joint_states`` at the times ``t_ns`` (evaluation only)."""
    with LogReader(path) as log:
        for topic in ("/truth/gait", "/truth/joint_states"):
            _require(log, str(path), topic, "evaluation needs a simulated session")
        g = log.channel("/truth/gait")
        js = log.channel("/truth/joint_states")
        names = [str(x) for x in js.first("name")]
        tg = g.log_time
        heading = np.unwrap(g["heading"].astype(float))
        v = g["pelvis_velocity"]
        fwd = v[:, 0] * np.cos(heading) + v[:, 1] * np.sin(heading)
        vel = _interp_cols(tg, np.stack([fwd, v[:, 2]], axis=1), t_ns)
        pos = _interp_cols(tg, g["pelvis_position"], t_ns)
        joints = _interp_cols(
            js.log_time, js["position"][:, [names.index(n) for n in DECODER_JOINTS]], t_ns
        )
        return Truth(
            phase=interp_phase(tg, g["phase"].astype(float), t_ns),
            walking=_hold(tg, g["walking"].astype(bool), t_ns),
            velocity=vel,
            speed=np.interp(t_ns, tg, g["speed"].astype(float)),
            joints=joints,
            delta=_walk_delta(pos, vel, t_ns),
        )
