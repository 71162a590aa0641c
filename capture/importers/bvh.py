"""BVH motion files: any hierarchy, any rotation order per joint, position channels anywhere.

One message per frame on ``/mocap/skeleton`` (JointState; ``name`` = ``<joint>.<channel>``
for every channel, ``position`` = the channel values in rad and m) and the forward-kinematics
joint positions on ``/mocap/joints`` (MarkerSet, m, the BVH's own axes: y up). The hierarchy
travels as two attachments, the original HIERARCHY text and a JSON description.

BVH conventions used here: a joint's rotation is the product of its rotation channels in the
order listed (intrinsic, ``Zrotation Xrotation Yrotation`` -> Rz @ Rx @ Ry), angles in
degrees; a joint's position channels replace its OFFSET on their axes (the OFFSET is the rest
pose, as Axis Neuron and most exporters write it). Lengths have no unit in BVH: ``unit="auto"``
picks m, cm, mm, in or CMU units (1/0.45 in, the CMU conversions) from the rest-pose height.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Device, Session, StreamSamples
from .common import device_name, frame_times, read_text

LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
BODY_HEIGHT_M = (1.2, 2.2)  # rest-pose heights that identify the length unit
CHANNEL_NAMES = {
    f"{axis}{kind}": (kind, "xyz".index(axis.lower()))
    for axis in "XYZ"
    for kind in ("position", "rotation")
}


@dataclass
class BvhJoint:
    """One joint (or End Site) of a BVH hierarchy."""

    name: str
    parent: int  # index into the joint list, -1 for a root
    offset: np.ndarray  # (3,), file units
    channels: list[str] = field(default_factory=list)  # e.g. Xposition, Zrotation
    end_site: bool = False
    line: int = 0

    @property
    def rotation_order(self) -> str:
        """The rotation channels' axes in order, e.g. ``ZXY`` ('' without rotations)."""
        return "".join(c[0].upper() for c in self.channels if c.endswith("rotation"))


@dataclass
class BvhMotion:
    """A parsed BVH file: the hierarchy, the frame period and one row of values per frame."""

    joints: list[BvhJoint]
    frame_time: float  # s
    values: np.ndarray  # (frames, channels), file units and degrees
    hierarchy_text: str

    @property
    def channel_names(self) -> list[str]:
        return [f"{j.name}.{c}" for j in self.joints for c in j.channels]

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.frame_time


def _norm_channel(token: str, path: Path, line: int) -> str:
    for name in CHANNEL_NAMES:
        if token.lower() == name.lower():
            return name
    raise MotionlogError(f"{path}:{line}: unknown BVH channel {token!r}")


