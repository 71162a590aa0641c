"""Simulated sessions for the gait tests: sensor columns on true time, and their truth."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache

import numpy as np

from motionlog.capture.sim import simulate
from motionlog.capture.sim.truth import stream_true, true_events
from motionlog.processors.gait.events import GaitEvents
from motionlog.schemas.catalogue import LOWER_BODY_MARKERS


@dataclass
class SimGait:
    session: object
    truth: dict
    reference: GaitEvents

    def stream(self, topic: str):
        return stream_true(self.session, topic)

    def markers(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        t, st = self.stream("/mocap/markers")
        pos = st.columns["positions"].reshape(len(t), -1, 3)
        return t, {n: pos[:, i] for i, n in enumerate(LOWER_BODY_MARKERS)}

    def protocol(self) -> dict:
        att = {name: data for name, _, data in self.session.attachments}
        return json.loads(att["marker_set.json"])["protocol"]


@cache
def sim_gait(seed: int, duration_s: float = 60.0, **kw) -> SimGait:
    s = simulate(duration_s, seed, video=False, **kw)
    truth = s.metadata["motionlog.truth"]
    ref = GaitEvents.build([(t, f, e, 1.0) for t, f, e in true_events(truth)])
    return SimGait(s, truth, ref)
