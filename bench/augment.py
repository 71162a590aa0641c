"""Seed 004, Table 1 on Bandai-Namco clips: how close augmented motions are to real test clips.

Per content class (default walk, wave-both-hands, raise-up-both-hands of dataset-2; each
model trained on that content's training clips only):

* GAN - the LSTM generator from 128-D noise, frame- and sequence-wise discriminators;
* VAE, VAE + adv (discriminators in training), VAE + near (z near 2 random training clips'
  posteriors), VAE + both - two trained VAEs (with / without discriminators), each sampled
  both ways;
* IK, IK + time - keyframe-target IK with the shipped regions, then +-10 % time scaling;
* original - the training clips themselves (the seed's "Original Motions" row).

Split: clips 001-008 of every style train, 009-010 test (no clip in both; checked) when
``--train`` and ``--test`` are the same folder; different folders are used whole.
Metrics (motionlog.augment.metrics): min-DTW = mean over test clips of the DTW distance to the
closest generated motion (Euclidean frame distance over the 21 rotating joints' 6-D rotations,
per test frame, 30 fps); MMD = unbiased squared MMD between the test and generated sets (each
motion resampled to 32 frames and flattened; Gaussian kernel, h^2 = median squared distance
over the content's real clips, train + test, fixed for all methods). ``--n`` motions per method.

    python bench/augment.py [--contents walk,wave-both-hands,raise-up-both-hands]
        [--epochs 100] [--frames 32] [--batch-size 8] [--adv-weight 0.02] [--n 60]
        [--validate] [--physics 10] [--workers 2] [--train DIR] [--test DIR] [--plots DIR]
        [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
import torch  # noqa: E402

from motionlog.augment import metrics  # noqa: E402
from motionlog.augment.keyframe import KeyframeIKAugmenter  # noqa: E402
from motionlog.augment.motion import Clip, MotionFormat, load_clip  # noqa: E402
from motionlog.augment.physics import MAX_MAE_DEG, MIN_BASE_M, track_on_biped  # noqa: E402
from motionlog.augment.timescale import random_factor, scale_time  # noqa: E402
from motionlog.augment.train import MotionGenerator, plot_losses  # noqa: E402

BANDAI = Path(__file__).resolve().parents[2] / "shared/data/bvh/bandai/dataset-2"
METHODS = ("original", "gan", "vae", "vae_adv", "vae_near", "vae_both", "ik", "ik_time")
LEARNED = ("gan", "vae", "vae_adv", "vae_near", "vae_both")
GAIT_CONTENTS = ("walk", "walk-turn-left", "walk-turn-right", "run")
VALIDATION_IDS = ("007", "008")
EPOCHS, FRAMES, BATCH = 100, 32, 8
ADV_WEIGHT, ADV_LOSS, ADV_START, DIS_LR = 0.02, "features", 0.5, 2e-4
GAN_LR, GAN_LOSS = 2e-4, "bce"
SEED_TABLE = {  # seed 004, Table 1 (HDM05, Euler angles): min-DTW, MMD
    "original": (2.92, None), "gan": (2.90, 4.28), "vae": (2.73, 1.94),
    "vae_adv": (2.71, 1.37), "vae_near": (2.72, 0.85), "vae_both": (2.70, 0.20),
}  # fmt: skip


def split(train_dir: Path, test_dir: Path, content: str, test_ids: set[str],
          drop_ids: set[str] = frozenset()) -> tuple[list[Clip], list[Clip]]:  # fmt: skip
    """Training and test clips of ``content`` (clips whose id is in ``drop_ids`` unused)."""

    def clips(d: Path) -> list[Clip]:
        every = [load_clip(p) for p in sorted(d.glob(f"*_{content}_*.bvh"))]
        return [c for c in every if c.clip_id not in drop_ids]

    if train_dir.resolve() == test_dir.resolve():
        every = clips(train_dir)
        train = [c for c in every if c.clip_id not in test_ids]
        test = [c for c in every if c.clip_id in test_ids]
    else:
        train, test = clips(train_dir), clips(test_dir)
    overlap = {c.name for c in train} & {c.name for c in test}
    if overlap or not train or not test:
        sys.exit(f"bench: {content}: bad split ({len(train)} train, {len(test)} test, "
                 f"{len(overlap)} in both)")  # fmt: skip
    return train, test


def model_settings(label: str, args: argparse.Namespace) -> dict:
    """The MotionGenerator parameters of one trained row (``gan``, ``vae``, ``vae_adv``)."""
    common = dict(epochs=args.epochs, frames=args.frames, batch_size=args.batch_size,
                  seed=args.seed)  # fmt: skip
    if label == "gan":
        return dict(kind="gan", lr=args.gan_lr, dis_lr=args.gan_lr, adv_loss=args.gan_loss,
                    **common)  # fmt: skip
    vae = dict(beta=args.beta, **common)
    if label == "vae":
        return dict(adversarial=False, **vae)
    adv = dict(adv_weight=args.adv_weight, adv_loss=args.adv_loss, adv_start=args.adv_start,
               adv_near=args.adv_near, dis_lr=args.dis_lr)  # fmt: skip
    return dict(adversarial=True, **adv, **vae)


def job(task: tuple[str, str, argparse.Namespace]) -> tuple[str, str, dict]:
    """One worker task: train one model of one content and sample it (both ways for a VAE),
    or run the IK rows; returns the generated motions as metric rotations."""
    content, label, args = task
    torch.set_num_threads(1)
    train, _ = split(args.train, args.test, content, args.test_ids, args.drop_ids)
    fmt = MotionFormat(train[0])
    rng = np.random.default_rng([args.seed, METHODS.index(label)])
    out: dict = {"generated": {}, "gen_seconds": {}, "physics": {}}
    cpu0 = time.process_time()
    if label == "ik":
        aug = KeyframeIKAugmenter(content).fit(train)
        for name, with_time in (("ik", False), ("ik_time", True)):
            t0 = time.perf_counter()
            bvhs = []
            for k in range(args.n):
                clip = train[k % len(train)]
                bvh = aug.augment(clip, rng).bvh
                if with_time:
                    bvh = scale_time(Clip(clip.name, bvh, clip.source), random_factor(rng))
                bvhs.append(bvh)
            out["gen_seconds"][name] = (time.perf_counter() - t0) / args.n
            out["generated"][name] = [fmt.rotations(fmt.features(Clip("g", b, "g"))) for b in bvhs]
            out["physics"][name] = physics_check(content, bvhs, args)
        out["physics"]["original"] = physics_check(content, [c.bvh for c in train], args)
        out["cpu_seconds"] = time.process_time() - cpu0
        return content, label, out
    model = MotionGenerator(**model_settings(label, args)).fit(train, progress=args.progress)
    out["train_seconds"] = model.train_seconds_
    out["losses"] = model.losses_
    rows = {"gan": (("gan", False),), "vae": (("vae", False), ("vae_near", True)),
            "vae_adv": (("vae_adv", False), ("vae_both", True))}[label]  # fmt: skip
    for name, near in rows:
        t0 = time.perf_counter()
        gen = model.sample(args.n, rng, near_sampling=near)
        bvhs = [model.format_.to_bvh(g.features, model.frame_time_, g.start) for g in gen]
        out["gen_seconds"][name] = (time.perf_counter() - t0) / args.n
        out["generated"][name] = [fmt.rotations(fmt.features(Clip("g", b, "g"))) for b in bvhs]
        out["physics"][name] = physics_check(content, bvhs, args)
    out["cpu_seconds"] = time.process_time() - cpu0
    return content, label, out


def physics_check(content: str, bvhs: list, args: argparse.Namespace) -> dict | None:
    """The first ``args.physics`` motions of a gait content on the MuJoCo biped: the share
    that stays trackable and their median worst-joint MAE (deg)."""
    if content not in GAIT_CONTENTS or args.physics <= 0:
        return None
    runs = [track_on_biped(b, f"{content} motion {k}") for k, b in enumerate(bvhs[: args.physics])]
    worst = [max(r.joint_mae_deg.values()) for r in runs]
    hips = [r.hip_range_deg for r in runs]
    return {"trackable": float(np.mean([r.trackable for r in runs])), "motions": len(runs),
            "median_worst_mae_deg": float(np.median(worst)),
            "median_hip_range_deg": float(np.median(hips))}  # fmt: skip


def score(task: tuple[str, str, list, argparse.Namespace]) -> tuple[str, str, dict]:
    """One worker task: min-DTW and MMD of one method's motions against the test clips."""
    content, name, generated, args = task
    train, test = split(args.train, args.test, content, args.test_ids, args.drop_ids)
    fmt = MotionFormat(train[0])
    rot = [fmt.rotations(fmt.features(c)) for c in test]
    real = [fmt.rotations(fmt.features(c)) for c in train]
    h2 = metrics.median_bandwidth(metrics.flatten_set(rot + real))
    gen = real if name == "original" else generated
    scores = {"min_dtw": metrics.min_dtw(rot, gen), "mmd": metrics.mmd(rot, gen, h2=h2)}
    return content, name, scores


