"""``motionlog sim``: seed 003's mode II without a recording -- commands -> gait -> biped.

``motionlog sim --speed U --period T --duration S -o robot.mcap --reference FILE`` fits a
gait template (per-joint Fourier series in the gait phase) to the walking of a recorded
joint-angle session, replays it at period T (the phase a sawtooth of period T; hip
excursion scaled so the stride is U * T), writes the reference as ``/synth/joint_states``
and its pelvis path as ``/synth/pelvis`` (GaitState), and runs ``robot.biped_sim`` on it:
the output is a session ``motionlog view`` opens (reference + /robot/* channels, the
biped's MJCF attached). The learned generator/decoder of the learned-gait issue replaces
the template once its models are installed; until then ``--reference`` is required.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

REFERENCE_TOPICS = ("/synth/joint_states", "/gait/joint_angles_mocap", "/truth/joint_states")
PHASE_TOPICS = ("/gait/phase", "/truth/gait")
SPEED_TOPICS = ("/gait/velocity_mocap", "/truth/gait")
EPOCH_NS = 1_767_225_600_000_000_000  # 2026-01-01: a wall-clock origin for the session


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="mode II: walking commands -> gait -> simulated biped")
    p.add_argument("--speed", type=float, default=None, help="walking speed U, m/s (default: "
                   "the reference's)")  # fmt: skip
    p.add_argument("--period", type=float, default=1.0, help="gait period T, s")
    p.add_argument("--duration", type=float, default=20.0, help="s")
    p.add_argument("--reference", type=Path, help="recorded session the gait is taken from")
    p.add_argument("--reference-topic", default=None, help="its joint-angle topic (default: "
                   + ", ".join(REFERENCE_TOPICS) + ", the first present)")  # fmt: skip
    p.add_argument("--controller", choices=("ours", "seed"), default="ours")
    p.add_argument("-o", "--output", type=Path, required=True)
    p.set_defaults(func=run)


def _template(path: Path, topic: str | None):
    import numpy as np

    from motionlog.processors.biped_gait import GaitTemplate
    from motionlog.processors.biped_reference import forward_path, pick_joints
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        topics = log.topics
        topic = topic or next((t for t in REFERENCE_TOPICS if t in topics), None)
        if topic is None or topic not in topics:
            raise MotionlogError(f"{path}: no joint-angle channel ({', '.join(REFERENCE_TOPICS)})")
        ph_topic = next((t for t in PHASE_TOPICS if t in topics), None)
        if ph_topic is None:
            raise MotionlogError(f"{path}: no gait phase channel ({', '.join(PHASE_TOPICS)})")
        js, ph = log.channel(topic), log.channel(ph_topic)
        speed_topic = next((t for t in SPEED_TOPICS if t in topics), None)
        sp = log.channel(speed_topic) if speed_topic else None
    if len(js) < 50 or len(ph) < 50:
        raise MotionlogError(f"{path}: {topic} or {ph_topic} is too short for a gait template")
    t = js.log_time / 1e9
    flex = pick_joints(list(js["name"][0]), js["position"], f"{path}: {topic}")
    tp = ph.log_time / 1e9
    phase = ph["phase"].astype(float)
    walking = ph["walking"].astype(bool)
    wraps = np.flatnonzero(np.diff(phase) < -0.5)
    periods = np.diff(tp[wraps])
    periods = periods[(periods > 0.6) & (periods < 2.5)]
    if not len(periods):
        raise MotionlogError(f"{path}: {ph_topic} has no complete strides")
    period = float(np.median(periods))
    speed = 0.0
    for src in (sp, ph):  # the walking speed: the pelvis channel's, else the phase channel's
        if src is not None and "speed" in src.columns and "walking" in src.columns:
            w = src["walking"].astype(bool)
            if w.any():
                speed = float(np.median(src["speed"][w]))
            if speed > 0.1:
                break
    if speed <= 0.1:
        raise MotionlogError(f"{path}: no walking speed in {', '.join(SPEED_TOPICS)}, {ph_topic}")
    # the phase channel's samples on the joint angles' times (nearest earlier sample)
    i = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 1)
    pel = (
        forward_path(ph["pelvis_position"], ph["heading"])
        if "pelvis_position" in ph.columns
        else None
    )
    z = pel[i, 1] if pel is not None and np.ptp(pel[:, 1]) > 0 else None
    tpl = GaitTemplate().fit(phase[i], walking[i], flex, speed * period, z)
    return tpl, topic, ph_topic


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from motionlog.processors.biped_model import JOINTS, MJCF_NAME, MJCF_PATH
    from motionlog.processors.runtime import run_log
    from motionlog.schemas import catalogue as cat
    from motionlog.schemas.columns import build
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import LogWriter, check_writable
    from motionlog.schemas.types import encode

    if not args.period > 0 or not args.duration > 0:
        raise MotionlogError("sim: --period and --duration must be positive")
    if args.reference is None:
        raise MotionlogError(
            "sim: give --reference FILE (a recorded session with joint angles and gait phase); "
            "the learned gait models are not installed"
        )
    out = check_writable(args.output)
    tpl, topic, ph_topic = _template(args.reference, args.reference_topic)
    stride_tpl = tpl.stride_length_
    if args.speed is not None:
        if not args.speed > 0:
            raise MotionlogError("sim: --speed must be positive")
        scale = float(np.clip(args.speed * args.period / stride_tpl, 0.5, 1.5))
        hip = [0, 2]
        tpl.joint_coef_[1:, hip] *= scale  # hip excursion ~ stride length
        tpl.stride_length_ = args.speed * args.period
    g = tpl.generate(args.period, args.duration)
    n = len(g["t"])
    t_ns = EPOCH_NS + np.rint(g["t"] * 1e9).astype(np.int64)
    with tempfile.TemporaryDirectory() as tmp:
        ref_path = Path(tmp) / "reference.mcap"
        with LogWriter(ref_path) as w:
            w.add_metadata("motionlog.session", {
                "source": "motionlog sim (mode II)", "speed_mps": tpl.stride_length_ / args.period,
                "period_s": args.period, "duration_s": args.duration,
                "reference": str(args.reference), "reference_topic": topic,
                "phase_topic": ph_topic, "generator": "gait template (biped_gait.GaitTemplate)",
            })  # fmt: skip
            w.add_attachment(MJCF_NAME, "application/xml", MJCF_PATH.read_bytes())
            cj = w.add_channel("/synth/joint_states", cat.JOINT_STATE)
            cg = w.add_channel("/synth/pelvis", cat.GAIT_STATE)
            pel = g["pelvis"]
            for k in range(n):
                js = build(cat.JOINT_STATE, {"stamp": int(t_ns[k]), "frame_id": "body",
                           "name": list(JOINTS), "position": g["flexion"][k]})  # fmt: skip
                w.write(cj, int(t_ns[k]), int(t_ns[k]), encode(js, cat.JOINT_STATE))
                gs = build(cat.GAIT_STATE, {
                    "stamp": int(t_ns[k]), "frame_id": "world", "phase": g["phase"][k],
                    "speed": tpl.stride_length_ / args.period, "walking": True,
                    "pelvis_position": (pel[k, 0], 0.0, pel[k, 1]),
                })  # fmt: skip
                w.write(cg, int(t_ns[k]), int(t_ns[k]), encode(gs, cat.GAIT_STATE))
        params = {"reference": "/synth/joint_states", "controller": args.controller}
        if args.controller == "seed":
            params["pelvis"] = "/synth/pelvis"
        res = run_log(ref_path, [("robot.biped_sim", params)], out=out)
    err = res.columns("/robot/tracking_error")
    mae = np.degrees(np.abs(np.asarray(err["values"], dtype=float)[:, :4])).mean(axis=0)
    print(f"wrote {out}: {n} frames, {args.duration:g} s at T = {args.period:g} s, "
          f"{tpl.stride_length_ / args.period:.2f} m/s; joint MAE "
          + ", ".join(f"{j} {v:.2f} deg" for j, v in zip(JOINTS, mae, strict=True)))  # fmt: skip
    return 0
