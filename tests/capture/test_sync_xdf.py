"""Host-time regression on real LSL data: clock_resets.xdf against pyxdf's own sync."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sync.clock import apply_offset_segments, fit_offset_segments

pyxdf = pytest.importorskip("pyxdf", reason="pyxdf not installed (pip install -e .)")


@pytest.fixture
def clock_resets(shared_data):
    path = shared_data / "xdf" / "clock_resets.xdf"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


def test_offset_segments_agree_with_pyxdf_within_1ms(clock_resets):
    raw, _ = pyxdf.load_xdf(str(clock_resets), synchronize_clocks=False, dejitter_timestamps=False)
    synced, _ = pyxdf.load_xdf(
        str(clock_resets), synchronize_clocks=True, dejitter_timestamps=False
    )
    checked = 0
    for a, b in zip(raw, synced, strict=True):
        times = np.asarray(a["clock_times"], dtype=np.float64)
        if len(times) < 2 or len(a["time_stamps"]) == 0:
            continue
        segs = fit_offset_segments(times, np.asarray(a["clock_values"], dtype=np.float64))
        assert len(segs) >= 2  # the file's point: the clock was reset mid-recording
        mine = apply_offset_segments(a["time_stamps"], times, segs)
        err = np.abs(mine - b["time_stamps"])
        assert err.max() < 1e-3, f"{a['info']['name']}: {err.max() * 1e3:.3f} ms"
        # and the correction is not trivial: it moved stamps by far more than 1 ms
        assert np.abs(mine - a["time_stamps"]).max() > 1.0
        checked += 1
    assert checked >= 1


def test_xdf_importer_host_time_agrees_with_pyxdf(clock_resets):
    """Through the importer: its device time (raw LSL stamps, shifted past resets) and host
    time go through our host-time regression, one line per clock segment between the resets
    the importer recorded; the result must match pyxdf's synchronised time stamps."""
    from motionlog.capture.importers.xdf import import_xdf
    from motionlog.capture.sync.clock import fit_host_time

    session = import_xdf(clock_resets)
    clocks = next(v for k, v in session.metadata.items() if k.startswith("motionlog.xdf_clocks"))
    synced, _ = pyxdf.load_xdf(
        str(clock_resets), synchronize_clocks=True, dejitter_timestamps=False
    )
    by_name = {s["info"]["name"][0]: np.asarray(s["time_stamps"]) for s in synced}
    checked = 0
    for stream in session.streams:
        info = clocks["streams"].get(stream.device)
        if info is None or len(stream) < 10 or info["stream"] not in by_name:
            continue
        expect = by_name[info["stream"]]
        cuts = [0, *[r["sample_index"] for r in info["resets"]], len(stream)]
        got = np.empty(len(stream))
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            model, _ = fit_host_time(stream.device_time[a:b], stream.host_time[a:b])
            got[a:b] = model.to_shared(stream.device_time[a:b]) / 1e9
        err = np.abs(got - expect)
        assert err.max() < 1e-3, f"{info['stream']}: {err.max() * 1e3:.3f} ms"
        checked += 1
    assert checked >= 1
