"""Channel -> Rerun entity converters, one per kind of channel, chosen from a small table.

Each converter receives a channel in batches (:class:`~motionlog.schemas.log.Channel`
slices, from a file or from the live bus), logs its per-channel constants once (series
names, a foot outline, marker labels) and each batch as columns with ``send_columns``.
Every batch carries two timelines: ``log_time`` (shared session time in a synced log, host
time in a raw one) and ``device_time`` (MCAP ``publish_time``, the device's own clock).

:data:`ROUTES` maps a topic prefix and/or message type to a converter; the first match
wins and :class:`GenericConverter` catches everything else, so no channel is ever dropped.
A derived channel family adds one row to the table (e.g. ``/memd/`` -> a spectrum image).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from motionlog.schemas import catalogue as cat
from motionlog.schemas.log import Channel

EPOCH_2000_NS = 946_684_800 * 1_000_000_000  # times after this are wall-clock timestamps

# Blueprint tabs, in display order.
TAB_IMU, TAB_INSOLE, TAB_JOINTS, TAB_GAIT, TAB_OTHER = "IMU", "Insoles", "Joints", "Gait", "Other"
TAB_ORIENTATION = "Orientation"
TABS = (TAB_IMU, TAB_INSOLE, TAB_JOINTS, TAB_GAIT, TAB_ORIENTATION, TAB_OTHER)


def source_of(topic: str) -> tuple[str, str | None]:
    """A derived copy of a sensor channel (``/window_mean/imu/pelvis``) and the namespace
    that made it (``window_mean``), so it can be drawn over its source; else (topic, None)."""
    for ns in cat.DERIVED_NAMESPACES:
        rest = topic[len(ns) - 1 :]
        if topic.startswith(ns) and rest.startswith(cat.SOURCE_NAMESPACES):
            return rest, ns.strip("/")
    return topic, None


def _series(names, ns: str | None) -> list[str]:
    return list(names) if ns is None else [f"{n} ({ns})" for n in names]


@dataclass
class Shown:
    """One entity the viewer wrote: where it came from, how it is drawn, how many rows."""

    topic: str
    entity: str
    kind: str  # scalars, points2d, points3d, lines3d, image, text, markers
    panel: str | None  # blueprint view the entity belongs to (None: not placed)
    tab: str = TAB_OTHER
    rows: int = 0
    series: int = 1  # plotted series (for the legend)


@dataclass
class ViewContext:
    """Where converters write: the recording, the timeline encoding, what was shown."""

    rec: rr.RecordingStream
    log_timestamps: bool | None = None  # log_time as wall-clock timestamps, else durations
    attachments: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    shown: dict[str, Shown] = field(default_factory=dict)
    _static: set[str] = field(default_factory=set)

    def set_clock(self, first_ns: int) -> None:
        """Fix the timeline kind from the first time seen: a wall clock (raw log, host time)
        shows as timestamps; a session clock (synced log, starting near 0) as durations."""
        if self.log_timestamps is None:
            self.log_timestamps = int(first_ns) >= EPOCH_2000_NS

    def times(self, batch: Channel) -> list[rr.TimeColumn]:
        """The two timelines of a batch, both the MCAP's own values: ``log_time`` and
        ``device_time`` (``publish_time``)."""
        self.set_clock(int(batch.log_time[0]))
        log_t = batch.log_time
        if self.log_timestamps:
            shared = rr.TimeColumn("log_time", timestamp=log_t.astype("datetime64[ns]"))
        else:
            shared = rr.TimeColumn("log_time", duration=log_t.astype("timedelta64[ns]"))
        # Device clocks differ in origin (boot time, epoch, zero): shown as their raw reading.
        device = rr.TimeColumn("device_time", duration=batch.publish_time.astype("timedelta64[ns]"))
        return [shared, device]

    def send(
        self,
        entity: str,
        batch: Channel,
        columns: Any,
        *,
        kind: str,
        panel: str | None,
        tab: str = TAB_OTHER,
        times: list[rr.TimeColumn] | None = None,
    ) -> None:
        """``send_columns`` one batch to ``entity`` and count its rows."""
        self.rec.send_columns(entity, indexes=times or self.times(batch), columns=columns)
        shown = self.shown.setdefault(entity, Shown(batch.topic, entity, kind, panel, tab))
        shown.rows += len(batch)

    def static(self, entity: str, *archetypes: Any) -> None:
        """Log per-entity constants once (the first batch decides)."""
        if entity in self._static:
            return
        self._static.add(entity)
        for archetype in archetypes:
            self.rec.log(entity, archetype, static=True)


def entity_of(topic: str, *parts: str) -> str:
    """The entity path under a topic (characters Rerun would need escaped become ``_``)."""
    base = re.sub(r"[^A-Za-z0-9_\-/]", "_", topic.rstrip("/")) or "/root"
    if not base.startswith("/"):
        base = "/" + base
    return "/".join([base, *(re.sub(r"[^A-Za-z0-9_\-]", "_", p) or "_" for p in parts)])


def _names(batch: Channel, key: str, width: int) -> list[str]:
    """Series names from a per-channel string list field, or 0..width-1."""
    col = batch.columns.get(key)
    if col is not None and len(col) and isinstance(col[0], list) and len(col[0]) == width:
        return [str(n) for n in col[0]]
    return [str(i) for i in range(width)]


def _scalars(
    ctx: ViewContext,
    batch: Channel,
    entity: str,
    values: np.ndarray,
    names: Sequence[str],
    panel: str | None,
    tab: str,
    times: list[rr.TimeColumn] | None = None,
) -> None:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None]
    ctx.static(entity, rr.SeriesLines(names=list(names)))
    fresh = entity not in ctx.shown
    ctx.send(
        entity,
        batch,
        rr.Scalars.columns(scalars=values),
        kind="scalars",
        panel=panel,
        tab=tab,
        times=times,
    )
    if fresh:
        ctx.shown[entity].series = values.shape[1]


class Converter:
    """Turns one channel's batches into entities; subclasses override :meth:`add`."""

    def __init__(self, ctx: ViewContext, topic: str, typename: str) -> None:
        self.ctx = ctx
        self.topic = topic
        self.typename = typename

    def add(self, batch: Channel) -> None:
        raise NotImplementedError


