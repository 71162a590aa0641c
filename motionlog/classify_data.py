"""Labelled motion clips for ``motionlog train classify``: BVH files or recorded sessions.

A clip is one labelled stretch of body motion (and the gloves, when a session has them):
a whole BVH file labelled by a pattern on its file name, or a segment of a session labelled
by a CSV of segments or by an annotation channel. Label sources (``--labels FROM``):

* ``name:REGEX`` - a regular expression on the file name with a ``label`` group; its other
  named groups (``style``, ``trial``, ``subject`` ...) are what ``--group`` may name;
  ``bandai`` is ``name:`` with the Bandai-Namco pattern ``dataset-N_{content}_{style}_{id}``.
* ``csv:FILE`` - rows ``file,start_s,end_s,label[,group...]`` (seconds from the log's start).
* ``annotation:TOPIC`` - a TextEvent channel of the session whose texts are ``begin LABEL``
  and ``end LABEL`` (the simulated tasks write ``/annotations/task``).
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motionlog.processors.motion_features import MotionFeatureExtractor, SkeletonModel
from motionlog.schemas.errors import MotionlogError

BANDAI_PATTERN = r"dataset-(?P<dataset>\d)_(?P<label>.+)_(?P<style>[^_]+)_(?P<trial>\d+)\.bvh$"
# dataset-1 styles that are dataset-2 styles under another name (equal names need no entry):
# training-only dataset-1 clips take the dataset-2 name as their group, so that a fold
# holding out a dataset-2 style holds out its dataset-1 counterpart too
BANDAI1_STYLE_AS_2 = {
    "old": "elderly",
    "tired": "exhausted",
    "masculinity": "masculine",
    "childish": "youthful",
}
BODY_TOPIC = "/mocap/skeleton"
GLOVE_TOPICS = ("/glove/left", "/glove/right")


@dataclass
class Clip:
    """One labelled stretch of motion, features not yet computed."""

    source: str  # file (and segment) it came from
    label: str
    groups: dict[str, str]
    skeleton: SkeletonModel
    names: list[str]
    values: np.ndarray  # (frames, channels) rad / m
    t: np.ndarray  # (frames,) s
    hands: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def features(self, fx: MotionFeatureExtractor, fingers: bool) -> np.ndarray:
        if fingers and not self.hands:
            raise MotionlogError(f"{self.source}: no glove channels for body + fingers features")
        hands = self.hands if fingers else ()
        return fx.integrated(self.skeleton, self.names, self.values, self.t, hands, self.source)[0]


@dataclass(frozen=True)
class LabelSource:
    kind: str  # "name", "csv", "annotation"
    value: str

    @classmethod
    def parse(cls, spec: str) -> LabelSource:
        if spec == "bandai":
            return cls("name", BANDAI_PATTERN)
        kind, sep, value = spec.partition(":")
        if not sep or kind not in ("name", "csv", "annotation") or not value:
            raise MotionlogError(
                f"--labels {spec!r}: expected name:REGEX, csv:FILE, annotation:TOPIC or bandai"
            )
        if kind == "name":
            try:
                rx = re.compile(value)
            except re.error as exc:
                raise MotionlogError(f"--labels {spec!r}: bad regular expression ({exc})") from None
            if "label" not in rx.groupindex:
                raise MotionlogError(f"--labels {spec!r}: the pattern has no (?P<label>...) group")
        return cls(kind, value)


def expand_inputs(inputs: list[str]) -> list[Path]:
    """Files named, and every .bvh / .mcap inside named folders, sorted."""
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted([*p.glob("*.bvh"), *p.glob("*.mcap")])
            if not found:
                raise MotionlogError(f"{p}: no .bvh or .mcap files in the folder")
            out += found
        elif p.exists():
            out.append(p)
        else:
            raise MotionlogError(f"{p}: no such file")
    if not out:
        raise MotionlogError("train classify: no input files")
    return out


def load_bvh_clip(path: Path, label: str, groups: dict[str, str]) -> Clip:
    from motionlog.capture.importers import bvh

    motion = bvh.parse_bvh(path)
    unit = bvh.detect_unit(motion) or "cm"
    skel = SkeletonModel.from_hierarchy(bvh.hierarchy_json(motion, unit), str(path))
    t = np.arange(len(motion.values)) / motion.rate_hz
    return Clip(
        str(path), label, groups, skel, motion.channel_names, bvh.skeleton_columns(motion, unit), t
    )


def session_skeleton(attachments: dict[str, tuple[str, bytes]], source: str) -> SkeletonModel:
    """The skeleton hierarchy attached to a session (``.../hierarchy.json``)."""
    for name, (_media, data) in sorted(attachments.items()):
        if name.endswith("hierarchy.json"):
            return SkeletonModel.from_hierarchy(json.loads(data), f"{source}: {name}")
    raise MotionlogError(f"{source}: no skeleton hierarchy attachment (*/hierarchy.json)")


def load_session(path: Path) -> dict:
    """Body, gloves and text channels of one session log, times in s from its start."""
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        if BODY_TOPIC not in log.channels:
            raise MotionlogError(f"{path}: no body channel {BODY_TOPIC}")
        t0 = log.start_time
        body = log.channel(BODY_TOPIC)
        if len(body.log_time) < 2:
            raise MotionlogError(f"{path}: {BODY_TOPIC} has fewer than 2 messages")
        names = list(body.columns["name"][0])
        hands = []
        for topic in GLOVE_TOPICS:
            if topic in log.channels and log.channels[topic].count:
                g = log.channel(topic)
                hands.append(((g.log_time - t0) / 1e9, np.asarray(g.columns["position"], float)))
        texts = {}
        for topic, info in log.channels.items():
            if info.type.endswith("TextEvent"):
                ch = log.channel(topic)
                texts[topic] = ((ch.log_time - t0) / 1e9, list(ch.columns.get("text", [])))
        skel = session_skeleton(log.attachments(), str(path))
        subject = (log.metadata().get("motionlog.session") or {}).get("subject", path.stem)
    return {
        "skeleton": skel,
        "names": names,
        "values": np.asarray(body.columns["position"], float),
        "t": (body.log_time - t0) / 1e9,
        "hands": hands,
        "texts": texts,
        "subject": str(subject),
    }


def annotation_segments(times: np.ndarray, texts: list[str], source: str):
    """(start_s, end_s, label) from ``begin LABEL`` / ``end LABEL`` texts."""
    open_: dict[str, float] = {}
    out = []
    for t, text in zip(times, texts, strict=True):
        word, _, label = str(text).partition(" ")
        if word == "begin" and label:
            open_[label] = float(t)
        elif word == "end" and label in open_:
            out.append((open_.pop(label), float(t), label))
    if not out:
        raise MotionlogError(f"{source}: no 'begin LABEL' / 'end LABEL' annotations")
    return out


def cut(session: dict, start: float, end: float, label: str, groups: dict, source: str) -> Clip:
    t = session["t"]
    keep = (t >= start) & (t <= end)
    if keep.sum() < 2:
        raise MotionlogError(f"{source}: segment {start:.2f}-{end:.2f} s has no body frames")
    hands = []
    for th, ang in session["hands"]:
        k = (th >= start - 0.1) & (th <= end + 0.1)
        if k.sum() >= 2:
            hands.append((th[k], ang[k]))
    return Clip(
        source,
        label,
        groups,
        session["skeleton"],
        session["names"],
        session["values"][keep],
        t[keep],
        hands,
    )


def load_clips(inputs: list[str], labels: str) -> list[Clip]:
    """Every labelled clip of the inputs; one clear line for anything that does not fit."""
    import sys

    from tqdm import tqdm

    src = LabelSource.parse(labels)
    files = expand_inputs(inputs)
    clips: list[Clip] = []
    csv_rows: dict[str, list[dict]] = {}
    if src.kind == "csv":
        csv_rows = read_segments_csv(Path(src.value))
    for path in tqdm(
        files,
        desc="loading",
        unit="file",
        leave=False,
        disable=len(files) < 20 or not sys.stderr.isatty(),
    ):
        if src.kind == "name":
            m = re.search(src.value, path.name)
            if not m:
                raise MotionlogError(f"{path}: file name does not match --labels {src.value!r}")
            groups = {k: v for k, v in m.groupdict().items() if k != "label" and v is not None}
            groups["file"] = path.name
            if path.suffix.lower() == ".bvh":
                clips.append(load_bvh_clip(path, m["label"], groups))
            else:
                s = load_session(path)
                clips.append(cut(s, -np.inf, np.inf, m["label"], groups, str(path)))
            continue
        if path.suffix.lower() == ".bvh" and src.kind == "annotation":
            raise MotionlogError(f"{path}: a BVH file has no annotation channel; use name: or csv:")
        if src.kind == "csv":
            rows = csv_rows.get(path.name) or csv_rows.get(str(path))
            if not rows:
                continue
            if path.suffix.lower() == ".bvh":
                whole = load_bvh_clip(path, "", {})
                s = {
                    "skeleton": whole.skeleton,
                    "names": whole.names,
                    "values": whole.values,
                    "t": whole.t,
                    "hands": [],
                }
            else:
                s = load_session(path)
            for r in rows:
                groups = {
                    k: v for k, v in r.items() if k not in ("file", "start_s", "end_s", "label")
                }
                groups["file"] = path.name
                clips.append(
                    cut(
                        s,
                        r["start_s"],
                        r["end_s"],
                        r["label"],
                        groups,
                        f"{path}[{r['start_s']:.2f}-{r['end_s']:.2f}s]",
                    )
                )
            continue
        s = load_session(path)
        if src.value not in s["texts"]:
            raise MotionlogError(f"{path}: no annotation channel {src.value}")
        times, texts = s["texts"][src.value]
        meta_subject = s["subject"]
        for k, (a, b, lab) in enumerate(annotation_segments(times, texts, f"{path}:{src.value}")):
            groups = {"file": path.name, "subject": meta_subject, "trial": str(k)}
            clips.append(cut(s, a, b, lab, groups, f"{path}[{a:.2f}-{b:.2f}s]"))
    check_classes(clips, labels)
    return clips


def read_segments_csv(path: Path) -> dict[str, list[dict]]:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read ({exc.strerror})") from None
    need = {"file", "start_s", "end_s", "label"}
    if not rows or not need <= set(rows[0]):
        raise MotionlogError(f"{path}: a segments CSV needs columns {', '.join(sorted(need))}")
    out: dict[str, list[dict]] = {}
    for i, r in enumerate(rows, start=2):
        try:
            r["start_s"], r["end_s"] = float(r["start_s"]), float(r["end_s"])
        except ValueError:
            raise MotionlogError(f"{path}:{i}: start_s/end_s are not numbers") from None
        if not r["label"]:
            raise MotionlogError(f"{path}:{i}: empty label")
        out.setdefault(r["file"], []).append(r)
    return out


def check_classes(clips: list[Clip], labels: str) -> None:
    """At least two classes, none of them empty."""
    if not clips:
        raise MotionlogError(f"--labels {labels}: no labelled clips in the inputs")
    counts: dict[str, int] = {}
    for c in clips:
        counts[c.label] = counts.get(c.label, 0) + len(c.t)
    empty = [k for k, v in counts.items() if not k.strip() or v < 2]
    if empty:
        raise MotionlogError(f"--labels {labels}: class {empty[0]!r} is empty")
    if len(counts) < 2:
        raise MotionlogError(f"--labels {labels}: only one class ({next(iter(counts))!r})")


def training_only_clips(
    inputs: list[str], labels: str, classes: set[str], group: str
) -> list[Clip]:
    """Clips of another dataset to add to training only: those whose label names one of
    ``classes`` (the same content under the same name; any other content is dropped), with
    their ``group`` renamed to the main data's name for it (``BANDAI1_STYLE_AS_2``)."""
    clips = [c for c in load_clips(inputs, labels) if c.label in classes]
    if not clips:
        raise MotionlogError(
            f"{inputs[0]}: no clip of the training classes ({', '.join(sorted(classes))})"
        )
    for c in clips:
        if group in c.groups:
            c.groups[group] = BANDAI1_STYLE_AS_2.get(c.groups[group], c.groups[group])
    return clips
