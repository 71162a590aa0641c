"""Simulated-rig generation speed: seconds to generate a session, ms to render a video frame.

Prints figures (no pass/fail). ``--json`` prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import time

from motionlog.capture.sim import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=600.0, help="session length, s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--frames", type=int, default=300, help="video frames to render")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    simulate(5.0, args.seed, video=True)  # warm up: imports, caches
    t0 = time.perf_counter()
    plain = simulate(args.duration, args.seed, video=False)
    gen_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = simulate(args.duration, args.seed, video=True)
    gen_video = time.perf_counter() - t0
    cam = next(st for st in full.streams if st.render is not None)
    n = min(args.frames, len(cam))
    step = max(1, len(cam) // n)
    t0 = time.perf_counter()
    size = 0
    for i in range(0, step * n, step):
        size += len(cam.render(i)["data"])
    render_ms = (time.perf_counter() - t0) / n * 1e3
    samples = sum(len(st) for st in plain.streams)
    figures = {
        "duration_s": args.duration,
        "samples_without_video": samples,
        "generate_s_without_video": round(gen_plain, 3),
        "generate_s_with_video": round(gen_video, 3),
        "realtime_factor_without_video": round(args.duration / gen_plain, 1),
        "video_frames": len(cam),
        "render_ms_per_frame": round(render_ms, 3),
        "jpeg_bytes_per_frame": size // n,
        "all_frames_render_s": round(render_ms * len(cam) / 1e3, 2),
    }
    for k, v in figures.items():
        print(f"{k:32s} {v}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
