"""``motionlog train encoder|decoder SESSION.mcap... -o model.pt``: seed 003's learned gait models.

Registered in :mod:`motionlog.cmd_train` (``TRAINERS``) as the ``encoder`` and ``decoder``
model kinds.

Builds the dataset from the rig's labels (walking only: phase from the insoles, velocity and
joint angles from the markers; never ``/truth``), trains (see
:mod:`motionlog.processors.gaitml.training`), and writes the model file, a loss-curve PNG
beside it (``model_loss.png``) and the training report with timings (``model.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def register(kinds: argparse._SubParsersAction) -> None:
    helps = {
        "encoder": "gait.encoder: pelvis IMU -> velocity and phase (Bi-LSTM, seed 003)",
        "decoder": "synth.decoder: velocity and phase -> hip/knee angles (MLP, seed 003)",
    }
    for kind, text in helps.items():
        _add(kinds.add_parser(kind, help=text), kind)
    _add_calibration(
        kinds.add_parser(
            "gait-calibration",
            help="a subject's calibration walk -> corrections for gait.encoder, synth.decoder",
        )
    )


def _add_calibration(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", metavar="SESSION.mcap", help="synced log starting with the walk")
    p.add_argument("-o", "--output", required=True, help="calibration file to write (.json)")
    p.add_argument("--span", type=float, default=30.0, help="s of calibration walk (from start)")
    p.add_argument("--harmonics", type=int, default=3, help="of the joint-residual series")
    p.add_argument("--encoder", default=None, help="encoder model (default: the shipped one)")
    p.add_argument("--decoder", default=None, help="decoder model (default: the shipped one)")
    p.add_argument(
        "--labels",
        choices=("auto", "channels", "processors"),
        default="auto",
        help="the log's label channels, else the gait label processors run here",
    )
    p.set_defaults(func=calibrate)


def calibrate(args: argparse.Namespace) -> int:
    from motionlog.processors.gaitml.calibration import fit_calibration
    from motionlog.processors.gaitml.session import load_session
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import check_writable

    out = check_writable(args.output)
    if args.span <= 0 or args.harmonics < 1:
        raise MotionlogError("--span must be > 0 s and --harmonics >= 1")
    session = load_session(args.session, ("phase", "velocity", "joints"), labels=args.labels)
    import torch

    from motionlog.processors.gaitml.modelfile import GaitModel
    from motionlog.processors.registry import lookup

    torch.set_num_threads(1)

    def model(processor: str, given: str | None, kind: str) -> GaitModel:
        path = lookup(processor)({"model": given} if given else {}).model()
        return GaitModel.load(path, kind)

    encoder = model("gait.encoder", args.encoder, "encoder")
    decoder = model("synth.decoder", args.decoder, "decoder")
    cal = fit_calibration(session, encoder, decoder, args.span, args.harmonics)
    out.write_text(json.dumps(cal.to_json(), indent=1) + "\n")
    vx, vz = cal.velocity_map
    print(
        f"{out}: {cal.walking_s:.1f} s of walking in the first {args.span:g} s; v_x = "
        f"{vx[0]:+.3f} + {vx[1]:.3f} est, v_z = {vz[0]:+.3f} + {vz[1]:.3f} est; joint "
        f"residual series of {args.harmonics} harmonics",
        file=sys.stderr,
    )
    return 0


def _add(p: argparse.ArgumentParser, kind: str) -> None:
    p.set_defaults(kind=kind)
    p.add_argument("sessions", nargs="+", metavar="SESSION.mcap", help="synced, labelled logs")
    p.add_argument("-o", "--output", required=True, help="model file to write (.pt)")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation and shuffling")
    p.add_argument(
        "--split",
        choices=("time", "subject"),
        default="time",
        help="75/10/15 contiguous time blocks per session, or by subject",
    )
    p.add_argument(
        "--epochs", type=int, default=40, help="most epochs (early stopping ends sooner)"
    )
    p.add_argument("--patience", type=int, default=5, help="epochs without validation gain")
    p.add_argument("--lr", type=float, default=5e-4, help="initial learning rate (Adam)")
    p.add_argument("--decay", type=float, default=0.95, help="learning-rate factor per epoch")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--window", type=int, default=10, help="frames per input window")
    p.add_argument("--hidden", type=int, default=None, help="encoder LSTM units (default 64)")
    p.add_argument(
        "--phase-head",
        choices=("clip", "sincos"),
        default=None,
        help="encoder phase head (default sincos)",
    )
    p.add_argument(
        "--frame",
        choices=("sensor", "heading_free"),
        default=None,
        help="encoder input frame (default sensor)",
    )
    p.add_argument(
        "--condition",
        choices=("none", "body"),
        default="none",
        help="condition on the subject's body record (the log's skeleton.json: segment "
        "lengths the lab enters), or not",
    )
    p.add_argument(
        "--condition-noise",
        type=float,
        default=0.0,
        help="training-time jitter of the body record, in units of the subjects' spread",
    )
    if kind == "encoder":
        p.add_argument(
            "--bias-noise",
            type=float,
            nargs=2,
            default=None,
            metavar=("ACC", "GYRO"),
            help="training-time IMU offset per window: std m/s^2 and rad/s per axis",
        )
    p.add_argument("--stride", type=int, default=1, help="keep every N-th training window")
    p.add_argument("--max-windows", type=int, default=None, help="cap on training windows")
    p.add_argument(
        "--labels",
        choices=("auto", "channels", "processors", "provisional"),
        default="auto",
        help="auto (default): the log's label channels, else the gait label processors run "
        "here in-process; provisional: rough labels from insoles and markers (development only)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=train)


def train(args: argparse.Namespace) -> int:
    from motionlog.processors.gaitml.session import load_session
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import check_writable

    out = check_writable(args.output)
    for name in ("epochs", "patience", "batch", "window", "stride"):
        if getattr(args, name) < 1:
            raise MotionlogError(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.condition_noise < 0 or any(b < 0 for b in getattr(args, "bias_noise", None) or []):
        raise MotionlogError("--condition-noise and --bias-noise must be >= 0")
    t0 = time.perf_counter()
    need = ("phase", "velocity") if args.kind == "encoder" else ("phase", "velocity", "joints")
    sessions = [load_session(p, need, labels=args.labels) for p in args.sessions]
    import torch  # after the inputs are known good: a refusal stays quick

    from motionlog.processors.gaitml.modelfile import to_bytes
    from motionlog.processors.gaitml.training import TrainOptions
    from motionlog.processors.gaitml.training import train as run

    torch.set_num_threads(int(os.environ.get("MOTIONLOG_TORCH_THREADS", "1")))
    config: dict = {
        "window": args.window,
        "stride": args.stride,
        "condition": args.condition,
        "condition_noise": args.condition_noise,
    }
    if args.kind == "encoder":
        for key, val in (
            ("bias_noise", args.bias_noise),
            ("hidden", args.hidden),
            ("phase_head", args.phase_head),
            ("frame", args.frame),
        ):
            if val is not None:
                config[key] = val
    elif args.hidden or args.phase_head or args.frame:
        raise MotionlogError("--hidden, --phase-head and --frame are encoder options")
    opts = TrainOptions(
        seed=args.seed,
        epochs=args.epochs,
        patience=args.patience,
        lr=args.lr,
        decay=args.decay,
        batch=args.batch,
        split=args.split,
        progress=not args.no_progress,
        max_train=args.max_windows,
    )
    png = out.with_name(out.stem + "_loss.png")
    t1, c1 = time.perf_counter(), time.process_time()
    doc = run(args.kind, sessions, config, opts, loss_png=png)
    train_s, train_cpu_s = time.perf_counter() - t1, time.process_time() - c1
    tmp = out.with_name(out.name + ".partial")
    tmp.write_bytes(to_bytes(doc))
    tmp.replace(out)
    report = dict(
        doc["report"],
        train_s=round(train_s, 1),
        train_cpu_s=round(train_cpu_s, 1),
        total_s=round(time.perf_counter() - t0, 1),
        config=doc["config"],
        labels=doc["labels"],
        sessions=doc["sessions"],
    )
    out.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
    r = doc["report"]
    test = r.get("test", r["validation"])
    print(
        f"{out}: {args.kind}, {r['windows']['train']} training windows, best epoch "
        f"{r['best_epoch']}/{r['epochs_run']}, {train_s:.0f} s ({train_cpu_s:.0f} s CPU); "
        f"test {_fmt(test)}; loss curve {png}",
        file=sys.stderr,
    )
    return 0


def _fmt(errors: dict) -> str:
    if "joint_mae_deg" in errors:
        return ", ".join(f"{k} {v:.2f} deg" for k, v in errors["joint_mae_deg"].items())
    return ", ".join(f"{k} {v:.4f}" for k, v in errors.items())
