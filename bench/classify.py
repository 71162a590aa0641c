"""Benchmark of motion classification (issue 15): HMM per class beside a CNN and DTW-kNN.

Default run (the issue's figures, all on data the models never saw):

* ``bandai2``: Bandai-Namco dataset-2 (700 clips, 10 contents x 7 styles), leave-one-style-
  out folds: accuracy of the HMM classifier (features chosen per fold by nested CV), and on
  the same features and folds of the CNN baseline, DTW 3-nearest-neighbour and the three's
  majority vote (these two on the log lines only: the JSON keeps the issue's keys);
* ``bandai1``: dataset-1, the 10 contents recorded in every style (165 clips, 15 styles;
  the six contents with only 'normal' clips cannot be held out by style), the same folds;
* ``sim_tasks``: simulated standing hand tasks (6 subjects x 60 s, 3 task pairs), leave-
  one-subject-out, HMM on body-only vs body + finger features;
* ``realtime_factor``: seconds of motion classified per second of compute (features +
  forward algorithm over every class) on dataset-2's held-out clips.

``--data DIR [--model FILE]`` instead evaluates a trained model (default: the shipped one)
on a folder of BVH clips labelled by file name (``--labels``, default the Bandai pattern).
``--json`` prints one JSON line last with exactly the issue's keys. ``--part`` runs some of
``bandai2,bandai1,sim_tasks`` only (the realtime factor comes with ``bandai2``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = (ROOT / "../shared/data/bvh/bandai").resolve()
BANDAI1_CONTENTS = (
    "walk",
    "run",
    "dash",
    "walk-back",
    "walk-left",
    "walk-right",
    "bow",
    "bye",
    "guide",
    "byebye",
)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# candidate feature sets, fixed before any dataset-2 run of this session; per held-out
# style the inner CV on the training styles alone picks one (nested CV: no held-out style
# enters its own choice). `plain` (the first session's features) is no longer a candidate:
# the development set (dataset-1) and every inner CV of the last session ranked it below
# `invariant`.
INVARIANT = {"speed_normalise": True, "shape": True, "direction": True}
CANDIDATES = {"invariant": INVARIANT, "oscillation": INVARIANT | {"oscillation": True}}


def features(clips, fingers=False, **blocks):
    from motionlog.processors.motion_features import MotionFeatureExtractor

    fx = MotionFeatureExtractor(**blocks)
    return [c.features(fx, fingers) for c in clips]


def vote(*preds: list[str]) -> list[str]:
    """Majority of the methods' labels per clip; when all differ, the first (the HMM)."""
    out = []
    for labs in zip(*preds, strict=True):
        counts = {lab: labs.count(lab) for lab in labs}
        top = max(counts.values())
        out.append(next(lab for lab in labs if counts[lab] == top))
    return out


def on_choice(make, feats: dict, ys: list[str], gs: np.ndarray, chosen: dict) -> dict:
    """Leave-one-group-out scores (and predictions) of the classifier ``make()`` trained,
    per held-out group, on the feature set ``chosen`` for that group."""
    from motionlog.classify_eval import scores

    pred = [""] * len(ys)
    for group, pick in chosen.items():
        test, train = np.flatnonzero(gs == group), np.flatnonzero(gs != group)
        xs = feats[pick]
        clf = make().fit([xs[i] for i in train], [ys[i] for i in train])
        for i, p in zip(test, clf.predict([xs[i] for i in test]), strict=True):
            pred[i] = p
    out = scores(ys, pred, len(chosen))
    out["pred"] = pred
    return out


