"""Gait events, phase, pelvis velocity and joint angles against the simulator's truth.

On simulated sessions of subjects and seeds that no test or tuning used (default subjects
31-36, seeds 301-302, 120 s each; tests use subjects 1-24 and seeds below 100, tuning
subjects 1-24 / seeds 3-8): every method of ``motionlog.processors.gait`` on the rig's own
sensors, each device's samples put on true time with the simulator's stated clocks (so the
figures are the methods' own, without the sync error of < 1 ms on top), scored against
``motionlog.truth``:

* events per source (insole, foot_imu, markers) and kind: median and 95th percentile of
  the absolute timing error (ms) of matched events (one-to-one within 100 ms), recall and
  precision against the walking heel strikes / toe-offs;
* ``gaitmap``: gaitmap's ``HerzerEventDetection`` (gaitmap 2.6.0, MIT) on the same
  foot-IMU samples, given what it requires: the data in its foot sensor frame (the true
  mount rotation applied, gyroscope in deg/s) and segmented stride borders, which come from
  the TRUE toe-offs (consecutive true toe-offs of a foot within a walk; the most generous
  borders it could get). gaitmap pins numpy < 2.1, so it runs in its own venv (created on
  demand: ``--gaitmap-venv``, default /tmp/motionlog-gaitmap, ``pip install gaitmap==2.6.0``)
  in a subprocess, on data written as .npz;
* phase MAE (circular, on truth-walking samples up to the last true right toe-off), from
  the insole events; pelvis velocity MAE (v_x along the walk, v_z; m/s, truth-walking
  samples); marker joint-angle MAE per joint (deg, every sample).

    python bench/gait_events.py [--subjects 31-36] [--seeds 301,302] [--duration 120] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from motionlog.capture.sim import simulate
from motionlog.capture.sim.truth import stream_true, true_events
from motionlog.processors.gait.events import EventScore, GaitEvents, score_events
from motionlog.processors.gait.foot_imu_events import FootImuEventDetector
from motionlog.processors.gait.insole_events import InsoleEventDetector
from motionlog.processors.gait.joint_angles import MarkerJointAngles
from motionlog.processors.gait.marker_events import MarkerEventDetector
from motionlog.processors.gait.pelvis_velocity import PelvisVelocityEstimator
from motionlog.processors.gait.phase import GaitPhaseEstimator, circular_phase_error
from motionlog.schemas.catalogue import INSOLE_CELLS, LEG_JOINTS, LOWER_BODY_MARKERS

PELVIS = ("LASI", "RASI", "LPSI", "RPSI")
KINDS = ("heel_strike", "toe_off")
GAITMAP_SCRIPT = r"""
import sys, numpy as np, pandas as pd
from gaitmap.event_detection import HerzerEventDetection
from gaitmap.utils.coordinate_conversion import convert_left_foot_to_fbf, convert_right_foot_to_fbf
d = np.load(sys.argv[1])
out = {}
for foot in ("left", "right"):
    acc, gyr, rate = d[foot + "_acc"], d[foot + "_gyr"], float(d["rate"])
    sl = d[foot + "_strides"].astype(int)
    cols = ["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"]
    df = pd.DataFrame(np.hstack([acc, gyr]), columns=cols)
    bf = (convert_left_foot_to_fbf if foot == "left" else convert_right_foot_to_fbf)(df)
    strides = pd.DataFrame({"s_id": np.arange(len(sl)), "start": sl[:, 0], "end": sl[:, 1]})
    strides = strides.set_index("s_id")
    ed = HerzerEventDetection().detect(data=bf, stride_list=strides, sampling_rate_hz=rate)
    ev = ed.annotated_original_event_list_
    out[foot + "_ic"] = ev["ic"].dropna().to_numpy(float)
    out[foot + "_tc"] = ev["tc"].dropna().to_numpy(float)
