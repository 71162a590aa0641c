"""``motionlog train classify SESSIONS|BVH... --labels FROM -o model.pkl``: HMM per class.

Seed 002's classifier: one Gaussian HMM per motion class over the integrated feature
vectors (body joints, plus both gloves' finger joints when every input has them), Baum-Welch
training, forward-algorithm likelihoods. Before training the final model on everything it
cross-validates with folds that hold out whole groups (``--group style`` for the Bandai
clips, ``subject`` for sessions), body-only and body + fingers side by side, with a small
neural sequence classifier (``--nn``) on the same features and folds, and writes
``<model>.report.json`` and ``<model>.confusion.png`` beside the model. A model trained on
the Bandai-Namco clips carries CC BY-NC 4.0 in its metadata and gets the licence file
beside it.
"""

from __future__ import annotations

import argparse
import os
import pickle
import shutil
import sys
import time
from pathlib import Path

BANDAI_LICENCE = "CC BY-NC 4.0"
BANDAI_CREDIT = (
    "Bandai Namco Research Motion Dataset (github.com/BandaiNamcoResearchInc/"
    "Bandai-Namco-Research-Motiondataset), CC BY-NC 4.0: non-commercial use only"
)


def register(kinds: argparse._SubParsersAction) -> None:
    p = kinds.add_parser("classify", help="one Gaussian HMM per motion class (seed 002)")
    p.add_argument("inputs", nargs="+", help="BVH clips, session logs (.mcap) or folders")
    p.add_argument(
        "--labels",
        required=True,
        metavar="FROM",
        help="name:REGEX (a (?P<label>) group), bandai, csv:FILE or annotation:TOPIC",
    )
    p.add_argument("-o", "--out", required=True, help="model file (.pkl)")
    p.add_argument(
        "--group",
        default="file",
        help="cross-validation groups: a named group of the pattern (style, trial, "
        "...), subject, or file (default)",
    )
    p.add_argument(
        "--folds",
        type=int,
        default=0,
        help="k folds of groups (default 0: one fold per group, 4 with --group file; -1: no CV)",
    )
    p.add_argument("--states", type=int, default=8, help="HMM states per class (default 8)")
    p.add_argument("--covariance", default="diag", help="diag, full, spherical or tied")
    p.add_argument("--topology", default="left-right", help="left-right, cyclic or ergodic")
    p.add_argument("--projection", default="lda", help="lda, pca or none (default lda)")
    p.add_argument("--components", type=int, default=24, help="projected dimensions")
    p.add_argument("--representation", default="positions", help="positions or 6d")
    p.add_argument("--rate", type=float, default=30.0, help="feature frame rate, Hz")
    p.add_argument(
        "--invariant",
        default="",
        metavar="BLOCKS",
        help="style-invariant feature blocks, comma-separated: speed (velocities over the "
        "clip's own RMS speed), shape (paths over their own size), direction (direction "
        "of motion, path straightness), oscillation (how often each joint's velocity "
        "reverses in the clip or window), oscillation-rate (the same per second); default none",
    )
    p.add_argument(
        "--window-invariant",
        metavar="BLOCKS",
        help="also fit a second model of the same method, with these --invariant blocks, "
        "that classify.motion runs on its sliding windows instead of the first (e.g. "
        "oscillation-rate: per-clip reversal counts do not carry over to 2 s windows); "
        "default none: the windows use the first model",
    )
    p.add_argument("--iterations", type=int, default=10, help="Baum-Welch iterations")
    p.add_argument(
        "--fingers",
        choices=("auto", "on", "off"),
        default="auto",
        help="the model's features: body + fingers when the inputs have gloves",
    )
    p.add_argument("--nn", action="store_true", help="also cross-validate the CNN baseline")
    p.add_argument(
        "--dtw", action="store_true", help="also cross-validate DTW nearest neighbour (k=3)"
    )
    p.add_argument(
        "--method",
        choices=("hmm", "dtw"),
        default="hmm",
        help="the model written: hmm (one HMM per class, seed 002; default) or dtw (DTW "
        "3-nearest-neighbour on the HMM's projection; cross-validated too)",
    )
    p.add_argument(
        "--extra",
        nargs="+",
        default=[],
        metavar="PATH",
        help="training-only clips (another dataset, same --labels): those of the inputs' "
        "classes join every fit; a fold leaves out those of its held-out group",
    )
    p.add_argument("--licence", help="licence of the training data (default: from the inputs)")
    p.set_defaults(func=train_classify)


def licence_of(paths: list[str]) -> tuple[str, str]:
    if any("bandai" in str(p).lower() for p in paths):
        return BANDAI_LICENCE, BANDAI_CREDIT
    return "as the training data", "see the training data's own licence"


INVARIANT_BLOCKS = {
    "speed": ("speed_normalise",),
    "shape": ("shape",),
    "direction": ("direction",),
    "oscillation": ("oscillation",),
    # reversals per second: a 2 s window of classify.motion and a whole clip agree
    "oscillation-rate": ("oscillation", "oscillation_rate"),
}