def parse_hierarchy(lines: list[str], path: Path) -> tuple[list[BvhJoint], int]:
    """Parse HIERARCHY ... up to MOTION; returns the joints and the index of the MOTION line."""
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pending: BvhJoint | None = None
    names: set[str] = set()
    i = 0
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines) or lines[i].split()[0].upper() != "HIERARCHY":
        raise MotionlogError(f"{path}:{i + 1}: not a BVH file (no HIERARCHY)")
    start = i + 1
    for i in range(start, len(lines)):
        tok = lines[i].split()
        ln = i + 1
        if not tok:
            continue
        key = tok[0].upper()
        if key == "MOTION":
            if stack or pending is not None:
                raise MotionlogError(f"{path}:{ln}: MOTION inside an open joint (missing '}}')")
            if not joints:
                raise MotionlogError(f"{path}:{ln}: hierarchy without joints")
            return joints, i
        if key in ("ROOT", "JOINT"):
            if len(tok) < 2:
                raise MotionlogError(f"{path}:{ln}: {tok[0]} without a name")
            if key == "JOINT" and not stack:
                raise MotionlogError(f"{path}:{ln}: JOINT outside a ROOT")
            name = " ".join(tok[1:])
            if name in names:
                raise MotionlogError(f"{path}:{ln}: joint {name!r} defined twice")
            names.add(name)
            pending = BvhJoint(name, stack[-1] if stack else -1, np.zeros(3), line=ln)
        elif key == "END":
            if not stack:
                raise MotionlogError(f"{path}:{ln}: End Site outside a joint")
            parent = joints[stack[-1]].name
            name = f"{parent}_EndSite"
            while name in names:
                name += "_"
            names.add(name)
            pending = BvhJoint(name, stack[-1], np.zeros(3), end_site=True, line=ln)
        elif key == "{":
            if pending is None:
                raise MotionlogError(f"{path}:{ln}: '{{' without a joint")
            joints.append(pending)
            stack.append(len(joints) - 1)
            pending = None
        elif key == "}":
            if not stack:
                raise MotionlogError(f"{path}:{ln}: unbalanced '}}'")
            stack.pop()
        elif key == "OFFSET":
            if not stack:
                raise MotionlogError(f"{path}:{ln}: OFFSET outside a joint")
            try:
                joints[stack[-1]].offset = np.array([float(v) for v in tok[1:4]])
            except ValueError:
                raise MotionlogError(f"{path}:{ln}: OFFSET needs 3 numbers") from None
            if len(tok) != 4:
                raise MotionlogError(f"{path}:{ln}: OFFSET needs 3 numbers, got {len(tok) - 1}")
        elif key == "CHANNELS":
            if not stack:
                raise MotionlogError(f"{path}:{ln}: CHANNELS outside a joint")
            try:
                count = int(tok[1])
            except (IndexError, ValueError):
                raise MotionlogError(f"{path}:{ln}: CHANNELS needs a count") from None
            if len(tok) - 2 != count:
                raise MotionlogError(
                    f"{path}:{ln}: CHANNELS declares {count}, lists {len(tok) - 2}"
                )
            joints[stack[-1]].channels = [_norm_channel(t, path, ln) for t in tok[2:]]
        else:
            raise MotionlogError(f"{path}:{ln}: unexpected {tok[0]!r} in HIERARCHY")
    raise MotionlogError(f"{path}: truncated BVH: no MOTION section")


def parse_bvh(path: str | Path, text: str | None = None) -> BvhMotion:
    """Parse a BVH file; every error names the file and the line."""
    path = Path(path)
    text = read_text(path) if text is None else text
    lines = text.splitlines()
    joints, motion = parse_hierarchy(lines, path)
    n_channels = sum(len(j.channels) for j in joints)
    header: dict[str, str] = {}
    i = motion + 1
    while i < len(lines) and len(header) < 2:
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep or key.strip().lower() not in ("frames", "frame time"):
            raise MotionlogError(f"{path}:{i}: expected 'Frames:' and 'Frame Time:', got {line!r}")
        header[key.strip().lower()] = value.strip()
    if len(header) < 2:
        raise MotionlogError(f"{path}: truncated BVH: MOTION without 'Frames:'/'Frame Time:'")
    try:
        n_frames = int(header["frames"])
        frame_time = float(header["frame time"])
    except ValueError:
        raise MotionlogError(f"{path}:{i}: bad 'Frames:' or 'Frame Time:' value") from None
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise MotionlogError(f"{path}:{i}: Frame Time must be positive, got {frame_time}")
    if n_frames <= 0:
        raise MotionlogError(f"{path}:{i}: 'Frames: {n_frames}': no motion to import")
    values = np.empty((n_frames, n_channels))
    f = 0
    for k in range(i, len(lines)):
        tok = lines[k].split()
        if not tok:
            continue
        if f >= n_frames:
            raise MotionlogError(f"{path}:{k + 1}: more frames than 'Frames: {n_frames}'")
        if len(tok) != n_channels:
            raise MotionlogError(
                f"{path}:{k + 1}: frame {f} has {len(tok)} values, the hierarchy has "
                f"{n_channels} channels"
            )
        try:
            values[f] = np.array(tok, dtype=np.float64)
        except ValueError:
            raise MotionlogError(f"{path}:{k + 1}: frame {f} has a non-numeric value") from None
        f += 1
    if f < n_frames:
        raise MotionlogError(
            f"{path}:{len(lines)}: truncated BVH: ends after {f} of {n_frames} frames"
        )
    hierarchy_text = "\n".join(lines[:motion]) + "\n"
    return BvhMotion(joints, frame_time, values, hierarchy_text)


