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
Beside every MMD^2: the permutation-test p-value (test and generated motions re-split) and a
95 % bootstrap interval (paired across methods), and intervals of the key differences and of
the GAN / VAE + both ratio: with 14 test clips the estimator's noise is about +-0.02.

    python bench/augment.py [--contents walk,wave-both-hands,raise-up-both-hands]
        [--epochs 500] [--frames 32] [--batch-size 8] [--adv-weight 0.005] [--n 60]
        [--validate] [--physics 10] [--workers 2] [--train DIR] [--test DIR] [--plots DIR]
        [--labels vae_adv,gan,vae,ik] [--permutations 2000] [--resamples 2000] [--json]
        [--phase auto|off] [--cache DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
import torch  # noqa: E402

from motionlog.augment import metrics  # noqa: E402
from motionlog.augment.keyframe import KeyframeIKAugmenter  # noqa: E402
from motionlog.augment.motion import Clip, MotionFormat, load_clip  # noqa: E402
from motionlog.augment.physics import (  # noqa: E402
    MAX_MAE_DEG,
    MIN_BASE_M,
    MIN_HIP_RANGE_DEG,
    track_on_biped,
)
from motionlog.augment.timescale import random_factor, scale_time  # noqa: E402
from motionlog.augment.train import MotionGenerator, plot_losses  # noqa: E402

BANDAI = Path(__file__).resolve().parents[2] / "shared/data/bvh/bandai/dataset-2"
METHODS = ("original", "gan", "vae", "vae_adv", "vae_near", "vae_both", "ik", "ik_time")
LEARNED = ("gan", "vae", "vae_adv", "vae_near", "vae_both")
ROWS = {"vae_adv": ("vae_adv", "vae_both"), "gan": ("gan",), "vae": ("vae", "vae_near"),
        "ik": ("ik", "ik_time")}  # fmt: skip
GAIT_CONTENTS = ("walk", "walk-turn-left", "walk-turn-right", "run")
VALIDATION_IDS = ("007", "008")
EPOCHS, FRAMES, BATCH = 500, 32, 8  # 500: the validation split's choice of 100 / 300 / 500
ADV_WEIGHT, ADV_LOSS, ADV_START, DIS_LR = 0.005, "features", 0.5, 2e-4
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
                  phase=args.phase, seed=args.seed)  # fmt: skip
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
    for name, near in zip(ROWS[label], (False, True), strict=False):
        t0 = time.perf_counter()
        gen = model.sample(args.n, rng, near_sampling=near)
        bvhs = [model.format_.to_bvh(g.features, model.frame_time_, g.start) for g in gen]
        out["gen_seconds"][name] = (time.perf_counter() - t0) / args.n
        out["generated"][name] = [fmt.rotations(fmt.features(Clip("g", b, "g"))) for b in bvhs]
        out["physics"][name] = physics_check(content, bvhs, args)
    out["cpu_seconds"] = time.process_time() - cpu0
    return content, label, out


def physics_check(content: str, bvhs: list, args: argparse.Namespace) -> dict | None:
    """The first ``args.physics`` motions of a gait content on the MuJoCo biped: the shares
    that stay trackable, step and walk (both), their median worst-joint MAE and hip flexion
    range (deg)."""
    if content not in GAIT_CONTENTS or args.physics <= 0:
        return None
    runs = [track_on_biped(b, f"{content} motion {k}") for k, b in enumerate(bvhs[: args.physics])]
    worst = [max(r.joint_mae_deg.values()) for r in runs]
    hips = [r.hip_range_deg for r in runs]
    return {"trackable": float(np.mean([r.trackable for r in runs])), "motions": len(runs),
            "steps": float(np.mean([r.steps for r in runs])),
            "walks": float(np.mean([r.walks for r in runs])),
            "median_worst_mae_deg": float(np.median(worst)),
            "median_hip_range_deg": float(np.median(hips))}  # fmt: skip


def clip_sets(content: str, args: argparse.Namespace) -> tuple[list, list]:
    """The test and training clips of ``content`` as metric rotations (frames, 126)."""
    train, test = split(args.train, args.test, content, args.test_ids, args.drop_ids)
    fmt = MotionFormat(train[0])
    return [fmt.rotations(fmt.features(c)) for c in test], [
        fmt.rotations(fmt.features(c)) for c in train]  # fmt: skip


def score_dtw(task: tuple[str, str, list, argparse.Namespace]) -> tuple[str, str, float]:
    """One worker task: min-DTW of one method's motions against the test clips."""
    content, name, generated, args = task
    test, train = clip_sets(content, args)
    return content, name, metrics.min_dtw(test, train if name == "original" else generated)


