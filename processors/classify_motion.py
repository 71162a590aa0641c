"""``classify.motion``: the motion class of sliding windows of body (+ finger) motion.

Every ``stride`` seconds, the last ``window`` seconds of ``/mocap/skeleton`` (and of the
gloves when the model was trained with fingers) become integrated feature vectors
(:mod:`~motionlog.processors.motion_features`) and are scored by every class HMM of the
model (:class:`~motionlog.processors.motion_classifier.MotionClassifier`, forward
algorithm; a window may start and end in any state, since it cuts motions anywhere).
Each window gives one ``/classify/motion`` message (``motionlog_msgs/MotionClass``): the
most likely class, the log-likelihood per class (nats per frame) and the margin between
the best and the second best, stamped at the window's end (own-time output).

The skeleton is the session's ``bvh/mocap/hierarchy.json`` attachment when it has one,
else the one the model was trained on (its channel names must match). The default model
(``classify_bandai2.pkl``) was trained on all of Bandai-Namco dataset-2 and is CC BY-NC 4.0
(``classify_bandai2.LICENSE.txt`` beside it; docs/classify.md has the command).
"""

from __future__ import annotations

import json

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.types import msg_class, time_msg

from .motion_classifier import load_model
from .motion_features import MotionFeatureExtractor, SkeletonModel
from .runtime import Batch, Context, Outputs, Param, Port, Processor

BODY_TOPIC = "/mocap/skeleton"
GLOVES = ("/glove/left", "/glove/right")
OUTPUT_TOPIC = "/classify/motion"
HIERARCHY = "bvh/mocap/hierarchy.json"


class MotionClassProcessor(Processor):
    name = "classify.motion"
    version = "1"
    description = "motion class of sliding windows: one Gaussian HMM per class (seed 002)"
    inputs = (
        Port(BODY_TOPIC, catalogue.JOINT_STATE),
        *(Port(t, catalogue.JOINT_STATE, optional=True) for t in GLOVES),
    )
    outputs = (Port(OUTPUT_TOPIC, catalogue.MOTION_CLASS),)
    parameters = (
        Param("window", float, 2.0, "window length, s"),
        Param("stride", float, 0.5, "time between windows, s"),
        Param("model", "path", None, "model from `motionlog train classify` (default: shipped)"),
    )
    max_delay = 0.1  # s: a window is stamped at its end, just before the frame that closed it
    context = (HIERARCHY,)
    model_file = "classify_bandai2.pkl"

    def check(self) -> None:
        w, s = self.params["window"], self.params["stride"]
        if not w > 0:
            raise MotionlogError(f"processor {self.name}: window must be > 0 s, got {w}")
        if not s > 0:
            raise MotionlogError(f"processor {self.name}: stride must be > 0 s, got {s}")

    def setup(self, ctx: Context) -> None:
        model = load_model(ctx.model_path)
        # a model may carry a second classifier for windows (features that carry over from
        # whole training clips to a window, e.g. reversals per second): it runs here
        scorer = model.get("window") or model
        self.clf = scorer["classifier"]
        self.fx = MotionFeatureExtractor(**scorer["features"])
        self.fingers = bool(model["fingers"])
        self.skeleton = model.get("skeleton")
        if HIERARCHY in ctx.attachments:
            doc = json.loads(ctx.attachments[HIERARCHY])
            self.skeleton = SkeletonModel.from_hierarchy(doc, HIERARCHY)
        if self.skeleton is None:
            raise MotionlogError(f"processor {self.name}: no skeleton ({HIERARCHY} missing)")
        if self.fingers:
            missing = [t for t in GLOVES if ctx.topics and t not in ctx.topics]
            if missing:
                raise MotionlogError(
                    f"processor {self.name}: the model uses fingers but {missing[0]} is absent"
                )
        self._msg = msg_class(catalogue.MOTION_CLASS)
        self.classes = list(self.clf.classes_)
        self.win_ns = int(round(self.params["window"] * 1e9))
        self.stride_ns = int(round(self.params["stride"] * 1e9))

    def reset(self) -> None:
        self.t: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.names: list[str] | None = None
        self.hands: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {
            g: ([], []) for g in GLOVES
        }
        self.next_end: int | None = None

    def _trim(self, keep_from: int) -> None:
        t = np.concatenate(self.t)
        k = np.searchsorted(t, keep_from)
        self.t, self.v = [t[k:]], [np.concatenate(self.v)[k:]]
        for g, (ts, vs) in self.hands.items():
            if ts:
                tg = np.concatenate(ts)
                kg = max(0, np.searchsorted(tg, keep_from) - 1)
                self.hands[g] = ([tg[kg:]], [np.concatenate(vs)[kg:]])

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        pos = np.asarray(batch.columns["position"], float)
        if topic in GLOVES:
            ts, vs = self.hands[topic]
            ts.append(batch.log_time.copy())
            vs.append(pos)
            return None
        if self.names is None:
            self.names = list(batch.columns["name"][0])
            self.next_end = int(batch.log_time[0]) + self.win_ns
        self.t.append(batch.log_time.copy())
        self.v.append(pos)
        out = []
        last = int(batch.log_time[-1])
        while self.next_end is not None and last >= self.next_end:
            msg = self._window(self.next_end)
            if msg is not None:
                out.append((OUTPUT_TOPIC, msg, self.next_end))
            self.next_end += self.stride_ns
        if out:
            self._trim(self.next_end - self.win_ns - self.stride_ns)
        return out

    def _window(self, end: int):
        t = np.concatenate(self.t)
        start = end - self.win_ns
        keep = (t >= start) & (t <= end)
        if keep.sum() < 4:
            return None
        tw = (t[keep] - start) / 1e9
        values = np.concatenate(self.v)[keep]
        hands = []
        if self.fingers:
            for g in GLOVES:
                ts, vs = self.hands[g]
                if not ts:
                    return None
                tg = np.concatenate(ts)
                hands.append(((tg - start) / 1e9, np.concatenate(vs)))
        x, _ = self.fx.integrated(self.skeleton, self.names, values, tw, hands, BODY_TOPIC)
        label, ll = self.clf.classify_window(x)
        best = self.classes.index(label)
        margin = float(ll[best] - np.delete(ll, best).max()) if len(ll) > 1 else 0.0
        header = msg_class("std_msgs/msg/Header")(stamp=time_msg(end), frame_id="classify")
        return self._msg(
            header=header,
            label=label,
            classes=self.classes,
            log_likelihood=ll.astype(np.float64),
            margin=margin,
            window_length=self.params["window"],
        )