def _axis_rotations(axis: int, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices about x/y/z (0/1/2) by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((len(angle), 3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, a, a] = c
    out[:, a, b] = -s
    out[:, b, a] = s
    out[:, b, b] = c
    return out


def local_transforms(bvh: BvhMotion, rest_pose: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per joint and frame: rotation (J, F, 3, 3) and translation from the parent (J, F, 3).

    ``rest_pose`` ignores the channels (offsets only, no rotation)."""
    n = len(bvh.values)
    rots = np.empty((len(bvh.joints), n, 3, 3))
    trans = np.empty((len(bvh.joints), n, 3))
    col = 0
    for j, joint in enumerate(bvh.joints):
        r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        t = np.broadcast_to(joint.offset, (n, 3)).copy()
        for ch in joint.channels:
            kind, axis = CHANNEL_NAMES[ch]
            if rest_pose:
                col += 1
                continue
            v = bvh.values[:, col]
            if kind == "position":
                t[:, axis] = v
            else:
                r = r @ _axis_rotations(axis, np.deg2rad(v))
            col += 1
        rots[j], trans[j] = r, t
    return rots, trans


def forward_kinematics(bvh: BvhMotion, local: tuple | None = None) -> np.ndarray:
    """World positions of every joint and End Site, (frames, joints, 3) in file units."""
    rots, trans = local if local is not None else local_transforms(bvh)
    n = rots.shape[1]
    g_rot = np.empty_like(rots)
    g_pos = np.empty((len(bvh.joints), n, 3))
    for j, joint in enumerate(bvh.joints):  # parents always come before their children
        if joint.parent < 0:
            g_rot[j] = rots[j]
            g_pos[j] = trans[j]
        else:
            p = joint.parent
            g_rot[j] = g_rot[p] @ rots[j]
            g_pos[j] = g_pos[p] + np.einsum("fij,fj->fi", g_rot[p], trans[j])
    return g_pos.transpose(1, 0, 2)


def rest_height(bvh: BvhMotion) -> float:
    """Vertical (y) extent of the skeleton in its rest pose, file units."""
    rest = BvhMotion(bvh.joints, bvh.frame_time, np.zeros((1, len(bvh.channel_names))), "")
    rots, trans = local_transforms(rest, rest_pose=True)
    y = forward_kinematics(rest, (rots, trans))[0, :, 1]
    return float(y.max() - y.min())


def detect_unit(bvh: BvhMotion) -> str | None:
    """The length unit whose rest-pose height is a human's, or None if none fits."""
    height = rest_height(bvh)
    for unit, scale in LENGTH_UNITS.items():
        if BODY_HEIGHT_M[0] <= height * scale <= BODY_HEIGHT_M[1]:
            return unit
    return None


def hierarchy_json(bvh: BvhMotion, unit: str) -> dict:
    """The hierarchy as a JSON document (offsets in metres and in file units)."""
    scale = LENGTH_UNITS[unit]
    return {
        "format": "bvh",
        "length_unit": unit,
        "up_axis": "y",
        "frame_time_s": bvh.frame_time,
        "frames": len(bvh.values),
        "joints": [
            {
                "name": j.name,
                "parent": bvh.joints[j.parent].name if j.parent >= 0 else None,
                "offset": j.offset.tolist(),
                "offset_m": (j.offset * scale).tolist(),
                "channels": j.channels,
                "rotation_order": j.rotation_order,
                "end_site": j.end_site,
            }
            for j in bvh.joints
        ],
    }


def skeleton_columns(bvh: BvhMotion, unit: str) -> np.ndarray:
    """Channel values in state units: rotations in rad, positions in m, (frames, channels)."""
    scale = LENGTH_UNITS[unit]
    kinds = [CHANNEL_NAMES[c][0] for j in bvh.joints for c in j.channels]
    factor = np.array([np.pi / 180.0 if k == "rotation" else scale for k in kinds])
    return bvh.values * factor


MARKER_SET_ATTACHMENT = "marker_set.json"  # the viewer draws its segments between markers


def bone_segments(hierarchy: dict) -> list[tuple[str, str]]:
    """(parent, child) joint-name pairs of a hierarchy JSON: the bones to draw."""
    return [(j["parent"], j["name"]) for j in hierarchy["joints"] if j["parent"] is not None]


def add_bone_segments(session: Session) -> None:
    """Add a ``marker_set.json`` attachment with the bones of every BVH hierarchy in the
    session (so ``/mocap/joints`` is drawn as a skeleton), unless one is already there."""
    names = {name for name, _t, _d in session.attachments}
    if MARKER_SET_ATTACHMENT in names:
        return
    segments: list[tuple[str, str]] = []
    for name, _t, data in session.attachments:
        if name.startswith("bvh/") and name.endswith("/hierarchy.json"):
            segments += bone_segments(json.loads(data))
    if segments:
        doc = {"segments": [list(s) for s in dict.fromkeys(segments)], "source": "bvh"}
        session.attachments.append((MARKER_SET_ATTACHMENT, "application/json",
                                    json.dumps(doc).encode()))  # fmt: skip


def import_bvh(path: str | Path, device: str | None = None, unit: str = "auto") -> Session:
    """A session from one BVH file: /mocap/skeleton and /mocap/joints, one device."""
    path = Path(path)
    if unit != "auto" and unit not in LENGTH_UNITS:
        raise MotionlogError(
            f"{path}: unknown BVH length unit {unit!r} (auto, {', '.join(LENGTH_UNITS)})"
        )
    bvh = parse_bvh(path)
    unit_source = "given"
    if unit == "auto":
        found = detect_unit(bvh)
        unit, unit_source = (found, "rest-pose height") if found else ("cm", "assumed")
    dev = device_name(path, device)
    n = len(bvh.values)
    t = frame_times(n, bvh.rate_hz)
    scale = LENGTH_UNITS[unit]
    joints = bvh.joints
    pos = forward_kinematics(bvh) * scale
    finite = np.isfinite(bvh.values).all(axis=1)  # a frame with NaN/inf: nothing of it known
    visible = np.isfinite(pos).all(axis=2) & finite[:, None]
    pos[~visible] = np.nan
    warnings = []
    if not finite.all():
        bad = np.flatnonzero(~finite)
        warnings.append(
            f"{path.name}: {len(bad)} frames hold NaN/inf values (first: frame {bad[0]}); "
            "their joints are marked not visible"
        )
    skeleton = StreamSamples(
        topic="/mocap/skeleton",
        type=catalogue.JOINT_STATE,
        device=dev,
        host_time=t,
        device_time=t.copy(),
        columns={"position": skeleton_columns(bvh, unit)},
        static={"name": bvh.channel_names, "frame_id": "bvh"},
    )
    markers = StreamSamples(
        topic="/mocap/joints",
        type=catalogue.MARKERS,
        device=dev,
        host_time=t,
        device_time=t.copy(),
        columns={"positions": pos.reshape(n, -1), "visible": visible},
        static={"names": [j.name for j in joints], "frame_id": "bvh_world"},
    )
    hier = hierarchy_json(bvh, unit)
    return Session(
        streams=[skeleton, markers],
        devices=[
            Device(
                dev,
                "mocap",
                [skeleton.topic, markers.topic],
                bvh.rate_hz,
                clock="BVH frame counter x Frame Time, t = 0 at frame 0",
            )
        ],  # fmt: skip
        metadata={
            f"motionlog.import.{dev}": {
                "file": str(path),
                "format": "bvh",
                "device": dev,
                "frames": n,
                "rate_hz": bvh.rate_hz,
                "length_unit": unit,
                "length_unit_from": unit_source,
                "rest_height_m": rest_height(bvh) * scale,
                "up_axis": "y",
                "channels": len(bvh.channel_names),
                "joints": len(joints),
                "hierarchy_attachment": f"bvh/{dev}/hierarchy.json",
                "warnings": warnings
                + (
                    [f"{path.name}: length unit not recognised, assumed cm (--bvh-unit)"]
                    if unit_source == "assumed"
                    else []
                ),
            }
        },
        attachments=[
            (f"bvh/{dev}/hierarchy.bvh", "text/plain", bvh.hierarchy_text.encode()),
            (f"bvh/{dev}/hierarchy.json", "application/json", json.dumps(hier).encode()),
        ],
    )
