"""Issue 17 case 8: every numeric option is checked (finite, in range) before any work."""

from __future__ import annotations

import pytest

from tests.reliability.helpers import assert_one_line, run_cli, write_small_log


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return write_small_log(tmp_path_factory.mktemp("args") / "r.mcap", seconds=2.0)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["record", "--sim", "--duration", "nan"], "--duration"),
        (["record", "--sim", "--duration", "inf"], "--duration"),
        (["record", "--sim", "--duration", "0.001"], "--duration"),
        (["record", "--sim", "--seed", "-1"], "--seed"),
    ],
)
def test_record_numbers(tmp_path, args, needle):
    out = tmp_path / "o.mcap"
    assert_one_line(run_cli(*args, "-o", out), needle)
    assert not out.exists()


@pytest.mark.parametrize("stamp", ["left_glove=-5", "left_glove=1e12", "left_glove=nan"])
def test_sync_manual_stamps(raw, tmp_path, stamp):
    out = tmp_path / "s.mcap"
    assert_one_line(run_cli("sync", raw, "-o", out, "--manual-stamp", stamp), "--manual-stamp")
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--start", "8", "--end", "3"], "--start"),
        (["--start", "nan"], "--start"),
        (["--end", "-1"], "--end"),
        (["--rate", "inf"], "--rate"),
        (["--start", "100"], "--start"),  # after the log's end: nothing to replay
    ],
)
def test_replay_window_and_rate(raw, tmp_path, extra, needle):
    out = tmp_path / "r.mcap"
    assert_one_line(run_cli("replay", raw, "-o", out, "--processors", "echo", *extra), needle)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_view_window(raw, tmp_path):
    out = tmp_path / "v.rrd"
    assert_one_line(run_cli("view", raw, "-o", out, "--start", "5", "--end", "1"), "--start")
    assert not out.exists()
