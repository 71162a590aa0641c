"""Biped tracking benchmark (issue 13): seed 003's controller and ours, side by side with
seed 003's Table 2, on simulated sessions, plus the simulation's real-time factor.

Mode I: the reference is a simulated session's leg joint angles (``/truth/joint_states``,
used here as the robot's *reference input*, the stand-in for the decoder's output) and, for
the seed's base reference, its pelvis path scaled by the leg-length ratio (from the markers).
Mode II: a gait template fitted on another session (``--template-seed``) replayed at
T = 1.0 s and 1.5 s (the phase a sawtooth of period T); its pelvis scaled by the template
subject's marker leg ratio (``--mode2-ratio stride``: by the pelvis distance over the
distance the joint angles carry the robot instead).

Figures: joint tracking MAE (deg) per joint; ``x_mae_m``/``z_mae_m``: base position MAE (m)
against the base reference the controller was given (seed: the scaled pelvis; ours: the
base the joint angles imply); ``x_vs_pelvis_m``: both against the scaled human pelvis.

    python bench/biped.py [--seeds 21,22] [--duration 60] [--json]
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from motionlog.capture.sim.rig import simulate  # noqa: E402
from motionlog.processors.biped_gait import GaitTemplate  # noqa: E402
from motionlog.processors.biped_model import JOINTS  # noqa: E402
from motionlog.processors.biped_reference import (  # noqa: E402
    build_reference,
    forward_path,
    leg_ratio_from_markers,
    pick_joints,
)
from motionlog.processors.biped_sim import BipedSimulator, tracking_mae  # noqa: E402
from motionlog.schemas import catalogue as cat  # noqa: E402

# Seed 003, Table 2 (mode II at T = 1.0 s): X, Z in m, joints in deg.
PAPER = {
    "mode1": {"x_m": 0.11, "z_m": 0.05, "right_hip": 2.01, "right_knee": 2.88,
              "left_hip": 2.22, "left_knee": 3.11},
    "mode2_T1.0": {"x_m": 0.18, "z_m": 0.03, "right_hip": 4.33, "right_knee": 2.21,
                   "left_hip": 2.78, "left_knee": 4.12},
}  # fmt: skip


def session(seed: int, duration: float, subject: int | None) -> dict:
    kw = {"video": False}
    if subject is not None:
        if "subject" not in inspect.signature(simulate).parameters:
            raise SystemExit("--subjects: this simulator has one subject (issue 11 adds more)")
        kw["subject"] = subject
    s = simulate(duration, seed, **kw)
    by = {x.topic: x for x in s.streams}
    js, gait, mk = by["/truth/joint_states"], by["/truth/gait"], by["/mocap/markers"]
    n = min(len(mk), 240)
    pos = np.asarray(mk.columns["positions"][:n], dtype=float).reshape(n, -1, 3)
    return {
        "t": js.device_time / 1e9,
        "flexion": pick_joints(list(cat.LEG_JOINTS), js.columns["position"], "truth"),
        "pelvis": forward_path(gait.columns["pelvis_position"], gait.columns["heading"]),
        "phase": gait.columns["phase"].astype(float),
        "walking": np.asarray(gait.columns["walking"], dtype=bool),
        "speed": gait.columns["speed"].astype(float),
        "leg_ratio": leg_ratio_from_markers(list(mk.static["names"]), pos),
    }


def template_from(s: dict) -> GaitTemplate:
    wraps = np.flatnonzero(np.diff(s["phase"]) < -0.5)
    periods = np.diff(s["t"][wraps])
    period = float(np.median(periods[(periods > 0.6) & (periods < 2.5)]))
    stride = float(np.median(s["speed"][s["walking"]])) * period
    z = s["pelvis"][:, 1]
    vx = np.gradient(s["pelvis"][:, 0], s["t"])
    return GaitTemplate().fit(s["phase"], s["walking"], s["flexion"], stride, z, vx)


def run_pair(t, flex, pelvis, ratio, timing: dict) -> dict:
    ref = build_reference(t, flex, pelvis=pelvis, leg_ratio=ratio)
    out = {}
    for name, base in (("seed", "pelvis"), ("ours", "kinematic")):
        sim = BipedSimulator(name, base=base).setup()
        w0, c0 = time.perf_counter(), time.process_time()
        a = sim.run(ref).arrays()
        timing.setdefault(name, [0.0, 0.0, 0.0])
        timing[name][0] += float(t[-1] - t[0])
        timing[name][1] += time.perf_counter() - w0
        timing[name][2] += time.process_time() - c0
        mae = tracking_mae(a)
        x_p = float(np.mean(np.abs(a["base"][:, 0] - ref.base_pelvis[:, 0])))
        out[name] = {
            "joint_mae_deg": {j: mae[j] for j in JOINTS},
            "x_mae_m": mae["x_m"],
            "z_mae_m": mae["z_m"],
            "x_vs_pelvis_m": x_p,
            "max_torque_nm": float(np.abs(a["joint_effort"]).max()),
            "min_foot_z_m": float(a["foot_z"].min()),
            "saturated_steps": sim.run_.saturated,
        }
    return out


def mean_of(results: list[dict]) -> dict:
    out = {}
    for name in ("seed", "ours"):
        rs = [r[name] for r in results]
        out[name] = {
            "joint_mae_deg": {
                j: float(np.mean([r["joint_mae_deg"][j] for r in rs])) for j in JOINTS
            },
            **{k: float(np.mean([r[k] for r in rs])) for k in rs[0] if k != "joint_mae_deg"},
        }
    return out


def table(name: str, res: dict) -> None:
    cols = ["x_m", "z_m", *JOINTS]
    print(f"\n{name}: base MAE (m) and joint MAE (deg)")
    print(f"{'':10s}" + "".join(f"{c:>12s}" for c in cols))
    rows = []
    key = "mode2_T1.0" if name.startswith("mode2") else "mode1"
    if key in PAPER and name in ("mode1", "mode2_T1.0"):
        rows.append(("paper", [PAPER[key][c] for c in cols]))
    for ctrl in ("seed", "ours"):
        r = res[ctrl]
        rows.append((ctrl, [r["x_mae_m"], r["z_mae_m"], *[r["joint_mae_deg"][j] for j in JOINTS]]))
    for label, vals in rows:
        print(f"{label:10s}" + "".join(f"{v:12.3f}" for v in vals))


def bvh_figures(path: Path) -> None:
    """Real optical mocap: a BVH walk's joint centres as the reference (no pelvis scaling:
    both controllers on the kinematic base)."""
    from motionlog.capture.importers import import_files
    from motionlog.capture.recorder import record_session
    from motionlog.processors.biped_reference import flexion_from_joint_centres
    from motionlog.schemas.log import LogReader

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bvh.mcap"
        record_session(import_files([path]), log)
        with LogReader(log) as rd:
            mj = rd.channel("/mocap/joints")
    flex = flexion_from_joint_centres(list(mj["names"][0]), mj["positions"], str(path))
    t = (mj.log_time - mj.log_time[0]) / 1e9
    ref = build_reference(t, flex)
    print(f"\nreal BVH {path.name} ({t[-1]:.1f} s): joint MAE (deg)")
    for name in ("seed", "ours"):
        sim = BipedSimulator(name, base="kinematic").setup()
        a = sim.run(ref).arrays()
        mae = tracking_mae(a)
        print(f"  {name:5s} " + "  ".join(f"{j} {mae[j]:.2f}" for j in JOINTS)
              + f"  (torque-clipped steps {sim.run_.saturated})")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="21,22", help="simulated sessions of mode I")
    ap.add_argument("--subjects", default="", help="simulated subjects (needs issue 11)")
    ap.add_argument("--template-seed", type=int, default=99, help="session the template fits")
    ap.add_argument("--duration", type=float, default=60.0, help="s per session / mode II run")
    ap.add_argument("--mode2-ratio", choices=("markers", "stride"), default="markers",
                    help="mode II pelvis scale: the template subject's leg ratio, or the stride "
                    "ratio (pelvis distance / the robot's kinematic distance)")  # fmt: skip
    ap.add_argument("--bvh", nargs="*", default=[], help="real BVH walks to track as well")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s]
    subjects = [int(s) for s in args.subjects.split(",") if s] or [None]
    timing: dict = {}
    t_start = time.perf_counter()
    mode1 = []
    for subject in subjects:
        for seed in seeds:
            s = session(seed, args.duration, subject)
            mode1.append(run_pair(s["t"], s["flexion"], s["pelvis"], s["leg_ratio"], timing))
            print(
                f"mode I seed {seed} subject {subject}: leg ratio {s['leg_ratio']:.2f}", flush=True
            )
    result = {"mode1": mean_of(mode1)}
    tpl_session = session(args.template_seed, args.duration, subjects[0])
    tpl = template_from(tpl_session)
    for period in (1.0, 1.5):
        g = tpl.generate(period, args.duration)
        ratio = tpl_session["leg_ratio"] if args.mode2_ratio == "markers" else "stride"
        r = run_pair(g["t"], g["flexion"], g["pelvis"], ratio, timing)
        result[f"mode2_T{period}"] = mean_of([r])
    for name in ("mode1", "mode2_T1.0", "mode2_T1.5"):
        table(name, result[name])
    rtf = {k: {"wall": v[0] / v[1], "cpu": v[0] / v[2]} for k, v in timing.items()}
    print("\nreal-time factor (simulated s per s):")
    for k, v in rtf.items():
        print(f"  {k}: {v['wall']:.1f}x wall, {v['cpu']:.1f}x CPU time")
    print(f"benchmark wall time {time.perf_counter() - t_start:.0f} s; sessions {seeds}, "
          f"template session {args.template_seed}, {args.duration:.0f} s each")  # fmt: skip
    for path in args.bvh:
        bvh_figures(Path(path))
    # the keys, exactly: joint MAE per joint and x MAE per controller, and the
    # wall-clock real-time factor of our controller (CPU-time figures are printed above)
    out = {
        mode: {
            ctrl: {"joint_mae_deg": result[mode][ctrl]["joint_mae_deg"],
                   "x_mae_m": result[mode][ctrl]["x_mae_m"]}
            for ctrl in ("seed", "ours")
        }
        for mode in ("mode1", "mode2_T1.0", "mode2_T1.5")
    }  # fmt: skip
    out["realtime_factor"] = rtf["ours"]["wall"]
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