class ImuConverter(Converter):
    """Acceleration and angular velocity as x/y/z plots; orientation when the IMU has one."""

    def add(self, batch: Channel) -> None:
        ctx, t, topic = self.ctx, self.ctx.times(batch), self.topic
        src, ns = source_of(topic)  # a derived copy shares its source's plots
        for key, label in (("linear_acceleration", "acceleration"), ("angular_velocity", "gyro")):
            entity = entity_of(topic, key)
            _scalars(ctx, batch, entity, batch[key], _series("xyz", ns), f"{src} {label}",
                     TAB_IMU, t)  # fmt: skip
        cov = batch.columns.get("orientation_covariance")
        quat = batch.columns.get("orientation")
        known = cov is None or (cov.ndim == 2 and cov.shape[1] and (cov[:, 0] != -1).all())
        if quat is not None and known and not _identity(quat):  # covariance[0] = -1: none
            entity = entity_of(topic, "orientation")
            _scalars(ctx, batch, entity, quat, _series("xyzw", ns), f"{src} orientation",
                     TAB_ORIENTATION, t)  # fmt: skip


def _identity(quat: np.ndarray) -> bool:
    return bool((quat[:, :3] == 0).all() and ((quat[:, 3] == 1) | (quat[:, 3] == 0)).all())


# Insole cell centres on a right-foot outline (x lateral, y from toes down to heel, cm);
# the left foot is the mirror image.
CELL_XY = {
    "heel_l": (-1.6, 22.0), "heel_r": (1.6, 22.0), "arch": (1.6, 14.5),
    "met1": (-2.4, 7.5), "met3": (0.0, 7.0), "met5": (2.6, 8.5),
    "hallux": (-2.3, 2.0), "toes": (1.2, 3.0),
}  # fmt: skip
FOOT_OUTLINE = np.array(
    [(-1.0, 0.0), (-3.3, 1.0), (-4.0, 5.0), (-3.6, 10.0), (-2.6, 14.0), (-2.6, 19.0),
     (-2.2, 23.5), (0.0, 25.0), (2.2, 23.5), (3.0, 19.0), (3.4, 13.0), (4.2, 8.0),
     (3.6, 3.5), (2.2, 1.0), (-1.0, 0.0)], dtype=np.float32)  # fmt: skip
FOOT_GAP_CM = 6.0  # half distance between the two feet on the map
PRESSURE_FULL_KPA = 300.0  # top of the colour scale
_TURBO = np.array(
    [(48, 18, 59), (70, 134, 251), (26, 228, 182), (164, 252, 60), (251, 185, 56),
     (228, 70, 10), (122, 4, 3)], dtype=np.float64)  # fmt: skip


