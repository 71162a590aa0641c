"""The standing hand-task protocol: task pairs alike in arm motion, different in grasp.

``simulate_tasks(duration_s, seed)`` has one standing subject do manipulation tasks in a
shuffled order, each a few seconds with a pause between: drink from a mug / a bottle,
open / close an umbrella, pick up a pen / a ball. Within a pair the arm follows the same
trajectory family (reach, carry, return) and only the hand's grasp differs (seed 002's
"drink from a mug" vs "drink from a bottle": alike in body posture, apart in the fingers),
so body-only features cannot tell a pair apart and the gloves can. The subject (the
``subject`` argument, default from the seed) sets limb lengths, tempo, reach amplitude and
personal grasp offsets; every trial varies on top of that.

Channels: ``/mocap/skeleton`` (JointState, BVH-style ``<joint>.<channel>`` names, 60 Hz,
upper body: pelvis, spine, chest, neck, head, shoulders, arms, hands, hips for the pelvis
frame) with its hierarchy attached as ``bvh/mocap/hierarchy.json`` (z up),
``/mocap/joints`` (forward kinematics, m), ``/glove/left`` and ``/glove/right`` (22 joint
angles, rad, 100 Hz), ``/annotations/task`` (TextEvent ``begin TASK`` / ``end TASK``: the
experimenter's marks, a rig channel) and ``/truth/task`` (the same from the simulator).
"""

from __future__ import annotations

import json

import numpy as np

from motionlog.capture.importers.bvh import BvhJoint, BvhMotion, forward_kinematics
from motionlog.capture.samples import Device, Session, StreamSamples
from motionlog.schemas import catalogue as cat

from .protocol import smoothstep5

DEFAULT_EPOCH_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z
MOCAP_HZ = 60.0
GLOVE_HZ = 100.0
ANNOTATION_TOPIC = "/annotations/task"
TRUTH_TOPIC = "/truth/task"
PAIRS = (
    ("drink-mug", "drink-bottle"),
    ("open-umbrella", "close-umbrella"),
    ("pick-pen", "pick-ball"),
)
TASKS = tuple(t for pair in PAIRS for t in pair)

# joint, parent, offset (m; x forward, y left, z up), has rotation channels
JOINTS = (
    ("Hips", None, (0.0, 0.0, 1.0)),
    ("Spine", "Hips", (0.0, 0.0, 0.10)),
    ("Chest", "Spine", (0.0, 0.0, 0.25)),
    ("Neck", "Chest", (0.0, 0.0, 0.20)),
    ("Head", "Neck", (0.0, 0.0, 0.10)),
    ("Shoulder_L", "Chest", (0.0, 0.05, 0.17)),
    ("UpperArm_L", "Shoulder_L", (0.0, 0.14, 0.0)),
    ("LowerArm_L", "UpperArm_L", (0.0, 0.0, -0.30)),
    ("Hand_L", "LowerArm_L", (0.0, 0.0, -0.28)),
    ("Shoulder_R", "Chest", (0.0, -0.05, 0.17)),
    ("UpperArm_R", "Shoulder_R", (0.0, -0.14, 0.0)),
    ("LowerArm_R", "UpperArm_R", (0.0, 0.0, -0.30)),
    ("Hand_R", "LowerArm_R", (0.0, 0.0, -0.28)),
    ("UpperLeg_L", "Hips", (0.0, 0.09, -0.05)),
    ("UpperLeg_R", "Hips", (0.0, -0.09, -0.05)),
)
ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition")

