"""`motionlog replay SESSION... -o OUTDIR --jobs N`: several sessions, same processors."""

from __future__ import annotations

from motionlog.processors.runtime import run_log

from .logs import channels, motionlog, replay_record, write_log


def test_two_sessions_in_parallel_match_single_runs(tmp_path):
    a = write_log(tmp_path / "a.mcap", seconds=1.0, seed=6)
    b = write_log(tmp_path / "b.mcap", seconds=1.5, seed=7)
    out = tmp_path / "out"
    res = motionlog("replay", str(a), str(b), "-o", str(out), "--jobs", "2", "--max",
                    "--processors", "window_mean", "--param", "window_mean.window=3",
                    "--prefix", "test/many")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["a.mcap", "b.mcap"]
    for src in (a, b):
        got = channels(out / src.name)
        ref = run_log(src, [("window_mean", {"window": 3})])
        for topic, msgs in ref.outputs.items():
            assert got[topic] == msgs, (src.name, topic)
        assert replay_record(out / src.name)["partial"] is False


def test_bad_session_lists_fail_before_anything_starts(tmp_path):
    a = write_log(tmp_path / "a.mcap", seconds=0.5, seed=6)
    (tmp_path / "x").mkdir()
    b = write_log(tmp_path / "x" / "a.mcap", seconds=0.5, seed=7)
    for args, message in (
        ([str(a), str(b), "-o", str(tmp_path / "o1")], "same name as"),
        ([str(a), str(tmp_path / "none.mcap"), "-o", str(tmp_path / "o2")], "cannot open"),
        ([str(a), str(b)], "several sessions need -o OUTDIR"),
    ):
        res = motionlog("replay", *args, "--processors", "echo", "--max")
        assert res.returncode == 2, res.stderr
        assert res.stderr.startswith("motionlog: ") and message in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()