def evaluate(name: str, clips, group: str, nn: bool, epochs: int, inner: int | None) -> dict:
    """The HMM (features chosen per held-out group by nested CV), DTW-kNN and the CNN (on
    the HMM's choice of features) and their majority vote, on one dataset."""
    from motionlog.classify_eval import nested_cross_validate, scores
    from motionlog.processors.motion_classifier import MotionClassifier
    from motionlog.processors.motion_dtw import DTWNearestNeighbour
    from motionlog.processors.motion_nn import SequenceCNNClassifier

    timing = {"predict_s": 0.0, "fit_s": 0.0, "predict_cpu_s": 0.0, "frames": 0}
    feats = {}
    for k, v in CANDIDATES.items():
        t0, c0 = time.perf_counter(), time.process_time()
        feats[k] = features(clips, **v)
        timing[f"features_{k}_s"] = time.perf_counter() - t0
        timing[f"features_{k}_cpu_s"] = time.process_time() - c0
    timing["clip_frames"] = sum(len(x) for x in next(iter(feats.values())))
    ys = [c.label for c in clips]
    gs = np.array([c.groups[group] for c in clips])

    def hmm(trx, tr_y, tex):
        t0 = time.perf_counter()
        clf = MotionClassifier().fit(trx, tr_y)
        t1, c1 = time.perf_counter(), time.process_time()
        out = clf.predict(tex)
        timing["fit_s"] += t1 - t0
        timing["predict_s"] += time.perf_counter() - t1
        timing["predict_cpu_s"] += time.process_time() - c1
        timing["frames"] += sum(len(x) for x in tex)
        return out

    def report(method: str, r: dict, t0: float, c0: float) -> None:
        ch = r.get("chosen")
        picks = (
            " (features per held-out fold by inner CV: "
            + ", ".join(f"{k} {sum(v == k for v in ch.values())}" for k in CANDIDATES)
            + "; each candidate alone: "
            + ", ".join(f"{k} {v:.3f}" for k, v in r["candidates"].items())
            + ")"
            if ch
            else ""
        )
        worst = sorted(r["recall"].items(), key=lambda kv: kv[1])[:3]
        log(
            f"{name}: {method} accuracy {r['accuracy']:.3f} on {r['n']} held-out clips, "
            f"{r['folds']} folds by {group}{picks}; lowest recall "
            + ", ".join(f"{c} {v:.2f}" for c, v in worst)
            + f"; {time.process_time() - c0:.0f} s CPU, {time.perf_counter() - t0:.0f} s wall"
        )

    res = {}
    t0, c0 = time.perf_counter(), time.process_time()
    res["hmm"] = nested_cross_validate(feats, ys, gs, hmm, f"{name} hmm", inner)
    report("HMM", res["hmm"], t0, c0)
    chosen = res["hmm"]["chosen"]
    # the other methods get, per held-out group, the features the HMM's inner CV chose
    # there (a nested CV of their own would cost another 28-120 fits per candidate)
    t0, c0 = time.perf_counter(), time.process_time()
    res["dtw"] = on_choice(lambda: DTWNearestNeighbour(), feats, ys, gs, chosen)
    report("DTW-kNN", res["dtw"], t0, c0)
    if nn:
        t0, c0 = time.perf_counter(), time.process_time()
        res["nn"] = on_choice(lambda: SequenceCNNClassifier(epochs=epochs), feats, ys, gs, chosen)
        report("CNN", res["nn"], t0, c0)
        t0, c0 = time.perf_counter(), time.process_time()
        pred = vote(res["hmm"]["pred"], res["nn"]["pred"], res["dtw"]["pred"])
        res["vote"] = scores(ys, pred, len(chosen))
        res["vote"]["pred"] = pred
        report("vote (HMM, CNN, DTW)", res["vote"], t0, c0)
    by_style = {
        m: {
            str(u): float(np.mean([r["pred"][i] == ys[i] for i in np.flatnonzero(gs == u)]))
            for u in sorted(set(gs))
        }
        for m, r in res.items()
        if "pred" in r
    }
    log(f"{name}: accuracy per held-out {group}: {json.dumps(by_style)}")
    res["by_group"] = by_style
    res["timing"] = timing
    return res


def speed(tm: dict) -> tuple[float, float]:
    """Seconds of motion classified per second, wall and CPU: the slower feature set's
    extraction plus the forward algorithm, each measured as a rate and combined."""
    out = []
    for suffix in ("s", "cpu_s"):
        feat_s = max(tm[f"features_{k}_{suffix}"] for k in CANDIDATES) / tm["clip_frames"]
        pred_s = tm["predict_" + suffix] / max(tm["frames"], 1)
        out.append(1.0 / 30.0 / (feat_s + pred_s))
    return out[0], out[1]


def sim_task_clips(n_subjects: int, duration: float, tmp: Path):
    from motionlog.capture.recorder import record_session
    from motionlog.capture.sim.tasks import simulate_tasks
    from motionlog.classify_data import load_clips

    paths = []
    for s in range(1, n_subjects + 1):
        p = tmp / f"tasks_{s}.mcap"
        record_session(simulate_tasks(duration, s), p, progress=False)
        paths.append(str(p))
    return load_clips(paths, "annotation:/annotations/task")


