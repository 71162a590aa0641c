"""Grouped k-fold cross-validation of motion classifiers and its report (JSON + PNG).

Folds hold out whole groups (a style, a subject, a trial), so every figure is on clips
of a group the model never saw. Accuracy is the share of held-out clips classified right;
per-class recall the same within each true class; the confusion matrix counts clips.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError


def group_folds(groups: Sequence[str], k: int | None) -> list[np.ndarray]:
    """Test-index arrays: one fold per group (k None or >= groups), else k folds of groups."""
    uniq = sorted(set(groups))
    if len(uniq) < 2:
        raise MotionlogError(f"cross-validation needs >= 2 groups, got {len(uniq)} ({uniq})")
    g = np.asarray(groups)
    if k is None or k >= len(uniq):
        return [np.flatnonzero(g == u) for u in uniq]
    if k < 2:
        raise MotionlogError(f"--folds must be >= 2, got {k}")
    order = np.random.default_rng(0).permutation(len(uniq))
    return [np.flatnonzero(np.isin(g, [uniq[i] for i in order[f::k]])) for f in range(k)]


@dataclass(frozen=True)
class Extra:
    """Training-only clips (another dataset): features, labels and groups. A fit whose test
    groups include one of theirs leaves those clips out (a held-out style stays unseen,
    under any dataset's name for it); they are never tested."""

    features: Sequence[np.ndarray]
    labels: Sequence[str]
    groups: Sequence[str]

    def training(self, held_out: Sequence[str]) -> tuple[list[np.ndarray], list[str]]:
        keep = [i for i, g in enumerate(self.groups) if g not in set(held_out)]
        return [self.features[i] for i in keep], [self.labels[i] for i in keep]


def cross_validate(
    features: Sequence[np.ndarray],
    labels: Sequence[str],
    groups: Sequence[str],
    fit_predict: Callable[[list[np.ndarray], list[str], list[np.ndarray]], list[str]],
    k: int | None = None,
    progress: str | None = None,
    extra: Extra | None = None,
) -> dict:
    """Predictions for every clip from models trained without its group (plus the
    training-only ``extra`` clips of other groups)."""
    import sys

    from tqdm import tqdm

    labels = list(labels)
    pred: list[str | None] = [None] * len(labels)
    folds = group_folds(groups, k)
    for test in tqdm(
        folds,
        desc=progress or "folds",
        leave=False,
        disable=progress is None or not sys.stderr.isatty(),
    ):
        train = np.setdiff1d(np.arange(len(labels)), test)
        trx, tr_y = [features[i] for i in train], [labels[i] for i in train]
        if extra is not None:
            ex, ey = extra.training(sorted({groups[i] for i in test}))
            trx, tr_y = trx + ex, tr_y + ey
        out = fit_predict(trx, tr_y, [features[i] for i in test])
        for i, p in zip(test, out, strict=True):
            pred[i] = p
    return scores(labels, pred, len(folds))


def nested_cross_validate(
    features: dict[str, Sequence[np.ndarray]],
    labels: Sequence[str],
    groups: Sequence[str],
    fit_predict: Callable[[list[np.ndarray], list[str], list[np.ndarray]], list[str]],
    progress: str | None = None,
    inner_folds: int | None = None,
    extra: dict[str, Extra] | None = None,
    shard: tuple[int, int] | None = None,
    fitted: dict[tuple[str, tuple[str, ...]], Sequence[str]] | None = None,
) -> dict:
    """Leave-one-group-out predictions where the feature set is chosen per held-out group.

    ``features`` maps a candidate name to per-clip features. For each held-out group g,
    every candidate is scored by cross-validation on the other groups only (leave one of
    them out, or ``inner_folds`` folds of them; models trained without g and without the
    inner test groups); the best (the first listed on ties) is trained on every group but
    g and predicts g's clips. No figure of g enters its own choice. The per-candidate plain
    leave-one-group-out accuracies come back too (``candidates``), for information, and
    every clip's prediction (``pred``). ``extra`` adds, per candidate, training-only clips
    (:class:`Extra`) to every fit whose held-out groups are not theirs: a candidate may be
    a choice of training data as well as of features.

    The fits are independent: ``shard=(i, n)`` runs every n-th of them from the i-th and
    returns only their predictions (``{"fits": {(candidate, held-out groups): labels}}``);
    ``fitted`` hands such predictions back (any shard's), and only the fits not in it run."""
    import sys

    from tqdm import tqdm

    labels = list(labels)
    g = np.asarray(groups)
    uniq = sorted(set(groups))
    if len(uniq) < 3:
        raise MotionlogError(f"nested cross-validation needs >= 3 groups, got {len(uniq)}")
    y = np.asarray(labels)
    # the inner test sets of each held-out group; a model is trained once per set of groups
    # left out (leave-one-out inner fits are shared by the two groups they leave out)
    inner: dict[str, list[tuple[str, ...]]] = {}
    for u in uniq:
        rest = [v for v in uniq if v != u]
        if inner_folds is None or inner_folds >= len(rest):
            inner[u] = [(v,) for v in rest]
        else:
            inner[u] = [tuple(np.asarray(rest)[f]) for f in group_folds(rest, inner_folds)]
    held = sorted({(u,) for u in uniq} | {tuple(sorted((u, *f))) for u in uniq for f in inner[u]})
    right: dict[tuple[str, tuple[str, ...]], dict[int, bool]] = {}
    pred: dict[tuple[str, str], dict[int, str]] = {}
    jobs = [(name, out) for name in features for out in held]
    done: dict[tuple[str, tuple[str, ...]], list[str]] = {}
    for k, (name, out) in enumerate(
        tqdm(
            jobs,
            desc=progress or "nested",
            leave=False,
            disable=progress is None or not sys.stderr.isatty(),
        )
    ):
        xs = features[name]
        test = np.flatnonzero(np.isin(g, out))
        if fitted is not None and (name, out) in fitted:
            got = [str(p) for p in fitted[name, out]]
            if len(got) != len(test):
                raise MotionlogError(
                    f"nested CV: fit {name} {out}: {len(got)} labels, {len(test)} clips"
                )
        elif shard is not None and k % shard[1] != shard[0]:
            continue
        else:
            train = np.flatnonzero(~np.isin(g, out))
            trx, tr_y = [xs[i] for i in train], [labels[i] for i in train]
            if extra and name in extra:
                ex, ey = extra[name].training(out)
                trx, tr_y = trx + ex, tr_y + ey
            got = list(fit_predict(trx, tr_y, [xs[i] for i in test]))
        done[name, out] = got
        right[name, out] = {int(i): p == y[i] for i, p in zip(test, got, strict=True)}
        if len(out) == 1:
            pred[name, out[0]] = {int(i): p for i, p in zip(test, got, strict=True)}
    if shard is not None:
        return {"fits": done}
    final: list[str | None] = [None] * len(labels)
    chosen: dict[str, str] = {}
    inner_acc: dict[str, dict[str, float]] = {}
    for u in uniq:
        acc = {}
        for name in features:
            hits = [
                ok
                for f in inner[u]
                for i, ok in right[name, tuple(sorted((u, *f)))].items()
                if g[i] != u
            ]
            acc[name] = float(np.mean(hits))
        best = max(features, key=lambda n: acc[n])  # first listed wins ties
        chosen[str(u)] = best
        inner_acc[str(u)] = acc
        for i, p in pred[best, u].items():
            final[i] = p
    out = scores(labels, final, len(uniq))
    out["chosen"] = chosen
    out["inner_accuracy"] = inner_acc
    out["candidates"] = {
        name: float(np.mean([pred[name, g[i]][i] == y[i] for i in range(len(y))]))
        for name in features
    }
    out["pred"] = final
    return out


def scores(labels: Sequence[str], pred: Sequence[str], n_folds: int = 0) -> dict:
    classes = sorted(set(labels) | set(pred))
    idx = {c: i for i, c in enumerate(classes)}
    conf = np.zeros((len(classes), len(classes)), int)
    for t, p in zip(labels, pred, strict=True):
        conf[idx[t], idx[p]] += 1
    recall = {c: float(conf[i, i] / conf[i].sum()) for i, c in enumerate(classes) if conf[i].sum()}
    return {
        "accuracy": float(np.trace(conf) / conf.sum()),
        "n": int(conf.sum()),
        "folds": n_folds,
        "classes": classes,
        "recall": recall,
        "confusion": conf.tolist(),
    }


def confusion_png(results: dict[str, dict], path: Path, title: str) -> None:
    """One confusion matrix (row-normalised, counts written in) per result, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    size = max(4.0, 0.45 * max(len(r["classes"]) for r in results.values()) + 2)
    fig, axes = plt.subplots(1, n, figsize=(size * n, size), squeeze=False)
    for ax, (name, r) in zip(axes[0], results.items(), strict=True):
        conf = np.asarray(r["confusion"], float)
        norm = conf / np.maximum(conf.sum(1, keepdims=True), 1)
        ax.imshow(norm, vmin=0, vmax=1, cmap="Blues")
        for i in range(len(conf)):
            for j in range(len(conf)):
                if conf[i, j]:
                    ax.text(
                        j,
                        i,
                        int(conf[i, j]),
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="white" if norm[i, j] > 0.5 else "black",
                    )
        ticks = range(len(r["classes"]))
        ax.set_xticks(ticks, r["classes"], rotation=90, fontsize=7)
        ax.set_yticks(ticks, r["classes"], fontsize=7)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"{name}: acc {r['accuracy']:.3f} (n={r['n']})", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(report: dict, out_dir: Path, stem: str) -> tuple[Path, Path]:
    """``STEM.report.json`` and ``STEM.confusion.png`` beside the model."""
    out_dir.mkdir(parents=True, exist_ok=True)
    js = out_dir / f"{stem}.report.json"
    png = out_dir / f"{stem}.confusion.png"
    js.write_text(json.dumps(report, indent=1) + "\n")
    confusion_png(report["results"], png, report.get("title", stem))
    return js, png


def summary_lines(report: dict) -> list[str]:
    lines = []
    for name, r in report["results"].items():
        worst = sorted(r["recall"].items(), key=lambda kv: kv[1])[:3]
        lines.append(
            f"{name}: accuracy {r['accuracy']:.3f} on {r['n']} held-out clips, {r['folds']} folds;"
            f" lowest recall " + ", ".join(f"{c} {v:.2f}" for c, v in worst)
        )
    return lines


def window_cuts(t: np.ndarray, window_s: float, stride_s: float) -> list[np.ndarray]:
    """Frame indices of the windows ``classify.motion`` cuts from frames at times ``t`` (s):
    the first ends ``window_s`` after the first frame, the next every ``stride_s`` until
    the last frame; each keeps the frames in [end - window, end], when there are >= 4."""
    out = []
    end = t[0] + window_s
    while t[-1] >= end - 1e-9:
        keep = np.flatnonzero((t >= end - window_s - 1e-9) & (t <= end + 1e-9))
        if len(keep) >= 4:
            out.append(keep)
        end += stride_s
    return out


def window_features(fx, clip, fingers: bool, window_s: float, stride_s: float) -> list:
    """The feature arrays ``classify.motion`` computes for each window of ``clip``: the
    window's own features (its own speed, size and oscillation counts)."""
    out = []
    for keep in window_cuts(clip.t, window_s, stride_s):
        t = clip.t[keep]
        hands = [(th - t[0], ang) for th, ang in clip.hands] if fingers else []
        x, _ = fx.integrated(clip.skeleton, clip.names, clip.values[keep], t - t[0], hands)
        out.append(x)
    return out


def window_labels(clf, fx, clip, fingers: bool, window_s: float, stride_s: float) -> list[str]:
    """What ``classify.motion`` labels each window of ``clip`` with
    (``clf.classify_window`` on :func:`window_features`)."""
    return [
        clf.classify_window(x)[0] for x in window_features(fx, clip, fingers, window_s, stride_s)
    ]
