"""The channel catalogue: every topic motionlog knows, with its type, rate, units and frame.

This is the one place a topic is defined. Recorders, importers, processors and the viewer
look channels up here; derived channels are matched by namespace prefix.
"""

from __future__ import annotations

from dataclasses import dataclass

IMU = "sensor_msgs/msg/Imu"
JOINT_STATE = "sensor_msgs/msg/JointState"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
INSOLE = "motionlog_msgs/msg/InsolePressure"
MARKERS = "motionlog_msgs/msg/MarkerSet"
STAMP_EVENT = "motionlog_msgs/msg/StampEvent"
GAIT_STATE = "motionlog_msgs/msg/GaitState"
SCALARS = "motionlog_msgs/msg/Scalars"
TEXT_EVENT = "motionlog_msgs/msg/TextEvent"
GAIT_EVENT = "motionlog_msgs/msg/GaitEvent"
DECOMPOSITION = "motionlog_msgs/msg/Decomposition"  # decompose.memd: IMFs per frame
HILBERT_SPECTRUM = "motionlog_msgs/msg/HilbertSpectrum"  # decompose.memd: one spectrum column

INSOLE_CELLS = ("heel_l", "heel_r", "arch", "met1", "met3", "met5", "hallux", "toes")

# Lower-body marker set of the simulated rig (and a common Plug-in-Gait-like subset).
LOWER_BODY_MARKERS = (
    "LASI", "RASI", "LPSI", "RPSI",
    "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
    "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE",
)  # fmt: skip

# 22 finger joints per hand (CyberGlove-style): per finger MCP flexion/abduction, PIP, DIP,
# thumb CMC/MCP/IP plus palm arch and wrist pitch/yaw.
GLOVE_JOINTS = (
    "thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp", "thumb_ip",
    "index_mcp", "index_abd", "index_pip", "index_dip",
    "middle_mcp", "middle_abd", "middle_pip", "middle_dip",
    "ring_mcp", "ring_abd", "ring_pip", "ring_dip",
    "pinky_mcp", "pinky_abd", "pinky_pip", "pinky_dip",
    "palm_arch", "wrist_pitch",
)  # fmt: skip

# Sagittal-plane leg joints the simulator drives (and the gait processors estimate).
LEG_JOINTS = (
    "right_hip", "right_knee", "right_ankle",
    "left_hip", "left_knee", "left_ankle",
)  # fmt: skip


@dataclass(frozen=True)
class ChannelSpec:
    """What a topic carries."""

    topic: str
    type: str
    rate_hz: float | None  # nominal rate; None for event streams
    units: str
    frame: str
    description: str


_SENSORS = [
    ChannelSpec("/imu/pelvis", IMU, 100.0, "m/s^2, rad/s", "pelvis_imu",
                "pelvis IMU: acceleration incl. gravity and angular velocity, sensor frame"),
    ChannelSpec("/imu/left_foot", IMU, 100.0, "m/s^2, rad/s", "left_foot_imu", "left foot IMU"),
    ChannelSpec("/imu/right_foot", IMU, 100.0, "m/s^2, rad/s", "right_foot_imu", "right foot IMU"),
    ChannelSpec("/insole/left", INSOLE, 100.0, "kPa", "left_insole", "left pressure insole, 8 cells"),
    ChannelSpec("/insole/right", INSOLE, 100.0, "kPa", "right_insole", "right pressure insole, 8 cells"),
    ChannelSpec("/mocap/markers", MARKERS, 120.0, "m", "world", "optical markers, world frame, z up"),
    ChannelSpec("/glove/left", JOINT_STATE, 100.0, "rad", "left_hand", "left data glove, 22 joints"),
    ChannelSpec("/glove/right", JOINT_STATE, 100.0, "rad", "right_hand", "right data glove, 22 joints"),
    ChannelSpec("/camera/side/image/compressed", COMPRESSED_IMAGE, 30.0, "jpeg", "side_camera",
                "side-view video"),
]  # fmt: skip

_FIXED = _SENSORS + [
    ChannelSpec("/sync/stamps", STAMP_EVENT, None, "ns", "shared", "detected foot stamps per device"),
    ChannelSpec("/truth/gait", GAIT_STATE, 100.0, "1, m/s, m, rad", "world",
                "simulator truth: gait phase, speed, pelvis velocity and position"),
    ChannelSpec("/truth/joint_states", JOINT_STATE, 100.0, "rad", "body",
                "simulator truth: leg joint angles (flexion positive)"),
    ChannelSpec("/truth/stamps", STAMP_EVENT, None, "ns", "true", "simulator truth: stamp times"),
]  # fmt: skip

CATALOGUE: dict[str, ChannelSpec] = {c.topic: c for c in _FIXED}

# Imported skeletons (capture/importers/bvh.py, capture/sources/bvh_tcp.py): rate = the file's.
_IMPORTED = [
    ChannelSpec("/mocap/skeleton", JOINT_STATE, None, "rad, m", "bvh",
                "BVH skeleton: every channel as <joint>.<channel>; rotations rad, positions m"),
    ChannelSpec("/mocap/joints", MARKERS, None, "m", "bvh_world",
                "joint centres from BVH forward kinematics, the BVH's own axes (y up)"),
    ChannelSpec("/mocap/events", TEXT_EVENT, None, "-", "c3d", "C3D events (foot strike, ...)"),
    ChannelSpec("/robot/target_joint_states", JOINT_STATE, None, "rad", "humanoid",
                "robot.retarget: humanoid joint targets from the skeleton, clamped to limits"),
    ChannelSpec("/robot/bodies", MARKERS, None, "m", "mujoco_world",
                "robot.retarget: humanoid body origins from MuJoCo kinematics (z up)"),
]  # fmt: skip
CATALOGUE.update({c.topic: c for c in _IMPORTED})

