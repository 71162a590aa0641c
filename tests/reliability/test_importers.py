"""Issue 17 case 7 (importers): damaged inputs are refused in one line or imported with a
warning and not-visible markers, never silently or with a traceback."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.schemas.log import LogReader
from tests.capture.test_import_bvh import SMALL
from tests.reliability.helpers import assert_one_line, run_cli


def _import(*args):
    return run_cli("import", *args, "--bvh-unit", "cm")


def test_bvh_with_nan_and_inf_marks_those_joints_not_visible(tmp_path):
    bvh = tmp_path / "nan.bvh"
    bvh.write_text(SMALL.replace("1 2 3 0 0 0 0 20 0 0 0 90", "1 2 nan 0 0 0 0 inf 0 0 0 90"))
    out = tmp_path / "o.mcap"
    proc = _import(bvh, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "NaN/inf" in proc.stderr and "not visible" in proc.stderr
    with LogReader(out) as log:
        joints = log.channel("/mocap/joints")
    assert joints["visible"][0].all() and not joints["visible"][1].any()
    assert np.isnan(joints["positions"][1]).all()


def test_bvh_with_no_frames_is_one_line(tmp_path):
    bvh = tmp_path / "empty.bvh"
    bvh.write_text(SMALL.split("Frames: 2")[0] + "Frames: 0\nFrame Time: 0.01\n")
    out = tmp_path / "o.mcap"
    assert_one_line(_import(bvh, "-o", out), "empty.bvh", "Frames: 0")
    assert not out.exists()


def test_trc_cut_inside_a_row_drops_that_row_with_a_warning(shared_data, tmp_path):
    text = (shared_data / "c3d" / "markers.trc").read_text()
    rows = text.rstrip("\n").splitlines()
    cut_text = "\n".join(rows) + "\n"
    cut_text = cut_text[: cut_text.rindex("\n", 0, len(cut_text) - 1) + 1]  # drop last row
    full_rows = sum(1 for ln in cut_text.splitlines()[5:] if ln.strip(",\t "))
    last = rows[len(cut_text.splitlines())]  # the row after the last complete one
    cut_text += last[: len(last) // 2]  # the writer stopped in the middle of a number
    trc = tmp_path / "cut.trc"
    trc.write_text(cut_text)
    out = tmp_path / "o.mcap"
    proc = _import(trc, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "last row is cut" in proc.stderr
    with LogReader(out) as log:
        n = len(log.channel("/mocap/markers"))
    assert n == full_rows  # every complete row; the cut one is not imported


def test_c3d_cut_in_half_warns_with_the_frame_counts(shared_data, tmp_path):
    data = (shared_data / "c3d" / "markers_analogs.c3d").read_bytes()
    c3d = tmp_path / "half.c3d"
    c3d.write_bytes(data[: len(data) // 2])
    out = tmp_path / "o.mcap"
    proc = _import(c3d, "-o", out)
    if proc.returncode == 0:
        assert "the header declares" in proc.stderr and "cut short" in proc.stderr
    else:
        assert_one_line(proc, "half.c3d")


def test_xdf_with_flipped_bytes_is_one_line_or_imports(shared_data, tmp_path):
    src = sorted((shared_data / "xdf").glob("*.xdf"))
    if not src:
        pytest.skip("no XDF recording in the shared data")
    data = bytearray(src[0].read_bytes())
    rng = np.random.default_rng(0)
    for trial in range(2):
        bad = bytearray(data)
        for p in rng.integers(0, len(bad), 8):
            bad[p] ^= 0xFF
        path = tmp_path / f"flip{trial}.xdf"
        path.write_bytes(bad)
        proc = _import(path, "-o", tmp_path / f"o{trial}.mcap")
        assert "Traceback" not in proc.stderr, proc.stderr
        if proc.returncode != 0:
            assert_one_line(proc, path.name)
