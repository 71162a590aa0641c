"""Clock sync accuracy: foot stamps vs host-time regression alone, against simulator truth.

For each seed a simulated session (default 10 minutes, no video) is synchronised twice in
memory: with stamp detection (the default), and with host receive times only (the LSL-style
baseline: lower envelope + robust line per device, no events). For every device whose clock
the stamps can reach (the insoles: own clocks, off the mocap/IMU sync line) the error of the
fitted mapping against the true clock is taken at the start and at the end of the session.
Printed side by side: median and max over seeds and devices, and the ratio baseline/stamps.
Also: the cost of rewriting ``header.stamp`` by patching 8 CDR bytes vs decode + encode.

    python bench/sync.py [--seeds 20] [--minutes 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from motionlog.capture.sim import simulate
from motionlog.capture.sync.rewrite import patch_stamp, rewrite_stamp_by_codec
from motionlog.capture.sync.session import (
    METHOD_HOST,
    SyncOptions,
    device_spans,
    streams_from_session,
    synchronize,
)
from motionlog.capture.sync.session import truth_errors as errors_vs_truth
from motionlog.capture.sync.stamps import StampDetections
from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.types import encode


class NoStamps:
    """A detector that finds nothing: what sync does from host receive times alone."""

    def detect(self, time_ns, columns) -> StampDetections:
        return StampDetections()


HOST_ONLY = SyncOptions(
    detectors={t: NoStamps() for t in (catalogue.INSOLE, catalogue.IMU, catalogue.MARKERS)}
)


def one_seed(seed: int, seconds: float) -> dict:
    session = simulate(seconds, seed, video=False)
    truth = session.metadata["motionlog.truth"]
    streams = streams_from_session(session)
    spans = device_spans(streams)
    t0 = time.perf_counter()
    stamped = synchronize(streams, session.rig())
    wall = time.perf_counter() - t0
    host = synchronize(streams, session.rig(), HOST_ONLY)
    e_st = errors_vs_truth(stamped, truth, spans)["per_device"]
    e_host = errors_vs_truth(host, truth, spans)["per_device"]
    out = {"seed": seed, "sync_s": wall, "devices": {}}
    for dev, e in e_st.items():
        if dev not in e_host or stamped.devices[dev].group == stamped.reference:
            continue
        out["devices"][dev] = {
            "method": stamped.devices[dev].method,
            "stamps": stamped.devices[dev].matched,
            "stamps_start_ms": e["start_ms"],
            "stamps_end_ms": e["end_ms"],
            "host_start_ms": e_host[dev]["start_ms"],
            "host_end_ms": e_host[dev]["end_ms"],
        }
    return out


def stamp_rewrite_cost(n: int = 20000) -> dict:
    """µs per message to rewrite header.stamp: patch 8 bytes vs decode + encode (Imu)."""
    msg = build(catalogue.IMU, {"stamp": 123, "linear_acceleration": (0.0, 0.0, 9.81)})
    data = encode(msg, catalogue.IMU)
    t = time.perf_counter()
    for k in range(n):
        patch_stamp(data, k)
    patch_us = (time.perf_counter() - t) / n * 1e6
    t = time.perf_counter()
    for k in range(n // 10):
        rewrite_stamp_by_codec(data, catalogue.IMU, k)
    codec_us = (time.perf_counter() - t) / (n // 10) * 1e6
    return {"patch_us": patch_us, "codec_us": codec_us, "speedup": codec_us / patch_us}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    runs = [
        one_seed(s, args.minutes * 60) for s in range(args.first_seed, args.first_seed + args.seeds)
    ]
    every = [d for r in runs for d in r["devices"].values()]
    rows = [d for d in every if d["method"] != METHOD_HOST]  # clocks the stamps reached
    no_stamp = [d for d in every if d["method"] == METHOD_HOST]  # gloves (no video here)

    def stat(key: str, rows_=rows) -> dict:
        v = np.array([d[key] for d in rows_])
        return {"median_ms": float(np.median(v)), "max_ms": float(v.max())} if len(v) else {}

    result = {
        "seeds": args.seeds,
        "minutes": args.minutes,
        "devices_compared": len(rows),
        "stamps": {"start": stat("stamps_start_ms"), "end": stat("stamps_end_ms")},
        "host_time": {"start": stat("host_start_ms"), "end": stat("host_end_ms")},
        "devices_without_stamps": len(no_stamp),
        "without_stamps_host_time": {
            "start": stat("host_start_ms", no_stamp),
            "end": stat("host_end_ms", no_stamp),
        },
        "sync_s_per_session": float(np.median([r["sync_s"] for r in runs])),
        "stamp_rewrite": stamp_rewrite_cost(),
    }
    worst_st = max(result["stamps"]["start"]["max_ms"], result["stamps"]["end"]["max_ms"])
    worst_host = max(result["host_time"]["start"]["max_ms"], result["host_time"]["end"]["max_ms"])
    med_st = max(result["stamps"]["start"]["median_ms"], result["stamps"]["end"]["median_ms"])
    med_host = max(
        result["host_time"]["start"]["median_ms"], result["host_time"]["end"]["median_ms"]
    )
    result["ratio_max"] = worst_host / worst_st
    result["ratio_median"] = med_host / med_st
    result["goal_max_below_1ms"] = worst_st < 1.0
    result["goal_5x_better"] = result["ratio_max"] >= 5 and result["ratio_median"] >= 5

    print(
        f"clock error vs truth, {args.seeds} seeds x {args.minutes:g} min, "
        f"{len(rows)} device clocks reached by stamps (off the reference sync group)"
    )
    print(f"{'':22}{'stamps':>22}{'host time alone':>22}")
    for when in ("start", "end"):
        for k in ("median_ms", "max_ms"):
            print(
                f"  {when + ' ' + k[:-3]:<20}{result['stamps'][when][k]:>19.3f} ms"
                f"{result['host_time'][when][k]:>19.3f} ms"
            )
    print(
        f"  ratio host/stamps: median {result['ratio_median']:.1f}x, max {result['ratio_max']:.1f}x"
    )
    if no_stamp:
        w = result["without_stamps_host_time"]
        print(
            f"  {len(no_stamp)} clocks without stamps (the gloves; host time only): "
            f"max {max(w['start']['max_ms'], w['end']['max_ms']):.3f} ms"
        )
    rw = result["stamp_rewrite"]
    print(
        f"header.stamp rewrite: patch {rw['patch_us']:.2f} us vs decode+encode "
        f"{rw['codec_us']:.2f} us per Imu ({rw['speedup']:.0f}x)"
    )
    print(f"sync (detect + match + fit) per session: {result['sync_s_per_session']:.2f} s")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
