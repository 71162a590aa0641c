"""ZUPT strapdown stride speed from the simulated foot IMUs, checked against the truth."""

from __future__ import annotations

import numpy as np

from motionlog.processors.gaitml.session import load_truth
from motionlog.processors.gaitml.zupt import ZuptStrideSpeed, speed_at
from motionlog.schemas.log import LogReader


def test_zupt_stride_speed_tracks_the_true_walking_speed(sim_session):
    strides = []
    with LogReader(sim_session) as log:
        for side in ("left", "right"):
            c = log.channel(f"/imu/{side}_foot")
            z = ZuptStrideSpeed().fit(
                c.log_time / 1e9, c["linear_acceleration"], c["angular_velocity"]
            )
            strides.append(z.strides_)
        t = log.channel("/imu/pelvis").log_time
    st = np.concatenate(strides)
    assert len(st) >= 6
    assert np.all((st[:, 2] > 0.3) & (st[:, 2] < 2.2))
    truth = load_truth(sim_session, t)
    sp = speed_at(st, t / 1e9)
    m = truth.walking & np.isfinite(sp)
    assert m.sum() > 0.4 * truth.walking.sum()
    assert np.mean(np.abs(sp[m] - truth.speed[m])) < 0.15
