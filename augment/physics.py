"""Physics check of generated gait (issue item 4): can the MuJoCo biped of the robot issue
track a motion's hip and knee flexion?

A BVH motion's joint centres (forward kinematics) give the sagittal hip and knee flexion
(:func:`motionlog.processors.biped_reference.flexion_from_joint_centres`, as for an
imported BVH walk); the planar biped (`processors/models/biped.xml`) tracks them with the
contact-QP controller ("ours") on the kinematic base. A motion is **trackable** when the
robot stays up (its base centre never below ``min_base_m``) and every joint's mean absolute
tracking error is below ``max_mae_deg``; it **steps** when its hip flexion swings through at
least ``min_hip_range_deg`` (a motion that barely moves its legs is trivially trackable and
is no walk); the verdict **walks** needs both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlog.capture.importers.bvh import BvhMotion, forward_kinematics

MAX_MAE_DEG = 5.0  # real Bandai walks track at 0.5-2.3 deg (docs/robot.md)
MIN_BASE_M = 0.2  # the base centre stands at 0.43 m; a fall ends near 0.03-0.15 m
# Bandai dataset-2 hip flexion range (mean of both hips): every one of the 70 walks 27-59 deg
# (median 47), the 140 wave / raise-up clips (standing) median 4 deg
MIN_HIP_RANGE_DEG = 20.0


@dataclass
class Tracking:
    """One motion on the biped: per-joint MAE (deg), lowest base height (m), the reference's
    hip flexion range (deg, mean of both hips: near 0 for a motion that does not step), and
    the verdicts: ``trackable``, ``steps``, ``walks`` (both)."""

    joint_mae_deg: dict[str, float]
    hip_range_deg: float
    min_base_m: float
    saturated_steps: int
    trackable: bool
    steps: bool

    @property
    def walks(self) -> bool:
        """Trackable and stepping: a walk the robot can follow."""
        return self.trackable and self.steps


def track_on_biped(bvh: BvhMotion, where: str = "motion", max_mae_deg: float = MAX_MAE_DEG,
                   min_base_m: float = MIN_BASE_M,
                   min_hip_range_deg: float = MIN_HIP_RANGE_DEG) -> Tracking:  # fmt: skip
    """Run the biped on ``bvh``'s hip and knee flexion; ``where`` names it in errors."""
    from motionlog.processors.biped_model import JOINTS
    from motionlog.processors.biped_reference import build_reference, flexion_from_joint_centres
    from motionlog.processors.biped_sim import BipedSimulator, tracking_mae

    names = [j.name for j in bvh.joints]
    flexion = flexion_from_joint_centres(names, forward_kinematics(bvh), where)
    t = bvh.frame_time * np.arange(len(flexion))
    sim = BipedSimulator("ours", base="kinematic").setup()
    run = sim.run(build_reference(t, flexion)).arrays()
    mae = tracking_mae(run)
    joints = {j: mae[j] for j in JOINTS}
    low = float(run["base"][:, 1].min())
    ok = low >= min_base_m and max(joints.values()) < max_mae_deg
    hips = np.degrees(np.ptp(flexion[:, [0, 2]], axis=0)).mean()
    steps = bool(hips >= min_hip_range_deg)
    return Tracking(joints, float(hips), low, sim.run_.saturated, bool(ok), steps)
