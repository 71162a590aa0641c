"""Evaluate the shipped learned-gait models on fresh simulated subjects against /truth.

    python bench/gait_models.py [--subjects 5,6,31,...] [--seeds 302] [--calibration 30]
                                [--data DIR] [--json]

Records one session per (subject, seed), syncs it, labels it with the gait-label processors
(insoles, markers; never /truth). The first ``--calibration`` seconds are the subject's
calibration walk: a subject calibration (:mod:`processors.gaitml.calibration`) is fitted
there on the rig's labels, and every figure is scored after it, against /truth on the
walking samples: the encoder (uncalibrated, calibrated, Kalman-tracked), a ridge regression
on the same windows (trained on a fresh session of a training subject), the ZUPT foot-IMU
speed, the decoder fed by the labels (case 1: scored where the labels cover its whole
window, as a walk's first and last steps have none) and by the encoder (case 2: every
walking sample), uncalibrated and calibrated, replay speed of gait.encoder + synth.decoder
(x real time) and the models' training time. The evaluation subjects and seeds must differ
from the models' training ones. Paper figures (seed 003) are printed alongside. ``--json``:
the issue's keys, with the calibrated figures when ``--calibration`` > 0.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
PAPER = {
    "encoder": {"vx_mae": 0.052, "vz_mae": 0.020, "phase_mae": 0.039},
    "decoder_case1": {"right_hip": 1.35, "right_knee": 1.73, "left_hip": 1.42, "left_knee": 1.75},
    "decoder_case2": {"right_hip": 2.44, "right_knee": 5.16, "left_hip": 2.32, "left_knee": 2.82},
}
GOAL = {"vx_mae": 0.026, "vz_mae": 0.010, "phase_mae": 0.02, "case1": 0.7, "case2": 1.2, "rt": 50}
MOTIONLOG = [sys.executable, "-m", "motionlog"]


def record(folder: Path, subject: int, seed: int, duration: float) -> Path:
    raw = folder / f"raw_s{subject}_{seed}.mcap"
    synced = folder / f"sim_s{subject}_{seed}.mcap"
    if synced.is_file():
        return synced
    cmd = [
        *MOTIONLOG,
        "record",
        "-o",
        str(raw),
        "--sim",
        "--duration",
        str(duration),
        "--seed",
        str(seed),
        "--no-video",
    ]
    if subject != 1:
        cmd += ["--subject", str(subject)]
    subprocess.run(cmd, check=True, capture_output=True)
    subprocess.run(
        [*MOTIONLOG, "sync", str(raw), "-o", str(synced)], check=True, capture_output=True
    )
    raw.unlink()
    return synced


def ridge_fit(sessions, frame: str, window: int):
    from sklearn.linear_model import Ridge

    from motionlog.processors.gaitml.frames import to_frame
    from motionlog.processors.gaitml.windows import gather, window_ends

    xs, ys = [], []
    for s in sessions:
        ok = s.walking & np.isfinite(s.phase) & np.isfinite(s.velocity).all(axis=1)
        ends = window_ends(ok, window)
        xs.append(gather(to_frame(s.imu, s.quat, frame), ends, window).reshape(len(ends), -1))
        a = 2 * np.pi * s.phase[ends]
        ys.append(np.column_stack([s.velocity[ends], np.sin(a), np.cos(a)]))
    x, y = np.concatenate(xs), np.concatenate(ys)
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-9
    return Ridge(alpha=1.0).fit((x - mu) / sd, y), mu, sd


def ridge_predict(model, s, frame: str, window: int):
    from motionlog.processors.gaitml.frames import to_frame
    from motionlog.processors.gaitml.windows import gather

    reg, mu, sd = model
    ends = np.arange(window - 1, len(s))
    x = gather(to_frame(s.imu, s.quat, frame), ends, window).reshape(len(ends), -1)
    y = reg.predict((x - mu) / sd)
    return ends, y[:, :2], np.mod(np.arctan2(y[:, 2], y[:, 3]) / (2 * np.pi), 1.0)


def replay_speed(path: Path, encoder: Path, decoder: Path) -> float:
    from motionlog.processors.runtime import run_log
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        imu = log.channel("/imu/pelvis")
        span = (imu.log_time[-1] - imu.log_time[0]) / 1e9
    chain = [("gait.encoder", {"model": str(encoder)}), ("synth.decoder", {"model": str(decoder)})]
    run_log(path, chain, include=["/imu/pelvis"])  # warm: imports, model loading
    t0 = time.perf_counter()
    run_log(path, chain, include=["/imu/pelvis"])
    return span / (time.perf_counter() - t0)


def train_seconds(model: Path, key: str = "train_s") -> float | None:
    """Training time from the model's report (``train_s`` wall, ``train_cpu_s`` CPU)."""
    side = model.with_suffix(".json")
    if side.is_file():
        return json.loads(side.read_text()).get(key)
    return None


