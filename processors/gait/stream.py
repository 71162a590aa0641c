"""What the gait processors share: inputs into a :class:`~.windowed.TickScheduler`, the
whole-window methods on each tick, and their results as output columns.

Each ``*_window`` function takes one tick's window (per topic: log time, header stamp,
columns) and returns results on the log's clock (the header stamps mapped to log time by
:func:`~.windowed.stamp_to_log`, the identity after ``motionlog sync``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np

from motionlog.schemas.catalogue import INSOLE_CELLS, LEG_JOINTS

from .events import GaitEvents
from .foot_imu_events import FootImuEventDetector
from .insole_events import InsoleEventDetector
from .joint_angles import MarkerJointAngles
from .marker_events import MarkerEventDetector
from .pelvis_velocity import PelvisVelocityEstimator
from .windowed import stamp_to_log

Window = Mapping[str, tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]]
SIDES = ("left", "right")
INSOLE_TOPICS = {"left": "/insole/left", "right": "/insole/right"}
FOOT_IMU_TOPICS = {"left": "/imu/left_foot", "right": "/imu/right_foot"}
MARKER_TOPIC = "/mocap/markers"
PELVIS = ("LASI", "RASI", "LPSI", "RPSI")


def _to_log(ev: GaitEvents, stamp: np.ndarray, log_time: np.ndarray) -> GaitEvents:
    if not len(ev):
        return ev
    return GaitEvents(stamp_to_log(stamp, log_time)(ev.time_ns), ev.foot, ev.event, ev.confidence)


def insole_window(win: Window, params: Mapping | None = None) -> GaitEvents:
    parts = []
    for side, topic in INSOLE_TOPICS.items():
        lt, st, cols = win.get(topic, (None, None, None))
        if lt is None or len(lt) < 20:
            continue
        names = cols.get("cell_names")
        cells = list(names[0]) if names is not None and len(names) else list(INSOLE_CELLS)
        det = InsoleEventDetector(**(params or {})).detect(st, cols["pressures"], side, cells)
        parts.append(_to_log(det.events_, st, lt))
    return GaitEvents.concat(parts)


def foot_imu_window(win: Window, params: Mapping | None = None) -> GaitEvents:
    parts = []
    for side, topic in FOOT_IMU_TOPICS.items():
        lt, st, cols = win.get(topic, (None, None, None))
        if lt is None or len(lt) < 50:
            continue
        det = FootImuEventDetector(**(params or {})).detect(
            st, cols["linear_acceleration"], cols["angular_velocity"], side
        )
        parts.append(_to_log(det.events_, st, lt))
    return GaitEvents.concat(parts)


def marker_arrays(cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Marker name -> (N, 3) positions from MarkerSet columns (names of the first row)."""
    pos = np.asarray(cols["positions"], dtype=np.float64)
    names = list(cols["names"][0]) if len(cols["names"]) else []
    pos = pos.reshape(len(pos), -1, 3)
    return {n: pos[:, i] for i, n in enumerate(names) if i < pos.shape[1]}


def marker_window(win: Window, params: Mapping | None = None) -> GaitEvents:
    lt, st, cols = win.get(MARKER_TOPIC, (None, None, None))
    if lt is None or len(lt) < 50:
        return GaitEvents()
    mk = marker_arrays(cols)
    parts = []
    for side in SIDES:
        p = side[0].upper()
        if not all(p + n in mk for n in ("HEE", "TOE", "ANK")):
            continue
        det = MarkerEventDetector(**(params or {})).detect(
            st, mk[p + "HEE"], mk[p + "TOE"], mk[p + "ANK"], side
        )
        parts.append(_to_log(det.events_, st, lt))
    return GaitEvents.concat(parts)


SOURCES = {"insole": insole_window, "foot_imu": foot_imu_window, "markers": marker_window}
SOURCE_TOPICS = {
    "insole": tuple(INSOLE_TOPICS.values()),
    "foot_imu": tuple(FOOT_IMU_TOPICS.values()),
    "markers": (MARKER_TOPIC,),
}


def event_columns(ev: GaitEvents, source: str) -> dict[str, np.ndarray]:
    """GaitEvent output columns: each stamped at its own instant."""
    n = len(ev)
    return {
        "log_time": ev.time_ns,
        "stamp": ev.time_ns,
        "frame_id": np.array(["shared"] * n, dtype=object),
        "foot": ev.foot.astype(object),
        "event": ev.event.astype(object),
        "source": np.array([source] * n, dtype=object),
        "confidence": ev.confidence,
    }


def protocol_template(attachments: Mapping[str, bytes]):
    """(pelvis template (4, 3), hip half width) of the rig's marker protocol, or (None, None)
    when ``marker_set.json`` states none (the processors then derive the hip centres)."""
    raw = attachments.get("marker_set.json")
    if raw is None:
        return None, None
    try:
        proto = json.loads(raw).get("protocol", {})
        frame = proto["pelvis_frame"]
        return np.array([frame[n] for n in PELVIS], dtype=float), float(proto["hip_half_width"])
    except (KeyError, ValueError, TypeError):
        return None, None


def velocity_window(win: Window, template, half) -> dict[str, np.ndarray] | None:
    lt, st, cols = win.get(MARKER_TOPIC, (None, None, None))
    if lt is None or len(lt) < 50:
        return None
    mk = marker_arrays(cols)
    if not all(n in mk for n in PELVIS):
        return None
    est = PelvisVelocityEstimator(template=template, hip_half_width=half)
    est.estimate(st, np.stack([mk[n] for n in PELVIS], axis=1))
    return {
        "log_time": stamp_to_log(st, lt)(st),
        "pelvis_velocity": est.velocity_,
        "pelvis_position": est.position_,
        "speed": est.speed_.astype(np.float32),
        "heading": est.heading_.astype(np.float32),
        "walking": est.walking_,
    }


def joint_window(win: Window, template, half) -> dict[str, np.ndarray] | None:
    lt, st, cols = win.get(MARKER_TOPIC, (None, None, None))
    if lt is None or len(lt) < 50:
        return None
    mk = marker_arrays(cols)
    need = [*PELVIS] + [p + n for p in "LR" for n in ("KNE", "ANK", "HEE", "TOE")]
    if not all(n in mk for n in need):
        return None
    ja = MarkerJointAngles(template=template, hip_half_width=half).compute(st, mk)
    return {
        "log_time": stamp_to_log(st, lt)(st),
        "position": np.stack([ja.angles_[j] for j in LEG_JOINTS], axis=1),
    }


def select_rows(cols: dict[str, np.ndarray], lo: int, hi: int) -> dict[str, np.ndarray]:
    """Rows with ``lo <= log_time < hi`` whose values are all finite."""
    lt = cols["log_time"]
    m = (lt >= lo) & (lt < hi)
    for k, v in cols.items():
        if k != "log_time" and np.issubdtype(np.asarray(v).dtype, np.floating):
            m &= np.isfinite(v).reshape(len(v), -1).all(axis=1)
    return {k: v[m] for k, v in cols.items()}
