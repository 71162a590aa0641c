"""Putting every device of a session on one clock: detection, matching, fitting, checks.

The unit of a clock is a *clock group*: the devices of one declared hardware sync group, or
a single device. Per group the pipeline is

1. host-time regression (device time -> host receive time, lower envelope + Huber line);
   composed with the inverse of the reference group's, it is the coarse model;
2. stamps detected per stream (plus manual stamps), mapped through the coarse model and
   matched against the reference group's stamps;
3. a robust line (offset + drift) through the matched pairs; with too few pairs for a drift
   the stamps give the offset and host time the drift; with none, host time alone.

:func:`synchronize` works on :class:`StreamTimes` (from a file or straight from a simulated
``Session``); :mod:`.rewrite` applies the result to a file.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .clock import NS, ClockModel, fit_host_time, huber_line
from .gait_refine import refine_with_gait
from .matching import match_stamps
from .records import (  # noqa: F401 - the shared records, re-exported for callers
    CLUSTER_NS,
    MERGE_KINDS,
    METHOD_GAIT_DRIFT,
    METHOD_GAIT_OFFSET,
    METHOD_HOST,
    METHOD_REFERENCE,
    METHOD_STAMP_OFFSET,
    METHOD_STAMPS,
    UNMATCHED,
    DeviceSync,
    StampRecord,
    StreamTimes,
    SyncOptions,
    SyncResult,
)
from .stamps import StampDetections, detector_for


def rig_groups(rig: Mapping[str, Any] | None, streams: Iterable[StreamTimes]) -> dict[str, str]:
    """Device -> clock group: its declared sync group, else the device itself."""
    groups: dict[str, str] = {}
    devices = (rig or {}).get("devices", {})
    for name, dev in devices.items():
        groups[name] = dev.get("sync_group") or name
    for s in streams:
        if s.device is not None and s.device not in groups:
            groups[s.device] = s.device
    return groups


def default_reference(rig: Mapping[str, Any] | None, groups: Mapping[str, str]) -> str:
    """The mocap/IMU hardware-sync group if declared; else the group of the first mocap or
    IMU device; else the first group."""
    devices = (rig or {}).get("devices", {})
    for kind in MERGE_KINDS:
        for dev in devices.values():
            if dev.get("kind") == kind and dev.get("sync_group"):
                return dev["sync_group"]
    for kind in MERGE_KINDS:
        for name, dev in devices.items():
            if dev.get("kind") == kind and name in groups:
                return groups[name]
    if not groups:
        raise MotionlogError("no device streams to synchronise")
    return sorted(set(groups.values()))[0]


def _resolve_reference(options: SyncOptions, rig, groups: Mapping[str, str]) -> str:
    ref = options.reference
    if ref is None:
        return default_reference(rig, groups)
    if ref in groups.values():
        return ref
    if ref in groups:
        return groups[ref]
    raise MotionlogError(f"--reference {ref}: no such device or sync group")


def _detect(streams: list[StreamTimes], options: SyncOptions) -> dict[str, StampDetections]:
    per_device: dict[str, list[StampDetections]] = {}
    for s in streams:
        if s.device is None or s.columns is None:
            continue
        det = options.detectors.get(s.device) or options.detectors.get(s.type)
        det = det or detector_for(s.type)
        if det is None:
            continue
        found = det.detect(s.device_time, s.columns)
        ok = found.confidence >= options.min_confidence
        per_device.setdefault(s.device, []).append(
            StampDetections(found.time_ns[ok], found.confidence[ok])
        )
    for dev, times in options.manual_stamps.items():
        t = np.asarray(sorted(times), dtype=np.int64)
        per_device.setdefault(dev, []).append(StampDetections(t, np.ones(len(t))))
    return {d: StampDetections.merge(p, CLUSTER_NS) for d, p in per_device.items()}


# Which detector of a hardware-sync group times a stamp best, first: markers see the foot
# stop at the floor directly (sub-millisecond at 120 Hz); insoles and IMUs see it through a
# compliant sole or an anti-alias filter. Lower rank = trusted more.
TIMING_RANK = {"manual": 0, "mocap": 1, "insole": 2, "imu": 3}


def _reference_stamps(
    members: list[tuple[str, StampDetections]],
    ranks: Mapping[str, int],
    options: SyncOptions,
    warnings: list[str],
) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
    """Physical stamps of the reference group (one clock, several detectors).

    Detections closer than 0.1 s are one stamp. The best-ranked detector with stamps is the
    anchor; every other detector's constant bias against it is measured on the stamps both
    saw (possible because they share a clock) and removed; a stamp's time is the anchor's
    where it saw the stamp, else the median of the bias-corrected others. Returns the stamp
    times and, per member in order, each detection's stamp index.
    """
    sizes = [len(d) for _, d in members]
    if sum(sizes) == 0:
        return np.zeros(0, np.int64), [(n, np.zeros(0, int)) for n, _ in members]
    t = np.concatenate([d.time_ns for _, d in members])
    owner = np.concatenate([np.full(n, k) for k, n in enumerate(sizes)])
    order = np.argsort(t, kind="stable")
    new = np.ones(len(t), bool)
    new[1:] = np.diff(t[order]) > CLUSTER_NS
    cluster = np.empty(len(t), int)
    cluster[order] = np.cumsum(new) - 1
    n_cl = int(cluster.max()) + 1
    origin = int(t.min())
    rel = (t - origin).astype(np.float64)
    # per member, its detection time in each cluster (NaN: not seen)
    at = np.full((len(members), n_cl), np.nan)
    at[owner, cluster] = rel
    present = [k for k, n in enumerate(sizes) if n]
    anchor = min(present, key=lambda k: (ranks.get(members[k][0], 9), -sizes[k]))
    bias = np.zeros(len(members))
    for k in present:
        both = np.isfinite(at[k]) & np.isfinite(at[anchor])
        if k != anchor and sizes[k] >= 2 and both.sum() < 0.5 * sizes[k]:
            warnings.append(
                f"{members[k][0]}: only {int(both.sum())} of its {sizes[k]} stamps line up "
                f"with {members[anchor][0]} although both are declared on one sync group "
                "(is the hardware sync declaration right?)"
            )
        if k != anchor and both.sum() >= 2:
            bias[k] = float(np.median(at[k, both] - at[anchor, both]))
            if abs(bias[k]) > options.contradiction_s * NS:
                warnings.append(
                    f"{members[k][0]}: its stamps are {bias[k] / 1e6:+.1f} ms off "
                    f"{members[anchor][0]} on the same sync group (detector delay, or the "
                    "hardware sync declaration is wrong); corrected"
                )
    corrected = at - bias[:, None]
    times = np.where(
        np.isfinite(corrected[anchor]),
        corrected[anchor],
        np.nanmedian(np.where(np.isfinite(corrected), corrected, np.nan), axis=0)
        if len(members) > 1
        else corrected[anchor],
    )
    stamp_times = origin + np.rint(times).astype(np.int64)
    bounds = np.cumsum([0, *sizes])
    return stamp_times, [
        (n, cluster[bounds[k] : bounds[k + 1]]) for k, (n, _) in enumerate(members)
    ]


def _timing_ranks(rig, streams: list[StreamTimes], options: SyncOptions) -> dict[str, int]:
    """Device -> TIMING_RANK from its kind (rig) or the message type of its streams."""
    from motionlog.schemas import catalogue

    by_type = {catalogue.MARKERS: "mocap", catalogue.INSOLE: "insole", catalogue.IMU: "imu"}
    kinds = {n: d.get("kind") for n, d in ((rig or {}).get("devices") or {}).items()}
    ranks: dict[str, int] = {}
    for s in streams:
        if s.device is None:
            continue
        kind = kinds.get(s.device) or by_type.get(s.type)
        rank = TIMING_RANK.get(kind or "", 9)
        if s.device in options.manual_stamps:
            rank = TIMING_RANK["manual"]
        ranks[s.device] = min(rank, ranks.get(s.device, 9))
    return ranks


def _host_models(
    streams: list[StreamTimes], groups: Mapping[str, str], window_s: float
) -> dict[str, ClockModel]:
    pooled: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for s in streams:
        if s.device is None or len(s.device_time) == 0:
            continue
        dts, hts = pooled.setdefault(groups[s.device], ([], []))
        dts.append(np.asarray(s.device_time, np.int64))
        hts.append(np.asarray(s.host_time, np.int64))
    models = {}
    for g, (dts, hts) in pooled.items():
        d, h = np.concatenate(dts), np.concatenate(hts)
        if len(d) >= 2:
            models[g] = fit_host_time(d, h, window_s=window_s)[0]
    return models


def synchronize(
    streams: list[StreamTimes],
    rig: Mapping[str, Any] | None = None,
    options: SyncOptions | None = None,
) -> SyncResult:
    """Clock models for every device of ``streams`` (see the module docstring)."""
    options = options or SyncOptions()
    groups = rig_groups(rig, streams)
    for dev in options.manual_stamps:
        if dev not in groups:
            raise MotionlogError(f"manual stamp for unknown device {dev!r}")
    ref = _resolve_reference(options, rig, groups)
    host = _host_models(streams, groups, options.host_window_s)
    if ref not in host:
        with_host = sorted(host)
        if not with_host:
            raise MotionlogError("no stream has two or more samples: no clock can be fitted")
        ref = with_host[0]
    warnings: list[str] = []
    detections = _detect(streams, options)
    seen = {s.device for s in streams if s.device is not None}
    members: dict[str, list[str]] = {}
    for dev in sorted(seen):
        members.setdefault(groups[dev], []).append(dev)

    ranks = _timing_ranks(rig, streams, options)
    ref_members = [(d, detections.get(d, StampDetections())) for d in members.get(ref, [])]
    ref_times, ref_clusters = _reference_stamps(ref_members, ranks, options, warnings)
    ref_inv = host[ref].inverse()
    result_devices: dict[str, DeviceSync] = {}
    records: list[StampRecord] = []
    uncertainty: dict[str, float] = {}

    pivot_of = {d: lo for d, (lo, _hi) in device_spans(streams).items()}

    # the reference group: identity
    ident_notes = [] if len(ref_times) else ["reference group: no stamps detected"]
    for dev, cl in ref_clusters:
        det = detections.get(dev, StampDetections())
        model = ClockModel(pivot_of.get(dev, 0), 0.0, 0.0, METHOD_REFERENCE)
        result_devices[dev] = DeviceSync(
            dev, ref, model, METHOD_REFERENCE, len(det), len(det), uncertainty_ns=0.0
        )
        result_devices[dev].notes.extend(ident_notes)
        for t, c, k in zip(det.time_ns, det.confidence, cl, strict=True):
            records.append(StampRecord(dev, int(t), int(t), int(k), float(c)))
    if not len(ref_times):
        warnings.append(
            f"reference {ref}: no stamps detected; every device falls back to host time"
        )

    for g, devs in sorted(members.items()):
        if g == ref:
            continue
        if g not in host:
            for dev in devs:
                warnings.append(
                    f"{dev}: fewer than two samples, no clock model; log time mapped through "
                    "the reference's host time, payload unchanged"
                )
            continue
        coarse = host[g].then(ref_inv)
        fit = _fit_group(g, devs, coarse, detections, ref_times, options, warnings, uncertainty)
        for dev in devs:
            model, method, notes, matched, idx = fit[dev]
            det = detections.get(dev, StampDetections())
            piv = pivot_of.get(dev, model.pivot_ns)
            model = ClockModel(
                piv,
                model.offset_ns + model.drift * (piv - model.pivot_ns),
                model.drift,
                method,
                model.residuals_ns,
            )
            ds = DeviceSync(dev, g, model, method, len(det), matched, notes, uncertainty.get(g))
            result_devices[dev] = ds
            shared = model.to_shared(det.time_ns) if len(det) else np.zeros(0, np.int64)
            for t, s_t, c, k in zip(det.time_ns, shared, det.confidence, idx, strict=True):
                records.append(StampRecord(dev, int(t), int(s_t), int(k), float(c)))
    if options.gait:
        refine_with_gait(streams, result_devices, records, ref, host, options, warnings)
    records.sort(key=lambda r: (r.shared_time, r.device))
    return SyncResult(ref, result_devices, records, host, warnings)


def _fit_group(
    group: str,
    devs: list[str],
    coarse: ClockModel,
    detections: Mapping[str, StampDetections],
    ref_times: np.ndarray,
    options: SyncOptions,
    warnings: list[str],
    uncertainty: dict[str, float],
) -> dict[str, tuple[ClockModel, str, list[str], int, np.ndarray]]:
    """One model for all devices of a clock group from their pooled matched stamps."""
    pairs_dev, pairs_ref, pairs_w, pairs_owner, pairs_k = [], [], [], [], []
    index: dict[str, np.ndarray] = {}
    notes: dict[str, list[str]] = {d: [] for d in devs}
    for dev in devs:
        det = detections.get(dev, StampDetections())
        index[dev] = np.full(len(det), UNMATCHED, dtype=np.int64)
        if not len(det):
            notes[dev].append("no stamp detected")
            continue
        if not len(ref_times):
            continue
        m = match_stamps(
            ref_times,
            coarse.to_shared(det.time_ns),
            tolerance_s=options.match_tolerance_s,
            max_offset_s=options.max_offset_s,
        )
        if m.ambiguous:
            notes[dev].append("stamp matching ambiguous (periodic stamps?); took the nearest")
        if not len(m.device_index):
            notes[dev].append(f"{len(det)} stamps detected, none matched the reference")
            continue
        index[dev][m.device_index] = m.reference_index
        pairs_dev.append(det.time_ns[m.device_index])
        pairs_ref.append(ref_times[m.reference_index])
        pairs_w.append(det.confidence[m.device_index])
        pairs_owner.extend([dev] * len(m.device_index))
        pairs_k.append(m.device_index)
    out: dict[str, tuple[ClockModel, str, list[str], int, np.ndarray]] = {}
    if not pairs_dev:
        for dev in devs:
            notes[dev].append("host-time regression only")
            warnings.append(f"{dev}: no matched stamps; clock from host receive times only")
            out[dev] = (coarse, METHOD_HOST, notes[dev], 0, index[dev])
        return out
    d = np.concatenate(pairs_dev)
    r = np.concatenate(pairs_ref)
    w = np.concatenate(pairs_w)
    owner = np.asarray(pairs_owner)
    det_k = np.concatenate(pairs_k)
    pivot = coarse.pivot_ns
    x = (d - pivot).astype(np.float64)
    y = (r - d).astype(np.float64)  # shared - device
    keep = np.ones(len(x), bool)
    span = float(np.ptp(x)) / NS if len(x) else 0.0
    drift_ok = len(x) >= options.min_pairs_for_drift and span >= options.min_span_for_drift_s
    # host time knows the drift too (from every sample, not a handful of stamps): a prior
    sigma_host = max(coarse.drift_sigma, options.host_drift_floor_ppm * 1e-6)
    for _ in range(3):
        if drift_ok and keep.sum() >= options.min_pairs_for_drift:
            r0 = y[keep] - np.median(y[keep])
            sigma_stamp = max(1.4826 * float(np.median(np.abs(r0 - np.median(r0)))), 3e5)
            if keep.sum() >= 3:
                c0_, c1_ = huber_line(x[keep], y[keep], options.fit_delta_s * NS, w[keep])
                rr = y[keep] - (c0_ + c1_ * x[keep])
                sigma_stamp = max(1.4826 * float(np.median(np.abs(rr))), 3e5)
            ratio = float(np.mean(w[keep])) * (sigma_stamp / sigma_host) ** 2
            c0, c1 = huber_line(
                x[keep],
                y[keep],
                options.fit_delta_s * NS,
                w[keep],
                slope_prior=(coarse.drift, ratio),
            )
        else:
            c1 = coarse.drift
            c0 = float(np.median(y[keep] - c1 * x[keep]))
        resid = y - (c0 + c1 * x)
        sigma = 1.4826 * float(np.median(np.abs(resid[keep] - np.median(resid[keep]))))
        new_keep = np.abs(resid) <= max(options.outlier_s * NS, 3.5 * sigma)
        if new_keep.sum() == 0 or (new_keep == keep).all():
            keep = new_keep if new_keep.sum() else keep
            break
        keep = new_keep
    if drift_ok and keep.sum() >= options.min_pairs_for_drift:
        method = METHOD_STAMPS
    else:
        method = METHOD_STAMP_OFFSET
        c1 = coarse.drift
        c0 = float(np.median(y[keep] - c1 * x[keep]))
        why = (
            f"{int(keep.sum())} matched stamps over {span:.1f} s: too few for a drift; "
            "offset from stamps, drift from host time"
        )
        warnings.append(f"{group}: {why}")
        for dev in devs:
            notes[dev].append(why)
    resid = y - (c0 + c1 * x)
    host_gap = c0 - coarse.offset_ns
    if abs(host_gap) > options.host_disagreement_s * NS:
        warnings.append(
            f"{group}: stamps put its clock {host_gap / NS:+.3f} s away from what host receive "
            "times say (a host clock jump or a stalled link?); the stamps were used"
        )
    dropped = int((~keep).sum())
    if dropped:
        warnings.append(f"{group}: {dropped} matched stamps dropped as outliers")
    _check_group_agreement(group, devs, owner, resid, keep, options, warnings)
    for dev in devs:
        mine = owner == dev
        idx = index[dev]
        idx[det_k[mine & ~keep]] = UNMATCHED  # outliers lose their match
        dev_model = ClockModel(pivot, c0, c1, method, tuple(resid[mine & keep].tolist()))
        out[dev] = (dev_model, method, notes[dev], int((mine & keep).sum()), idx)
    # scatter of the kept stamps (never trusted below the floor: a handful of stamps
    # under-estimates it), over the square root of their number
    n = int(keep.sum())
    scatter = 1.4826 * float(np.median(np.abs(resid[keep]))) if n >= 3 else 0.0
    uncertainty[group] = max(scatter, options.stamp_sigma_floor_s * NS) / np.sqrt(max(n, 1))
    return out


def _check_group_agreement(group, devs, owner, resid, keep, options, warnings) -> None:
    if len(devs) < 2:
        return
    meds = {}
    for dev in devs:
        sel = (owner == dev) & keep
        if sel.sum() >= 2:
            meds[dev] = float(np.median(resid[sel]))
    if len(meds) >= 2:
        spread = max(meds.values()) - min(meds.values())
        if spread > options.contradiction_s * NS:
            detail = ", ".join(f"{k} {v / 1e6:+.1f} ms" for k, v in sorted(meds.items()))
            warnings.append(f"{group}: devices disagree on the shared clock ({detail})")


def truth_errors(
    result: SyncResult,
    truth: Mapping[str, Any],
    spans: Mapping[str, tuple[int, int]],
) -> dict[str, Any] | None:
    """Largest error of each fitted model against the simulator's true clocks (ms).

    ``truth["clocks"][device] = {offset_ns, drift_ppm}`` with device = (1 + drift) * t_true
    + offset; ``spans[device]`` = (first, last) device time of the device. The error is
    evaluated at both ends of the span (both maps are affine, so the maximum is there).
    """
    clocks = truth.get("clocks") if truth else None
    if not clocks:
        return None
    ref_devs = [d for d, s in result.devices.items() if s.group == result.reference]
    ref_dev = next((d for d in ref_devs if d in clocks), None)
    if ref_dev is None:
        return None
    rc = clocks[ref_dev]
    per_device = {}
    for dev, ds in result.devices.items():
        if dev not in clocks or dev not in spans:
            continue
        c = clocks[dev]
        t_dev = np.asarray(spans[dev], dtype=np.int64)
        t_true = (t_dev - float(c["offset_ns"])) / (1 + float(c["drift_ppm"]) * 1e-6)
        true_shared = (1 + float(rc["drift_ppm"]) * 1e-6) * t_true + float(rc["offset_ns"])
        fitted = ds.model.to_shared(t_dev).astype(np.float64)
        err = np.abs(fitted - true_shared) / 1e6
        per_device[dev] = {
            "start_ms": float(err[0]),
            "end_ms": float(err[-1]),
            "max_abs_error_ms": float(err.max()),
            "method": ds.method,
        }
    if not per_device:
        return None
    stamped = [v["max_abs_error_ms"] for v in per_device.values() if v["method"] != METHOD_HOST]
    host = [v["max_abs_error_ms"] for v in per_device.values() if v["method"] == METHOD_HOST]
    return {
        "reference_device": ref_dev,
        # devices on the shared clock through stamps or a declared hardware sync
        "max_abs_error_ms": max(stamped) if stamped else None,
        # devices with no stamp (gloves, video): host receive times only
        "host_time_max_abs_error_ms": max(host) if host else None,
        "all_devices_max_abs_error_ms": max(v["max_abs_error_ms"] for v in per_device.values()),
        "per_device": per_device,
    }


def device_spans(streams: Iterable[StreamTimes]) -> dict[str, tuple[int, int]]:
    """(first, last) device time per device."""
    spans: dict[str, tuple[int, int]] = {}
    for s in streams:
        if s.device is None or not len(s.device_time):
            continue
        lo, hi = int(np.min(s.device_time)), int(np.max(s.device_time))
        if s.device in spans:
            lo, hi = min(lo, spans[s.device][0]), max(hi, spans[s.device][1])
        spans[s.device] = (lo, hi)
    return spans


def streams_from_session(session: Any) -> list[StreamTimes]:
    """Sync inputs straight from a simulated/imported ``Session`` (no file round trip)."""
    from motionlog.schemas import catalogue

    out = []
    for s in session.streams:
        if catalogue.is_truth(s.topic):
            continue
        cols = None
        if detector_for(s.type) is not None:  # the heel-strike detectors read the same types
            cols = dict(s.columns)
            for k, v in s.static.items():
                cols.setdefault(k, v)
        out.append(StreamTimes(s.topic, s.type, s.device, s.host_time, s.device_time, cols))
    return out