def score_mmd(task: tuple[int, str, dict, argparse.Namespace]) -> tuple[str, dict]:
    """One worker task: every method's MMD^2 against one content's test clips, with the
    permutation null of each (``args.permutations`` re-splits of test + generated) and a
    paired bootstrap (``args.resamples``, the test resample shared by all methods)."""
    index, content, generated, args = task
    test, train = clip_sets(content, args)
    x = metrics.flatten_set(test)
    h2 = metrics.median_bandwidth(metrics.flatten_set(test + train))
    ys = {n: metrics.flatten_set(train if n == "original" else generated[n]) for n in args.methods}
    rng = np.random.default_rng([args.seed, 1000 + index])
    null = {n: metrics.mmd2_permutation_null(x, y, h2, args.permutations, rng)
            for n, y in ys.items()}  # fmt: skip
    boot = metrics.mmd2_bootstrap(x, list(ys.values()), h2, args.resamples, rng)
    return content, {"mmd": {n: metrics.mmd2_vectors(x, y, h2) for n, y in ys.items()},
                     "null": null, "boot": dict(zip(ys, boot.T, strict=True))}  # fmt: skip


RUN_ONLY = ("workers", "plots", "progress", "json", "cache", "labels", "contents", "methods")


def settings_key(args: argparse.Namespace) -> str:
    """A digest of every option that changes a task's result (not of how the run is run) and
    of the code that computes it (augment/*.py and this file)."""
    opts = {k: sorted(v) if isinstance(v, set) else str(v) for k, v in vars(args).items()
            if k not in RUN_ONLY}  # fmt: skip
    h = hashlib.sha256(json.dumps(opts, sort_keys=True).encode())
    code = Path(__file__).resolve()
    for f in [code, *sorted((code.parents[1] / "augment").glob("*.py"))]:
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def run_task(item: tuple[str, str, tuple]) -> tuple:
    """One worker task ``(function, name, task)``; with ``--cache DIR`` its result is kept as
    DIR/NAME_KEY.pkl and a later run with the same settings and code loads it instead (a run
    stopped by its timeout resumes where it was)."""
    fn_name, name, task = item
    fn = {"job": job, "score_dtw": score_dtw, "score_mmd": score_mmd}[fn_name]
    args = task[-1]
    if not args.cache:
        return fn(task)
    path = Path(args.cache) / f"{name}_{settings_key(args)}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    out = fn(task)
    tmp = path.with_name(path.name + ".partial")
    tmp.write_bytes(pickle.dumps(out))
    tmp.replace(path)
    return out


def run_all(args: argparse.Namespace, contents: list[str]) -> tuple[dict, dict]:
    """Every content's models and IK rows on ``args.workers`` processes (one torch thread
    each; the longest tasks first), then every method's metrics; returns the per-content
    figures and the MMD^2 noise arrays (permutation nulls, bootstrap) per content."""
    tasks = [(c, label, args) for label in args.labels for c in contents]
    keys = ("gen_seconds", "train_seconds", "cpu_seconds", "losses", "methods", "physics")
    per: dict[str, dict] = {c: {k: {} for k in keys} for c in contents}
    generated: dict[str, dict[str, list]] = {c: {} for c in contents}
    noise: dict[str, dict] = {}
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.workers) as pool:
        items = [("job", f"job_{t[0]}_{t[1]}", t) for t in tasks]
        for content, label, out in pool.imap_unordered(run_task, items):
            print(f"  done: {content} {label} ({out['cpu_seconds']:.0f} s CPU)", file=sys.stderr)
            r = per[content]
            r["gen_seconds"].update(out["gen_seconds"])
            r["physics"].update({k: v for k, v in out["physics"].items() if v})
            r["cpu_seconds"][label] = out["cpu_seconds"]
            if "train_seconds" in out:
                r["train_seconds"][label] = out["train_seconds"]
                r["losses"][label] = out["losses"]
            generated[content].update(out["generated"])
        dtw = [(c, n, generated[c].get(n), args) for c in contents for n in args.methods]
        mmd = [(i, c, generated[c], args) for i, c in enumerate(contents)]
        dtw = [("score_dtw", f"dtw_{t[0]}_{t[1]}", t) for t in dtw]
        for content, name, d in pool.imap_unordered(run_task, dtw):
            per[content]["methods"][name] = {"min_dtw": d}
        mmd = [("score_mmd", f"mmd_{t[0]}_{t[1]}_{'-'.join(args.methods)}", t) for t in mmd]
        for content, out in pool.imap_unordered(run_task, mmd):
            noise[content] = out
            for name, m in per[content]["methods"].items():
                m["mmd"] = out["mmd"][name]
                m["mmd_p"] = p_value(out["null"][name], m["mmd"])
                m["mmd_ci"] = interval(out["boot"][name])
    return per, noise