def invariant_blocks(spec: str) -> dict[str, bool]:
    """``--invariant speed,shape,direction`` as MotionFeatureExtractor keyword arguments."""
    from motionlog.schemas.errors import MotionlogError

    names = [b.strip() for b in spec.split(",") if b.strip()]
    bad = [b for b in names if b not in INVARIANT_BLOCKS]
    if bad:
        raise MotionlogError(
            f"--invariant {bad[0]!r}: expected some of {', '.join(INVARIANT_BLOCKS)}"
        )
    return {kw: True for b in names for kw in INVARIANT_BLOCKS[b]}


def make_classifier(args) -> object:
    from motionlog.processors.motion_classifier import MotionClassifier

    proj = None if args.projection == "none" else args.projection
    clf = MotionClassifier(
        n_states=args.states,
        covariance_type=args.covariance,
        topology=args.topology,
        projection=proj or "none",
        n_components=args.components,
        n_iter=args.iterations,
    )
    clf.check()
    return clf


def make_model(args):
    """The classifier that ``--method`` writes (DTW uses its own fixed settings)."""
    if args.method == "dtw":
        from motionlog.processors.motion_dtw import DTWNearestNeighbour

        return DTWNearestNeighbour()
    return make_classifier(args)


MODEL_PARAMETERS = {
    "hmm": ("n_states", "covariance_type", "topology", "projection", "n_components", "n_iter"),
    "dtw": ("n_frames", "n_components", "lda_slices", "k", "band"),
}


def baseline_fit_predict(kind: str):
    """fit-and-predict of a baseline beside the HMM: ``nn`` (the CNN) or ``dtw`` (DTW 3-NN)."""
    if kind == "nn":
        from motionlog.processors.motion_nn import SequenceCNNClassifier as Model
    else:
        from motionlog.processors.motion_dtw import DTWNearestNeighbour as Model

    def fit_predict(trx, tr_y, tex):
        return Model().fit(trx, tr_y).predict(tex)

    return fit_predict


