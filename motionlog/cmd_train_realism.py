"""``motionlog train realism FILE... -o model.pt``: the seed 000 realism autoencoder.

Inputs are BVH clips or session logs with ``/robot/target_joint_states``; each file is one
motion (clip) for the 90/10 split. Writes the model (weights, normalisation, training data,
licence and loss report in its metadata), ``<model>.json`` (the report), ``<model>.png``
(loss curves) and, when the data carries one, a licence file beside the model.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

BANDAI_LICENCE = "CC BY-NC 4.0"


def register(kinds: argparse._SubParsersAction) -> None:
    p = kinds.add_parser(
        "realism", help="basic motion -> realistic features autoencoder (seed 000)"
    )
    p.add_argument("files", nargs="+", help="BVH clips or .mcap sessions (one motion each)")
    p.add_argument("-o", "--out", required=True, help="model file (.pt)")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--dropout", type=float, default=0.25, help="dropout before each conv")
    p.add_argument("--arch", choices=("seed", "deep"), default="seed",
                   help="seed: the seed's network; deep: adds a dilated encoder conv")  # fmt: skip
    p.add_argument("--test-fraction", type=float, default=0.1, help="share of clips held out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--directions", type=int, default=64, help="MEMD directions")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for MEMD")
    p.add_argument(
        "--augment",
        action="append",
        default=[],
        metavar="SPEC",
        help="add windows of the training clips changed before MEMD (repeatable): "
        "mirror, time0.8-1.25, offset60, parts joined by + (test clips never)",
    )
    p.add_argument(
        "--windows-cache",
        help="npz of decomposed windows (reused if present; "
        "augmentations it lacks are added to it)",
    )
    p.add_argument("--licence", help="licence of the training data (default: from the files)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=train_realism)


def licence_of(files: list[str]) -> tuple[str, str]:
    """(licence, credit) of the training data from where the files come from."""
    if any("bandai" in f.lower() for f in files):
        credit = (
            "Bandai-Namco-Research-Motiondataset (github.com/BandaiNamcoResearchInc), "
            "CC BY-NC 4.0: non-commercial use, credit the source"
        )
        return BANDAI_LICENCE, credit
    return ("the training data's own licence", "see the training files")


def train_realism(args: argparse.Namespace) -> int:
    import dataclasses
    import os

    import numpy as np
    import torch
    from tqdm import tqdm

    from motionlog.processors.realism_data import (
        Variant,
        augment_windows,
        build_windows,
        load_windows,
        save_windows,
        select_clips,
    )
    from motionlog.processors.realism_model import save_model, split_by_clip, train
    from motionlog.schemas.errors import MotionlogError

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    torch.set_num_threads(1)
    out = Path(args.out)
    if not out.parent.is_dir():
        raise MotionlogError(f"{out}: folder {out.parent} does not exist")
    if args.epochs < 1 or args.lr <= 0:
        raise MotionlogError("train realism: --epochs must be >= 1 and --lr > 0")
    for spec in args.augment:
        Variant.parse(spec)
    files = sorted(dict.fromkeys(args.files))
    t0 = time.perf_counter()
    cache = Path(args.windows_cache) if args.windows_cache else None
    if cache is not None and cache.is_file():
        windows = load_windows(cache)
        print(f"windows from {cache}: {len(windows.basic)}")
    else:
        bar = tqdm(total=len(files), desc="MEMD", unit="clip", disable=args.no_progress)
        windows = build_windows(files, args.directions, args.jobs, progress=bar.update)
        bar.close()
        if cache is not None:
            save_windows(cache, windows)
    missing = [s for s in dict.fromkeys(args.augment) if s not in windows.variants]
    if missing:
        # the training clips of train()'s split: augmented windows never of a test clip
        keep = ~split_by_clip(len(windows.clips), args.test_fraction, args.seed)
        bar = tqdm(total=len(missing) * int(keep.sum()), desc="augment", unit="clip",
                   disable=args.no_progress)  # fmt: skip
        windows = augment_windows(windows, missing, keep, args.directions, args.jobs,
                                  progress=bar.update)  # fmt: skip
        bar.close()
        if cache is not None:
            save_windows(cache, windows)
    used = np.isin(np.asarray(windows.variants)[windows.variant], ["", *args.augment])
    if not used.all():  # a cache may hold augmentations not asked for this time
        all_clips = np.ones(len(windows.clips), dtype=bool)
        windows = dataclasses.replace(select_clips(windows, all_clips, ["", *args.augment]),
                                      skipped=windows.skipped)  # fmt: skip
    prep_s = time.perf_counter() - t0
    n_orig = int(windows.original.sum())
    print(f"{n_orig} windows of 240 frames from {len(windows.clips)} clips "
          f"({len(windows.skipped)} shorter clips skipped), {len(windows.basic) - n_orig} "
          f"augmented ({', '.join(args.augment) or 'none'}) in {prep_s:.0f} s")  # fmt: skip
    bar = tqdm(total=args.epochs, desc="train", unit="epoch", disable=args.no_progress)

    def progress(epoch: int, h: dict) -> None:
        if epoch:
            bar.update(1)
        bar.set_postfix(train=f"{h['train']:.3f}", test=f"{h['test']:.3f}")

    t1 = time.perf_counter()
    res = train(windows, args.epochs, args.lr, args.batch_size, args.test_fraction, args.seed,
                dropout=args.dropout, arch=args.arch, progress=progress)  # fmt: skip
    bar.close()
    train_s = time.perf_counter() - t1
    licence, credit = (args.licence, args.licence) if args.licence else licence_of(windows.clips)
    last = res.history[-1]
    report = {
        "model": "seed 000 realism autoencoder: dropout, conv1d 25->256 width 25, ReLU, "
        "max-pool 2, dropout, upsample 2, conv1d 256->25 width 25",
        "loss": "MSE of R in per-DOF variances of the training R (R divided by the training "
        "R's per-DOF std, B z-scored per DOF; R = 0 scores 1 on the training windows)",
        "epochs": args.epochs, "lr": args.lr, "batch_size": args.batch_size, "seed": args.seed,
        "dropout": args.dropout, "arch": args.arch,
        "memd_directions": args.directions,
        "windows": {"frames": 240, "hop": 120, "rate_hz": 60.0,
                    "train": res.n_train, "test": res.n_test},
        "augment": {"variants": list(args.augment), "of": "training clips only; test "
                    "windows as recorded; normalisation and train loss over all training "
                    "windows, augmented included"},
        "split": f"by clip, {args.test_fraction:.0%} of clips held out (seed {args.seed})",
        "train_loss": last["train"], "test_loss": last["test"],
        "zero_predictor": {"train": res.zero_train, "test": res.zero_test},
        "seed_paper": {"train": [0.9, 0.41], "test": [1.18, 0.59], "epochs": 500},
        "history": res.history,
        "training_data": {"clips": [Path(c).name for c in windows.clips],
                          "skipped_short_clips": len(windows.skipped), "credit": credit},
        "licence": licence,
        "seconds": {"memd": round(prep_s, 1), "train": round(train_s, 1)},
        "command": f"motionlog train realism --epochs {args.epochs} --lr {args.lr} "
        f"--dropout {args.dropout} --arch {args.arch}"
        + "".join(f" --augment {a}" for a in args.augment) + f" FILES -o {out.name}",
    }  # fmt: skip
    save_model(out, res, windows.joint_names, report)
    out.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
    if "CC BY-NC" in licence:
        out.with_name(out.stem + ".LICENSE.txt").write_text(
            f"{out.name} was trained on the Bandai-Namco-Research-Motiondataset\n"
            "(https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset).\n"
            "The model inherits the data's licence: Creative Commons Attribution-NonCommercial\n"
            "4.0 International (CC BY-NC 4.0), https://creativecommons.org/licenses/by-nc/4.0/\n"
            "Non-commercial use only; credit: Bandai Namco Research Inc.\n"
        )
    _plot(out.with_suffix(".png"), res.history, res.zero_test)
    print(f"epoch {last['epoch']}: train {last['train']:.3f}, test {last['test']:.3f} "
          f"(R = 0 predictor: test {res.zero_test:.3f}); seed: 0.41 / 0.59")  # fmt: skip
    print(f"wrote {out}, {out.with_suffix('.json')}, {out.with_suffix('.png')}")
    return 0


def _plot(path: Path, history: list[dict], zero_test: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(ep, [h["train"] for h in history], label="train")
    ax.plot(ep, [h["test"] for h in history], label="test (held-out clips)")
    ax.axhline(zero_test, color="grey", ls="--", label="R = 0 predictor, test")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (per-DOF variance of R)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
