"""The simulated rig: streams, determinism, clocks and physics checks on the generated arrays."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sim import simulate
from motionlog.schemas import catalogue as cat


@pytest.fixture(scope="module")
def session():
    return simulate(40.0, 7, video=False)


def test_every_sensor_topic_with_catalogue_types():
    s = simulate(4.0, 1, video=True)
    topics = {st.topic: st for st in s.streams}
    for topic in cat.SENSOR_TOPICS:
        assert topic in topics, topic
        assert topics[topic].type == cat.CATALOGUE[topic].type
        assert len(topics[topic]) > 0
    for topic in ("/truth/gait", "/truth/joint_states", "/truth/stamps"):
        assert topics[topic].type == cat.CATALOGUE[topic].type
