"""IK augmentation of seed 004 (Sec. 3.2): per content class, a keyframe end-effector target
sampled in a region, the offset propagated linearly over the clip, IK in every frame.

:class:`KeyframeIKAugmenter` reads the regions (``regions.toml`` beside this module, or a
user's TOML of the same shape), learns the joint limits from the clips it is fitted on, and
``augment(clip, rng)`` returns one new motion with its provenance.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.capture.importers.bvh import LENGTH_UNITS, BvhMotion, detect_unit, forward_kinematics
from motionlog.schemas.errors import MotionlogError

from .ik import ChainIK, propagate_targets
from .motion import Clip

DEFAULT_REGIONS = "regions.toml"
AXES = ("forward", "up", "left")


def load_regions(path: str | Path | None = None) -> dict[str, Any]:
    """The regions document (the shipped one when ``path`` is None)."""
    try:
        if path is None:
            text = resources.files("motionlog.augment").joinpath(DEFAULT_REGIONS).read_text()
            where = DEFAULT_REGIONS
        else:
            text, where = Path(path).read_text(encoding="utf-8"), str(path)
        doc = tomllib.loads(text)
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise MotionlogError(f"{path}: bad TOML ({exc})") from None
    for cls, spec in doc.items():
        if cls == "defaults":
            continue
        effs = spec.get("effector") if isinstance(spec, dict) else None
        if not effs:
            raise MotionlogError(f"{where}: class {cls!r} has no [[{cls}.effector]]")
        for e in effs:
            for key in ("joint", "chain", *AXES):
                if key not in e:
                    raise MotionlogError(f"{where}: {cls} effector needs {key!r}")
            for ax in AXES:
                lo_hi = e[ax]
                if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
                    raise MotionlogError(f"{where}: {cls}.{e['joint']}.{ax} must be [lo, hi]")
    return doc


@dataclass
class IKAugmented:
    """One IK-augmented motion and what was done."""

    bvh: BvhMotion
    provenance: dict[str, Any]


class KeyframeIKAugmenter:
    """Seed-004 IK augmentation for one content class.

    Parameters
    ----------
    content : str
        The class whose region to use (a key of the regions TOML).
    regions : dict, optional
        The regions document (:func:`load_regions`; default the shipped one).
    """

    def __init__(self, content: str, regions: dict[str, Any] | None = None) -> None:
        self.content = content
        self.regions = regions

    def fit(self, clips: list[Clip]) -> KeyframeIKAugmenter:
        """Joint limits from ``clips``: each chain channel's range, widened by the margin."""
        doc = self.regions if self.regions is not None else load_regions()
        if self.content not in doc or self.content == "defaults":
            known = ", ".join(k for k in doc if k != "defaults")
            raise MotionlogError(f"IK augment: no region for class {self.content!r} "
                                 f"(regions for: {known}; give --regions FILE)")  # fmt: skip
        if not clips:
            raise MotionlogError("IK augment needs at least one clip")
        self.defaults_ = doc.get("defaults", {})
        self.effectors_ = doc[self.content]["effector"]
        margin = float(self.defaults_.get("limit_margin_deg", 15.0))
        bvh = clips[0].bvh
        names = [j.name for j in bvh.joints]
        starts = np.cumsum([0] + [len(j.channels) for j in bvh.joints])
        self.limits_: dict[str, list[list[float]]] = {}
        values = np.concatenate([c.bvh.values for c in clips])
        for e in self.effectors_:
            for jn in e["chain"]:
                if jn not in names:
                    raise MotionlogError(f"IK augment: region {self.content}: no joint {jn!r}")
                j = names.index(jn)
                lim = []
                for k, ch in enumerate(bvh.joints[j].channels):
                    if not ch.endswith("rotation"):
                        continue
                    col = values[:, starts[j] + k]
                    lo, hi = float(col.min()), float(col.max())
                    lim.append([lo - margin, hi + margin] if hi - lo < 300 else [-np.inf, np.inf])
                self.limits_[jn] = lim
        return self

    def augment(self, clip: Clip, rng: np.random.Generator) -> IKAugmented:
        """One new motion from ``clip``: every effector's keyframe target sampled, IK solved."""
        if not hasattr(self, "limits_"):
            raise MotionlogError("IK augment: augment() before fit()")
        bvh = clip.bvh
        names = [j.name for j in bvh.joints]
        scale = LENGTH_UNITS[detect_unit(bvh) or "cm"]
        values = bvh.values.copy()
        pos = forward_kinematics(bvh) * scale
        done = []
        for e in self.effectors_:
            if e["joint"] not in names:
                raise MotionlogError(f"IK augment: {clip.source}: no joint {e['joint']!r}")
            eff = pos[:, names.index(e["joint"])]
            key = self._keyframe(e, pos, names, eff)
            offset = np.array([rng.uniform(*e[ax]) for ax in AXES])
            world = self._body_frame(pos[key], names) @ offset
            targets = propagate_targets(eff, key, eff[key] + world)
            # warm start from each frame's own pose, no random restarts: neighbouring frames
            # stay on one IK branch (a restart may jump to another), targets out of reach end
            # at the nearest pose inside the limits
            ik = ChainIK(e["joint"], list(e["chain"]), self.limits_, max_iter=60, restarts=0)
            current = BvhMotion(bvh.joints, bvh.frame_time, values, bvh.hierarchy_text)
            res = ik.solve(current, targets, values)
            values = res.values
            done.append({
                "effector": e["joint"], "chain": list(e["chain"]), "keyframe": int(key),
                "offset_body_m": offset.round(4).tolist(),
                "target_m": (eff[key] + world).round(4).tolist(),
                "max_error_mm": float(res.error_m.max() * 1000), "iterations": res.iterations,
            })  # fmt: skip
        out = BvhMotion(bvh.joints, bvh.frame_time, values, bvh.hierarchy_text)
        return IKAugmented(out, {"content": self.content, "effectors": done})

    @staticmethod
    def _keyframe(e: dict, pos: np.ndarray, names: list[str], eff: np.ndarray) -> int:
        rule = e.get("keyframe", "highest")
        if isinstance(rule, int):
            return int(np.clip(rule, 0, len(eff) - 1))
        if rule == "highest":
            return int(np.argmax(eff[:, 1]))
        if rule == "middle":
            return len(eff) // 2
        if rule == "farthest":
            top = pos[:, names.index(e["chain"][0])]
            return int(np.argmax(np.linalg.norm(eff - top, axis=1)))
        raise MotionlogError(f"IK augment: unknown keyframe rule {rule!r}")

    def _body_frame(self, frame_pos: np.ndarray, names: list[str]) -> np.ndarray:
        """3x3 matrix whose columns are forward, up, left (world, y up) at one frame."""
        lj = self.defaults_.get("left_joint", "UpperLeg_L")
        rj = self.defaults_.get("right_joint", "UpperLeg_R")
        for j in (lj, rj):
            if j not in names:
                raise MotionlogError(f"IK augment: body-frame joint {j!r} not in the skeleton")
        left = frame_pos[names.index(lj)] - frame_pos[names.index(rj)]
        left[1] = 0.0
        left /= max(np.linalg.norm(left), 1e-9)
        up = np.array([0.0, 1.0, 0.0])
        forward = np.cross(left, up)
        return np.stack([forward, up, left], axis=1)
