"""The simulated rig: one walking subject seen by nine devices, plus ground truth.

``simulate(duration_s, seed)`` plans the seed-003 protocol, renders one body motion and
samples it with every device at that device's own (drifting, jittering, dropping) clock.
"""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np

from motionlog.capture.samples import Device, Session, StreamSamples
from motionlog.schemas import catalogue as cat

from . import protocol
from .body import Motion, build_motion
from .clocks import MODEL, DeviceClock, random_clock, sample_times
from .kinematics import pose_at
from .sensors import ImuModel, glove_columns, imu_columns, insole_columns, marker_columns
from .skeleton import MARKER_SEGMENTS
from .subjects import DEFAULT_SUBJECT, Subject, nominal_markers, placed_markers
from .subjects import subject as make_subject
from .video import FrameRenderer, SideCamera, project_frames

DEFAULT_EPOCH_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z
REFERENCE_GROUP = "mocap_sync"

# device -> (kind, topic, rate, sync group, dropout rate per sample, bursts per second)
DEVICES = {
    "pelvis_imu": ("imu", "/imu/pelvis", 100.0, REFERENCE_GROUP, 0.002, 0.05),
    "left_foot_imu": ("imu", "/imu/left_foot", 100.0, REFERENCE_GROUP, 0.002, 0.05),
    "right_foot_imu": ("imu", "/imu/right_foot", 100.0, REFERENCE_GROUP, 0.002, 0.05),
    "left_insole": ("insole", "/insole/left", 100.0, None, 0.004, 0.2),
    "right_insole": ("insole", "/insole/right", 100.0, None, 0.004, 0.2),
    "mocap": ("mocap", "/mocap/markers", 120.0, REFERENCE_GROUP, 0.0, 0.0),
    "left_glove": ("glove", "/glove/left", 100.0, None, 0.001, 0.02),
    "right_glove": ("glove", "/glove/right", 100.0, None, 0.001, 0.02),
    "side_camera": ("camera", "/camera/side/image/compressed", 30.0, None, 0.0, 0.0),
}
JITTER_NS = {"imu": 2e5, "insole": 4e5, "mocap": 2e4, "glove": 3e5, "camera": 5e5}
LATENCY_MS = {"imu": 4.0, "insole": 8.0, "mocap": 3.0, "glove": 6.0, "camera": 35.0}
TRUTH_TOPICS = ["/truth/gait", "/truth/joint_states", "/truth/stamps"]


def _clocks(rng: np.random.Generator) -> dict[str, DeviceClock]:
    shared = random_clock(rng, jitter_ns=0, latency_ms=1, burst_rate_hz=0, dropout_rate=0)
    out = {}
    for name, (kind, _, _, group, drop, burst) in DEVICES.items():
        own = random_clock(
            rng,
            jitter_ns=JITTER_NS[kind],
            latency_ms=LATENCY_MS[kind],
            burst_rate_hz=burst,
            dropout_rate=drop,
        )
        if group == REFERENCE_GROUP:  # one hardware sync line: one clock, own link
            own = DeviceClock(
                shared.offset_ns,
                shared.drift_ppm,
                own.jitter_ns,
                own.latency_ms,
                own.latency_jitter_ms,
                own.burst_rate_hz,
                own.dropout_rate,
            )
        out[name] = own
    return out


def _clock_words(name: str, clock: DeviceClock) -> str:
    group = DEVICES[name][3]
    base = f"hardware sync line {group}" if group else "free-running crystal"
    return (
        f"{base}; jitter ~{clock.jitter_ns / 1e3:.0f} us; link latency ~{clock.latency_ms:.0f} ms"
    )


