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

Beyond the issue's figures: ``--part windows`` is the held-out accuracy of the 2 s windows
``classify.motion`` labels (per-clip vs per-second reversal counts, HMM and DTW);
``bandai2``'s nested CV (dataset-1's walk / run clips a training-data candidate) can run in
shards, ``--shard I/N --shard-out F`` each, then ``--fitted F...`` reuses their fits.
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


# candidate feature sets, fixed before any dataset-2 run of the third session; per held-out
# style the inner CV on the training styles alone picks one (nested CV: no held-out style
# enters its own choice). `plain` (the first session's features) is no longer a candidate:
# the development set (dataset-1) and every inner CV of the second session ranked it below
# `invariant`.
INVARIANT = {"speed_normalise": True, "shape": True, "direction": True}
OSCILLATION = INVARIANT | {"oscillation": True}
CANDIDATES = {"invariant": (INVARIANT, False), "oscillation": (OSCILLATION, False)}
# dataset-2 (fourth session): the training data is the choice. `invariant` is no longer a
# candidate (every inner CV of the third session chose `oscillation`, 0.934 vs 0.847);
# `+dataset-1` adds dataset-1's clips of dataset-2's contents (walk, run: the same names)
# to every fit's training side, minus the held-out style's dataset-1 counterpart
CANDIDATES_2 = {"oscillation": (OSCILLATION, False), "oscillation+dataset-1": (OSCILLATION, True)}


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


def on_choice(make, feats: dict, ys: list[str], gs: np.ndarray, chosen: dict, extra=None) -> dict:
    """Leave-one-group-out scores (and predictions) of the classifier ``make()`` trained,
    per held-out group, on the candidate ``chosen`` for that group (``extra``: per candidate,
    training-only clips, ``classify_eval.Extra``)."""
    from motionlog.classify_eval import scores

    pred = [""] * len(ys)
    for group, pick in chosen.items():
        test, train = np.flatnonzero(gs == group), np.flatnonzero(gs != group)
        xs = feats[pick]
        trx, tr_y = [xs[i] for i in train], [ys[i] for i in train]
        if extra and pick in extra:
            ex, ey = extra[pick].training([group])
            trx, tr_y = trx + ex, tr_y + ey
        clf = make().fit(trx, tr_y)
        for i, p in zip(test, clf.predict([xs[i] for i in test]), strict=True):
            pred[i] = p
    out = scores(ys, pred, len(chosen))
    out["pred"] = pred
    return out


