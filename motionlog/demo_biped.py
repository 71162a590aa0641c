"""The demo's biped stage (issue 13): ``robot.biped_sim`` on the session's joint angles.

With a leg joint-angle channel in the replayed log (``/gait/joint_angles_mocap`` from the
marker joint-angle processor, or ``/synth/joint_states`` from the learned decoder), the
biped runs in-process over the derived log and its channels are added to it (the view then
shows the robot beside the subject). Without one, the biped walks a mode II gait fitted on
the session (``motionlog sim``) into ``robot.mcap`` (its own view, ``robot.rrd``).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

REFERENCES = ("/gait/joint_angles_mocap", "/synth/joint_states")


def biped_stage(derived: Path, synced: Path, out_dir: Path, duration: float) -> Path | None:
    """Run the biped; returns an extra log to view (mode II) or None (added to ``derived``)."""
    from motionlog.processors.runtime import run_log
    from motionlog.schemas.log import LogReader

    with LogReader(derived) as log:
        ref = next((t for t in REFERENCES if t in log.topics), None)
    t0 = time.perf_counter()
    if ref is not None:
        tmp = derived.with_name(derived.stem + ".robot.mcap")
        res = run_log(derived, [("robot.biped_sim", {"reference": ref})], out=tmp)
        os.replace(tmp, derived)
        err = res.columns("/robot/tracking_error")["values"]
        _summary(f"robot.biped_sim on {ref}", err, time.perf_counter() - t0)
        return None
    from motionlog.cmd_sim import run as sim

    robot = out_dir / "robot.mcap"
    print(f"no joint-angle reference in {derived.name} ({', '.join(REFERENCES)}): mode II, "
          f"a gait fitted on {synced.name} at T = 1.0 s -> {robot}")  # fmt: skip
    args = argparse.Namespace(speed=None, period=1.0, duration=min(duration, 30.0),
                              reference=synced, reference_topic=None, controller="ours",
                              output=robot)  # fmt: skip
    sim(args)
    return robot


def _summary(what: str, err, wall_s: float) -> None:
    import numpy as np

    err = np.degrees(np.abs(np.asarray(err, dtype=float)[:, :4])).mean(axis=0)
    print(f"{what}: joint MAE " + ", ".join(f"{v:.2f}" for v in err) + f" deg in {wall_s:.1f} s")
