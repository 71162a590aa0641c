"""``motionlog augment vae|ik|time`` and ``motionlog train augment`` (seed 004, docs/augment.md).

``augment`` writes generated motions as BVH (the inputs' skeleton) and as sessions with
provenance; ``train augment`` trains the VAE (both tricks switchable) or the GAN baseline and
writes the model, its loss curves (PNG) and their values (JSON).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _inputs(p: argparse.ArgumentParser, required: bool = True) -> None:
    p.add_argument("inputs", nargs="+" if required else "*", metavar="INPUT",
                   help="BVH files, sessions (.mcap) or folders of BVH files")  # fmt: skip
    p.add_argument("--content", help="the inputs' content class (Bandai inputs of other "
                   "contents, by file name, are left out)")  # fmt: skip


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("augment", help="synthesise new motions from a few (VAE, IK, time)")
    methods = p.add_subparsers(dest="method", required=True, metavar="METHOD")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-o", "--output", required=True, help="output folder")
    common.add_argument("--n", type=int, default=10, help="motions to generate (default 10)")
    common.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    common.add_argument("--no-sessions", action="store_true", help="write BVH files only")

    v = methods.add_parser("vae", parents=[common], help="sample a trained VAE (or GAN)")
    _inputs(v, required=False)
    v.add_argument("--model", help="model from `motionlog train augment` (default: train one "
                   "on the inputs and keep it in the output folder)")  # fmt: skip
    v.add_argument("--epochs", type=int, default=500, help="epochs when training (default 500)")
    v.add_argument("--no-adversarial", action="store_true", help="train without discriminators")
    v.add_argument("--no-near-sampling", action="store_true",
                   help="sample z ~ N(0, I) instead of near the inputs")  # fmt: skip
    v.set_defaults(func=run_vae)

    k = methods.add_parser("ik", parents=[common], help="keyframe-target IK augmentation")
    _inputs(k)
    k.add_argument("--regions", help="regions TOML (default: the shipped augment/regions.toml)")
    k.add_argument("--time-scaling", action="store_true", help="also scale time by +-10 %%")
    k.set_defaults(func=run_ik)

    t = methods.add_parser("time", parents=[common], help="temporal scaling (+-10 %%)")
    _inputs(t)
    t.add_argument("--range", nargs=2, type=float, default=[0.9, 1.1], metavar=("LO", "HI"),
                   help="duration factor range (default 0.9 1.1)")  # fmt: skip
    t.set_defaults(func=run_time)


def register_trainer(kinds: argparse._SubParsersAction) -> None:
    """``motionlog train augment`` (listed in motionlog.cmd_train.TRAINERS)."""
    tr = kinds.add_parser("augment", help="train the seed-004 VAE or GAN")
    _inputs(tr)
    tr.add_argument("-o", "--output", required=True, help="model file to write (.pt)")
    tr.add_argument("--kind", choices=["vae", "gan"], default="vae")
    tr.add_argument("--no-adversarial", action="store_true", help="VAE without discriminators")
    tr.add_argument("--no-near-sampling", action="store_true",
                    help="the model samples z ~ N(0, I) by default")  # fmt: skip
    tr.add_argument("--epochs", type=int, default=500, help="epochs (default 500)")
    tr.add_argument("--frames", type=int, default=32, help="time-normalised length (32)")
    tr.add_argument("--batch-size", type=int, default=8)
    tr.add_argument("--lr", type=float, help="Adam lr (default 2e-3 VAE, 2e-4 GAN)")
    tr.add_argument("--beta", type=float, default=0.05, help="KL weight (default 0.05)")
    tr.add_argument("--adv-weight", type=float, default=0.005, help="adversarial weight (0.005)")
    tr.add_argument("--adv-start", type=float, default=0.5,
                    help="share of epochs before the adversarial term starts (0.5)")  # fmt: skip
    tr.add_argument("--phase", choices=["auto", "off"], default="auto",
                    help="auto: periodic clips (walks) learnt as phase-aligned cycles; "
                    "off: whole clips (default auto)")  # fmt: skip
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--plot", help="loss-curve PNG (default: MODEL with .losses.png)")
    tr.set_defaults(func=run_train)


def load_inputs(paths: list[str], content: str | None = None) -> list:
    """Clips from files and folders (folders: their *.bvh), optionally one content only."""
    from motionlog.augment.motion import load_clip
    from motionlog.schemas.errors import MotionlogError

    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.bvh"))
            if not found:
                raise MotionlogError(f"{p}: no .bvh files in this folder")
            files += found
        else:
            files.append(p)
    clips = [load_clip(f) for f in files]
    if content:  # Bandai clips of other contents are dropped; unlabelled clips are kept
        clips = [c for c in clips if c.content in (content, "")]
    if not clips:
        raise MotionlogError(f"no input motions{f' of content {content!r}' if content else ''}")
    if content:
        for c in clips:
            c.content = c.content or content
    return clips


def _set_threads() -> None:
    import torch

    torch.set_num_threads(1)


def _report(rows: list[dict], out: str) -> None:
    what = "BVH + sessions" if rows and "session" in rows[0] else "BVH"
    print(f"{out}: {len(rows)} motion(s) written ({what}; provenance in augment.json)",
          file=sys.stderr)  # fmt: skip


def _command() -> str:
    return " ".join(["motionlog", *sys.argv[1:]])


def run_vae(args: argparse.Namespace) -> int:
    import numpy as np

    from motionlog.augment.generate import augment_vae, write_outputs
    from motionlog.augment.train import MotionGenerator, plot_losses
    from motionlog.schemas.errors import MotionlogError

    _set_threads()
    clips = load_inputs(args.inputs, args.content) if args.inputs else []
    if args.model:
        model = MotionGenerator.load(args.model)
        if clips and model.kind == "vae":
            model.use_pool(clips)
    else:
        if len(clips) < 2:
            raise MotionlogError("augment vae: give --model or at least 2 input motions")
        model = MotionGenerator(adversarial=not args.no_adversarial, epochs=args.epochs,
                                seed=args.seed).fit(clips, progress=True)  # fmt: skip
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        model.save(out / "model.pt")
        model.path_ = out / "model.pt"
        plot_losses(model.losses_, out / "model_losses.png", "VAE training")
    items = augment_vae(model, args.n, np.random.default_rng(args.seed),
                        near_sampling=False if args.no_near_sampling else None)  # fmt: skip
    rows = write_outputs(items, args.output, model.kind, not args.no_sessions, _command())
    _report(rows, args.output)
    return 0


def run_ik(args: argparse.Namespace) -> int:
    import numpy as np

    from motionlog.augment.generate import augment_ik, write_outputs

    clips = load_inputs(args.inputs, args.content)
    items = augment_ik(clips, args.n, np.random.default_rng(args.seed), args.content,
                       args.regions, args.time_scaling)  # fmt: skip
    prefix = "ik_time" if args.time_scaling else "ik"
    rows = write_outputs(items, args.output, prefix, not args.no_sessions, _command())
    worst = max(e["max_error_mm"] for it in items for e in it.provenance["parameters"]["effectors"])
    print(f"motionlog: IK worst effector error {worst:.3f} mm", file=sys.stderr)
    _report(rows, args.output)
    return 0


def run_time(args: argparse.Namespace) -> int:
    import numpy as np

    from motionlog.augment.generate import augment_time, write_outputs

    clips = load_inputs(args.inputs, args.content)
    items = augment_time(clips, args.n, np.random.default_rng(args.seed), tuple(args.range))
    rows = write_outputs(items, args.output, "time", not args.no_sessions, _command())
    _report(rows, args.output)
    return 0


def run_train(args: argparse.Namespace) -> int:
    from motionlog.augment.train import MotionGenerator, losses_json, plot_losses

    _set_threads()
    clips = load_inputs(args.inputs, args.content)
    model = MotionGenerator(
        kind=args.kind, adversarial=not args.no_adversarial,
        near_sampling=not args.no_near_sampling, epochs=args.epochs, batch_size=args.batch_size,
        lr=args.lr, frames=args.frames, beta=args.beta, adv_weight=args.adv_weight,
        adv_start=args.adv_start, phase=args.phase, seed=args.seed,
    ).fit(clips, progress=True)  # fmt: skip
    out = Path(args.output)
    model.save(out, {"command": _command(), "content": args.content})
    plot = Path(args.plot) if args.plot else out.with_suffix(".losses.png")
    plot_losses(model.losses_, plot, f"{model._label()} on {len(clips)} clips")
    plot.with_suffix(".json").write_text(losses_json(model.losses_))
    final = ", ".join(f"{k} {v[-1]:.4f}" for k, v in model.losses_.items())
    print(f"{out}: {model._label()} trained on {len(clips)} clips, {args.epochs} epochs in "
          f"{model.train_seconds_:.0f} s ({final}); curves {plot}", file=sys.stderr)  # fmt: skip
    return 0
