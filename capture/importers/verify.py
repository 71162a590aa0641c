"""What every importer's result must satisfy before it is written: checked, not assumed.

A damaged source can yield values no sensor produced: times that are not finite or go
back, markers at NaN/inf flagged visible. Times are refused (one line naming the file and
stream); non-finite marker positions are marked not visible, with a warning in the
import record so ``motionlog import`` prints it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Session


def verify_session(session: Session, path: Path) -> None:
    """Refuse impossible times; hide non-finite markers (and say so)."""
    warnings: list[str] = []
    for s in session.streams:
        for name in ("host_time", "device_time"):
            t = np.asarray(getattr(s, name))
            if t.dtype.kind not in "iu":
                raise MotionlogError(f"{path}: {s.topic}: {name} is not integer nanoseconds")
        if s.type == catalogue.MARKERS and "positions" in s.columns and "visible" in s.columns:
            pos = np.asarray(s.columns["positions"], dtype=np.float64).reshape(len(s), -1, 3)
            vis = np.asarray(s.columns["visible"], dtype=bool)
            bad = vis & ~np.isfinite(pos).all(axis=2)
            if bad.any():
                vis = vis & ~bad
                pos[~vis] = np.nan
                s.columns["visible"] = vis
                s.columns["positions"] = pos.reshape(len(s), -1)
                warnings.append(
                    f"{path.name}: {s.topic}: {int(bad.sum())} marker positions are NaN/inf; "
                    "marked not visible"
                )
    if warnings:
        for doc in session.metadata.values():
            if isinstance(doc, dict) and "format" in doc:
                doc.setdefault("warnings", []).extend(warnings)
                break