def sim_tasks(n_subjects: int, duration: float) -> dict:
    from motionlog.classify_eval import cross_validate
    from motionlog.processors.motion_classifier import MotionClassifier

    with tempfile.TemporaryDirectory() as tmp:
        clips = sim_task_clips(n_subjects, duration, Path(tmp))
    ys = [c.label for c in clips]
    gs = [c.groups["subject"] for c in clips]
    out = {}
    for key, fingers in (("body_acc", False), ("body_fingers_acc", True)):
        r = cross_validate(
            features(clips, fingers),
            ys,
            gs,
            lambda a, b, c: MotionClassifier().fit(a, b).predict(c),
        )
        out[key] = r["accuracy"]
        log(
            f"sim tasks ({'body + fingers' if fingers else 'body only'}): accuracy "
            f"{r['accuracy']:.3f} on {r['n']} held-out trials, {r['folds']} subjects"
        )
    out["n"] = len(clips)
    return out


def eval_data(folder: Path, model_path: Path | None, labels: str) -> dict:
    from motionlog.classify_data import load_clips
    from motionlog.processors.classify_motion import MotionClassProcessor
    from motionlog.processors.motion_classifier import load_model
    from motionlog.processors.motion_features import MotionFeatureExtractor

    path = model_path or MotionClassProcessor().model()
    model = load_model(path)
    clips = load_clips([str(folder)], labels)
    fx = MotionFeatureExtractor(**model["features"])
    clf = model["classifier"]
    t0, c0 = time.perf_counter(), time.process_time()
    xs = [c.features(fx, model["fingers"]) for c in clips]
    pred = clf.predict(xs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    acc = float(np.mean([p == c.label for p, c in zip(pred, clips, strict=True)]))
    motion_s = sum(len(x) for x in xs) / fx.rate_hz
    log(
        f"{folder}: accuracy {acc:.3f} on {len(clips)} clips with {path}; features + forward "
        f"algorithm {motion_s / wall:.0f}x real time by wall clock, {motion_s / cpu:.0f}x per "
        "CPU second"
    )
    return {"acc": acc, "n": len(clips)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="one JSON line last")
    ap.add_argument("--data", type=Path, help="evaluate a model on this folder of BVH clips")
    ap.add_argument("--model", type=Path, help="with --data: model file (default: shipped)")
    ap.add_argument("--labels", default="bandai", help="with --data: label source")
    ap.add_argument("--no-nn", action="store_true", help="skip the CNN baseline")
    ap.add_argument("--epochs", type=int, default=20, help="CNN epochs (default 20)")
    ap.add_argument("--subjects", type=int, default=6, help="simulated task subjects")
    ap.add_argument(
        "--part",
        default="bandai2,bandai1,sim_tasks",
        help="comma-separated parts to run (default all: bandai2,bandai1,sim_tasks)",
    )
    args = ap.parse_args()
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(1)
    from motionlog.classify_data import load_clips
    from motionlog.schemas.errors import MotionlogError

    try:
        if args.data:
            result = {"data": eval_data(args.data, args.model, args.labels)}
        else:
            t_all, c_all = time.perf_counter(), time.process_time()
            parts = set(args.part.split(","))
            result = {}
            if "bandai2" in parts:
                d2 = load_clips([str(SHARED / "dataset-2")], "bandai")
                b2 = evaluate("bandai2", d2, "style", not args.no_nn, args.epochs, None)
                result["bandai2"] = {
                    "hmm_acc": b2["hmm"]["accuracy"],
                    "nn_acc": b2["nn"]["accuracy"] if "nn" in b2 else None,
                }
            if "bandai1" in parts:
                d1 = [
                    c
                    for c in load_clips([str(SHARED / "dataset-1")], "bandai")
                    if c.label in BANDAI1_CONTENTS
                ]
                # 15 styles: the inner CV uses 3 folds of the 14 training styles (cost)
                b1 = evaluate("bandai1", d1, "style", not args.no_nn, args.epochs, 3)
                result["bandai1"] = {
                    "hmm_acc": b1["hmm"]["accuracy"],
                    "nn_acc": b1["nn"]["accuracy"] if "nn" in b1 else None,
                }
            if "sim_tasks" in parts:
                st = sim_tasks(args.subjects, 60.0)
                result["sim_tasks"] = {
                    "body_acc": st["body_acc"],
                    "body_fingers_acc": st["body_fingers_acc"],
                }
            if "bandai2" in parts:
                rtf, rtf_cpu = speed(b2["timing"])
                log(
                    f"classification speed: {rtf:.0f}x real time by wall clock, {rtf_cpu:.0f}x "
                    "per CPU second (the slower candidate's features + forward algorithm over "
                    "10 class HMMs, dataset-2 clips; prediction timed over every nested-CV fit)"
                )
                result["realtime_factor"] = rtf
            log(
                f"whole run: {time.process_time() - c_all:.0f} s CPU, "
                f"{time.perf_counter() - t_all:.0f} s wall"
            )
    except MotionlogError as exc:
        print(f"bench/classify: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