def simulate(
    duration_s: float,
    seed: int,
    *,
    video: bool = True,
    start_epoch_ns: int = DEFAULT_EPOCH_NS,
    subject: int = DEFAULT_SUBJECT,
) -> Session:
    """A deterministic simulated session of ``duration_s`` seconds of subject ``subject``
    (see :mod:`.subjects`) for ``seed`` (the session's randomness)."""
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration_s must be a positive number of seconds, got {duration_s}")
    subj = make_subject(subject)
    streams_rng = np.random.SeedSequence(seed).spawn(len(DEVICES) + 5)
    rng = {
        name: np.random.default_rng(s)
        for name, s in zip(
            ["protocol", "body", "clocks", "truth", *DEVICES, "placement"], streams_rng, strict=True
        )
    }
    body = subj.body
    style = None if subject == DEFAULT_SUBJECT else subj.style
    segments = protocol.plan_protocol(duration_s, rng["protocol"], style, body.thigh + body.shank)
    motion = build_motion(segments, duration_s, rng["body"], body, style)
    placement = placed_markers(subj, rng["placement"])
    clocks = _clocks(rng["clocks"])
    imus = {
        name: ImuModel.random(name.removesuffix("_imu"), rng["clocks"])
        for name in ("pelvis_imu", "left_foot_imu", "right_foot_imu")
    }

    streams: list[StreamSamples] = []
    devices: list[Device] = []
    dropped: dict[str, int] = {}
    camera = SideCamera()
    for name, (kind, topic, rate, group, _, _) in DEVICES.items():
        if kind == "camera" and not video:
            continue
        r = rng[name]
        times = sample_times(clocks[name], rate, duration_s, start_epoch_ns, r)
        dropped[name] = times.dropped
        t = times.true_s
        spec = cat.CATALOGUE[topic]
        static: dict = {"frame_id": spec.frame}
        render = None
        if kind == "imu":
            cols = imu_columns(motion, imus[name], t, rate, r)
            static.update(
                orientation_covariance=[
                    np.radians(0.3) ** 2,
                    0,
                    0,
                    0,
                    np.radians(0.3) ** 2,
                    0,
                    0,
                    0,
                    np.radians(1.0) ** 2,
                ],
                angular_velocity_covariance=[0.004**2, 0, 0, 0, 0.004**2, 0, 0, 0, 0.004**2],
                linear_acceleration_covariance=[0.03**2, 0, 0, 0, 0.03**2, 0, 0, 0, 0.03**2],
            )
        elif kind == "insole":
            cols = insole_columns(motion, name.split("_")[0], t, r)
            static["cell_names"] = list(cat.INSOLE_CELLS)
        elif kind == "mocap":
            cols = marker_columns(motion, t, r, rate, placement)
            static["names"] = list(cat.LOWER_BODY_MARKERS)
        elif kind == "glove":
            cols = glove_columns(motion, name.split("_")[0], t, r, rate)
            static["name"] = list(cat.GLOVE_JOINTS)
        else:
            cols = {}
            static["format"] = "jpeg"
            render = FrameRenderer(project_frames(motion, t, camera), camera)
        streams.append(
            StreamSamples(
                topic, spec.type, name, times.host_ns, times.device_ns, cols, static, render
            )
        )
        devices.append(Device(name, kind, [topic], rate, group, _clock_words(name, clocks[name])))

    streams += _truth_streams(motion, duration_s, start_epoch_ns)
    devices.append(Device("truth", "truth", TRUTH_TOPICS, 100.0, None, "true session time"))
    metadata = {
        "motionlog.session": {
            "subject": subj.name,
            "source": "sim",
            "seed": int(seed),
            "duration_s": float(duration_s),
            "protocol": protocol.describe(),
            "start_epoch_ns": int(start_epoch_ns),
        },
        "motionlog.truth": _truth_record(motion, segments, clocks, imus, dropped, duration_s)
        | {"subject": subj.to_json(), "marker_placement": placement},
    }
    return Session(streams, devices, metadata, _attachments(camera, subj))


def _truth_streams(motion: Motion, duration_s: float, epoch: int) -> list[StreamSamples]:
    n = int(np.floor(duration_s * 100.0)) + 1
    true_ns = np.arange(n, dtype=np.int64) * 10_000_000
    true_ns = true_ns[true_ns <= int(duration_s * 1e9)]
    t = true_ns / 1e9
    i, f = motion.index(t)
    lerp = Motion.lerp
    vel = np.gradient(motion.pelvis, motion.t[1] - motion.t[0], axis=0)
    heading = np.angle(np.exp(1j * lerp(motion.heading, i, f)))
    stance = {
        s: motion.feet[s].contact[np.clip(i + (f > 0.5), 0, len(motion.t) - 1)]
        for s in ("left", "right")
    }
    walking = motion.walking[np.clip(i + (f > 0.5), 0, len(motion.t) - 1)]
    phase = np.where(walking, lerp(motion.phase, i, f), 0.0)
    # the grid holds phase in [0, 1): interpolating across the wrap at right toe-off would blur
    wrap = motion.phase[i + 1] < motion.phase[i] - 0.5
    phase[wrap] = np.mod(
        motion.phase[i[wrap]] + f[wrap] * (motion.phase[i[wrap] + 1] + 1 - motion.phase[i[wrap]]),
        1.0,
    )
    gait = {
        "phase": phase.astype(np.float32),
        "speed": lerp(motion.speed, i, f).astype(np.float32),
        "pelvis_velocity": lerp(vel, i, f),
        "pelvis_position": lerp(motion.pelvis, i, f),
        "heading": heading.astype(np.float32),
        "left_stance": stance["left"],
        "right_stance": stance["right"],
        "walking": walking,
    }
    pose = pose_at(motion, t)
    joints = np.stack(
        [
            pose.legs[side].__dict__[j]
            for side in ("right", "left")
            for j in ("hip_flex", "knee_flex", "ankle_dorsi")
        ],
        axis=1,
    )
    host = epoch + true_ns
    stamp_ns = np.array(
        [int(round(s["t"] * 1e9)) for s in motion.stamps if s["t"] <= duration_s], dtype=np.int64
    )
    k = len(stamp_ns)
    stamps = {
        "device": np.array(["truth"] * k, dtype=object),
        "device_time": stamp_ns,
        "stamp_index": np.arange(k, dtype=np.uint32),
        "confidence": np.ones(k, dtype=np.float32),
    }
    return [
        StreamSamples(
            "/truth/gait", cat.GAIT_STATE, "truth", host, true_ns, gait, {"frame_id": "world"}
        ),
        StreamSamples(
            "/truth/joint_states",
            cat.JOINT_STATE,
            "truth",
            host,
            true_ns.copy(),
            {"position": joints},
            {"name": list(cat.LEG_JOINTS), "frame_id": "body"},
        ),
        StreamSamples(
            "/truth/stamps",
            cat.STAMP_EVENT,
            "truth",
            epoch + stamp_ns,
            stamp_ns.copy(),
            stamps,
            {"frame_id": "true"},
        ),
    ]