def evaluate(
    name: str,
    clips,
    group: str,
    nn: bool,
    epochs: int,
    inner: int | None,
    candidates: dict = CANDIDATES,
    extra_clips=None,
    shard: tuple[int, int] | None = None,
    fitted: dict | None = None,
) -> dict:
    """The HMM (candidate chosen per held-out group by nested CV), DTW-kNN and the CNN (on
    the HMM's choice) and their majority vote, on one dataset. A candidate is a feature set
    and whether ``extra_clips`` (training only) join every fit."""
    from motionlog.classify_eval import Extra, nested_cross_validate, scores
    from motionlog.processors.motion_classifier import MotionClassifier
    from motionlog.processors.motion_dtw import DTWNearestNeighbour
    from motionlog.processors.motion_nn import SequenceCNNClassifier

    timing = {"predict_s": 0.0, "fit_s": 0.0, "predict_cpu_s": 0.0, "frames": 0}
    timing["features_s"], timing["features_cpu_s"] = {}, {}
    feats, extra, cache = {}, {}, {}
    for k, (blocks, with_extra) in candidates.items():
        key = json.dumps(blocks, sort_keys=True)
        if key not in cache:
            t0, c0 = time.perf_counter(), time.process_time()
            cache[key] = features(clips, **blocks)
            timing["features_s"][k] = time.perf_counter() - t0
            timing["features_cpu_s"][k] = time.process_time() - c0
        feats[k] = cache[key]
        if with_extra:
            extra[k] = Extra(
                features(extra_clips, **blocks),
                [c.label for c in extra_clips],
                [c.groups[group] for c in extra_clips],
            )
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
            + ", ".join(f"{k} {sum(v == k for v in ch.values())}" for k in candidates)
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
    res["hmm"] = nested_cross_validate(
        feats, ys, gs, hmm, f"{name} hmm", inner, extra, shard=shard, fitted=fitted
    )
    if shard is not None:  # this shard's fits only: the run that hands them back chooses
        return {"fits": res["hmm"]["fits"], "timing": timing}
    report("HMM", res["hmm"], t0, c0)
    chosen = res["hmm"]["chosen"]
    # the other methods get, per held-out group, the features the HMM's inner CV chose
    # there (a nested CV of their own would cost another 28-120 fits per candidate)
    t0, c0 = time.perf_counter(), time.process_time()
    res["dtw"] = on_choice(lambda: DTWNearestNeighbour(), feats, ys, gs, chosen, extra)
    report("DTW-kNN", res["dtw"], t0, c0)
    if nn:
        t0, c0 = time.perf_counter(), time.process_time()
        res["nn"] = on_choice(
            lambda: SequenceCNNClassifier(epochs=epochs), feats, ys, gs, chosen, extra
        )
        report("CNN", res["nn"], t0, c0)
        t0, c0 = time.perf_counter(), time.process_time()
        pred = vote(res["hmm"]["pred"], res["nn"]["pred"], res["dtw"]["pred"])
        res["vote"] = scores(ys, pred, len(chosen))
        res["vote"]["pred"] = pred
        report("vote (HMM, CNN, DTW)", res["vote"], t0, c0)
    for k in candidates:  # for information, outer folds only: no choice rests on this
        if any(v != k for v in chosen.values()):
            t0, c0 = time.perf_counter(), time.process_time()
            every = dict.fromkeys(chosen, k)
            res[f"dtw {k}"] = on_choice(lambda: DTWNearestNeighbour(), feats, ys, gs, every, extra)
            report(f"DTW-kNN, {k} in every fold", res[f"dtw {k}"], t0, c0)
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
    res["clips"] = [{"source": c.source, "label": c.label, group: c.groups[group]} for c in clips]
    return res


# the oscillation block in sliding windows: `count` (reversals per clip or window, what the
# features have used so far: a 2 s window of a long wave counts fewer than its clip) and
# `rate` (reversals per second: a window and its clip agree)
WINDOW_VARIANTS = {"count": OSCILLATION, "rate": OSCILLATION | {"oscillation_rate": True}}