# Motion classification (issue 15): the task protocol's annotations and the classifier's output.
MOTION_CLASS = "motionlog_msgs/msg/MotionClass"
_CLASSIFY = [
    ChannelSpec("/annotations/task", TEXT_EVENT, None, "-", "annotator",
                "experimenter's task marks: 'begin TASK' / 'end TASK' (sim tasks protocol)"),
    ChannelSpec("/truth/task", TEXT_EVENT, None, "-", "truth", "simulator truth: task segments"),
    ChannelSpec("/classify/motion", MOTION_CLASS, None, "nats", "-",
                "classify.motion: class per window, log-likelihood per class, margin"),
]  # fmt: skip
CATALOGUE.update({c.topic: c for c in _CLASSIFY})

# robot.biped_sim (processors/robot_biped.py): seed 003's planar biped in MuJoCo.
_BIPED = [
    ChannelSpec("/robot/joint_states", JOINT_STATE, 100.0, "m, rad; m/s, rad/s; N m", "biped",
                "robot.biped_sim: base_x, base_z slides and hip/knee flexion, velocity, torque"),
    ChannelSpec("/robot/base_pose", "geometry_msgs/msg/PoseStamped", 100.0, "m", "world",
                "robot.biped_sim: base centre (x forward, z up), upright"),
    ChannelSpec("/robot/contacts", SCALARS, 100.0, "N, 1", "biped",
                "robot.biped_sim: per-foot normal force and contact flag"),
    ChannelSpec("/robot/tracking_error", SCALARS, 100.0, "rad, m", "biped",
                "robot.biped_sim: reference minus robot per joint and base"),
    ChannelSpec("/robot/reference_joint_states", JOINT_STATE, 100.0, "m, rad", "biped",
                "robot.biped_sim: the reference the robot tracked (clamped to its ranges)"),
]  # fmt: skip
CATALOGUE.update({c.topic: c for c in _BIPED})

# Gait labels (issue 11; the learned encoder/decoder of issue 12 trains on them).
_GAIT = [
    ChannelSpec("/gait/events", GAIT_EVENT, None, "-", "shared",
                "gait events (heel strike, toe-off) per foot and detector, at their instant"),
    ChannelSpec("/gait/phase", GAIT_STATE, None, "1", "world",
                "gait phase (0 at right toe-off .. 1 at the next), stance per foot, walking"),
    ChannelSpec("/gait/velocity_mocap", GAIT_STATE, 120.0, "m/s, rad", "walk",
                "pelvis velocity from the pelvis markers: v_x along the walk, v_z up"),
    ChannelSpec("/gait/joint_angles_mocap", JOINT_STATE, 120.0, "rad", "body",
                "hip, knee, ankle flexion from the marker geometry (LEG_JOINTS names)"),
]  # fmt: skip
CATALOGUE.update({c.topic: c for c in _GAIT})

# Issue 14: realism synthesis (/memd/<input topic>/{imfs,basic,realistic,spectrum} depend on
# the input topic: types DECOMPOSITION, JOINT_STATE, JOINT_STATE, HILBERT_SPECTRUM, 60 Hz).
_SYNTH = [
    ChannelSpec("/synth/keyframes", JOINT_STATE, 60.0, "rad", "humanoid",
                "motionlog keyframes: robot keyframe motion interpolated to 60 Hz"),
    ChannelSpec("/synth/realistic_joint_states", JOINT_STATE, 60.0, "rad", "humanoid",
                "synth.realism: keyframes + gain x generated realistic features within speed limits"),
    ChannelSpec("/synth/realistic_features", JOINT_STATE, 60.0, "rad", "humanoid",
                "synth.realism: the realistic features added (after the speed-limit filter)"),
    ChannelSpec("/synth/bodies", MARKERS, 60.0, "m", "mujoco_world",
                "synth.realism: humanoid body origins of the result, MuJoCo kinematics (z up)"),
]  # fmt: skip
CATALOGUE.update({c.topic: c for c in _SYNTH})

SENSOR_TOPICS: tuple[str, ...] = tuple(c.topic for c in _SENSORS)

# Derived channel namespaces: any topic under these prefixes is a known derived channel.
DERIVED_NAMESPACES = ("/gait/", "/synth/", "/memd/", "/robot/", "/echo/", "/window_mean/")
DERIVED_NAMESPACES += ("/classify/",)  # issue 15


# Namespaces of sensor and imported channels whose exact topic depends on the rig or file.
SOURCE_NAMESPACES = ("/imu/", "/insole/", "/mocap/", "/glove/", "/camera/", "/analog/", "/xdf/")


def is_known(topic: str) -> bool:
    """Whether ``topic`` is in the catalogue or under one of its namespaces."""
    return topic in CATALOGUE or topic.startswith(
        SOURCE_NAMESPACES + DERIVED_NAMESPACES + ("/sync/", "/truth/")
    )


def lookup(topic: str) -> ChannelSpec | None:
    """The catalogue entry of ``topic``, or None for a topic the catalogue does not know."""
    return CATALOGUE.get(topic)


def is_truth(topic: str) -> bool:
    """Truth channels come from the simulator only and are never a processor's input."""
    return topic.startswith("/truth/")
