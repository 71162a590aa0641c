"""Drift refinement from heel strikes, after the stamp fit (see :mod:`.gait`).

For each device that sees one foot's heel strikes (an insole), its heel strikes are mapped
to shared time through the model the stamps (or host time) gave, paired one-to-one with the
reference group's heel-marker strikes of the same foot within ``gait_tolerance_s`` of their
median difference, and a Huber line through the differences gives a drift correction and its
uncertainty (from the line's residual scatter, each walk counted as one unit: steps of one
walk share a pace). That correction is combined with the drift already there by inverse
variance (prior sigma: host-time drift's, floored at ``host_drift_floor_ppm``, combined with
the stamps' own for a stamp-fitted drift), so heel strikes only move the drift as far as
they are more precise than what the device already had -- unless the two contradict each
other (beyond ``gait_contradiction_z`` sigma: host receive times whose latency creeps), when
the heel strikes alone give the drift. The offset stays anchored on the stamps: the
model keeps its shared time at the centroid of the device's matched stamps.

A device with no matched stamp takes its offset from the heel strikes minus the constant
delay between the two detectors (insole load onset vs heel marker), measured on the devices
that do have stamps (the median of their heel-strike differences once stamp-synced). With no
stamped device to calibrate that delay, a device keeps its host-time offset.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from motionlog.schemas import catalogue

from .clock import NS, ClockModel, huber_line
from .gait import foot_of
from .matching import _one_to_one
from .records import (
    METHOD_GAIT_DRIFT,
    METHOD_GAIT_OFFSET,
    METHOD_HOST,
    METHOD_STAMP_OFFSET,
    METHOD_STAMPS,
    UNMATCHED,
    DeviceSync,
    StampRecord,
    StreamTimes,
    SyncOptions,
)


@dataclass
class GaitLine:
    """Heel-strike differences (reference - device model) of one device, and their line."""

    device_ns: np.ndarray  # paired device heel strikes (device clock)
    diff_ns: np.ndarray  # reference - model(device), ns
    slope: float  # drift correction (dimensionless)
    slope_sigma: float
    median_ns: float  # median difference (the detectors' delay plus any offset error)
    scatter_ns: float  # robust sigma of one pair about the line


def reference_heel_strikes(
    streams: list[StreamTimes], ref_devices: set[str], options: SyncOptions
) -> dict[str, np.ndarray]:
    """Foot -> heel strikes of the reference group's heel markers (reference clock)."""
    out: dict[str, np.ndarray] = {}
    for s in streams:
        if s.device not in ref_devices or s.type != catalogue.MARKERS or s.columns is None:
            continue
        for foot, marker in options.heel_markers.items():
            det = replace(options.marker_heel_strike, markers=(marker,))
            found = det.detect(s.device_time, s.columns)
            if len(found) and (foot not in out or len(found) > len(out[foot])):
                out[foot] = found.time_ns
    return out


def gait_line(
    device_ns: np.ndarray, model: ClockModel, reference_ns: np.ndarray, options: SyncOptions
) -> GaitLine | None:
    """Pair a device's heel strikes with the reference's and fit the line; None if too few."""
    if len(device_ns) < options.min_gait_events or len(reference_ns) < options.min_gait_events:
        return None
    ref = np.sort(reference_ns).astype(np.float64)
    pred = model.to_shared(device_ns).astype(np.float64)
    origin = ref[0]
    r, d = ref - origin, pred - origin
    j = np.clip(np.searchsorted(r, d), 1, len(r) - 1)
    near = np.where(np.abs(d - r[j - 1]) <= np.abs(d - r[j]), r[j - 1], r[j])
    close = np.abs(near - d) < 0.3 * NS  # strides are ~1 s apart
    if close.sum() < options.min_gait_events:
        return None
    med = float(np.median(near[close] - d[close]))
    di, ri = _one_to_one(r, d + med, options.gait_tolerance_s * NS)
    if len(di) < options.min_gait_events:
        return None
    x_dev = np.asarray(device_ns)[di]
    x = (x_dev - model.pivot_ns).astype(np.float64)
    y = r[ri] - d[di]
    if np.ptp(x) < options.min_gait_span_s * NS:
        return None
    r0 = y - np.median(y)
    sigma0 = max(1.4826 * float(np.median(np.abs(r0))), 1e5)
    c0, c1 = huber_line(x, y, 1.345 * sigma0)
    resid = y - (c0 + c1 * x)
    scatter = max(1.4826 * float(np.median(np.abs(resid - np.median(resid)))), 1e5)
    keep = np.abs(resid) <= 3.5 * scatter
    if keep.sum() < options.min_gait_events:
        return None
    x, y = x[keep], y[keep]
    c0, c1 = huber_line(x, y, 1.345 * scatter)
    return GaitLine(x_dev[keep], y, c1, _cluster_slope_sigma(x, y - c0 - c1 * x, scatter),
                    float(np.median(y)), scatter)  # fmt: skip