def windows_held_out(makes: dict, clips, group: str, blocks: dict, extra_clips=None) -> dict:
    """What ``classify.motion`` outputs, on held-out groups: per held-out group each
    classifier ``makes[m]()`` is trained on the other groups' whole clips (plus the
    ``extra_clips`` of the other groups), then labels the held-out whole clips and every
    2 s window (0.5 s stride) of them from the window's own features (``window_features``:
    what the processor computes). A window's truth is its clip's label."""
    from motionlog.classify_eval import Extra, window_features
    from motionlog.processors.motion_features import MotionFeatureExtractor

    fx = MotionFeatureExtractor(**blocks)
    t0, c0 = time.perf_counter(), time.process_time()
    xs = [c.features(fx, False) for c in clips]
    any_windows = any(not m.endswith(":clips") for m in makes)
    wins = [window_features(fx, c, False, 2.0, 0.5) if any_windows else [] for c in clips]
    log(
        f"windows: {sum(map(len, wins))} windows of {len(clips)} clips, features "
        f"{time.process_time() - c0:.0f} s CPU, {time.perf_counter() - t0:.0f} s wall"
    )
    ys = [c.label for c in clips]
    gs = np.array([c.groups[group] for c in clips])
    extra = None
    if extra_clips:
        extra = Extra(
            [c.features(fx, False) for c in extra_clips],
            [c.label for c in extra_clips],
            [c.groups[group] for c in extra_clips],
        )
    out = {}
    for m, make in makes.items():
        t0, c0 = time.perf_counter(), time.process_time()
        on_windows = not m.endswith(":clips")  # "dtw:clips": whole clips only (cheap)
        clip_ok, win_ok = np.zeros(len(clips), bool), [[] for _ in clips]
        for u in sorted(set(gs)):
            test, train = np.flatnonzero(gs == u), np.flatnonzero(gs != u)
            trx, tr_y = [xs[i] for i in train], [ys[i] for i in train]
            if extra is not None:
                ex, ey = extra.training([u])
                trx, tr_y = trx + ex, tr_y + ey
            clf = make().fit(trx, tr_y)
            for i, p in zip(test, clf.predict([xs[i] for i in test]), strict=True):
                clip_ok[i] = p == ys[i]
                if on_windows:
                    win_ok[i] = [clf.classify_window(w)[0] == ys[i] for w in wins[i]]
        out[m] = {
            "clip_acc": float(clip_ok.mean()),
            "clip_acc_by_group": {str(u): float(clip_ok[gs == u].mean()) for u in sorted(set(gs))},
        }
        if on_windows:
            flat = [ok for w in win_ok for ok in w]
            out[m] |= {
                "window_acc": float(np.mean(flat)),
                "windows": len(flat),
                "window_acc_by_group": {
                    str(u): float(
                        np.mean([ok for i in np.flatnonzero(gs == u) for ok in win_ok[i]])
                    )
                    for u in sorted(set(gs))
                },
                "window_acc_by_class": {
                    c: float(
                        np.mean([ok for i in range(len(ys)) if ys[i] == c for ok in win_ok[i]])
                    )
                    for c in sorted(set(ys))
                },
            }
        line = (
            f"windows ({m}): clip accuracy {out[m]['clip_acc']:.3f} on {len(clips)} held-out "
            f"clips; per held-out {group}: "
            + json.dumps({k: round(v, 3) for k, v in out[m]["clip_acc_by_group"].items()})
        )
        if on_windows:
            line += (
                f"; window accuracy {out[m]['window_acc']:.3f} on {len(flat)} windows (2 s, "
                f"0.5 s stride); per held-out {group}: "
                + json.dumps({k: round(v, 3) for k, v in out[m]["window_acc_by_group"].items()})
                + "; per class: "
                + json.dumps({k: round(v, 3) for k, v in out[m]["window_acc_by_class"].items()})
            )
        log(line + f"; {time.process_time() - c0:.0f} s CPU, {time.perf_counter() - t0:.0f} s wall")
    return out


