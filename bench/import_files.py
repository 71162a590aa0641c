"""Import figures: the shared real files end to end, vectorized BVH forward kinematics vs a
per-frame loop, and XDF host times vs pyxdf's own clock synchronisation.

1. Per shared file: parse + write seconds, messages, messages/s.
2. BVH FK over all frames (numpy over frames) vs the same FK one frame at a time, ratio
   measured in this run, and the largest difference between them.
3. clock_resets.xdf: largest |host time - pyxdf synchronised time| per stream.

    python bench/import_files.py [--data ../shared/data] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from motionlog.capture.importers import import_files
from motionlog.capture.importers.bvh import BvhMotion, forward_kinematics, parse_bvh
from motionlog.capture.importers.common import write_session

FILES = [
    "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh",
    "c3d/markers_analogs.c3d",
    "c3d/markers.trc",
    "xdf/clock_resets.xdf",
    "xdf/minimal.xdf",
    "xdf/empty_streams.xdf",
]


def bench_files(data: Path, repeat: int) -> dict[str, dict[str, float]]:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rel in FILES:
            best, count = np.inf, 0
            for _ in range(repeat):
                t = time.perf_counter()
                count = write_session(import_files([data / rel]), Path(tmp) / "x.mcap")
                best = min(best, time.perf_counter() - t)
            out[rel] = {"seconds": best, "messages": count, "messages_per_s": count / best}
    return out


def fk_per_frame(bvh: BvhMotion) -> np.ndarray:
    """The baseline: forward kinematics one frame at a time (same maths)."""
    frames = []
    for row in bvh.values:
        one = BvhMotion(bvh.joints, bvh.frame_time, row[None, :], "")
        frames.append(forward_kinematics(one)[0])
    return np.stack(frames)


def bench_fk(path: Path, repeat: int) -> dict[str, float]:
    bvh = parse_bvh(path)
    vec = loop = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        a = forward_kinematics(bvh)
        vec = min(vec, time.perf_counter() - t)
        t = time.perf_counter()
        b = fk_per_frame(bvh)
        loop = min(loop, time.perf_counter() - t)
    return {
        "frames": len(bvh.values),
        "joints": len(bvh.joints),
        "vectorized_ms": vec * 1e3,
        "per_frame_ms": loop * 1e3,
        "speedup": loop / vec,
        "max_abs_diff": float(np.abs(a - b).max()),
    }


def bench_xdf(path: Path) -> dict[str, float]:
    import pyxdf

    synced, _ = pyxdf.load_xdf(str(path), synchronize_clocks=True, dejitter_timestamps=False)
    session = import_files([path])
    out = {}
    for s in synced:
        name = s["info"]["name"][0]
        mine = next(st for st in session.streams if st.topic.endswith(name.lower()))
        out[name] = float(np.abs(mine.host_time * 1e-9 - s["time_stamps"]).max() * 1e3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared/data"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    data = Path(args.data)
    result = {
        "files": bench_files(data, args.repeat),
        "bvh_fk": bench_fk(data / FILES[0], args.repeat),
        "xdf_host_vs_pyxdf_ms": bench_xdf(data / "xdf/clock_resets.xdf"),
    }
    for rel, r in result["files"].items():
        print(f"{rel:40s} {r['messages']:7d} msgs  {r['seconds']*1e3:8.1f} ms  "
              f"{r['messages_per_s']:9.0f} msg/s")  # fmt: skip
    fk = result["bvh_fk"]
    print(f"BVH FK {fk['frames']} frames x {fk['joints']} joints: vectorized "
          f"{fk['vectorized_ms']:.1f} ms, per frame {fk['per_frame_ms']:.1f} ms "
          f"({fk['speedup']:.0f}x), max diff {fk['max_abs_diff']:.1e}")  # fmt: skip
    for name, ms in result["xdf_host_vs_pyxdf_ms"].items():
        print(f"XDF {name}: host time vs pyxdf sync, max {ms:.3f} ms")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
