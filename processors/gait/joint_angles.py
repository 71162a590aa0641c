"""Hip, knee and ankle flexion from the marker geometry, in the sagittal plane of each leg.

Joint centres: the hips from the fitted pelvis (:mod:`.pelvis`), the knee at the lateral
knee marker, the ankle at the lateral malleolus marker (their lateral offsets lie along
the flexion axis, so they drop out of the sagittal projection). Each leg's sagittal plane
contains the pelvis' forward direction on the floor and the hip-ankle line (as a two-link
leg does). Segment angles from the vertical in that plane (forward positive):

* hip flexion = thigh angle + pelvic tilt (the pelvis' forward axis below the horizontal);
* knee flexion = thigh angle - shank angle;
* ankle dorsiflexion = foot pitch (heel->toe marker line above the floor) - shank angle.

Static calibration: while the subject stands still, the feet are flat, so the heel->toe
line's pitch there is the markers' own height offset and is subtracted. References: Davis
et al. (1991), "A gait analysis data collection and reduction technique", Hum. Mov. Sci. 10;
Winter (2009), Biomechanics and Motor Control of Human Movement (sagittal segment angles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pelvis import PelvisTracker
from .rigid import interpolate_gaps


@dataclass
class MarkerJointAngles:
    """Parameters: ``template``/``hip_half_width`` (pelvis marker protocol), ``still_speed``
    (m/s: the standing frames of the static calibration), ``max_gap_s`` (marker gaps
    bridged by interpolation).

    Attributes
    ----------
    angles_ : dict joint -> (N,) rad (``right_hip`` ... ``left_ankle``), NaN where unseen
    foot_offset_ : dict side -> rad, the static heel->toe pitch subtracted
    """

    template: np.ndarray | None = None
    hip_half_width: float | None = None
    still_speed: float = 0.02
    max_gap_s: float = 0.15

    def compute(self, time_ns: np.ndarray, markers: dict[str, np.ndarray]) -> MarkerJointAngles:
        """``markers``: name -> (N, 3) positions (m, z up), NaN where not seen."""
        time_ns = np.asarray(time_ns, np.int64)
        t = (time_ns - int(time_ns[0])) / 1e9
        pel_pts = np.stack([markers[n] for n in ("LASI", "RASI", "LPSI", "RPSI")], axis=1)
        pel = PelvisTracker(self.template, self.hip_half_width).track(time_ns, pel_pts)
        fx = pel.rot_[:, :, 0]
        fwd = np.stack([fx[:, 0], fx[:, 1], np.zeros(len(t))], axis=1)
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        lat = np.stack([-fwd[:, 1], fwd[:, 0], np.zeros(len(t))], axis=1)  # left
        up = np.array([0.0, 0.0, 1.0])
        tilt = np.arcsin(np.clip(-fx[:, 2], -1, 1))
        speed = np.linalg.norm(np.gradient(pel.origin_, t, axis=0), axis=1)
        still = np.nan_to_num(speed, nan=1.0) < self.still_speed
        self.angles_, self.foot_offset_ = {}, {}
        for side in ("right", "left"):
            p = side[0].upper()
            g = {
                k: interpolate_gaps(t, markers[p + k], self.max_gap_s)
                for k in ("KNE", "ANK", "HEE", "TOE")
            }
            hip, knee, ankle = pel.hip(side), g["KNE"], g["ANK"]
            d = ankle - hip
            alpha = np.arctan2(np.sum(d * lat, 1), -d[:, 2])
            down = np.sin(alpha)[:, None] * lat - np.cos(alpha)[:, None] * up

            def angle(v, down=down):
                return np.arctan2(np.sum(v * fwd, 1), np.sum(v * down, 1))

            thigh, shank = angle(knee - hip), angle(ankle - knee)
            foot = g["TOE"] - g["HEE"]
            pitch = np.arcsin(np.clip(foot[:, 2] / np.linalg.norm(foot, axis=1), -1, 1))
            ok = still & np.isfinite(pitch)
            off = float(np.median(pitch[ok])) if ok.sum() >= 10 else 0.0
            self.foot_offset_[side] = off
            self.angles_[f"{side}_hip"] = thigh + tilt
            self.angles_[f"{side}_knee"] = thigh - shank
            self.angles_[f"{side}_ankle"] = (pitch - off) - shank
        return self