def _cluster_slope_sigma(x: np.ndarray, resid: np.ndarray, scatter: float) -> float:
    """Slope sigma with the heel strikes of one walk as one unit (cluster-robust sandwich).

    Steps of one walk share a pace, and a detector's delay moves with pace, so residuals are
    correlated within a walk: counting every step as independent understates the slope's
    error. Walks are runs of events without a 2.5 s gap; the plain estimate is a floor."""
    xc = x - x.mean()
    sxx = float(np.sum(xc * xc))
    plain = scatter / np.sqrt(sxx)
    walk = np.concatenate([[0], np.cumsum(np.diff(x) > 2.5 * NS)])
    if walk[-1] < 2:
        return plain
    clip = np.clip(resid, -3 * scatter, 3 * scatter)
    per_walk = np.bincount(walk, weights=xc * clip)
    n_w = walk[-1] + 1
    robust = float(np.sqrt(np.sum(per_walk**2) * n_w / (n_w - 1))) / sxx
    return max(plain, robust)


def _prior_sigma(
    ds: DeviceSync, host: ClockModel, stamps_ns: np.ndarray, options: SyncOptions
) -> float:
    """1-sigma of the drift the device has before heel strikes: host time's (floored), and
    for a stamp-fitted drift also the stamps' (scatter, at least the per-stamp floor, over
    the spread of their times), combined."""
    inv = 1.0 / max(host.drift_sigma, options.host_drift_floor_ppm * 1e-6) ** 2
    if ds.method == METHOD_STAMPS and len(stamps_ns) >= options.min_pairs_for_drift:
        resid = np.asarray(ds.model.residuals_ns, dtype=np.float64)
        scatter = 1.4826 * float(np.median(np.abs(resid))) if len(resid) else 0.0
        scatter = max(scatter, options.stamp_sigma_floor_s * NS)
        x = (stamps_ns - stamps_ns.mean()).astype(np.float64)
        sxx = float(np.sum(x * x))
        if sxx > 0:
            inv += sxx / scatter**2
    return float(1.0 / np.sqrt(inv))


def _anchored(model: ClockModel, drift: float, anchor_ns: int, method: str) -> ClockModel:
    """``model`` with a new drift, keeping its shared time at ``anchor_ns`` (device clock)."""
    at_anchor = model.offset_ns + model.drift * (anchor_ns - model.pivot_ns)
    offset = at_anchor - drift * (anchor_ns - model.pivot_ns)
    return ClockModel(model.pivot_ns, offset, drift, method, model.residuals_ns)