def p_value(null: np.ndarray, observed: float) -> float:
    """Permutation p-value: the share of null values at least ``observed`` (observed counted)."""
    return float((1 + np.sum(null >= observed)) / (1 + len(null)))


def interval(values: np.ndarray) -> list[float]:
    """The 95 % percentile interval of bootstrap values (+-inf kept, not interpolated)."""
    return [float(v) for v in np.quantile(values, [0.025, 0.975], method="inverted_cdf")]


def ratio(gan: np.ndarray, other: np.ndarray) -> np.ndarray:
    """GAN MMD^2 / another method's, +inf where the other's is <= 0 (no distance left)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(other > 0, gan / np.where(other > 0, other, 1.0), np.inf)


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
    ap.add_argument(
        "--phase",
        choices=("auto", "off"),
        default="auto",
        help="auto: periodic contents (walk) learnt as phase-aligned cycles; off: whole clips",
    )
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
    ap.add_argument("--permutations", type=int, default=2000, help="MMD^2 permutation test")
    ap.add_argument("--resamples", type=int, default=2000, help="MMD^2 bootstrap resamples")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--physics",
        type=int,
        default=10,
        help="gait motions per method replayed on the MuJoCo biped (0: none)",
    )
    ap.add_argument(
        "--labels",
        default="vae_adv,gan,vae,ik",
        help="tasks to run (vae_adv: VAE + adv and + both rows; vae: VAE and + near; gan; "
        "ik: IK and IK + time); the goals need all four",
    )
    ap.add_argument("--workers", type=int, default=2, help="processes (one torch thread each)")
    ap.add_argument("--plots", help="folder for the loss-curve PNGs")
    ap.add_argument("--progress", action="store_true", help="tqdm bars while training")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--cache",
        help="folder keeping every finished task (keyed by the settings and the code): a rerun "
        "of a run cut short resumes",
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.cache:
        Path(args.cache).mkdir(parents=True, exist_ok=True)
    if not args.train.is_dir() or not args.test.is_dir():
        sys.exit(f"bench: clips not found ({args.train}, {args.test})")
    args.drop_ids = set(args.test_ids.split(",")) if args.validate else set()
    args.test_ids = set(VALIDATION_IDS if args.validate else args.test_ids.split(","))
    args.labels = args.labels.split(",")
    if not set(args.labels) <= set(ROWS):
        sys.exit(f"bench: --labels: pick from {','.join(ROWS)}")
    args.methods = [m for m in METHODS if m == "original" or any(m in ROWS[b] for b in args.labels)]
    t_start, cpu_start = time.perf_counter(), time.process_time()
    contents = args.contents.split(",")
    per, noise = run_all(args, contents)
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
        print_table(r["methods"], r["gen_seconds"])
        if r["physics"]:
            print(
                f"  physics check ({content}, MuJoCo biped, contact-QP controller; trackable = "
                f"base >= {MIN_BASE_M} m and every joint MAE < {MAX_MAE_DEG} deg; steps = hip "
                f"flexion range >= {MIN_HIP_RANGE_DEG:.0f} deg; walks = both):"
            )
            for name, ph in r["physics"].items():
                print(
                    f"    {name:10s} {ph['walks']:5.0%} walk, {ph['trackable']:5.0%} "
                    f"trackable, {ph['steps']:5.0%} step (of {ph['motions']}); "
                    f"median worst-joint MAE {ph['median_worst_mae_deg']:.2f} deg, "
                    f"median hip flexion range {ph['median_hip_range_deg']:.0f} deg"
                )
    # means over contents; the null and bootstrap of a mean: the contents' arrays averaged
    # (independent re-splits and resamples per content)
    boot = {n: np.mean([noise[c]["boot"][n] for c in per], axis=0) for n in args.methods}
    mean = {}
    for name in args.methods:
        m = {k: float(np.mean([per[c]["methods"][name][k] for c in per]))
             for k in ("min_dtw", "mmd")}  # fmt: skip
        m["mmd_p"] = p_value(np.mean([noise[c]["null"][name] for c in per], axis=0), m["mmd"])
        m["mmd_ci"] = interval(boot[name])
        mean[name] = m
    gen_s = {name: float(np.mean([per[c]["gen_seconds"][name] for c in per]))
             for name in args.methods if name != "original"}  # fmt: skip
    print(
        f"\nmean over {len(per)} contents (seed 004 Table 1 on HDM05 beside it; other data, "
        "other representation: compare orderings and ratios, not values)"
    )
    print_table(mean, {}, seed=True)
    print(
        f"  p: permutation test of MMD^2 ({args.permutations} re-splits of test + generated "
        "motions; small p = the generated set is told apart from the test clips); 95 % CI: "
        f"bootstrap ({args.resamples} resamples of both sets, paired across methods)"
    )
    figures = {"methods": mean, "gen_seconds_per_motion": gen_s,
               "per_content": {c: per[c]["methods"] for c in per},
               "physics": {c: per[c]["physics"] for c in per if per[c]["physics"]}}  # fmt: skip
    pairs = [(a, b) for a, b in (("vae_both", "vae_near"), ("vae_both", "vae"),
             ("vae_adv", "vae"), ("vae_both", "gan")) if {a, b} <= set(args.methods)]  # fmt: skip
    if pairs:
        figures["mmd_differences"] = {}
        print("  MMD^2 differences (paired bootstrap 95 % CI; an interval over 0: not shown real)")
        for a, b in pairs:
            d = {"value": mean[a]["mmd"] - mean[b]["mmd"], "ci": interval(boot[a] - boot[b])}
            figures["mmd_differences"][f"{a}-{b}"] = d
            print(f"    {a} - {b}: {d['value']:+.4f} [{d['ci'][0]:+.4f}, {d['ci'][1]:+.4f}]")
    if set(args.methods) != set(METHODS):
        print(f"total {time.perf_counter() - t_start:.0f} s wall (goals need every row)")
        if args.json:
            print(json.dumps(figures))
        return
    both, gan = mean["vae_both"], mean["gan"]
    best_dtw = min(LEARNED, key=lambda n: mean[n]["min_dtw"])
    best_mmd = min(LEARNED, key=lambda n: mean[n]["mmd"])
    worst_mmd = max(LEARNED, key=lambda n: mean[n]["mmd"])
    dtw_change = both["min_dtw"] / gan["min_dtw"] - 1
    mmd_ratio = float(ratio(np.array(gan["mmd"]), np.array(both["mmd"])))
    ratio_ci = interval(ratio(boot["gan"], boot["vae_both"]))
    figures["mmd_ratio_gan_over_vae_both"] = {"value": mmd_ratio, "ci": ratio_ci}
    print(
        f"\ngoals: best learned min-DTW {best_dtw}, best learned MMD {best_mmd}, "
        f"worst learned MMD {worst_mmd} (seed: vae_both, vae_both, gan)"
    )
    per_content = []
    for c in per:
        m = per[c]["methods"]
        d = m["vae_both"]["min_dtw"] / m["gan"]["min_dtw"] - 1
        r = float(ratio(np.array(m["gan"]["mmd"]), np.array(m["vae_both"]["mmd"])))
        rc = interval(ratio(noise[c]["boot"]["gan"], noise[c]["boot"]["vae_both"]))
        per_content.append(f"{c} {d:+.1%} / x{r:.1f} [{rc[0]:.1f}, {rc[1]:.1f}]")
    print(
        f"  vae_both vs gan: min-DTW {dtw_change:+.1%} (goal <= -7 %), MMD x{mmd_ratio:.1f} "
        f"lower, 95 % CI [x{ratio_ci[0]:.1f}, x{ratio_ci[1]:.1f}] (goal >= x20); per content: "
        f"{', '.join(per_content)}"
    )
    print(
        f"total {time.perf_counter() - t_start:.0f} s wall, main process CPU "
        f"{time.process_time() - cpu_start:.0f} s + tasks CPU "
        f"{sum(sum(r['cpu_seconds'].values()) for r in per.values()):.0f} s"
    )
    if args.json:
        print(json.dumps(figures))


def print_table(methods: dict[str, dict], gen_seconds: dict[str, float], seed: bool = False
                ) -> None:  # fmt: skip
    """One table row per method: min-DTW, MMD^2 with its p-value and 95 % CI, then the
    generation time or the seed's Table 1 figures."""
    last = "seed: min-DTW    MMD" if seed else "gen s/motion"
    print(f"  {'method':10s} {'min-DTW':>8s} {'MMD^2':>8s} {'p':>6s} {'95 % CI':>18s}   {last}")
    for name, m in methods.items():
        lo, hi = m["mmd_ci"]
        if seed:
            s = SEED_TABLE.get(name)
            tail = "" if s is None else f"{s[0]:8.2f} {'-' if s[1] is None else s[1]:>8}"
        else:
            gs = gen_seconds.get(name)
            tail = "" if gs is None else f"{gs:12.4f}"
        print(f"  {name:10s} {m['min_dtw']:8.3f} {m['mmd']:8.4f} {m['mmd_p']:6.3f} "
              f"[{lo:+.4f}, {hi:+.4f}]   {tail}")  # fmt: skip


if __name__ == "__main__":
    main()
