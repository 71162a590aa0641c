"""Issue 17 case 1: no command writes over its own input (or another of its outputs)."""

from __future__ import annotations

import hashlib
import os

import pytest

from tests.capture.test_import_bvh import SMALL
from tests.reliability.helpers import assert_one_line, run_cli, write_small_log


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return write_small_log(tmp_path_factory.mktemp("outputs") / "r.mcap")


def test_view_sync_recover_replay_export_refuse_their_input(raw, tmp_path):
    before = _sha(raw)
    link = tmp_path / "link.mcap"
    link.symlink_to(raw)
    hard = tmp_path / "hard.mcap"
    os.link(raw, hard)
    cases = [
        ("view", raw, "-o", raw),
        ("view", raw, "-o", link),  # a symlink to the input
        ("view", raw, "-o", hard),  # a hard link to the input
        ("sync", raw, "-o", tmp_path / "s.mcap", "--report", raw),
        ("sync", raw, "-o", tmp_path / "x.mcap", "--report", tmp_path / "x.mcap"),
        ("sync", link, "-o", hard),
        ("recover", raw, "-o", hard),
        ("replay", raw, "-o", link, "--processors", "echo", "--max"),
        ("export", raw, "-o", raw),
    ]
    for args in cases:
        proc = run_cli(*args)
        assert_one_line(proc)
        assert "would overwrite the input" in proc.stderr or "same file" in proc.stderr, (
            args,
            proc.stderr,
        )
    assert _sha(raw) == before  # the session is untouched
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "s.mcap").exists()


def test_export_refuses_a_table_that_is_the_input(raw, tmp_path):
    out = tmp_path / "tables"
    out.mkdir()
    victim = out / "imu.pelvis.csv"
    victim.write_bytes(raw.read_bytes())
    before = _sha(victim)
    assert_one_line(run_cli("export", victim, "-o", out), "would overwrite the input")
    assert _sha(victim) == before and sorted(p.name for p in out.iterdir()) == ["imu.pelvis.csv"]


def test_import_refuses_its_input_and_an_existing_output(tmp_path):
    bvh = tmp_path / "w.bvh"
    bvh.write_text(SMALL)
    assert_one_line(run_cli("import", bvh, "-o", bvh), "would overwrite the input")
    assert bvh.read_text() == SMALL
    out = tmp_path / "w.mcap"
    out.write_bytes(b"a session recorded earlier")
    assert_one_line(run_cli("import", bvh, "-o", out), "exists", "--overwrite")
    assert out.read_bytes() == b"a session recorded earlier"
    ok = run_cli("import", bvh, "-o", out, "--overwrite")
    assert ok.returncode == 0, ok.stderr
    assert out.read_bytes()[:5] == b"\x89MCAP"


def test_record_refuses_an_existing_session_unless_overwrite(raw, tmp_path):
    out = tmp_path / "session.mcap"
    out.write_bytes(raw.read_bytes())
    before = _sha(out)
    assert_one_line(run_cli("record", "--sim", "-o", out, "--duration", "1", "--no-video"),
                    "exists", "--overwrite")  # fmt: skip
    assert _sha(out) == before
    ok = run_cli("record", "--sim", "-o", out, "--duration", "1", "--no-video", "--overwrite")
    assert ok.returncode == 0, ok.stderr
    assert _sha(out) != before
