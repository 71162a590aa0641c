"""The pelvis from its four markers: anatomical frame, hip joint centres, walks.

The pelvis frame (origin midway between the hip joint centres, x forward, y left, z up) is
fitted per frame to the ASIS/PSIS markers (Kabsch; three markers are enough, so a gap in
one is bridged). The template is the marker protocol's (marker positions in the pelvis
frame, ``marker_set.json`` ``protocol.pelvis``) when the rig states one; otherwise it comes
from the markers themselves with the hip centres of Harrington et al. (2007), "Prediction of
the hip joint centre in adults, children, and patients with cerebral palsy based on
magnetic resonance imaging", J. Biomech. 40 (from pelvis width and depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rigid import interpolate_gaps, kabsch, template_from_frames

PELVIS_MARKERS = ("LASI", "RASI", "LPSI", "RPSI")


def harrington_template(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Pelvis template (4, 3) in a frame at mid-hip from the markers' own shape, and the
    hip half width (m), by Harrington's regression."""
    shape = template_from_frames(points)
    lasi, rasi, lpsi, rpsi = shape
    y = lasi - rasi
    pw = float(np.linalg.norm(y))
    y /= pw
    mid_asis, mid_psis = (lasi + rasi) / 2, (lpsi + rpsi) / 2
    x = mid_asis - mid_psis
    pd = float(np.linalg.norm(x))
    x = x - (x @ y) * y
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    pw_mm, pd_mm = pw * 1000, pd * 1000
    hjc = mid_asis + (-0.24 * pd_mm - 9.9) / 1000 * x + (-0.30 * pw_mm - 10.9) / 1000 * z
    half = (0.33 * pw_mm + 7.3) / 1000
    rot = np.stack([x, y, z], axis=1)
    return (shape - hjc) @ rot, half


@dataclass
class PelvisTracker:
    """Pelvis pose per marker frame.

    Parameters
    ----------
    template
        (4, 3) ASIS/PSIS positions in the pelvis frame (LASI, RASI, LPSI, RPSI); None: derive.
    hip_half_width
        m, hip joint centres at +-this on the pelvis y axis (with ``template``).
    max_gap_s
        frames with fewer than three pelvis markers are interpolated over gaps this short.

    Attributes
    ----------
    origin_ : (N, 3) mid-hip position, m
    rot_ : (N, 3, 3) world <- pelvis
    hip_half_width_ : float
    """

    template: np.ndarray | None = None
    hip_half_width: float | None = None
    max_gap_s: float = 0.25

    def track(self, time_ns: np.ndarray, points: np.ndarray) -> PelvisTracker:
        """``points`` (N, 4, 3) in PELVIS_MARKERS order, NaN where not seen."""
        t = (np.asarray(time_ns, np.int64) - int(time_ns[0])) / 1e9
        if self.template is None:
            template, half = harrington_template(points)
        else:
            template, half = np.asarray(self.template, float), float(self.hip_half_width or 0.09)
        origin, rot = kabsch(template, points, np.ones(points.shape[:2]))
        self.origin_ = interpolate_gaps(t, origin, self.max_gap_s)
        rot = interpolate_gaps(t, rot, self.max_gap_s)
        u, _, vt = np.linalg.svd(np.where(np.isfinite(rot), rot, 0.0))  # re-orthonormalise
        r = u @ vt
        r[~np.isfinite(rot).all(axis=(1, 2))] = np.nan
        self.rot_ = r
        self.hip_half_width_ = half
        return self

    def hip(self, side: str) -> np.ndarray:
        sign = 1.0 if side == "left" else -1.0
        return self.origin_ + self.rot_[:, :, 1] * (sign * self.hip_half_width_)


def walks(
    t: np.ndarray, xy: np.ndarray, min_speed: float = 0.3, min_s: float = 1.0, smooth_s: float = 0.5
) -> list[tuple[int, int]]:
    """(start, end) frame ranges where the horizontal speed, averaged over ``smooth_s``, stays
    above ``min_speed`` for at least ``min_s``: the walks."""
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(smooth_s / dt / 2)))
    xyf = interpolate_gaps(t, xy, 1.0)
    v = np.full(len(t), 0.0)
    v[k:-k] = np.linalg.norm(xyf[2 * k :] - xyf[: -2 * k], axis=1) / (t[2 * k :] - t[: -2 * k])
    v = np.nan_to_num(v)
    m = np.concatenate([[False], v > min_speed, [False]]).astype(np.int8)
    s, e = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    return [(int(a), int(b)) for a, b in zip(s, e, strict=True) if t[b - 1] - t[a] >= min_s]
