"""``motionlog keyframes FILE.toml|csv -o keyframes.mcap``: a robot keyframe motion as a log.

The poses are interpolated to a 60 Hz grid and written as ``/synth/keyframes``
(JointState, the humanoid profile's joints, rad), the input of ``synth.realism``.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("keyframes", help="robot keyframes (TOML/CSV) -> a 60 Hz joint log")
    p.add_argument("file", help="keyframes .toml or .csv (angles in degrees)")
    p.add_argument("-o", "--out", required=True, help="output .mcap")
    p.add_argument("--rate", type=float, default=60.0, help="grid rate, Hz")
    p.add_argument("--profile", default="humanoid25", help="humanoid profile (joint names)")
    p.set_defaults(func=keyframes)


def neutral_pose(profile: str):
    """Bends straight (180 deg), every other joint 0, clipped to the joint limits (rad)."""
    import numpy as np

    from motionlog.processors.retarget import load_profile

    joints = load_profile(profile)["joints"]
    pose = np.array([np.pi if j.rule == "bend" else 0.0 for j in joints])
    return [j.name for j in joints], np.clip(pose, [j.lower for j in joints],
                                             [j.upper for j in joints])  # fmt: skip


def keyframes(args: argparse.Namespace) -> int:
    from motionlog.processors.realism_synth import load_keyframes
    from motionlog.processors.synth_realism import KEYFRAME_TOPIC
    from motionlog.schemas import catalogue
    from motionlog.schemas.columns import build
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import LogWriter

    if args.rate <= 0:
        raise MotionlogError(f"keyframes: --rate {args.rate} must be > 0")
    names, neutral = neutral_pose(args.profile)
    kf = load_keyframes(args.file, names, neutral)
    t, y = kf.sample(args.rate)
    t0 = 1_000_000_000  # 1 s: log times start after zero like a recording
    with LogWriter(args.out) as log:
        log.add_metadata("motionlog.session", {"source": "keyframes", "file": str(args.file),
                                               "profile": args.profile})  # fmt: skip
        for ti, row in zip(t, y, strict=True):
            stamp = t0 + int(round((ti - t[0]) * 1e9))
            msg = build(catalogue.JOINT_STATE, {"stamp": stamp, "frame_id": args.profile,
                                                "name": names, "position": row})  # fmt: skip
            log.write_message(KEYFRAME_TOPIC, catalogue.JOINT_STATE, msg, stamp, stamp)
    print(f"{len(t)} frames ({t[-1] - t[0]:.1f} s at {args.rate:g} Hz, {len(kf.times)} poses) "
          f"-> {args.out} {KEYFRAME_TOPIC}")  # fmt: skip
    return 0