def train_classify(args: argparse.Namespace) -> int:
    from threadpoolctl import threadpool_limits

    threadpool_limits(int(os.environ.get("OMP_NUM_THREADS", "1")))  # BLAS: share the machine
    from motionlog import classify_eval as ev
    from motionlog.classify_data import load_clips, training_only_clips
    from motionlog.processors.motion_classifier import MODEL_FORMAT
    from motionlog.processors.motion_features import MotionFeatureExtractor
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import check_writable

    out = check_writable(args.out)
    make_classifier(args)  # parameters checked before any loading
    fx = MotionFeatureExtractor(
        rate_hz=args.rate, representation=args.representation, **invariant_blocks(args.invariant)
    )
    fx.check()
    fx_window = None
    if args.window_invariant is not None:
        fx_window = MotionFeatureExtractor(
            rate_hz=args.rate,
            representation=args.representation,
            **invariant_blocks(args.window_invariant),
        )
    t0 = time.perf_counter()
    clips = load_clips(args.inputs, args.labels)
    extra_clips = (
        training_only_clips(args.extra, args.labels, {c.label for c in clips}, args.group)
        if args.extra
        else []
    )
    has_hands = all(c.hands for c in clips)
    if args.fingers == "on" and not has_hands:
        missing = next(c.source for c in clips if not c.hands)
        raise MotionlogError(f"{missing}: --fingers on but no /glove/left or /glove/right")
    variants = {"body": False} | ({"body+fingers": True} if has_hands else {})
    feats = {name: [c.features(fx, f) for c in clips] for name, f in variants.items()}
    labels = [c.label for c in clips]
    extra = {
        name: ev.Extra(
            [c.features(fx, f) for c in extra_clips],
            [c.label for c in extra_clips],
            [c.groups.get(args.group, c.source) for c in extra_clips],
        )
        for name, f in variants.items()
    }
    if args.group == "file":
        groups = [c.groups.get("file", c.source) for c in clips]
    else:
        if any(args.group not in c.groups for c in clips):
            bad = next(c.source for c in clips if args.group not in c.groups)
            known = ", ".join(sorted(next(c for c in clips if c.source == bad).groups))
            raise MotionlogError(f"{bad}: no group {args.group!r} (known: {known})")
        groups = [c.groups[args.group] for c in clips]
    frames = sum(len(f) for f in feats["body"])
    print(
        f"train classify: {len(clips)} clips, {len(set(labels))} classes, {frames} frames "
        f"at {args.rate:g} Hz ({frames / args.rate / 60:.1f} min)"
        + (
            f"; {len(extra_clips)} training-only clips ("
            + ", ".join(sorted({c.label for c in extra_clips}))
            + ")"
            if extra_clips
            else ""
        ),
        file=sys.stderr,
    )
    results: dict[str, dict] = {}
    timing: dict[str, float] = {}
    if args.folds >= 0:
        # one fold per group; clips as groups (the default) get the seed's 4 folds instead
        k = args.folds or (4 if args.group == "file" else None)
        for name, xs in feats.items():
            t1 = time.perf_counter()

            def hmm_fit_predict(trx, tr_y, tex):
                return make_classifier(args).fit(trx, tr_y).predict(tex)

            ex = extra[name] if extra_clips else None
            results[f"hmm {name}"] = ev.cross_validate(
                xs, labels, groups, hmm_fit_predict, k, progress=f"hmm {name}", extra=ex
            )
            timing[f"hmm {name} cv_s"] = time.perf_counter() - t1
            dtw = args.dtw or args.method == "dtw"
            for kind in [m for m, on in (("nn", args.nn), ("dtw", dtw)) if on]:
                t1 = time.perf_counter()
                results[f"{kind} {name}"] = ev.cross_validate(
                    xs,
                    labels,
                    groups,
                    baseline_fit_predict(kind),
                    k,
                    progress=f"{kind} {name}",
                    extra=ex,
                )
                timing[f"{kind} {name} cv_s"] = time.perf_counter() - t1
    use_fingers = has_hands and args.fingers != "off"
    final = "body+fingers" if use_fingers else "body"
    t1 = time.perf_counter()
    train_x, train_y = extra[final].training([]) if extra_clips else ([], [])
    clf = make_model(args).fit(feats[final] + train_x, labels + train_y)
    timing["final fit_s"] = time.perf_counter() - t1
    window = None
    if fx_window is not None:  # the same clips, the window features: for classify.motion
        t1 = time.perf_counter()
        wx = [c.features(fx_window, use_fingers) for c in clips + extra_clips]
        clf_w = make_model(args).fit(wx, labels + [c.label for c in extra_clips])
        window = {"classifier": clf_w, "features": fx_window.params()}
        timing["window fit_s"] = time.perf_counter() - t1
    licence, credit = (
        (args.licence, "as given") if args.licence else licence_of(args.inputs + args.extra)
    )
    counts = {c: labels.count(c) for c in sorted(set(labels))}
    report = {
        "title": f"{len(clips)} clips, folds by {args.group}",
        "data": {
            "inputs": [str(p) for p in args.inputs],
            "labels": args.labels,
            "clips": len(clips),
            "frames": frames,
            "rate_hz": args.rate,
            "clips_per_class": counts,
            "group": args.group,
            "groups": sorted(set(groups)),
            "training_only": {
                "inputs": [str(p) for p in args.extra],
                "clips": len(extra_clips),
                "clips_per_class": {
                    c: [x.label for x in extra_clips].count(c)
                    for c in sorted({x.label for x in extra_clips})
                },
                "rule": "clips of the inputs' classes only (same content name); a fold "
                "leaves out those of its held-out group (dataset-1 styles under their "
                "dataset-2 names: classify_data.BANDAI1_STYLE_AS_2)",
            }
            if extra_clips
            else None,
        },
        "results": results,
        "timing_s": timing,
        "units": "accuracy and recall: share of held-out clips; confusion: clip counts",
    }
    model = {
        "format": MODEL_FORMAT,
        "classifier": clf,
        "features": fx.params(),
        "fingers": use_fingers,
        "classes": clf.classes_,
        "skeleton": clips[0].skeleton,
        "window": window,
        "metadata": {
            "licence": licence,
            "credit": credit,
            "training_data": report["data"],
            "report": {
                k: {
                    "accuracy": v["accuracy"],
                    "n": v["n"],
                    "folds": v["folds"],
                    "recall": v["recall"],
                }
                for k, v in results.items()
            },
            "command": "motionlog train classify " + " ".join(sys.argv[3:])
            if sys.argv[1:3] == ["train", "classify"]
            else "",
            "trained_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "method": args.method,
            "window_model": f"--window-invariant {args.window_invariant}"
            if window
            else "none (windows use the model itself)",
            "parameters": {k: getattr(clf, k) for k in MODEL_PARAMETERS[args.method]},
        },
    }
    tmp = out.with_name(out.name + ".part")
    with open(tmp, "wb") as f:
        pickle.dump(model, f, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(out)
    stem = out.name.removesuffix(out.suffix)
    if results:
        js, png = ev.write_report(report, out.parent, stem)
        for line in ev.summary_lines(report):
            print(line, file=sys.stderr)
        print(f"report: {js}, {png}", file=sys.stderr)
    if licence == BANDAI_LICENCE:
        lic = _bandai_licence_file(args.inputs)
        if lic is not None:
            shutil.copyfile(lic, out.parent / f"{stem}.LICENSE.txt")
    print(
        f"{out}: {args.method}, {len(clf.classes_)} classes ({final}), "
        f"{out.stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.0f} s",
        file=sys.stderr,
    )
    return 0


def _bandai_licence_file(inputs: list[str]) -> Path | None:
    for item in inputs:
        p = Path(item)
        for folder in (p, *p.parents):
            found = sorted(folder.glob("LICENSE-Bandai*")) if folder.is_dir() else []
            if found:
                return found[-1]
    return None