def pressure_colors(kpa: np.ndarray, full: float = PRESSURE_FULL_KPA) -> np.ndarray:
    """RGBA uint8 per value: a turbo-like ramp from 0 to ``full`` kPa."""
    u = np.clip(np.asarray(kpa, dtype=np.float64) / full, 0.0, 1.0) * (len(_TURBO) - 1)
    lo = np.floor(u).astype(int).clip(0, len(_TURBO) - 2)
    frac = (u - lo)[..., None]
    rgb = _TURBO[lo] * (1 - frac) + _TURBO[lo + 1] * frac
    alpha = np.full(rgb.shape[:-1] + (1,), 255.0)
    return np.concatenate([rgb, alpha], axis=-1).astype(np.uint8)


class InsoleConverter(Converter):
    """Per-foot heat map on a foot outline, per-cell pressure plots, and total load."""

    def add(self, batch: Channel) -> None:
        ctx, t, topic = self.ctx, self.ctx.times(batch), self.topic
        raw = batch["pressures"]
        if raw.dtype == object or raw.ndim != 2:  # ragged cells: plot what there is
            GenericConverter(ctx, topic, self.typename).add(batch)
            return
        kpa = raw.astype(np.float64)
        n, cells = kpa.shape
        names = _names(batch, "cell_names", cells)
        src, ns = source_of(topic)
        if ns is not None:  # a derived copy: its series over the source's plots, no map
            _scalars(ctx, batch, entity_of(topic, "pressures"), kpa, _series(names, ns),
                     f"{src} cells (kPa)", TAB_INSOLE, t)  # fmt: skip
            _scalars(ctx, batch, entity_of(topic, "total"), kpa.sum(axis=1), [topic],
                     TOTAL_PANEL, TAB_INSOLE, t)  # fmt: skip
            return
        side = -1.0 if "left" in topic else 1.0  # left foot: mirrored, drawn on the left
        xy = np.array([CELL_XY.get(c, (0.0, 12.0 + i)) for i, c in enumerate(names)], np.float32)
        outline = FOOT_OUTLINE.copy()
        for arr in (xy, outline):
            arr[:, 0] = arr[:, 0] * side + side * FOOT_GAP_CM
        line = entity_of(topic, "outline")
        ctx.static(line, rr.LineStrips2D([outline], colors=[(180, 180, 180)]))
        ctx.shown.setdefault(line, Shown(topic, line, "lines2d", "insole map", TAB_INSOLE))
        heat = entity_of(topic, "heatmap")
        ctx.static(heat, rr.Points2D(xy, labels=names, radii=1.2, show_labels=False))
        colors = rr.Points2D.columns(colors=pressure_colors(kpa).reshape(-1, 4))
        ctx.send(heat, batch, colors.partition([cells] * n), kind="points2d",
                 panel="insole map", tab=TAB_INSOLE, times=t)  # fmt: skip
        entity = entity_of(topic, "pressures")
        _scalars(ctx, batch, entity, kpa, names, f"{topic} cells (kPa)", TAB_INSOLE, t)
        total = entity_of(topic, "total")
        _scalars(ctx, batch, total, kpa.sum(axis=1), [topic], TOTAL_PANEL, TAB_INSOLE, t)


TOTAL_PANEL = "total load (kPa, sum of cells)"


# Built-in segments of LOWER_BODY_MARKERS (used when the log has no marker_set.json).
LOWER_BODY_SEGMENTS = (
    ("LASI", "RASI"), ("RASI", "RPSI"), ("RPSI", "LPSI"), ("LPSI", "LASI"),
    ("LASI", "LTHI"), ("LTHI", "LKNE"), ("LKNE", "LTIB"), ("LTIB", "LANK"),
    ("LANK", "LHEE"), ("LHEE", "LTOE"), ("LANK", "LTOE"),
    ("RASI", "RTHI"), ("RTHI", "RKNE"), ("RKNE", "RTIB"), ("RTIB", "RANK"),
    ("RANK", "RHEE"), ("RHEE", "RTOE"), ("RANK", "RTOE"),
)  # fmt: skip
MARKER_SET_ATTACHMENT = "marker_set.json"