def speed(tm: dict) -> tuple[float, float]:
    """Seconds of motion classified per second, wall and CPU: the slower feature set's
    extraction plus the forward algorithm, each measured as a rate and combined."""
    out = []
    for suffix in ("s", "cpu_s"):
        feat_s = max(tm["features_" + suffix].values()) / tm["clip_frames"]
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
    ap.add_argument("--details", type=Path, help="write per-clip predictions here (JSON)")
    ap.add_argument(
        "--shard",
        help="with --part bandai2: I/N, run only every N-th HMM fit of the nested CV from "
        "the I-th and write their predictions to --shard-out (the fits are independent)",
    )
    ap.add_argument("--shard-out", type=Path, help="with --shard: predictions file (JSON)")
    ap.add_argument(
        "--fitted",
        type=Path,
        nargs="+",
        default=[],
        help="with --part bandai2: shard files whose HMM fits are reused (the rest run)",
    )
    ap.add_argument(
        "--windows-variants",
        default="count,rate",
        help="with --part windows: oscillation variants (count, rate)",
    )
    ap.add_argument(
        "--windows-methods",
        default="hmm,dtw",
        help="with --part windows: hmm, dtw (METHOD:clips: whole clips only, no windows)",
    )
    ap.add_argument(
        "--windows-extra",
        action="store_true",
        help="with --part windows: dataset-1's walk / run clips join training (as +dataset-1)",
    )
    ap.add_argument("--epochs", type=int, default=20, help="CNN epochs (default 20)")
    ap.add_argument("--subjects", type=int, default=6, help="simulated task subjects")
    ap.add_argument(
        "--part",
        default="bandai2,bandai1,sim_tasks",
        help="comma-separated parts to run (default all: bandai2,bandai1,sim_tasks; also "
        "windows: held-out accuracy of 2 s windows, what classify.motion outputs)",
    )
    args = ap.parse_args()
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(1)
    from motionlog.classify_data import load_clips, training_only_clips
    from motionlog.schemas.errors import MotionlogError

    try:
        if args.data:
            result = {"data": eval_data(args.data, args.model, args.labels)}
        else:
            t_all, c_all = time.perf_counter(), time.process_time()
            parts = set(args.part.split(","))
            result, details = {}, {}
            if "bandai2" in parts:
                d2 = load_clips([str(SHARED / "dataset-2")], "bandai")
                d1_extra = training_only_clips(
                    [str(SHARED / "dataset-1")], "bandai", {c.label for c in d2}, "style"
                )
                log(
                    f"bandai2: {len(d1_extra)} dataset-1 clips join training ("
                    + ", ".join(sorted({c.label for c in d1_extra}))
                    + ")"
                )
                shard = tuple(map(int, args.shard.split("/"))) if args.shard else None
                fitted = {}
                for f in args.fitted:
                    for key, got in json.loads(f.read_text()).items():
                        cand, held = key.split("\t")
                        fitted[cand, tuple(held.split(","))] = got
                if fitted:
                    log(f"bandai2: {len(fitted)} HMM fits of the nested CV read from shards")
                b2 = evaluate(
                    "bandai2",
                    d2,
                    "style",
                    not args.no_nn,
                    args.epochs,
                    None,
                    CANDIDATES_2,
                    d1_extra,
                    shard,
                    fitted or None,
                )
                if shard is not None:
                    doc = {f"{c}\t{','.join(h)}": p for (c, h), p in b2["fits"].items()}
                    args.shard_out.write_text(json.dumps(doc) + "\n")
                    log(f"bandai2: shard {args.shard}: {len(doc)} fits to {args.shard_out}")
                    return 0
                details["bandai2"] = b2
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
                details["bandai1"] = b1
                result["bandai1"] = {
                    "hmm_acc": b1["hmm"]["accuracy"],
                    "nn_acc": b1["nn"]["accuracy"] if "nn" in b1 else None,
                }
            if "windows" in parts:  # not in the default run: for the processor's figures
                from motionlog.processors.motion_classifier import MotionClassifier
                from motionlog.processors.motion_dtw import DTWNearestNeighbour

                d2 = load_clips([str(SHARED / "dataset-2")], "bandai")
                d1_extra = None
                if args.windows_extra:
                    d1_extra = training_only_clips(
                        [str(SHARED / "dataset-1")], "bandai", {c.label for c in d2}, "style"
                    )
                makes = {"hmm": MotionClassifier, "dtw": DTWNearestNeighbour}
                makes = {m: makes[m.split(":")[0]] for m in args.windows_methods.split(",")}
                for v in args.windows_variants.split(","):
                    log(f"windows: oscillation {v}, dataset-1 in training: {bool(d1_extra)}")
                    r = windows_held_out(makes, d2, "style", WINDOW_VARIANTS[v], d1_extra)
                    details[f"windows {v}"] = r
                    result[f"windows_{v}"] = {
                        m: {"clip_acc": x["clip_acc"], "window_acc": x.get("window_acc")}
                        for m, x in r.items()
                    }
            if "sim_tasks" in parts:
                st = sim_tasks(args.subjects, 60.0)
                result["sim_tasks"] = {
                    "body_acc": st["body_acc"],
                    "body_fingers_acc": st["body_fingers_acc"],
                }
            if "bandai2" in parts and not args.fitted:  # reused fits were not timed here
                rtf, rtf_cpu = speed(b2["timing"])
                log(
                    f"classification speed: {rtf:.0f}x real time by wall clock, {rtf_cpu:.0f}x "
                    "per CPU second (the slower candidate's features + forward algorithm over "
                    "10 class HMMs, dataset-2 clips; prediction timed over every nested-CV fit)"
                )
                result["realtime_factor"] = rtf
            if args.details:
                args.details.write_text(json.dumps(details, default=str) + "\n")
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
