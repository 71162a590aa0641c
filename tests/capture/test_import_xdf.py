"""XDF import: every sample, raw LSL time as device time, clock offsets and resets kept."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.importers import import_files
from motionlog.capture.importers.common import write_session
from motionlog.schemas.log import LogReader


def _pyxdf(path):
    import pyxdf

    streams, _ = pyxdf.load_xdf(str(path), synchronize_clocks=False, dejitter_timestamps=False)
    return {s["info"]["name"][0]: s for s in streams}


def test_clock_resets_file_keeps_samples_and_offsets(shared_data, tmp_path):
    path = shared_data / "xdf/clock_resets.xdf"
    raw = _pyxdf(path)
    out = tmp_path / "x.mcap"
    write_session(import_files([path]), out)
    with LogReader(out) as r:
        eeg = r.channel("/xdf/biosemi")
        markers = r.channel("/xdf/mymarkerstream")
        clocks = r.metadata()["motionlog.xdf_clocks.clock_resets"]["streams"]
        rig = r.metadata()["motionlog.rig"]["devices"]
    assert len(eeg) == 27815 == len(raw["BioSemi"]["time_stamps"])
    assert eeg["values"].shape == (27815, 8)
    assert np.allclose(eeg["values"], raw["BioSemi"]["time_series"])
    assert len(markers) == len(raw["MyMarkerStream"]["time_stamps"]) == 175
    assert list(markers["text"][:3]) == [v[0] for v in raw["MyMarkerStream"]["time_series"][:3]]
    assert {"clock_resets.biosemi", "clock_resets.mymarkerstream"} <= set(rig)
    for dev, name in (("clock_resets.biosemi", "BioSemi"), ("clock_resets.mymarkerstream",
                                                           "MyMarkerStream")):  # fmt: skip
        c = clocks[dev]
        assert c["clock_times"] == list(raw[name]["clock_times"])
        assert c["clock_values"] == list(raw[name]["clock_values"])
        assert len(c["resets"]) == 1  # the clock reset is found and recorded
    # device time: raw LSL stamps before the reset, shifted by the recorded amount after it
    ts = np.round(raw["BioSemi"]["time_stamps"] * 1e9).astype(np.int64)
    reset = clocks["clock_resets.biosemi"]["resets"][0]
    a = reset["sample_index"]
    assert np.array_equal(eeg.publish_time[:a], ts[:a])
    assert np.array_equal(eeg.publish_time[a:] - reset["shift_ns"], ts[a:])
    assert np.all(np.diff(eeg.publish_time) > 0)
    # host time = LSL time + offset interpolated within the matching offset segment
    ct = np.array(raw["BioSemi"]["clock_times"])
    cv = np.array(raw["BioSemi"]["clock_values"])
    seg0 = clocks["clock_resets.biosemi"]["segments"][0]["offsets"]
    expect = raw["BioSemi"]["time_stamps"][:a] + np.interp(
        raw["BioSemi"]["time_stamps"][:a], ct[seg0[0] : seg0[1]], cv[seg0[0] : seg0[1]]
    )
    assert np.allclose(eeg.log_time[:a] * 1e-9, expect, atol=1e-6)
    # the host times agree with pyxdf's own clock synchronisation (a regression per segment)
    import pyxdf

    synced, _ = pyxdf.load_xdf(str(path), synchronize_clocks=True, dejitter_timestamps=False)
    synced = {s["info"]["name"][0]: s["time_stamps"] for s in synced}
    assert np.abs(eeg.log_time * 1e-9 - synced["BioSemi"]).max() < 2e-3
    assert np.abs(markers.log_time * 1e-9 - synced["MyMarkerStream"]).max() < 2e-3


def test_minimal_and_empty_streams(shared_data, tmp_path):
    out = tmp_path / "x.mcap"
    write_session(import_files([shared_data / "xdf/minimal.xdf",
                                shared_data / "xdf/empty_streams.xdf"]), out)  # fmt: skip
    with LogReader(out) as r:
        c = r.channel("/xdf/senddatac")
        s = r.channel("/xdf/senddatastring")
        rig = r.metadata()["motionlog.rig"]["devices"]
        clocks = r.metadata()["motionlog.xdf_clocks.minimal"]["streams"]
        topics = set(r.channels)
    assert len(c) == 9 and c["values"].shape == (9, 3) and len(s) == 9
    assert c.publish_time[0] == 5_100_000_000
    # minimal.xdf: offset -0.1 s at both clock offset records -> host = LSL time - 0.1 s
    assert clocks["minimal.senddatac"]["clock_values"] == pytest.approx([-0.1, -0.1])
    assert c.log_time[0] == 5_000_000_000
    # empty streams are devices of the rig without messages
    empty = [d for d in rig if d.startswith("empty_streams.empty_")]
    assert len(empty) == 2 and not any(t.endswith("empty_data_stream_test_stream_0_counter")
                                       for t in topics)  # fmt: skip
    assert len(rig) == 2 + 4