def refine_with_gait(
    streams: list[StreamTimes],
    devices: dict[str, DeviceSync],
    records: list[StampRecord],
    reference: str,
    host: Mapping[str, ClockModel],
    options: SyncOptions,
    warnings: list[str],
) -> None:
    """Refine drift (and, with a calibrated delay, offset) of every one-foot device in place."""
    ref_devs = {d for d, s in devices.items() if s.group == reference}
    ref_hs = reference_heel_strikes(streams, ref_devs, options)
    if not ref_hs:
        return
    dev_hs: dict[str, tuple[str, np.ndarray]] = {}
    for s in streams:
        ds = devices.get(s.device or "")
        if ds is None or ds.group == reference or s.type != catalogue.INSOLE or s.columns is None:
            continue
        foot = foot_of(s.device) or foot_of(s.topic)
        if foot is None or foot not in ref_hs:
            continue
        found = options.insole_heel_strike.detect(s.device_time, s.columns)
        dev_hs[s.device] = (foot, found.time_ns)
    # 1) devices with stamps: drift from stamps/host time and heel strikes, offset from stamps
    delays: list[tuple[float, float]] = []  # (median heel-strike difference, its weight)
    for dev, (foot, t_hs) in sorted(dev_hs.items()):
        ds = devices[dev]
        if ds.method not in (METHOD_STAMPS, METHOD_STAMP_OFFSET):
            continue
        line = gait_line(t_hs, ds.model, ref_hs[foot], options)
        if line is None:
            ds.notes.append("too few heel strikes paired for a gait drift (not walking?)")
            continue
        mine = [r.device_time for r in records if r.device == dev and r.stamp_index != UNMATCHED]
        sigma_prior = _prior_sigma(ds, host[ds.group], np.asarray(mine, np.int64), options)
        weight = sigma_prior**2 / (sigma_prior**2 + line.slope_sigma**2)
        z = abs(line.slope) / np.hypot(sigma_prior, line.slope_sigma)
        if z > options.gait_contradiction_z:  # the heel strikes refute the drift it had
            weight = 1.0
            warnings.append(
                f"{dev}: heel strikes put its drift {line.slope * 1e6:+.1f} ppm away from "
                f"what {'stamps and ' if ds.method == METHOD_STAMPS else ''}host time said "
                f"({z:.0f} sigma; a link whose latency creeps?); heel-strike drift used"
            )
        drift = ds.model.drift + weight * line.slope
        anchor = int(np.mean(mine)) if mine else ds.model.pivot_ns
        used = weight >= options.gait_min_weight
        method = METHOD_GAIT_DRIFT if used else ds.method
        ds.model = _anchored(ds.model, drift, anchor, method)
        ds.method = method
        ds.gait_events = len(line.device_ns)  # in the drift, at ``weight``
        ds.gait = _gait_doc(line, weight)
        ds.notes.append(
            f"drift {'refined' if used else 'checked'} from {len(line.device_ns)} heel strikes "
            f"({line.slope * 1e6:+.2f} +- {line.slope_sigma * 1e6:.2f} ppm, weight {weight:.2f})"
        )
        # the detectors' delay, on this device's stamp-anchored clock (re-measured on it)
        after = gait_line(t_hs, ds.model, ref_hs[foot], options)
        if after is not None:
            sig = np.hypot(after.scatter_ns / np.sqrt(len(after.device_ns)), ds.uncertainty_ns or 0)
            delays.append((after.median_ns, 1.0 / max(sig, 1.0) ** 2))
    # 2) devices without stamps: heel-strike offset minus the calibrated delay
    for dev, (foot, t_hs) in sorted(dev_hs.items()):
        ds = devices[dev]
        if ds.method != METHOD_HOST:
            continue
        if not delays:
            ds.notes.append(
                "heel strikes not used: no stamped device to calibrate the detector delay"
            )
            continue
        line = gait_line(t_hs, ds.model, ref_hs[foot], options)
        if line is None:
            ds.notes.append("too few heel strikes paired (not walking?); host time kept")
            continue
        vals = np.array([v for v, _ in delays])
        wts = np.array([w for _, w in delays])
        delay = float(np.sum(vals * wts) / np.sum(wts))
        sigma_prior = max(host[ds.group].drift_sigma, options.host_drift_floor_ppm * 1e-6)
        weight = sigma_prior**2 / (sigma_prior**2 + line.slope_sigma**2)
        x_mid = float(np.mean(line.device_ns - ds.model.pivot_ns))
        drift = ds.model.drift + weight * line.slope
        # shared time at the heel strikes' centroid: model + (median difference - delay)
        at_mid = ds.model.offset_ns + ds.model.drift * x_mid + line.median_ns - delay
        model = ClockModel(ds.model.pivot_ns, at_mid - drift * x_mid, drift, METHOD_GAIT_OFFSET)
        spread = float(np.ptp(vals)) if len(vals) > 1 else 0.0
        unc = np.hypot(
            line.scatter_ns / np.sqrt(len(line.device_ns)),
            max(spread, options.gait_delay_floor_s * NS, 1.0 / np.sqrt(np.sum(wts))),
        )
        ds.model, ds.method, ds.uncertainty_ns = model, METHOD_GAIT_OFFSET, float(unc)
        ds.gait_events = len(line.device_ns)
        ds.gait = {**_gait_doc(line, weight), "delay_ms": delay / 1e6, "calibrated_on": len(vals)}
        ds.notes.append(
            f"no stamps: offset from {len(line.device_ns)} heel strikes minus the detector "
            f"delay {delay / 1e6:+.2f} ms measured on {len(vals)} stamped device(s)"
        )
        warnings.append(
            f"{dev}: no stamps; clock from heel strikes (delay calibrated on stamped devices)"
        )
    # stamp records follow the refined models
    for r in records:
        ds = devices.get(r.device)
        if ds is not None and ds.gait is not None:
            r.shared_time = int(ds.model.to_shared(r.device_time))


def _gait_doc(line: GaitLine, weight: float) -> dict[str, Any]:
    return {
        "events": len(line.device_ns),
        "drift_correction_ppm": line.slope * 1e6,
        "drift_sigma_ppm": line.slope_sigma * 1e6,
        "weight": weight,
        "pair_scatter_ms": line.scatter_ns / 1e6,
        "median_difference_ms": line.median_ns / 1e6,
    }