def _truth_record(motion, segments, clocks, imus, dropped, duration_s) -> dict:
    stamps = [s for s in motion.stamps if s["t"] <= duration_s]
    walks = [
        {
            "start_ns": int(s.t0 * 1e9),
            "end_ns": int(s.t1 * 1e9),
            "paces": list(s.walk.paces),
            "n_strides": s.walk.n_strides,
            "distance_m": float(s.walk.progress(s.walk.phase[-1])),
            "heading_rad": float(np.angle(np.exp(1j * s.heading))),
        }
        for s in segments
        if s.kind == "walk" and s.t0 < duration_s
    ]
    return {
        "clocks": {name: c.to_json() for name, c in clocks.items()},
        "clock_model": MODEL,
        "reference_group": REFERENCE_GROUP,
        "sync_groups": {
            REFERENCE_GROUP: [n for n, d in DEVICES.items() if d[3] == REFERENCE_GROUP]
        },
        "true_time": "ns since session start; truth channels stamp it as device time and "
        "start_epoch_ns + true as host time",
        "stamps_true_ns": [int(round(s["t"] * 1e9)) for s in stamps],
        "stamps": [
            {
                "index": k,
                "true_ns": int(round(s["t"] * 1e9)),
                "foot": s["foot"],
                "device_ns": {
                    n: int(c.device_ns(np.array([s["t"] * 1e9]))[0]) for n, c in clocks.items()
                },
            }
            for k, s in enumerate(stamps)
        ],
        "walks": walks,
        "gait_events": _true_gait_events(motion, duration_s),
        "imus": {name: m.to_json() for name, m in imus.items()},
        "dropped_samples": dropped,
        "body": asdict(motion.body),
        "joint_angles": "rad; hip flexion, knee flexion, ankle dorsiflexion positive",
        "world_frame": "x along the walking line (0..6 m), y left, z up; mocap frame",
    }


def _true_gait_events(motion: Motion, duration_s: float) -> list[dict]:
    """Walking heel strikes (heel-first landings) and toe-offs (toe-last lift-offs), true ns.

    Landings and lift-offs of stamps and turning steps are not gait events (flat foot)."""
    out = []
    for side in ("left", "right"):
        for fp in motion.prints[side]:
            if fp.on_kind == "heel" and 0.0 <= fp.t_on <= duration_s:
                out.append({"true_ns": int(round(fp.t_on * 1e9)), "foot": side,
                            "event": "heel_strike"})  # fmt: skip
            if fp.off_kind == "toe" and 0.0 <= fp.t_off <= duration_s:
                out.append({"true_ns": int(round(fp.t_off * 1e9)), "foot": side,
                            "event": "toe_off"})  # fmt: skip
    return sorted(out, key=lambda e: e["true_ns"])


def _attachments(camera: SideCamera, subj: Subject) -> list[tuple[str, str, bytes]]:
    def js(doc) -> bytes:
        return json.dumps(doc, indent=1).encode()

    marker_set = {
        "names": list(cat.LOWER_BODY_MARKERS),
        "segments": [list(p) for p in MARKER_SEGMENTS],
        # the marker protocol: where the pelvis markers sit in the pelvis frame (origin
        # midway between the hip joint centres, x forward, y left, z up), as a lab measures
        # and enters for its model; the gait processors fit the pelvis to it
        "protocol": {
            "pelvis_frame": {
                n: list(v) for n, v in nominal_markers(subj).items() if n[1:] in ("ASI", "PSI")
            },
            "hip_half_width": subj.body.hip_half_width,
            "units": "m",
        },
    }
    BODY = subj.body  # noqa: N806 (the subject's body)
    skeleton = {
        "segments": {
            "thigh": BODY.thigh,
            "shank": BODY.shank,
            "foot": BODY.foot_length,
            "ankle_height": BODY.ankle_height,
            "pelvis_width": 2 * BODY.hip_half_width,
            "trunk": BODY.trunk,
        },
        "joints": list(cat.LEG_JOINTS),
        "chain": [["pelvis", "thigh"], ["thigh", "shank"], ["shank", "foot"]],
        "units": "m, rad",
    }
    return [
        ("marker_set.json", "application/json", js(marker_set)),
        ("skeleton.json", "application/json", js(skeleton)),
        ("camera_intrinsics.json", "application/json", js(camera.intrinsics())),
    ]
