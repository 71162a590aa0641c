"""Is the realism model's target R predictable from B at all? A linear check.

Ridge regression from basic motion B's local window (all DOF at lags -12, -9, ..., +12
frames, z-scored with the training folds' mean and std, plus a bias) to the realistic
features R at the centre frame (each DOF divided by the training folds' std of R: the
realism model's loss units), with k-fold cross-validation by clip, against predicting R = 0
on the same held-out clips. Clips: the first ``--clips`` of a seed-0 shuffle of the files
(clips shorter than one 240-frame window are skipped), decomposed exactly as for training.

    python bench/realism_ridge.py ../shared/data/bvh/bandai/dataset-1/*.bvh [--clips 90]
    python bench/realism_ridge.py --windows d1.npz d2.npz   # cached windows, all clips but
                                                            # the realism model's test clips
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from threadpoolctl import threadpool_limits

from motionlog.processors.realism_data import (
    build_windows,
    load_windows,
    merge_windows,
    select_clips,
)
from motionlog.processors.realism_model import split_by_clip

LAGS = np.arange(-12, 13, 3)
LAMBDAS = (1.0, 10.0, 100.0, 1000.0)


def features(b: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(windows * frames / 2, lags * DOF + 1): B's lagged window at every second frame."""
    z = np.pad((b - mean) / std, ((0, 0), (12, 12), (0, 0)), mode="edge")
    idx = np.arange(0, b.shape[1], 2)
    f = np.stack([z[:, idx + 12 + lag] for lag in LAGS], axis=2).reshape(len(b), len(idx), -1)
    return np.concatenate([f, np.ones(f.shape[:2] + (1,))], axis=2).reshape(-1, f.shape[-1] + 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", help="BVH clips (one motion each)")
    ap.add_argument("--windows", nargs="*", default=[], help="npz caches of decomposed windows")
    ap.add_argument("--clips", type=int, default=90, help="clips taken from a seed-0 shuffle")
    ap.add_argument("--folds", type=int, default=6)
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line last")
    args = ap.parse_args()
    threadpool_limits(1)
    if args.windows:  # every clip except motionlog train realism's seed-0 test clips
        w = merge_windows([load_windows(p) for p in args.windows])
        w = select_clips(w, ~split_by_clip(len(w.clips), 0.1, 0))
    else:
        files = sorted(args.files)
        files = [files[i] for i in np.random.default_rng(0).permutation(len(files))[: args.clips]]
        w = build_windows(files)
    n_clips = len(w.clips)
    fold = np.random.default_rng(0).permutation(n_clips) % args.folds
    zero, ridge, fit = [], {lam: [] for lam in LAMBDAS}, {lam: [] for lam in LAMBDAS}
    for k in range(args.folds):
        test = fold[w.clip] == k
        btr, rtr = w.basic[~test], w.realistic[~test]
        mean = btr.reshape(-1, btr.shape[-1]).mean(0)
        std = np.maximum(btr.reshape(-1, btr.shape[-1]).std(0), 1e-3)
        r_std = np.maximum(rtr.reshape(-1, rtr.shape[-1]).std(0), 1e-3)
        x_tr, x_te = features(btr, mean, std), features(w.basic[test], mean, std)
        y_tr = (rtr[:, ::2] / r_std).reshape(len(x_tr), -1)
        y_te = (w.realistic[test][:, ::2] / r_std).reshape(len(x_te), -1)
        gram, cross = x_tr.T @ x_tr, x_tr.T @ y_tr
        zero.append(float(np.mean(y_te**2)))
        for lam in LAMBDAS:
            coef = np.linalg.solve(gram + lam * np.eye(len(gram)), cross)
            ridge[lam].append(float(np.mean((x_te @ coef - y_te) ** 2)))
            fit[lam].append(float(np.mean((x_tr @ coef - y_tr) ** 2)))
    print(
        f"{n_clips} clips ({len(w.skipped)} shorter skipped), {len(w.basic)} windows, "
        f"{args.folds} folds by clip; units: MSE in per-DOF variances of the training R"
    )
    print(f"R = 0 predictor, held-out: {np.mean(zero):.3f}")
    for lam in LAMBDAS:
        ratio = np.mean(np.array(ridge[lam]) / np.array(zero))
        print(f"ridge lambda {lam:g}: held-out {np.mean(ridge[lam]):.3f} "
              f"({ratio:.2f} x R = 0), training folds {np.mean(fit[lam]):.3f}")  # fmt: skip
    if args.json:
        print(json.dumps({
            "clips": n_clips, "windows": len(w.basic), "folds": args.folds,
            "zero_predictor_test": float(np.mean(zero)),
            "ridge": {f"{lam:g}": {"test": float(np.mean(ridge[lam])),
                                   "train": float(np.mean(fit[lam]))} for lam in LAMBDAS},
        }))  # fmt: skip


if __name__ == "__main__":
    main()