def marker_segments(attachments: dict[str, tuple[str, bytes]]) -> list[tuple[str, str]]:
    """Segments from a ``marker_set.json`` attachment (``{"segments": [[a, b], ...]}``)."""
    if MARKER_SET_ATTACHMENT in attachments:
        try:
            doc = json.loads(attachments[MARKER_SET_ATTACHMENT][1])
            pairs = doc.get("segments") or doc.get("links") or doc.get("edges") or []
            out = [(str(a), str(b)) for a, b in pairs]
            if out:
                return out
        except (ValueError, TypeError, AttributeError):
            pass
    return list(LOWER_BODY_SEGMENTS)


def segment_strips(strips: np.ndarray) -> pa.Array:
    """(k, 2, 3) segment end points as Rerun's LineStrip3D arrow array, built in one go
    (the SDK's per-strip conversion costs ~15 us a segment)."""
    k = len(strips)
    dtype = rr.components.LineStrip3DBatch._ARROW_DATATYPE
    flat = pa.array(np.ascontiguousarray(strips, dtype=np.float32).reshape(-1), pa.float32())
    points = pa.FixedSizeListArray.from_arrays(flat, type=dtype.value_type)
    offsets = pa.array(np.arange(0, 2 * k + 1, 2, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, points, type=dtype)


class MarkerConverter(Converter):
    """Visible markers as labelled 3D points, and line segments between visible pairs."""

    def add(self, batch: Channel) -> None:
        ctx, t = self.ctx, self.ctx.times(batch)
        pos = batch["positions"]
        if pos.dtype == object or pos.ndim != 3:
            GenericConverter(ctx, self.topic, self.typename).add(batch)
            return
        n, m, _ = pos.shape
        names = _names(batch, "names", m)
        vis = batch.columns.get("visible")
        visible = np.isfinite(pos).all(axis=2)
        if vis is not None and vis.dtype != object and vis.shape == (n, m):
            visible &= vis.astype(bool)
        points = entity_of(self.topic, "points")
        if visible.all():
            ctx.static(
                points, rr.Points3D.from_fields(labels=names, radii=0.012, show_labels=False)
            )
            cols = rr.Points3D.columns(positions=pos.reshape(-1, 3)).partition([m] * n)
        else:
            ctx.static(points, rr.Points3D.from_fields(radii=0.012, show_labels=False))
            labels = np.broadcast_to(np.array(names, dtype=object), (n, m))[visible]
            cols = rr.Points3D.columns(positions=pos[visible], labels=list(labels)).partition(
                visible.sum(axis=1)
            )
        ctx.send(points, batch, cols, kind="points3d", panel="3D", tab="3D", times=t)
        index = {name: i for i, name in enumerate(names)}
        pairs = [
            (index[a], index[b])
            for a, b in marker_segments(ctx.attachments)
            if a in index and b in index
        ]
        if pairs:
            a, b = np.array(pairs).T
            ok = visible[:, a] & visible[:, b]  # (n, segments)
            strips = np.stack([pos[:, a], pos[:, b]], axis=2)[ok]  # (k, 2, 3)
            lines = entity_of(self.topic, "segments")
            ctx.static(lines, rr.LineStrips3D.from_fields(colors=[(200, 200, 255)], radii=0.004))
            col = rr.LineStrips3D.columns(strips=segment_strips(strips)).partition(ok.sum(axis=1))
            ctx.send(lines, batch, col, kind="lines3d", panel="3D", tab="3D", times=t)


class JointStateConverter(Converter):
    """Joint angles (and velocities, efforts when present) as named plots."""

    def add(self, batch: Channel) -> None:
        ctx, t = self.ctx, self.ctx.times(batch)
        pos = batch.columns.get("position")
        if pos is None or pos.dtype == object or pos.ndim != 2:
            GenericConverter(ctx, self.topic, self.typename).add(batch)
            return
        names = _names(batch, "name", pos.shape[1])
        leg = set(names) <= set(cat.LEG_JOINTS)
        if leg:  # one plot per joint: truth, marker estimate and synthesis overlay there
            for k, joint in enumerate(names):
                _scalars(ctx, batch, entity_of(self.topic, "position", joint), pos[:, k],
                         [self.topic], f"{joint} flexion (rad)", TAB_JOINTS, t)  # fmt: skip
            return
        src, ns = source_of(self.topic)
        panel = f"{src} joint angles (rad)"
        tab = TAB_JOINTS
        for key in ("position", "velocity", "effort"):
            values = batch.columns.get(key)
            if values is None or values.dtype == object or values.ndim != 2 or not values.shape[1]:
                continue
            this_panel = panel if key == "position" else f"{self.topic} {key}"
            series = _series(names, ns)
            _scalars(ctx, batch, entity_of(self.topic, key), values, series, this_panel, tab, t)


class ImageConverter(Converter):
    """Compressed video frames as encoded images (decoded by the viewer, not here)."""

    MEDIA = {"jpeg": "image/jpeg", "jpg": "image/jpeg", "png": "image/png"}

    def add(self, batch: Channel) -> None:
        fmt = [str(f).lower() for f in batch["format"]]
        media = [next((v for k, v in self.MEDIA.items() if k in f), "image/jpeg") for f in fmt]
        blobs = [bytes(b) for b in batch["data"]]
        self.ctx.send(
            entity_of(self.topic, "image"),
            batch,
            rr.EncodedImage.columns(blob=blobs, media_type=media),
            kind="image",
            panel=self.topic,
            tab="video",
        )


class StampConverter(Converter):
    """Stamp events: a text log, and per device a marker series shown on every plot."""

    def add(self, batch: Channel) -> None:
        ctx = self.ctx
        devices = [str(d) for d in batch["device"]]
        idx = batch["stamp_index"]
        conf = batch["confidence"]
        text = [
            f"{self.topic}: {d} stamp #{int(i)} (confidence {float(c):.2f})"
            for d, i, c in zip(devices, idx, conf, strict=True)
        ]
        log = entity_of(self.topic, "log")
        ctx.send(
            log,
            batch,
            rr.TextLog.columns(text=text, level=["INFO"] * len(text)),
            kind="text",
            panel="events",
            tab=TAB_OTHER,
        )
        truth = cat.is_truth(self.topic)
        for device in sorted(set(devices)):
            rows = np.array([d == device for d in devices])
            sub = Channel(self.topic, self.typename, batch.log_time[rows], batch.publish_time[rows])
            entity = entity_of(self.topic, "markers", device)
            ctx.static(
                entity,
                rr.SeriesPoints(
                    names=[f"{'true' if truth else 'detected'} stamp {device}"],
                    markers=["cross" if truth else "diamond"],
                    marker_sizes=[6.0],
                ),
            )
            ctx.send(
                entity,
                sub,
                rr.Scalars.columns(scalars=np.zeros(len(sub))),
                kind="markers",
                panel=None,
                tab=TAB_OTHER,
            )


# Text events (LSL string markers, C3D events); the importers add the type to the catalogue.
TEXT_EVENT = getattr(cat, "TEXT_EVENT", "motionlog_msgs/msg/TextEvent")


class TextEventConverter(Converter):
    """Text events as rows of a text log."""

    def add(self, batch: Channel) -> None:
        source = batch.columns.get("source")
        texts = batch["text"]
        rows = [
            f"{source[i]}: {texts[i]}" if source is not None and source[i] else str(texts[i])
            for i in range(len(batch))
        ]
        self.ctx.send(entity_of(self.topic, "log"), batch, rr.TextLog.columns(text=rows),
                      kind="text", panel="events", tab=TAB_OTHER)  # fmt: skip


class GaitConverter(Converter):
    """Gait phase, speed, pelvis velocity and stance as plots; pelvis position in 3D.

    Plots are shared by every GaitState channel (truth and estimates overlay), so each
    series carries its topic in its name.
    """

    PLOTS = (
        ("phase", ("phase",), "gait phase"),
        ("speed", ("speed",), "walking speed (m/s)"),
        ("pelvis_velocity", ("x", "y", "z"), "pelvis velocity (m/s)"),
        ("stance", ("left stance", "right stance", "walking"), "stance"),
    )

    # labels that fill only some fields (issue 11): the others are zeros, not drawn
    ONLY = {
        "/gait/phase": ("phase", "stance"),
        "/gait/velocity_mocap": ("speed", "pelvis_velocity"),
    }

    def add(self, batch: Channel) -> None:
        ctx, t, e = self.ctx, self.ctx.times(batch), self.topic
        stance = np.stack([batch["left_stance"], batch["right_stance"], batch["walking"]], axis=1)
        only = self.ONLY.get(e)
        for key, series, panel in self.PLOTS:
            if only is not None and key not in only:
                continue
            values = stance if key == "stance" else batch[key]
            names = [f"{e} {s}" for s in series]
            _scalars(ctx, batch, entity_of(e, key), values, names, panel, TAB_GAIT, t)
        if e == "/gait/phase":
            return
        pelvis = entity_of(e, "pelvis")
        ctx.static(pelvis, rr.Points3D.from_fields(radii=0.03, colors=[(255, 160, 0)]))
        positions = rr.Points3D.columns(positions=np.asarray(batch["pelvis_position"], np.float64))
        ctx.send(pelvis, batch, positions, kind="points3d", panel="3D", tab="3D", times=t)


class ScalarsConverter(Converter):
    """``motionlog_msgs/Scalars``: one plot of the named values."""

    def add(self, batch: Channel) -> None:
        values = batch.columns.get("values")
        if values is None or values.dtype == object or values.ndim != 2:
            GenericConverter(self.ctx, self.topic, self.typename).add(batch)
            return
        names = _names(batch, "names", values.shape[1])
        _scalars(
            self.ctx,
            batch,
            entity_of(self.topic, "values"),
            values,
            names,
            self.topic,
            _tab_of(self.topic),
        )


def _tab_of(topic: str) -> str:
    if topic.startswith(("/gait/", "/truth/", "/synth/", "/robot/")):
        return TAB_GAIT
    return TAB_OTHER


IGNORED_FIELDS = ("stamp", "frame_id")


def numeric_fields(batch: Channel) -> dict[str, np.ndarray]:
    """The plottable columns of a batch: numeric, non-empty, not the header."""
    out = {}
    for key, col in batch.columns.items():
        if key.split(".")[-1] in IGNORED_FIELDS or col.dtype == object:
            continue
        if col.dtype.kind not in "biuf" or (col.ndim == 2 and not col.shape[1]) or col.ndim > 2:
            continue
        if col.dtype == np.int64 and col.size and np.abs(col).max() > EPOCH_2000_NS // 1000:
            continue  # nanosecond times (builtin_interfaces/Time) are timelines, not values
        out[key] = col
    return out


class GenericConverter(Converter):
    """Any other channel: each numeric field as a plot, else one text row per message."""

    def add(self, batch: Channel) -> None:
        ctx = self.ctx
        fields = numeric_fields(batch)
        t = ctx.times(batch)
        for key, col in fields.items():
            width = 1 if col.ndim == 1 else col.shape[1]
            names = [key] if width == 1 else [f"{key}[{i}]" for i in range(width)]
            _scalars(
                ctx,
                batch,
                entity_of(self.topic, *key.split(".")),
                col,
                names,
                self.topic,
                _tab_of(self.topic),
                t,
            )
        if not fields:
            text = [_row_text(batch, i) for i in range(len(batch))]
            ctx.send(
                entity_of(self.topic, "log"),
                batch,
                rr.TextLog.columns(text=text),
                kind="text",
                panel="events",
                tab=TAB_OTHER,
                times=t,
            )


def _row_text(batch: Channel, i: int, limit: int = 200) -> str:
    parts = []
    for key, col in batch.columns.items():
        value = col[i]
        if isinstance(value, bytes):
            value = f"<{len(value)} bytes>"
        parts.append(f"{key}={value}")
    text = f"{batch.topic} [{batch.type}] " + ", ".join(parts)
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass(frozen=True)
class Route:
    """Which converter shows a channel: by topic prefix, message type, or both."""

    converter: Callable[[ViewContext, str, str], Converter]
    prefix: str | None = None
    type: str | None = None

    def matches(self, topic: str, typename: str) -> bool:
        return (self.prefix is None or topic.startswith(self.prefix)) and (
            self.type is None or typename == self.type
        )


# First match wins. Derived channel families add their rows here as they land.
ROUTES: list[Route] = [
    Route(ImuConverter, type=cat.IMU),
    Route(InsoleConverter, type=cat.INSOLE),
    Route(MarkerConverter, type=cat.MARKERS),
    Route(JointStateConverter, type=cat.JOINT_STATE),
    Route(ImageConverter, type=cat.COMPRESSED_IMAGE),
    Route(StampConverter, type=cat.STAMP_EVENT),
    Route(TextEventConverter, type=TEXT_EVENT),
    Route(GaitConverter, type=cat.GAIT_STATE),
    Route(ScalarsConverter, type=cat.SCALARS),
]



def converter_for(ctx: ViewContext, topic: str, typename: str) -> Converter:
    """The converter of a channel (the generic one when no route matches)."""
    from .view_routes import routes

    for route in routes():
        if route.matches(topic, typename):
            return route.converter(ctx, topic, typename)
    return GenericConverter(ctx, topic, typename)