def main(argv=None) -> int:
    import torch

    from motionlog.processors.gaitml import evaluation as ev
    from motionlog.processors.gaitml.calibration import fit_calibration
    from motionlog.processors.gaitml.modelfile import GaitModel
    from motionlog.processors.gaitml.session import load_session, load_truth
    from motionlog.processors.gaitml.zupt import ZuptStrideSpeed, speed_at
    from motionlog.schemas.log import LogReader

    torch.set_num_threads(1)
    models = Path(__file__).resolve().parents[1] / "processors" / "models"
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--subjects", default="5,6,31,32,33,34,35,36", help="evaluation subjects (sim --subject)"
    )
    p.add_argument("--seeds", default="302", help="evaluation seeds (one session per subject each)")
    p.add_argument("--duration", type=float, default=120.0, help="s per evaluation session")
    p.add_argument("--encoder", type=Path, default=models / "gait_encoder.pt")
    p.add_argument(
        "--also",
        type=Path,
        nargs="*",
        default=[],
        help="further encoders to score beside the default (e.g. a longer window)",
    )
    p.add_argument("--decoder", type=Path, default=models / "synth_decoder.pt")
    p.add_argument(
        "--ridge-subject",
        type=int,
        default=None,
        help="training subject of the ridge baseline (default: the encoder's first)",
    )
    p.add_argument(
        "--calibration",
        type=float,
        default=30.0,
        help="s of calibration walk at each session's start (labels: a subject calibration "
        "fitted there, scoring after it); 0: none",
    )
    p.add_argument("--data", type=Path, default=None, help="folder to keep recorded sessions")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON line last")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    subjects = [int(x) for x in args.subjects.split(",") if x]
    seeds = [int(x) for x in args.seeds.split(",") if x]
    enc = GaitModel.load(args.encoder, "encoder")
    dec = GaitModel.load(args.decoder, "decoder")
    extra = [GaitModel.load(a, "encoder") for a in (args.also or []) if a.is_file()]
    trained = {(s["subject"], s["seed"]) for m in (enc, dec) for s in m.doc["sessions"]}
    trained_subjects = {s for s, _ in trained}
    trained_seeds = {k for _, k in trained}
    for subj in subjects:
        name = f"sim-subject-{subj:02d}"
        if name in trained_subjects:
            sys.exit(f"gait_models: subject {subj} ({name}) is a training subject of the models")
    for k in seeds:
        if k in trained_seeds:
            sys.exit(f"gait_models: seed {k} is a training seed of the models")
    folder = args.data or Path(tempfile.mkdtemp(prefix="gait_models_"))
    folder.mkdir(parents=True, exist_ok=True)
    ridge_subject = args.ridge_subject or int(sorted(trained_subjects)[0].rsplit("-", 1)[1])
    ridge_log = record(folder, ridge_subject, 999, args.duration)
    w, frame = int(enc.config["window"]), str(enc.config["frame"])
    ridge = ridge_fit([load_session(ridge_log)], frame, w)

    parts: dict[str, list] = defaultdict(list)
    weights = []
    first_log = None
    for subj in subjects:
        for k in seeds:
            path = record(folder, subj, k, args.duration)
            first_log = first_log or path
            s = load_session(path, ("phase", "velocity", "joints"))
            truth = load_truth(path, s.t_ns)
            # the calibration walk is for fitting only: score what follows it
            truth.walking &= (s.t_ns - s.t_ns[0]) / 1e9 >= args.calibration
            weights.append(float(truth.walking.sum()))
            cal = fit_calibration(s, enc, dec, args.calibration) if args.calibration else None
            raw = ev.encode_session(enc, s)
            r = ev.encode_session(enc, s, calibration=cal)
            parts["enc"].append(ev.encoder_errors(r.velocity, r.phase, truth, r.ends))
            parts["enc_raw"].append(ev.encoder_errors(raw.velocity, raw.phase, truth, raw.ends))
            parts["kal"].append(ev.encoder_errors(r.kalman_velocity, r.kalman_phase, truth, r.ends))
            for i, m in enumerate(extra):
                rx = ev.encode_session(m, s)
                parts[f"x{i}"].append(ev.encoder_errors(rx.velocity, rx.phase, truth, rx.ends))
                parts[f"xk{i}"].append(
                    ev.encoder_errors(rx.kalman_velocity, rx.kalman_phase, truth, rx.ends)
                )
            ends, rv, rp = ridge_predict(ridge, s, frame, w)
            parts["ridge"].append(ev.encoder_errors(rv, rp, truth, ends))
            # speed: ZUPT per stride vs the encoder's tracked velocity, against true speed
            strides = []
            with LogReader(path) as log:
                for side in ("left", "right"):
                    c = log.channel(f"/imu/{side}_foot")
                    strides.append(
                        ZuptStrideSpeed()
                        .fit(c.log_time / 1e9, c["linear_acceleration"], c["angular_velocity"])
                        .strides_
                    )
            zs = speed_at(np.concatenate(strides), s.t_ns / 1e9)
            m = truth.walking & np.isfinite(zs)
            parts["zupt"].append(
                {
                    "speed_mae": float(np.mean(np.abs(zs[m] - truth.speed[m]))),
                    "coverage": float(m.sum() / max(truth.walking.sum(), 1)),
                }
            )
            me = truth.walking[r.ends]
            parts["enc_speed"].append(
                {
                    "speed_mae": float(
                        np.mean(np.abs(r.kalman_velocity[me, 0] - truth.speed[r.ends][me]))
                    )
                }
            )
            # decoder: case 1 from the rig's labels, case 2 from the encoder (raw, as in replay)
            lab_v, lab_p = np.nan_to_num(s.velocity), np.nan_to_num(s.phase)
            lab_ok = s.walking & np.isfinite(s.phase) & np.isfinite(s.velocity).all(axis=1)
            every = np.arange(len(s))
            for key, c in (("", cal), ("_raw", None)):
                parts["c1" + key].append(
                    ev.decoder_errors(dec, lab_v, lab_p, truth, every, s.body, s.path, c, lab_ok)
                )
                e = r if c is not None else raw
                parts["c2" + key].append(
                    ev.decoder_errors(dec, e.velocity, e.phase, truth, e.ends, s.body, s.path, c)
                )
            parts["labels"].append(ev.label_errors(s, truth))
    mean = {k: ev.mean_dicts(v, weights) for k, v in parts.items() if v}
    rt = replay_speed(first_log, args.encoder, args.decoder)
    models_used = {"encoder": args.encoder, "decoder": args.decoder}
    train_s = {k: train_seconds(m) for k, m in models_used.items()}
    bench_s = time.perf_counter() - t_start

    def row(name, d, paper=None):
        cells = "  ".join(f"{k} {d[k]:.4f}" for k in ("vx_mae", "vz_mae", "phase_mae"))
        print(f"  {name:34s} {cells}" + (f"   (paper {paper})" if paper else ""))

    print(
        f"gait_models: subjects {subjects} x seeds {seeds}, {args.duration:g} s each, "
        f"walking samples vs /truth (m/s, phase 0..1 circular)"
    )
    how = f"{frame}, {enc.config['phase_head']}, condition {enc.config.get('condition', 'none')}"
    row(f"encoder W={w} ({how})", mean["enc_raw"], "0.052 / 0.020 / 0.039")
    if args.calibration:
        row(f"  + subject calibration ({args.calibration:g} s)", mean["enc"])
    row("  + Kalman tracker", mean["kal"])
    for i, m in enumerate(extra):
        row(f"encoder W={m.config['window']} ({m.config['frame']})", mean[f"x{i}"])
        row("  + Kalman tracker", mean[f"xk{i}"])
    row(f"ridge W={w} (subject {ridge_subject}, seed 999)", mean["ridge"])
    row("rig labels themselves (floor)", mean["labels"])
    print(f"  goal: vx <= {GOAL['vx_mae']}, vz <= {GOAL['vz_mae']}, phase <= {GOAL['phase_mae']}")
    print(
        f"  speed MAE: ZUPT {mean['zupt']['speed_mae']:.4f} m/s (coverage "
        f"{mean['zupt']['coverage']:.0%}), encoder+Kalman {mean['enc_speed']['speed_mae']:.4f}"
    )
    cases = [("case 1 (labels)", "c1_raw"), ("case 2 (encoder)", "c2_raw")]
    if args.calibration:
        cases += [("case 1, calibrated", "c1"), ("case 2, calibrated", "c2")]
    for case, key in cases:
        d = mean[key]["joint_mae_deg"]
        paper = PAPER["decoder_case1" if key.startswith("c1") else "decoder_case2"]
        print(
            f"  decoder {case}: "
            + ", ".join(f"{j} {d[j]:.2f} deg (paper {paper[j]})" for j in d)
            + f"; pelvis dx {mean[key]['pelvis_dx_mae_mm']:.3f} mm, "
            f"dz {mean[key]['pelvis_dz_mae_mm']:.3f} mm; "
            f"{mean[key]['scored_share']:.0%} of walking scored"
        )
    print(f"  replay gait.encoder + synth.decoder: {rt:.0f}x real time (goal >= 50)")
    cpu = {k: train_seconds(m, "train_cpu_s") for k, m in models_used.items()}
    print(f"  training: {train_s} s wall, {cpu} s CPU; this benchmark {bench_s:.0f} s")
    if args.json:
        out = {
            "encoder": mean["enc"],
            "encoder_kalman": mean["kal"],
            "ridge": mean["ridge"],
            "zupt": {"speed_mae": mean["zupt"]["speed_mae"]},
            "decoder_case1": {"joint_mae_deg": mean["c1"]["joint_mae_deg"]},
            "decoder_case2": {"joint_mae_deg": mean["c2"]["joint_mae_deg"]},
            "realtime_factor": rt,
            "train_s": train_s,
        }
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
