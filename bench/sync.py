"""Clock sync accuracy: foot stamps vs host-time regression alone, against simulator truth.

For each seed a simulated session (default 10 minutes, no video) is synchronised twice in
memory: with stamp detection (the default), and with host receive times only (the LSL-style
baseline: lower envelope + robust line per device, no events). For every device whose clock
the stamps can reach (the insoles: own clocks, off the mocap/IMU sync line) the error of the
fitted mapping against the true clock is taken at the start and at the end of the session.
Printed side by side: median and max over seeds and devices, and the ratio baseline/stamps.
Also in the same run: stamps without the heel-strike refinement (``SyncOptions(gait=False)``),
and one insole per seed stripped of its stamps (host time vs heel strikes with the detector
delay calibrated on the other insole).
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
    gait=False,
    detectors={t: NoStamps() for t in (catalogue.INSOLE, catalogue.IMU, catalogue.MARKERS)},
)
NO_GAIT = SyncOptions(gait=False)


def one_seed(seed: int, seconds: float) -> dict:
    session = simulate(seconds, seed, video=False)
    truth = session.metadata["motionlog.truth"]
    streams = streams_from_session(session)
    spans = device_spans(streams)
    t0 = time.perf_counter()
    stamped = synchronize(streams, session.rig())
    wall = time.perf_counter() - t0
    host = synchronize(streams, session.rig(), HOST_ONLY)
    t0 = time.perf_counter()
    no_gait = synchronize(streams, session.rig(), NO_GAIT)
    wall_no_gait = time.perf_counter() - t0
    e_st = errors_vs_truth(stamped, truth, spans)["per_device"]
    e_host = errors_vs_truth(host, truth, spans)["per_device"]
    e_ng = errors_vs_truth(no_gait, truth, spans)["per_device"]
    out = {"seed": seed, "sync_s": wall, "sync_no_gait_s": wall_no_gait, "devices": {}}
    for dev, e in e_st.items():
        if dev not in e_host or stamped.devices[dev].group == stamped.reference:
            continue
        out["devices"][dev] = {
            "method": stamped.devices[dev].method,
            "stamps": stamped.devices[dev].matched,
            "gait_events": (stamped.devices[dev].gait or {}).get("events", 0),
            "stamps_start_ms": e["start_ms"],
            "stamps_end_ms": e["end_ms"],
            "no_gait_start_ms": e_ng[dev]["start_ms"],
            "no_gait_end_ms": e_ng[dev]["end_ms"],
            "host_start_ms": e_host[dev]["start_ms"],
            "host_end_ms": e_host[dev]["end_ms"],
        }
    # one insole without stamps (alternating feet over seeds)
    bare = ("left_insole", "right_insole")[seed % 2]
    strip = {bare: NoStamps()}
    e_b = errors_vs_truth(
        synchronize(streams, session.rig(), SyncOptions(detectors=strip)), truth, spans
    )
    e_bh = errors_vs_truth(
        synchronize(streams, session.rig(), SyncOptions(gait=False, detectors=strip)), truth, spans
    )
    out["no_stamps"] = {
        "device": bare,
        "method": e_b["per_device"][bare]["method"],
        "gait_ms": e_b["per_device"][bare]["max_abs_error_ms"],
        "host_ms": e_bh["per_device"][bare]["max_abs_error_ms"],
    }
    return out


def _summary(values: list[float]) -> dict:
    v = np.asarray(values, dtype=np.float64)
    return {"median_ms": float(np.median(v)), "max_ms": float(v.max()), "n": len(v)}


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
        "stamps_no_gait": {"start": stat("no_gait_start_ms"), "end": stat("no_gait_end_ms")},
        "gait_events_median": float(np.median([d["gait_events"] for d in rows])),
        "one_insole_without_stamps": {
            "heel_strikes": _summary([r["no_stamps"]["gait_ms"] for r in runs]),
            "host_time": _summary([r["no_stamps"]["host_ms"] for r in runs]),
            "methods": sorted({r["no_stamps"]["method"] for r in runs}),
        },
        "sync_s_per_session": float(np.median([r["sync_s"] for r in runs])),
        "sync_no_gait_s_per_session": float(np.median([r["sync_no_gait_s"] for r in runs])),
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
    ng = result["stamps_no_gait"]
    print(
        "  stamps without the heel-strike refinement: start median/max "
        f"{ng['start']['median_ms']:.3f}/{ng['start']['max_ms']:.3f} ms, end "
        f"{ng['end']['median_ms']:.3f}/{ng['end']['max_ms']:.3f} ms "
        f"(heel strikes paired per insole: median {result['gait_events_median']:.0f})"
    )
    ns = result["one_insole_without_stamps"]
    print(
        "one insole without stamps, max error: heel strikes (delay calibrated on the other) "
        f"median {ns['heel_strikes']['median_ms']:.3f} / max {ns['heel_strikes']['max_ms']:.3f} ms"
        f" vs host time median {ns['host_time']['median_ms']:.3f} / "
        f"max {ns['host_time']['max_ms']:.3f} ms"
    )
    print(
        f"sync (detect + match + fit) per session: {result['sync_s_per_session']:.2f} s "
        f"({result['sync_no_gait_s_per_session']:.2f} s without heel strikes)"
    )
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
