"""Issue 17 case 4: a full disk is one line and a non-zero exit, never a hang, a traceback
or a half-written output; a recording keeps what reached the disk and `recover` restores it."""

from __future__ import annotations

import pytest

from tests.capture.test_import_bvh import SMALL
from tests.reliability.diskfull import run_full, tmpfs_available
from tests.reliability.helpers import assert_one_line, messages, run_cli

pytestmark = pytest.mark.skipif(bool(tmpfs_available()), reason=tmpfs_available() or "ok")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A 3 s simulated session (about 0.45 MB): bigger than the full disk."""
    path = tmp_path_factory.mktemp("full") / "raw.mcap"
    proc = run_cli("record", "--sim", "-o", path, "--duration", "3", "--seed", "3", "--no-video")
    assert proc.returncode == 0, proc.stderr
    return path


def test_record_on_a_full_disk_keeps_what_reached_it_and_recover_restores_it(tmp_path):
    full, saved = tmp_path / "full", tmp_path / "saved"
    proc = run_full(["record", "--sim", "-o", full / "r.mcap", "--duration", "4", "--no-video"],
                    full, saved, size="256k")  # fmt: skip
    line = assert_one_line(proc, "r.mcap", "No space left on device", "motionlog recover")
    assert "kept" in line
    left = saved / "r.mcap"
    assert left.stat().st_size > 100_000  # what reached the disk is still there
    fixed = tmp_path / "fixed.mcap"
    rec = run_cli("recover", left, "-o", fixed)
    assert rec.returncode == 3, rec.stderr  # lossy: the rest never reached the disk
    got = messages(fixed)
    assert len(got) > 500 and "/imu/pelvis" in {t for t, *_ in got}


@pytest.mark.parametrize(
    "cmd, size",
    [
        (["sync", "{raw}", "-o", "{full}/s.mcap"], "64k"),
        (["view", "{raw}", "-o", "{full}/v.rrd", "--no-progress"], "64k"),
        (["export", "{raw}", "-o", "{full}/tables"], "512k"),  # some tables fit, then not
        (["export", "{raw}", "-o", "{full}/tables", "--format", "parquet"], "64k"),
        (["replay", "{raw}", "-o", "{full}/out.mcap", "--processors", "echo,window_mean",
          "--max", "--no-progress"], "64k"),
    ],
    ids=["sync", "view", "export", "export-parquet", "replay"],
)  # fmt: skip
def test_commands_on_a_full_disk_say_so_in_one_line_and_leave_nothing(session, tmp_path, cmd,
                                                                      size):  # fmt: skip
    full, saved = tmp_path / "full", tmp_path / "saved"
    args = [a.format(raw=session, full=full) for a in cmd]
    proc = run_full(args, full, saved, size=size, timeout=120)
    assert_one_line(proc, "No space left on device")
    left = sorted(p.relative_to(saved).as_posix() for p in saved.rglob("*"))
    assert not left, left  # no half-written output, no .partial, no half-filled folder


def test_import_on_a_full_disk(tmp_path):
    head, motion = SMALL.split("Frames: 2\n")
    rows = motion.split("\n", 1)[1].strip().splitlines()
    bvh = tmp_path / "long.bvh"
    n = 4_000
    bvh.write_text(head + f"Frames: {n}\nFrame Time: 0.01\n" + "\n".join(rows * (n // 2)) + "\n")
    full, saved = tmp_path / "full", tmp_path / "saved"
    proc = run_full(["import", bvh, "-o", full / "i.mcap", "--bvh-unit", "cm"], full, saved,
                    size="64k")  # fmt: skip
    assert_one_line(proc, "No space left on device")
    assert not [p for p in saved.rglob("*") if p.is_file()]