np.savez(sys.argv[2], **out)
"""


def ranges(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def gaitmap_python(venv: Path) -> Path:
    py = venv / "bin" / "python"
    if not py.exists():
        print(f"creating {venv} (gaitmap 2.6.0) ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "gaitmap==2.6.0"], check=True)
    return py


def session_figures(subject: int, seed: int, duration: float, gm_python: Path | None) -> dict:
    s = simulate(duration, seed, video=False, subject=subject)
    truth = s.metadata["motionlog.truth"]
    ref = GaitEvents.build([(t, f, e, 1.0) for t, f, e in true_events(truth)])
    detected: dict[str, list[GaitEvents]] = {"insole": [], "foot_imu": [], "markers": []}
    imu_data = {}
    for side in ("left", "right"):
        t, st = stream_true(s, f"/insole/{side}")
        d = InsoleEventDetector().detect(t, st.columns["pressures"], side, INSOLE_CELLS)
        detected["insole"].append(d.events_)
        t, st = stream_true(s, f"/imu/{side}_foot")
        acc, gyr = st.columns["linear_acceleration"], st.columns["angular_velocity"]
        detected["foot_imu"].append(FootImuEventDetector().detect(t, acc, gyr, side).events_)
        mount = truth["imus"][f"{side}_foot_imu"]["mount_segment_from_sensor"]
        imu_data[side] = (t, acc, gyr, np.array(mount))
    tm, st = stream_true(s, "/mocap/markers")
    pos = st.columns["positions"].reshape(len(tm), -1, 3)
    mk = {n: pos[:, i] for i, n in enumerate(LOWER_BODY_MARKERS)}
    for side in ("left", "right"):
        p = side[0].upper()
        d = MarkerEventDetector().detect(tm, mk[p + "HEE"], mk[p + "TOE"], mk[p + "ANK"], side)
        detected["markers"].append(d.events_)
    events = {k: GaitEvents.concat(v) for k, v in detected.items()}
    scores = {k: score_events(ref, v) for k, v in events.items()}
    if gm_python is not None:
        scores["gaitmap"] = score_events(ref, run_gaitmap(gm_python, imu_data, ref, truth))
    # phase from the insole events
    tg, g = stream_true(s, "/truth/gait")
    ph = GaitPhaseEstimator().estimate(events["insole"], tg)
    last_to = ref.select("right", "toe_off").max()
    m = g.columns["walking"] & (tg < last_to)
    phase_err = circular_phase_error(ph.phase_, g.columns["phase"])[m]
    # pelvis velocity and joint angles from the markers, with the rig's marker protocol
    att = {name: data for name, _, data in s.attachments}
    proto = json.loads(att["marker_set.json"])["protocol"]
    tmpl = np.array([proto["pelvis_frame"][n] for n in PELVIS])
    half = proto["hip_half_width"]
    vel = PelvisVelocityEstimator(template=tmpl, hip_half_width=half)
    vel.estimate(tm, np.stack([mk[n] for n in PELVIS], axis=1))
    h = g.columns["heading"].astype(float)
    tv = g.columns["pelvis_velocity"]
    w = g.columns["walking"]
    vx_true = np.cos(h) * tv[:, 0] + np.sin(h) * tv[:, 1]
    vx = np.interp(tg, tm, vel.velocity_[:, 0])
    vz = np.interp(tg, tm, vel.velocity_[:, 2])
    ja = MarkerJointAngles(template=tmpl, hip_half_width=half).compute(tm, mk)
    tj, j = stream_true(s, "/truth/joint_states")
    joint_err = {
        name: np.abs(np.degrees(np.interp(tj, tm, ja.angles_[name]) - j.columns["position"][:, k]))
        for k, name in enumerate(LEG_JOINTS)
    }
    return {
        "scores": scores,
        "phase_err": phase_err,
        "vx_err": np.abs(vx - vx_true)[w],
        "vz_err": np.abs(vz - tv[:, 2])[w],
        "joint_err": joint_err,
    }


def processor_figures(subject: int, seed: int, duration: float) -> dict:
    """The same figures from the processors' own outputs (the labels issue 12 trains on):
    the session recorded, synced (``motionlog sync``), run through gait.phase,
    gait.pelvis_velocity and gait.joint_angles in-process; shared time -> true time by the
    simulator's stated reference clock (so the sync error is included)."""
    from motionlog.capture.recorder import record_session
    from motionlog.capture.sync.rewrite import sync_file
    from motionlog.processors.runtime import run_log

    s = simulate(duration, seed, video=False, subject=subject)
    truth = s.metadata["motionlog.truth"]
    ref = GaitEvents.build([(t, f, e, 1.0) for t, f, e in true_events(truth)])
    with tempfile.TemporaryDirectory() as tmp:
        raw, synced = Path(tmp) / "raw.mcap", Path(tmp) / "synced.mcap"
        record_session(s, raw)
        sync_file(raw, synced)
        res = run_log(synced, ["gait.phase", "gait.pelvis_velocity", "gait.joint_angles"])
    c = truth["clocks"]["mocap"]

    def true_of(ns):
        return np.round((ns - c["offset_ns"]) / (1 + c["drift_ppm"] * 1e-6)).astype(np.int64)

    ev = res.columns("/gait/events")
    scores = {}
    for src in ("insole", "foot_imu", "markers"):
        m = ev["source"] == src
        det = GaitEvents.build([
            (int(t), str(f), str(k), 1.0)
            for t, f, k in zip(true_of(ev["log_time"][m]), ev["foot"][m], ev["event"][m],
                               strict=True)
        ])  # fmt: skip
        scores[src] = score_events(ref, det)
    tg, g = stream_true(s, "/truth/gait")
    ph = res.columns("/gait/phase")
    # the 100 Hz label grid at the truth's instants: interpolated on the unit circle
    z = np.exp(2j * np.pi * ph["phase"].astype(float))
    tp = true_of(ph["log_time"])
    zi = np.interp(tg, tp, z.real) + 1j * np.interp(tg, tp, z.imag)
    phase = np.mod(np.angle(zi) / (2 * np.pi), 1.0)
    last_to = ref.select("right", "toe_off").max()
    m = g.columns["walking"] & (tg < last_to)
    phase_err = circular_phase_error(phase, g.columns["phase"])[m]
    vel = res.columns("/gait/velocity_mocap")
    tv_ = true_of(vel["log_time"])
    h = g.columns["heading"].astype(float)
    tv = g.columns["pelvis_velocity"]
    w = g.columns["walking"]
    vx_true = np.cos(h) * tv[:, 0] + np.sin(h) * tv[:, 1]
    vx = np.interp(tg, tv_, vel["pelvis_velocity"][:, 0])
    vz = np.interp(tg, tv_, vel["pelvis_velocity"][:, 2])
    ja = res.columns("/gait/joint_angles_mocap")
    tj_, pos = true_of(ja["log_time"]), ja["position"]
    tj, j = stream_true(s, "/truth/joint_states")
    joint_err = {
        name: np.abs(np.degrees(np.interp(tj, tj_, pos[:, k]) - j.columns["position"][:, k]))
        for k, name in enumerate(LEG_JOINTS)
    }
    return {
        "scores": scores,
        "phase_err": phase_err,
        "vx_err": np.abs(vx - vx_true)[w],
        "vz_err": np.abs(vz - tv[:, 2])[w],
        "joint_err": joint_err,
    }