def run_all(args: argparse.Namespace, contents: list[str]) -> dict[str, dict]:
    """Every content's models and IK rows on ``args.workers`` processes (one torch thread
    each; the longest tasks first), then every method's metrics."""
    tasks = [(c, label, args) for label in ("vae_adv", "gan", "vae", "ik") for c in contents]
    keys = ("gen_seconds", "train_seconds", "cpu_seconds", "losses", "methods", "physics")
    per: dict[str, dict] = {c: {k: {} for k in keys} for c in contents}
    generated: dict[tuple[str, str], list] = {}
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.workers) as pool:
        for content, label, out in pool.imap_unordered(job, tasks):
            print(f"  done: {content} {label} ({out['cpu_seconds']:.0f} s CPU)", file=sys.stderr)
            r = per[content]
            r["gen_seconds"].update(out["gen_seconds"])
            r["physics"].update({k: v for k, v in out["physics"].items() if v})
            r["cpu_seconds"][label] = out["cpu_seconds"]
            if "train_seconds" in out:
                r["train_seconds"][label] = out["train_seconds"]
                r["losses"][label] = out["losses"]
            for name, g in out["generated"].items():
                generated[content, name] = g
        scores = [(c, n, generated.get((c, n)), args) for c in contents for n in METHODS]
        for content, name, m in pool.imap_unordered(score, scores):
            per[content]["methods"][name] = m
    return per


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contents", default="walk,wave-both-hands,raise-up-both-hands")
    ap.add_argument("--train", type=Path, default=BANDAI, help="folder of clips to train on")
    ap.add_argument("--test", type=Path, default=BANDAI, help="folder of clips to test on")
    ap.add_argument("--test-ids", default="009,010", help="clip ids held out (same folder)")
    ap.add_argument(
        "--validate",
        action="store_true",
        help="tuning split: train 001-006, score 007-008; the test ids unused",
    )
    ap.add_argument("--epochs", type=int, default=EPOCHS)
    ap.add_argument("--frames", type=int, default=FRAMES)
    ap.add_argument("--batch-size", type=int, default=BATCH)
    ap.add_argument("--beta", type=float, default=0.05, help="VAE KL weight")
    ap.add_argument("--adv-weight", type=float, default=ADV_WEIGHT, help="VAE adversarial weight")
    ap.add_argument("--adv-loss", choices=("features", "bce"), default=ADV_LOSS)
    ap.add_argument(
        "--adv-start",
        type=float,
        default=ADV_START,
        help="fraction of the epochs before the VAE's adversarial term starts",
    )
    ap.add_argument(
        "--no-adv-near",
        dest="adv_near",
        action="store_false",
        help="the discriminators do not judge near samples",
    )
    ap.add_argument("--dis-lr", type=float, default=DIS_LR, help="VAE discriminators' Adam lr")
    ap.add_argument("--gan-lr", type=float, default=GAN_LR, help="GAN Adam lr (both nets)")
    ap.add_argument("--gan-loss", choices=("features", "bce"), default=GAN_LOSS)
    ap.add_argument("--n", type=int, default=60, help="generated motions per method")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--physics",
        type=int,
        default=10,
        help="gait motions per method replayed on the MuJoCo biped (0: none)",
    )
    ap.add_argument("--workers", type=int, default=2, help="processes (one torch thread each)")
    ap.add_argument("--plots", help="folder for the loss-curve PNGs")
    ap.add_argument("--progress", action="store_true", help="tqdm bars while training")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if not args.train.is_dir() or not args.test.is_dir():
        sys.exit(f"bench: clips not found ({args.train}, {args.test})")
    args.drop_ids = set(args.test_ids.split(",")) if args.validate else set()
    args.test_ids = set(VALIDATION_IDS if args.validate else args.test_ids.split(","))
    t_start, cpu_start = time.perf_counter(), time.process_time()
    contents = args.contents.split(",")
    per = run_all(args, contents)
    split_name = "validation (train 001-006, score 007-008)" if args.validate else (
        f"test ids {','.join(sorted(args.test_ids))}")  # fmt: skip
    for content, r in per.items():
        train, test = split(args.train, args.test, content, args.test_ids, args.drop_ids)
        print(
            f"\n{content}: {len(train)} train clips, {len(test)} {split_name} clips, "
            f"{args.epochs} epochs, {args.n} motions per method; training wall s "
            f"{', '.join(f'{k} {v:.0f}' for k, v in r['train_seconds'].items())}; task CPU s "
            f"{', '.join(f'{k} {v:.0f}' for k, v in r['cpu_seconds'].items())}"
        )
        if args.plots:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
            for label, losses in r["losses"].items():
                plot_losses(losses, Path(args.plots) / f"{content}_{label}.png",
                            f"{content}: {label}, {args.epochs} epochs")  # fmt: skip
        print(f"  {'method':10s} {'min-DTW':>8s} {'MMD^2':>8s} {'gen s/motion':>13s}")
        for name in METHODS:
            m = r["methods"][name]
            gs = r["gen_seconds"].get(name)
            print(f"  {name:10s} {m['min_dtw']:8.3f} {m['mmd']:8.4f} "
                  f"{'' if gs is None else f'{gs:13.4f}'}")  # fmt: skip
        if r["physics"]:
            print(
                f"  physics check ({content}, MuJoCo biped, contact-QP controller; trackable = "
                f"base >= {MIN_BASE_M} m and every joint MAE < {MAX_MAE_DEG} deg):"
            )
            for name, ph in r["physics"].items():
                print(
                    f"    {name:10s} {ph['trackable']:6.0%} of {ph['motions']} trackable, "
                    f"median worst-joint MAE {ph['median_worst_mae_deg']:.2f} deg, "
                    f"median hip flexion range {ph['median_hip_range_deg']:.0f} deg"
                )
    mean = {name: {k: float(np.mean([per[c]["methods"][name][k] for c in per]))
                   for k in ("min_dtw", "mmd")} for name in METHODS}  # fmt: skip
    gen_s = {name: float(np.mean([per[c]["gen_seconds"][name] for c in per]))
             for name in METHODS if name != "original"}  # fmt: skip
    print(
        f"\nmean over {len(per)} contents (seed 004 Table 1 on HDM05 beside it; other data, "
        "other representation: compare orderings and ratios, not values)"
    )
    print(f"  {'method':10s} {'min-DTW':>8s} {'MMD^2':>8s}   seed: min-DTW    MMD")
    for name in METHODS:
        s = SEED_TABLE.get(name)
        seed = "" if s is None else f"{s[0]:8.2f} {'-' if s[1] is None else s[1]:>8}"
        print(f"  {name:10s} {mean[name]['min_dtw']:8.3f} {mean[name]['mmd']:8.4f}   {seed}")
    both, gan = mean["vae_both"], mean["gan"]
    best_dtw = min(LEARNED, key=lambda n: mean[n]["min_dtw"])
    best_mmd = min(LEARNED, key=lambda n: mean[n]["mmd"])
    worst_mmd = max(LEARNED, key=lambda n: mean[n]["mmd"])
    dtw_change = both["min_dtw"] / gan["min_dtw"] - 1
    mmd_ratio = gan["mmd"] / both["mmd"] if both["mmd"] > 0 else float("inf")
    print(
        f"\ngoals: best learned min-DTW {best_dtw}, best learned MMD {best_mmd}, "
        f"worst learned MMD {worst_mmd} (seed: vae_both, vae_both, gan)"
    )
    per_content = []
    for c in per:
        m = per[c]["methods"]
        d = m["vae_both"]["min_dtw"] / m["gan"]["min_dtw"] - 1
        r = m["gan"]["mmd"] / m["vae_both"]["mmd"] if m["vae_both"]["mmd"] > 0 else float("inf")
        per_content.append(f"{c} {d:+.1%} / x{r:.1f}")
    print(f"  vae_both vs gan: min-DTW {dtw_change:+.1%} (goal <= -7 %), MMD x{mmd_ratio:.1f} "
          f"lower (goal >= x20); per content: {', '.join(per_content)}")  # fmt: skip
    print(
        f"total {time.perf_counter() - t_start:.0f} s wall, main process CPU "
        f"{time.process_time() - cpu_start:.0f} s + tasks CPU "
        f"{sum(sum(r['cpu_seconds'].values()) for r in per.values()):.0f} s"
    )
    if args.json:
        print(json.dumps({"methods": mean, "gen_seconds_per_motion": gen_s}))


if __name__ == "__main__":
    main()
