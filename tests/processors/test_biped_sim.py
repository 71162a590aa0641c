"""The biped library in real MuJoCo: walking a simulated subject's gait, own-trajectory replay,
gaps and standing, determinism, the seed's controller beside ours."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sim.rig import simulate
from motionlog.processors.biped_gait import GaitTemplate
from motionlog.processors.biped_model import FLEXION_SIGN, JOINTS, STAND_HEIGHT, load_biped
from motionlog.processors.biped_reference import (
    build_reference,
    forward_path,
    pick_joints,
    standing_reference,
)
from motionlog.processors.biped_sim import BipedSimulator, tracking_mae
from motionlog.schemas import catalogue as cat
from motionlog.schemas.errors import MotionlogError


@pytest.fixture(scope="module")
def human() -> dict[str, np.ndarray]:
    """20 s of a simulated session: the subject's joint angles (the robot's reference input)
    and pelvis path."""
    s = simulate(20.0, 11, video=False)
    js = next(x for x in s.streams if x.topic == "/truth/joint_states")
    gait = next(x for x in s.streams if x.topic == "/truth/gait")
    return {
        "t": js.device_time / 1e9,
        "flexion": pick_joints(list(cat.LEG_JOINTS), js.columns["position"], "truth"),
        "pelvis": forward_path(gait.columns["pelvis_position"], gait.columns["heading"]),
        "phase": gait.columns["phase"].astype(float),
        "walking": gait.columns["walking"],
    }


@pytest.fixture(scope="module")
def ours_run(human):
    ref = build_reference(human["t"], human["flexion"], pelvis=human["pelvis"])
    sim = BipedSimulator("ours").setup()
    return ref, sim.run(ref).arrays(), sim


def test_model_is_seed003_biped() -> None:
    bm = load_biped()
    m = bm.model
    assert m.opt.timestep <= 0.001
    assert (m.nq, m.nv, m.nu) == (6, 6, 4)
    assert m.body_subtreemass[1] == pytest.approx(1.75)
    assert np.all(bm.torque_limit > 0)
    signs = [m.numeric(f"flexion_sign_{j}").data[0] for j in JOINTS]  # what the viewer reads
    assert np.array_equal(signs, FLEXION_SIGN)


def test_walks_upright_within_limits(ours_run) -> None:
    ref, a, sim = ours_run
    lim = sim.bm_.torque_limit
    assert a["t"][-1] - a["t"][0] == pytest.approx(20.0, abs=0.02)
    assert a["base"][:, 1].min() > 0.75 * STAND_HEIGHT  # never sinks or falls
    assert a["base"][-1, 0] - a["base"][0, 0] > 1.0  # advances (the walks of 20 s)
    assert np.all(np.abs(a["joint_effort"]) <= lim + 1e-9)
    assert a["foot_z"].min() > -0.003  # floor penetration below 3 mm
    mae = tracking_mae(a)
    assert all(mae[j] < 1.0 for j in JOINTS), mae
    assert a["contact"].any(axis=1).mean() > 0.95  # a foot on the floor nearly always


def test_own_trajectory_tracks_near_zero(ours_run) -> None:
    """The robot's recorded joint angles are dynamically feasible: fed back as the reference
    they are tracked to within 0.15 deg (impact transients and 100 Hz sampling remain)."""
    ref, a, _ = ours_run
    first = tracking_mae(a)
    ref2 = build_reference(a["t"], a["joint_position"])
    again = tracking_mae(BipedSimulator("ours").setup().run(ref2).arrays())
    for j in JOINTS:
        assert again[j] < 0.15, again  # near zero: what is left is the controller's own floor
        assert again[j] <= first[j] + 0.02


def test_gaps_and_standing_do_not_crash(human) -> None:
    t, flex = human["t"].copy(), human["flexion"].copy()
    keep = ~(((t > 3.0) & (t < 4.5)) | ((t > 9.0) & (t < 9.3)))  # two gaps
    flex[(t > 12) & (t < 15)] = flex[np.searchsorted(t, 12.0)]  # a frozen (standing) stretch
    ref = build_reference(t[keep][:1200], flex[keep][:1200])
    a = BipedSimulator("ours").setup().run(ref).arrays()
    assert np.isfinite(a["joint_position"]).all()
    assert a["base"][:, 1].min() > 0.75 * STAND_HEIGHT
    stand = standing_reference(3.0)
    b = BipedSimulator("seed").setup().run(stand).arrays()
    assert np.abs(b["base"][:, 0]).max() < 0.01  # stands still
    assert tracking_mae(b)["right_knee"] < 1.0


def test_deterministic_byte_identical(human) -> None:
    ref = build_reference(human["t"][:300], human["flexion"][:300])
    runs = [BipedSimulator("ours").setup().run(ref).arrays() for _ in range(2)]
    for k in runs[0]:
        assert runs[0][k].tobytes() == runs[1][k].tobytes(), k


def test_seed_controller_tracks_worse_than_ours(human, ours_run) -> None:
    _, a, _ = ours_run
    ref = build_reference(human["t"][:800], human["flexion"][:800], pelvis=human["pelvis"][:800])
    seed = tracking_mae(BipedSimulator("seed", base="pelvis").setup().run(ref).arrays())
    ours = tracking_mae(a)
    assert np.mean([seed[j] for j in JOINTS]) > 2 * np.mean([ours[j] for j in JOINTS])
    assert all(seed[j] < 15.0 for j in JOINTS)  # it still walks


def test_template_follows_period(human) -> None:
    tpl = GaitTemplate().fit(human["phase"], human["walking"], human["flexion"], 1.2)
    for period in (1.0, 1.5):
        g = tpl.generate(period, 20.0)
        hip = g["flexion"][200:, 0] - g["flexion"][200:, 0].mean()
        spec = np.abs(np.fft.rfft(hip))
        f = np.fft.rfftfreq(len(hip), 0.01)
        assert f[np.argmax(spec)] == pytest.approx(1.0 / period, rel=0.1)
        assert g["pelvis"][-1, 0] == pytest.approx(1.2 / period * 20.0, rel=0.1)


def test_bad_reference_is_one_clear_error() -> None:
    with pytest.raises(MotionlogError, match="left_knee"):
        pick_joints(["right_hip", "right_knee", "left_hip"], np.zeros((3, 3)), "/x")
    with pytest.raises(MotionlogError, match="fewer than two"):
        build_reference(np.array([0.0]), np.zeros((1, 4)))
    with pytest.raises(MotionlogError, match="controller"):
        BipedSimulator("pid")