# Arm keyframes per pair family: (phase 0..1, trunk flex, R shoulder flex, R abduction,
# R elbow flex, R wrist, L shoulder flex, L elbow flex), radians. Pairs share one family.
FAMILIES = {
    "drink": np.array(
        [
            (0.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
            (0.20, 0.10, 0.70, 0.15, 0.50, 0.1, 0.05, 0.15),  # reach to the table
            (0.30, 0.10, 0.70, 0.15, 0.50, 0.1, 0.05, 0.15),  # grasp
            (0.55, 0.00, 0.90, 0.35, 2.10, 0.5, 0.05, 0.15),  # to the mouth
            (0.70, -0.05, 1.00, 0.35, 2.20, 0.8, 0.05, 0.15),  # tilt and drink
            (0.85, 0.10, 0.70, 0.15, 0.50, 0.1, 0.05, 0.15),  # put down
            (1.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
        ]
    ),
    "umbrella": np.array(
        [
            (0.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
            (0.20, 0.00, 0.60, 0.05, 1.40, 0.0, 0.60, 1.40),  # both hands on the shaft
            (0.45, 0.00, 1.40, 0.10, 0.60, 0.2, 0.60, 1.40),  # right hand up the shaft
            (0.60, 0.00, 1.50, 0.10, 0.40, 0.2, 0.60, 1.40),
            (0.80, 0.00, 0.70, 0.05, 1.30, 0.0, 0.60, 1.40),  # back down
            (1.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
        ]
    ),
    "pick": np.array(
        [
            (0.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
            (0.25, 0.45, 0.55, 0.10, 0.30, 0.3, 0.10, 0.20),  # lean and reach down
            (0.40, 0.45, 0.55, 0.10, 0.30, 0.3, 0.10, 0.20),  # grasp
            (0.65, 0.05, 0.80, 0.20, 1.60, 0.2, 0.05, 0.15),  # lift to the chest, look
            (0.80, 0.45, 0.55, 0.10, 0.30, 0.3, 0.10, 0.20),  # put back
            (1.00, 0.00, 0.05, 0.10, 0.15, 0.0, 0.05, 0.15),
        ]
    ),
}
GRASP_WINDOW = {"drink": (0.25, 0.85), "umbrella": (0.15, 0.82), "pick": (0.35, 0.82)}

REST_HAND = np.array(
    [
        0.35,
        0.45,
        0.25,
        0.20,
        0.35,
        0.02,
        0.45,
        0.30,
        0.40,
        0.00,
        0.50,
        0.32,
        0.45,
        -0.03,
        0.55,
        0.35,
        0.50,
        -0.06,
        0.58,
        0.36,
        0.10,
        0.05,
    ]
)


def _hand(thumb, index, middle, ring, pinky, spread, palm, wrist) -> np.ndarray:
    """22 glove angles from per-finger (mcp, pip, dip), thumb (cmc_flex, cmc_abd, mcp, ip)."""
    out = list(thumb)
    for k, f in enumerate((index, middle, ring, pinky)):
        out += [f[0], spread * (1.5 - k), f[1], f[2]]
    return np.array(out + [palm, wrist])


# The right hand's grasp per task (rad): hook, power, push, pinch, precision, spherical.
GRASPS = {
    "drink-mug": _hand(
        (0.5, 0.4, 0.3, 0.2),
        (1.0, 1.4, 0.9),
        (1.0, 1.4, 0.9),
        (1.3, 1.5, 1.0),
        (1.3, 1.5, 1.0),
        0.00,
        0.20,
        0.10,
    ),
    "drink-bottle": _hand(
        (0.9, 0.9, 0.4, 0.3),
        (0.7, 0.8, 0.4),
        (0.7, 0.8, 0.4),
        (0.7, 0.8, 0.4),
        (0.7, 0.8, 0.4),
        0.02,
        0.45,
        0.10,
    ),
    "open-umbrella": _hand(
        (0.3, 0.2, 0.1, 0.05),
        (1.1, 1.3, 0.8),
        (1.1, 1.3, 0.8),
        (1.1, 1.3, 0.8),
        (1.1, 1.3, 0.8),
        0.00,
        0.30,
        -0.20,
    ),
    "close-umbrella": _hand(
        (0.8, 0.7, 0.5, 0.5),
        (0.4, 0.5, 0.3),
        (0.4, 0.5, 0.3),
        (0.9, 1.1, 0.7),
        (0.9, 1.1, 0.7),
        0.05,
        0.15,
        0.20,
    ),
    "pick-pen": _hand(
        (0.8, 0.5, 0.4, 0.4),
        (0.6, 0.7, 0.3),
        (0.7, 0.9, 0.5),
        (1.3, 1.5, 1.0),
        (1.3, 1.5, 1.0),
        -0.02,
        0.10,
        0.00,
    ),
    "pick-ball": _hand(
        (0.7, 1.0, 0.3, 0.2),
        (0.5, 0.6, 0.4),
        (0.5, 0.6, 0.4),
        (0.5, 0.6, 0.4),
        (0.5, 0.6, 0.4),
        0.18,
        0.50,
        0.05,
    ),
}


def family(task: str) -> str:
    return task.split("-")[0].replace("open", "umbrella").replace("close", "umbrella")


def skeleton_doc(scale: float = 1.0) -> dict:
    """The hierarchy JSON (as the BVH importer writes it) of the simulated upper body."""
    joints = []
    for name, parent, off in JOINTS:
        chans = [*POS, *ROT] if parent is None else list(ROT)
        o = [v * scale for v in off]
        joints.append(
            {
                "name": name,
                "parent": parent,
                "offset": o,
                "offset_m": o,
                "channels": chans,
                "rotation_order": "ZXY",
                "end_site": False,
            }
        )
    return {"format": "sim", "length_unit": "m", "up_axis": "z", "joints": joints}


def joint_positions(doc: dict, values: np.ndarray) -> np.ndarray:
    """Forward kinematics of the skeleton (frames, joints, 3), m, via the BVH importer's."""
    index = {j["name"]: i for i, j in enumerate(doc["joints"])}
    joints = [
        BvhJoint(
            j["name"],
            index[j["parent"]] if j["parent"] else -1,
            np.array(j["offset_m"]),
            list(j["channels"]),
        )
        for j in doc["joints"]
    ]
    deg = values.copy()
    rot = np.array(["rotation" in n for n in channel_names()])
    deg[:, rot] = np.degrees(deg[:, rot])
    return forward_kinematics(BvhMotion(joints, 1 / MOCAP_HZ, deg, ""))


def channel_names() -> list[str]:
    return [f"{n}.{c}" for n, p, _ in JOINTS for c in ([*POS, *ROT] if p is None else ROT)]


def plan(duration_s: float, rng: np.random.Generator, tempo: float):
    """(start_s, end_s, task) of every trial: shuffled blocks of the six tasks."""
    out, t = [], 1.0 + rng.uniform(0, 0.5)
    while True:
        for task in rng.permutation(TASKS):
            d = rng.uniform(2.6, 3.4) * tempo
            if t + d > duration_s - 0.3:
                return out
            out.append((t, t + d, str(task)))
            t += d + rng.uniform(0.7, 1.3)


def _arm_curve(task: str, phase: np.ndarray, amp: np.ndarray) -> np.ndarray:
    key = FAMILIES[family(task)]
    cols = [np.interp(phase, key[:, 0], key[:, k]) for k in range(1, key.shape[1])]
    rest = key[0, 1:]
    return rest + (np.stack(cols, 1) - rest) * amp


def _time_warp(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A smooth monotone warp of 0..1 (trial-to-trial timing differences)."""
    knots = np.sort(np.clip(np.linspace(0, 1, 5) + rng.normal(0, 0.04, 5), 0, 1))
    knots[0], knots[-1] = 0.0, 1.0
    return np.interp(u, np.linspace(0, 1, 5), knots)


def simulate_tasks(
    duration_s: float, seed: int, subject: int | None = None, start_epoch_ns: int = DEFAULT_EPOCH_NS
) -> Session:
    """A deterministic standing hand-task session of ``duration_s`` s for ``seed``."""
    if not np.isfinite(duration_s) or duration_s < 5:
        raise ValueError(f"the task protocol needs at least 5 s, got {duration_s}")
    subject = seed if subject is None else subject
    srng = np.random.default_rng([subject, 15])  # the subject's own constants
    rng = np.random.default_rng([seed, subject, 1015])
    size = srng.uniform(0.9, 1.1)
    tempo = srng.uniform(0.85, 1.2)
    amp_subject = srng.uniform(0.85, 1.15, 7)
    grasp_subject = srng.normal(0, 0.08, 22)
    heading = srng.uniform(-np.pi, np.pi)
    trials = plan(duration_s, rng, tempo)

    t_m = np.arange(0, duration_s, 1 / MOCAP_HZ)
    arm = np.tile(FAMILIES["drink"][0, 1:], (len(t_m), 1))
    t_g = np.arange(0, duration_s, 1 / GLOVE_HZ)
    grasp_r = np.zeros((len(t_g), 22))
    grasp_w = np.zeros(len(t_g))
    for a, b, task in trials:
        inside = (t_m >= a) & (t_m <= b)
        u = _time_warp((t_m[inside] - a) / (b - a), rng)
        amp = amp_subject * rng.uniform(0.93, 1.07, 7)
        arm[inside] = _arm_curve(task, u, amp)
        lo, hi = GRASP_WINDOW[family(task)]
        lo, hi = lo + rng.normal(0, 0.02), hi + rng.normal(0, 0.02)
        g_in = (t_g >= a) & (t_g <= b)
        ug = (t_g[g_in] - a) / (b - a)
        w = smoothstep5((ug - (lo - 0.12)) / 0.12) * (1 - smoothstep5((ug - hi) / 0.1))
        grasp_w[g_in] = np.maximum(grasp_w[g_in], w)
        shape = GRASPS[task] + grasp_subject + rng.normal(0, 0.05, 22)
        grasp_r[g_in] = shape
    # standing sway and breathing on the trunk; small tremor on the arms
    sway = 0.01 * np.sin(2 * np.pi * 0.25 * t_m + rng.uniform(0, 6)) + rng.normal(
        0, 0.002, len(t_m)
    )
    arm = arm + rng.normal(0, 0.01, arm.shape)
    values = np.zeros((len(t_m), len(channel_names())))
    col = {n: i for i, n in enumerate(channel_names())}
    values[:, col["Hips.Xposition"]] = sway
    values[:, col["Hips.Yposition"]] = 0.5 * sway
    values[:, col["Hips.Zposition"]] = 1.0 * size
    values[:, col["Hips.Zrotation"]] = heading
    values[:, col["Spine.Yrotation"]] = arm[:, 0]
    values[:, col["UpperArm_R.Yrotation"]] = -arm[:, 1]
    values[:, col["UpperArm_R.Xrotation"]] = -arm[:, 2]
    values[:, col["LowerArm_R.Yrotation"]] = -arm[:, 3]
    values[:, col["Hand_R.Yrotation"]] = -arm[:, 4]
    values[:, col["UpperArm_L.Yrotation"]] = -arm[:, 5]
    values[:, col["UpperArm_L.Xrotation"]] = 0.1
    values[:, col["LowerArm_L.Yrotation"]] = -arm[:, 6]
    values[:, col["Neck.Yrotation"]] = 0.3 * arm[:, 0]

    rest = REST_HAND + 0.5 * grasp_subject
    right = rest + grasp_w[:, None] * (grasp_r - rest)
    umb = np.zeros(len(t_g))  # the left hand holds the umbrella shaft in the umbrella tasks
    for a, b, task in trials:
        if family(task) == "umbrella":
            ug = (t_g - a) / (b - a)
            umb = np.maximum(
                umb, smoothstep5((ug - 0.1) / 0.1) * (1 - smoothstep5((ug - 0.85) / 0.1))
            )
    left = rest + umb[:, None] * (GRASPS["drink-bottle"] - rest)
    right = right + rng.normal(0, 0.02, right.shape)
    left = left + rng.normal(0, 0.02, left.shape)

    doc = skeleton_doc(size)
    names = channel_names()
    pos = joint_positions(doc, values)
    ns = lambda t: (start_epoch_ns + np.round(t * 1e9)).astype(np.int64)  # noqa: E731
    tm, tg = ns(t_m), ns(t_g)
    streams = [
        StreamSamples(
            "/mocap/skeleton",
            cat.JOINT_STATE,
            "mocap",
            tm,
            tm.copy(),
            {"position": values},
            {"name": names, "frame_id": "bvh"},
        ),
        StreamSamples(
            "/mocap/joints",
            cat.MARKERS,
            "mocap",
            tm,
            tm.copy(),
            {
                "positions": pos.reshape(len(t_m), -1),
                "visible": np.ones((len(t_m), len(JOINTS)), bool),
            },
            {"names": [j[0] for j in JOINTS], "frame_id": "world"},
        ),
        StreamSamples(
            "/glove/left",
            cat.JOINT_STATE,
            "left_glove",
            tg,
            tg.copy(),
            {"position": left},
            {"name": list(cat.GLOVE_JOINTS), "frame_id": "left_hand"},
        ),
        StreamSamples(
            "/glove/right",
            cat.JOINT_STATE,
            "right_glove",
            tg,
            tg.copy(),
            {"position": right},
            {"name": list(cat.GLOVE_JOINTS), "frame_id": "right_hand"},
        ),
    ]
    ev_t = np.array([x for a, b, _ in trials for x in (a, b)])
    ev_text = np.empty(len(ev_t), dtype=object)
    ev_text[:] = [f"{w} {task}" for _a, _b, task in trials for w in ("begin", "end")]
    for topic, dev in ((ANNOTATION_TOPIC, "annotator"), (TRUTH_TOPIC, "truth")):
        te = ns(ev_t)
        streams.append(
            StreamSamples(
                topic,
                cat.TEXT_EVENT,
                dev,
                te,
                te.copy(),
                {"text": ev_text.copy()},
                {"source": dev, "frame_id": dev},
            )
        )
    devices = [
        Device(
            "mocap",
            "mocap",
            ["/mocap/skeleton", "/mocap/joints"],
            MOCAP_HZ,
            None,
            "simulated mocap clock (true session time)",
        ),
        Device("left_glove", "glove", ["/glove/left"], GLOVE_HZ),
        Device("right_glove", "glove", ["/glove/right"], GLOVE_HZ),
        Device(
            "annotator",
            "annotation",
            [ANNOTATION_TOPIC],
            None,
            None,
            "experimenter's key presses, session time",
        ),
        Device("truth", "truth", [TRUTH_TOPIC], None, None, "true session time"),
    ]
    segments = [{"start_s": a, "end_s": b, "task": task} for a, b, task in trials]
    metadata = {
        "motionlog.session": {
            "subject": f"sim-task-subject-{subject:02d}",
            "source": "sim",
            "protocol": "tasks",
            "seed": int(seed),
            "duration_s": duration_s,
            "start_epoch_ns": int(start_epoch_ns),
            "tasks": list(TASKS),
        },
        "motionlog.truth": {"tasks": segments, "subject": {"size": size, "tempo": tempo}},
    }
    segs = {"segments": [[j[1], j[0]] for j in JOINTS if j[1]], "source": "bvh"}
    attachments = [
        ("bvh/mocap/hierarchy.json", "application/json", json.dumps(doc).encode()),
        ("marker_set.json", "application/json", json.dumps(segs).encode()),
    ]
    return Session(streams, devices, metadata, attachments)