def run_gaitmap(py: Path, imu_data: dict, ref: GaitEvents, truth: dict) -> GaitEvents:
    """gaitmap's HerzerEventDetection on the foot IMUs (see the module docstring)."""
    walks = [(w["start_ns"], w["end_ns"]) for w in truth["walks"]]
    arrays = {}
    for side, (t, acc, gyr, mount) in imu_data.items():
        rate = 1e9 / float(np.median(np.diff(t)))
        # sensor -> foot frame (gaitmap's FSF: x to the toes, y left, z up); gyro in deg/s
        arrays[side + "_acc"] = acc @ mount.T
        arrays[side + "_gyr"] = np.degrees(gyr @ mount.T)
        to = np.sort(ref.select(side, "toe_off"))
        strides = []
        for a, b in zip(to[:-1], to[1:], strict=True):
            if any(w0 <= a and b <= w1 + int(2e9) for w0, w1 in walks) and (b - a) < 2.5e9:
                strides.append(np.searchsorted(t, [a, b]))
        arrays[side + "_strides"] = np.array(strides, dtype=np.int64).reshape(-1, 2)
        arrays[side + "_t"] = t
    arrays["rate"] = np.array(rate)
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, **{k: v for k, v in arrays.items() if not k.endswith("_t")})
        subprocess.run([str(py), "-c", GAITMAP_SCRIPT, str(src), str(dst)], check=True)
        res = np.load(dst)
        rows = []
        for side in ("left", "right"):
            t = arrays[side + "_t"]
            for key, kind in (("_ic", "heel_strike"), ("_tc", "toe_off")):
                idx = np.clip(res[side + key].astype(int), 0, len(t) - 1)
                rows += [(int(t[i]), side, kind, 1.0) for i in idx]
    return GaitEvents.build(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", default="31-36")
    ap.add_argument("--seeds", default="301,302")
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--gaitmap-venv", default="/tmp/motionlog-gaitmap")
    ap.add_argument("--no-gaitmap", action="store_true")
    ap.add_argument(
        "--via",
        choices=("library", "processors"),
        default="library",
        help="score the methods on true-time arrays (library) or the processors' own labels "
        "on recorded, synced logs (processors; gaitmap still on the true-time arrays)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    gm = None if args.no_gaitmap else gaitmap_python(Path(args.gaitmap_venv))
    runs = []
    for subject in ranges(args.subjects):
        for seed in ranges(args.seeds):
            run = session_figures(subject, seed, args.duration, gm)
            if args.via == "processors":
                gmap = run["scores"].get("gaitmap")
                run = processor_figures(subject, seed, args.duration)
                if gmap is not None:
                    run["scores"]["gaitmap"] = gmap
            runs.append(run)
            print(f"subject {subject} seed {seed}: done", file=sys.stderr)
    sources = ["insole", "foot_imu", "markers"] + ([] if gm is None else ["gaitmap"])
    events = {
        src: {k: EventScore.merge([r["scores"][src][k] for r in runs]).summary() for k in KINDS}
        for src in sources
    }
    cat = np.concatenate
    doc = {
        "events": events,
        "phase_mae": float(np.mean(cat([r["phase_err"] for r in runs]))),
        "velocity_mae": {
            "vx": float(np.nanmean(cat([r["vx_err"] for r in runs]))),
            "vz": float(np.nanmean(cat([r["vz_err"] for r in runs]))),
        },
        "joint_mae_deg": {
            j: float(np.nanmean(cat([r["joint_err"][j] for r in runs]))) for j in LEG_JOINTS
        },
    }
    print(f"{len(runs)} sessions x {args.duration:g} s, subjects {args.subjects}, seeds "
          f"{args.seeds}, via {args.via}, {time.perf_counter() - t0:.0f} s")  # fmt: skip
    head = f"{'source':10} {'event':12} {'median ms':>10} {'p95 ms':>8} {'recall':>7}"
    print(head + f" {'precision':>9}")
    for src, kinds in events.items():
        for k, s in kinds.items():
            print(f"{src:10} {k:12} {s['median_ms']:10.2f} {s['p95_ms']:8.2f} "
                  f"{s['recall']:7.3f} {s['precision']:9.3f}")  # fmt: skip
    print(f"phase MAE {doc['phase_mae']:.4f}; velocity MAE vx {doc['velocity_mae']['vx']:.4f} "
          f"vz {doc['velocity_mae']['vz']:.4f} m/s")  # fmt: skip
    print("joint MAE deg: " + ", ".join(f"{j} {v:.2f}" for j, v in doc["joint_mae_deg"].items()))
    if args.json:
        print(json.dumps(doc))


if __name__ == "__main__":
    main()
