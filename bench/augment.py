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
        [--epochs 60] [--frames 48] [--adv-weight 0.02] [--n 100]
        [--train DIR] [--test DIR] [--plots DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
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
from motionlog.augment.timescale import random_factor, scale_time  # noqa: E402
from motionlog.augment.train import MotionGenerator, plot_losses  # noqa: E402

BANDAI = Path(__file__).resolve().parents[2] / "shared/data/bvh/bandai/dataset-2"
METHODS = ("original", "gan", "vae", "vae_adv", "vae_near", "vae_both", "ik", "ik_time")
LEARNED = ("gan", "vae", "vae_adv", "vae_near", "vae_both")
SEED_TABLE = {  # seed 004, Table 1 (HDM05, Euler angles): min-DTW, MMD
    "original": (2.92, None), "gan": (2.90, 4.28), "vae": (2.73, 1.94),
    "vae_adv": (2.71, 1.37), "vae_near": (2.72, 0.85), "vae_both": (2.70, 0.20),
}  # fmt: skip


def split(train_dir: Path, test_dir: Path, content: str, test_ids: set[str]):
    def clips(d: Path) -> list[Clip]:
        return [load_clip(p) for p in sorted(d.glob(f"*_{content}_*.bvh"))]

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


def run_content(content: str, args, train: list[Clip], test: list[Clip]) -> dict:
    fmt = MotionFormat(train[0])
    rot = [fmt.rotations(fmt.features(c)) for c in test]
    real = [fmt.rotations(fmt.features(c)) for c in train]
    h2 = metrics.median_bandwidth(metrics.flatten_set(rot + real))
    generated: dict[str, list[np.ndarray]] = {"original": real}
    seconds: dict[str, float] = {}
    train_s: dict[str, float] = {}
    rng = np.random.default_rng(args.seed)

    def timed_sample(model: MotionGenerator, name: str, near: bool) -> None:
        t0 = time.perf_counter()
        out = model.sample(args.n, rng, near_sampling=near)
        bvhs = [model.format_.to_bvh(g.features, model.frame_time_, g.start) for g in out]
        seconds[name] = (time.perf_counter() - t0) / args.n
        generated[name] = [fmt.rotations(fmt.features(Clip("g", b, "g"))) for b in bvhs]

    common = dict(epochs=args.epochs, frames=args.frames, seed=args.seed)
    for label, kw in (("gan", dict(kind="gan")), ("vae", dict(adversarial=False)),
                      ("vae_adv", dict(adversarial=True, adv_weight=args.adv_weight))):  # fmt: skip
        model = MotionGenerator(**kw, **common).fit(train, progress=args.progress)
        train_s[label] = model.train_seconds_
        if args.plots:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
            plot_losses(model.losses_, Path(args.plots) / f"{content}_{label}.png",
                        f"{content}: {label}, {args.epochs} epochs")  # fmt: skip
        if label == "gan":
            timed_sample(model, "gan", False)
        elif label == "vae":
            timed_sample(model, "vae", False)
            timed_sample(model, "vae_near", True)
        else:
            timed_sample(model, "vae_adv", False)
            timed_sample(model, "vae_both", True)

    aug = KeyframeIKAugmenter(content).fit(train)
    for name, with_time in (("ik", False), ("ik_time", True)):
        t0 = time.perf_counter()
        out = []
        for k in range(args.n):
            clip = train[k % len(train)]
            bvh = aug.augment(clip, rng).bvh
            if with_time:
                bvh = scale_time(Clip(clip.name, bvh, clip.source), random_factor(rng))
            out.append(bvh)
        seconds[name] = (time.perf_counter() - t0) / args.n
        generated[name] = [fmt.rotations(fmt.features(Clip("g", b, "g"))) for b in out]

    result = {}
    for name in METHODS:
        gen = generated[name]
        result[name] = {
            "min_dtw": metrics.min_dtw(rot, gen),
            "mmd": metrics.mmd(rot, gen, h2=h2),
        }
    return {"methods": result, "gen_seconds": seconds, "train_seconds": train_s,
            "train": len(train), "test": len(test)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contents", default="walk,wave-both-hands,raise-up-both-hands")
    ap.add_argument("--train", type=Path, default=BANDAI, help="folder of clips to train on")
    ap.add_argument("--test", type=Path, default=BANDAI, help="folder of clips to test on")
    ap.add_argument("--test-ids", default="009,010", help="clip ids held out (same folder)")
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--adv-weight", type=float, default=0.02, help="VAE adversarial weight")
    ap.add_argument("--n", type=int, default=100, help="generated motions per method")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plots", help="folder for the loss-curve PNGs")
    ap.add_argument("--progress", action="store_true", help="tqdm bars while training")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if not args.train.is_dir() or not args.test.is_dir():
        sys.exit(f"bench: clips not found ({args.train}, {args.test})")
    t_start = time.perf_counter()
    per: dict[str, dict] = {}
    for content in args.contents.split(","):
        train, test = split(args.train, args.test, content, set(args.test_ids.split(",")))
        t0 = time.perf_counter()
        per[content] = run_content(content, args, train, test)
        r = per[content]
        print(
            f"\n{content}: {r['train']} train clips, {r['test']} test clips, "
            f"{args.epochs} epochs, {args.n} motions per method, "
            f"{time.perf_counter() - t0:.0f} s "
            f"(training {', '.join(f'{k} {v:.0f} s' for k, v in r['train_seconds'].items())})"
        )
        print(f"  {'method':10s} {'min-DTW':>8s} {'MMD^2':>8s} {'gen s/motion':>13s}")
        for name in METHODS:
            m = r["methods"][name]
            gs = r["gen_seconds"].get(name)
            print(f"  {name:10s} {m['min_dtw']:8.3f} {m['mmd']:8.4f} "
                  f"{'' if gs is None else f'{gs:13.4f}'}")  # fmt: skip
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
    print(f"total {time.perf_counter() - t_start:.0f} s")
    if args.json:
        print(json.dumps({"methods": mean, "gen_seconds_per_motion": gen_s}))


if __name__ == "__main__":
    main()
