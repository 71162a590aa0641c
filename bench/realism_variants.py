"""Realism model choices on a validation split: more data, a deeper encoder, centred input.

The test clips of ``motionlog train realism`` (the seed-0 10 % of all clips) are removed
first and never looked at here. The remaining training clips are split again by clip
(``--val-seed``, 10 %) into fit and validation clips; every variant is trained on fit clips
and scored on the same validation windows each epoch:

* ``seed``: the seed's network (conv 25 -> 256, width 25), B z-scored per DOF;
* ``seed-d1``: the same, fitted on the dataset-1 fit clips only (is more data better?);
* ``deep``: a second, dilated encoder conv (receptive field 25 -> 73 frames);
* ``centred``: the seed's network, each window's B minus its own per-DOF mean (posture
  offset removed) before z-scoring;
* ``augmented``: the seed's network, fitted on the fit clips as recorded plus their
  augmented windows (``--augment`` caches: left/right mirror, time scaling, ...; the
  validation clips' augmented windows are dropped, validation is on them as recorded).

Losses: MSE of R in per-DOF variances of the fit clips' R (R = 0 scores 1 on fit clips),
beside the R = 0 predictor on the validation windows.

    python bench/realism_variants.py --windows d1.npz d2.npz [--epochs 12] [--json]
    python bench/realism_variants.py --windows d1.npz d2.npz --augment aug_mirror.npz \
        --variants seed,augmented
    python bench/realism_variants.py ../shared/data/bvh/bandai/dataset-*/*.bvh
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from motionlog.processors.realism_data import (
    add_windows,
    build_windows,
    load_windows,
    merge_windows,
    select_clips,
)
from motionlog.processors.realism_model import Windows, split_by_clip, train

VARIANTS = ("seed", "seed-d1", "deep", "centred", "augmented")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", help="BVH clips (decomposed here)")
    ap.add_argument("--windows", nargs="*", default=[], help="npz caches of decomposed windows")
    ap.add_argument("--augment", nargs="*", default=[],
                    help="npz caches of augmented windows of the same clips")  # fmt: skip
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--val-seed", type=int, default=1)
    ap.add_argument("--variants", default=",".join(VARIANTS[:4]))
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line last")
    args = ap.parse_args()
    threadpool_limits(1)
    torch.set_num_threads(1)
    parts = [load_windows(p) for p in args.windows]
    if args.files:
        parts.append(build_windows(sorted(args.files)))
    w = merge_windows(parts)
    for path in args.augment:
        w = add_windows(w, load_windows(path))
    test = split_by_clip(len(w.clips), 0.1, 0)  # motionlog train realism's test clips
    aug = select_clips(w, ~test)  # the training clips, with any augmented windows
    dev = select_clips(w, ~test, variants=[""])
    val = split_by_clip(len(dev.clips), 0.1, args.val_seed)
    d1 = np.array(["dataset-1" in c for c in dev.clips])
    print(f"{len(w.clips)} clips ({int(test.sum())} test clips set aside, unused); "
          f"{int((~val).sum())} fit clips ({int((~val & d1).sum())} of dataset-1), "
          f"{int(val.sum())} validation clips; {len(dev.basic)} windows "
          f"(+ {len(aug.basic) - len(dev.basic)} augmented)")  # fmt: skip
    out = {}
    for name in args.variants.split(","):
        data, held = dev, val
        if name == "seed-d1":  # fit on dataset-1 only, validate on the same clips
            data, held = select_clips(dev, d1 | val), val[d1 | val]
        if name == "augmented":
            data = aug
        if name == "centred":
            data = Windows(dev.basic - dev.basic.mean(axis=1, keepdims=True), dev.realistic,
                           dev.clip, dev.clips, dev.joint_names)  # fmt: skip
        t0, c0 = time.perf_counter(), time.process_time()
        res = train(data, args.epochs, args.lr, seed=0, held_out=held,
                    arch="deep" if name == "deep" else "seed")  # fmt: skip
        val_loss = [h["test"] for h in res.history]
        best = int(np.argmin(val_loss))
        out[name] = {"fit_windows": res.n_train, "val_windows": res.n_test,
                     "zero_predictor_val": res.zero_test, "val": val_loss,
                     "fit": [h["train"] for h in res.history], "best_epoch": best,
                     "cpu_s": round(time.process_time() - c0, 1)}  # fmt: skip
        print(f"{name:8s} fit {res.n_train} / val {res.n_test} windows: best val "
              f"{val_loss[best]:.3f} at epoch {best} ({val_loss[best] / res.zero_test:.2f} x "
              f"R = 0 = {res.zero_test:.3f}); last {val_loss[-1]:.3f}, "
              f"fit {res.history[-1]['train']:.3f}; "
              f"{time.process_time() - c0:.0f} s CPU, {time.perf_counter() - t0:.0f} s wall",
              flush=True)  # fmt: skip
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
