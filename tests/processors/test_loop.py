"""The processor loop in-process and on the bus: same bytes, own-time outputs, context,
models, parameter types, plug-in registry, multi-rate helpers."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from motionlog.processors.registry import lookup, registry
from motionlog.processors.runtime import (
    GridAligner,
    Param,
    TimeWindow,
    encode_columns,
    resample_to_grid,
    run_log,
)
from motionlog.schemas import catalogue as c
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from motionlog.schemas.types import encode

from ..replay.logs import ROOT, channels, motionlog, replay_record, write_log
from .contract import ProcessorContract

CENTRED = "tests.processors.procs_runtime:CentredMean"
LATE = "tests.processors.procs_runtime:LateByOne"
MODEL = ROOT / "processors" / "models" / "humanoid.toml"


@pytest.fixture(scope="module")
def log2(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("loop") / "in.mcap", seconds=2.0, seed=4)


class TestEchoContract(ProcessorContract):
    processor = "echo"


class TestWindowMeanContract(ProcessorContract):
    processor = "window_mean"
    params = {"window": 5}


class TestCentredMeanContract(ProcessorContract):
    processor = CENTRED
    params = {"half": 2, "tags": ["x", "y"]}


def test_process_in_file_matches_replay_over_the_bus_byte_for_byte(log2, tmp_path):
    """`motionlog process --in -o` (in-process) and `motionlog replay -o` (Zenoh) write the
    same file, own-time outputs, context and model hash included."""
    bus, local = tmp_path / "bus.mcap", tmp_path / "local.mcap"
    res = motionlog("replay", str(log2), "-o", str(bus), "--max", "--processors", CENTRED,
                    "--param", "centred_mean.half=2", "--prefix", "test/loopbus")  # fmt: skip
    assert res.returncode == 0, res.stderr
    res = motionlog("process", CENTRED, "--in", str(log2), "-o", str(local), "--param", "half=2")
    assert res.returncode == 0, res.stderr
    assert "outputs from" in res.stderr
    assert channels(local) == channels(bus)
    assert local.read_bytes() == bus.read_bytes()
    with LogReader(local) as r:
        prov = r.metadata()["motionlog.processor.centred_mean"]
        info = r.channel("/centred/info")
    assert prov["model"] == {
        "file": "humanoid.toml",
        "sha256": hashlib.sha256(MODEL.read_bytes()).hexdigest(),
    }
    assert prov["max_delay_s"] == 0.1
    assert prov["parameters"]["tags"] == ["a"] and prov["parameters"]["mode"] == "mean"
    notes_bytes, model_bytes, window_max, session_len = info["values"][0]
    assert notes_bytes == len(b"synthetic")  # the attachment reached the node
    assert model_bytes == MODEL.stat().st_size and session_len > 10
    assert window_max in (5, 6)  # 50 ms of 100 Hz samples with 0-2 ms jitter


def test_own_time_outputs_land_at_their_instant_and_the_file_stays_ordered(log2, tmp_path):
    out = tmp_path / "late.mcap"
    res = motionlog("replay", str(log2), "-o", str(out), "--rate", "20", "--processors",
                    f"{LATE},{CENTRED}", "--prefix", "test/late")  # fmt: skip
    assert res.returncode == 0, res.stderr
    src = channels(log2)["/imu/pelvis"]
    got = channels(out)
    late = got["/late/imu/pelvis"]
    assert [m[0] for m in late] == [src[0][0]] + [m[0] for m in src[:-1]]
    assert [m[2] for m in late] == [m[2] for m in src]
    centred = got["/centred/imu/pelvis"]
    assert [m[0] for m in centred] == [m[0] for m in src[3:-3]]  # at the centre sample
    with LogReader(out) as r:
        times = [m.log_time for m in r.raw_messages(log_time_order=False)]
    assert times == sorted(times)  # the collector wrote the whole file in log-time order
    local = run_log(log2, [LATE, CENTRED])
    assert local.outputs["/late/imu/pelvis"] == late
    assert local.outputs["/centred/imu/pelvis"] == centred


def test_outputs_too_early_or_undeclared_are_refused_per_message(log2):
    seen = []
    res = run_log(log2, ["tests.processors.procs_runtime:TooLate"],
                  report=lambda *a: seen.append(str(a[3])))  # fmt: skip
    n = len(channels(log2)["/imu/pelvis"])
    assert res.errors == {"too_late": n} and res.outputs["/too_late"] == []
    assert "is 1.000 s before its input; max_delay is 0 s" in seen[0]
    seen.clear()
    res = run_log(log2, ["tests.processors.procs_runtime:Undeclared"],
                  report=lambda *a: seen.append(str(a[3])))  # fmt: skip
    assert res.errors == {"undeclared": n} and "/not_declared is not a declared output" in seen[0]


def test_chain_in_process_matches_the_bus(log2, tmp_path):
    out = tmp_path / "chain.mcap"
    procs = "window_mean,tests.replay.procs:LagPair"
    res = motionlog("replay", str(log2), "-o", str(out), "--max", "--derived-only",
                    "--processors", procs, "--prefix", "test/chain")  # fmt: skip
    assert res.returncode == 0, res.stderr
    local = tmp_path / "local.mcap"
    run_log(log2, ["window_mean", "tests.replay.procs:LagPair"], local, derived_only=True)
    assert local.read_bytes() == out.read_bytes()
    assert replay_record(local)["partial"] is False


def test_in_process_reads_the_same_without_the_chunk_reader(log2, tmp_path, monkeypatch):
    """run_log reads runs of chunks; where the fast reader cannot (raw_chunks None), runs of
    batch_size messages from mcap's own reader: the same file either way."""
    chain = ["window_mean", "tests.replay.procs:LagPair"]
    fast = tmp_path / "fast.mcap"
    ref = run_log(log2, chain, fast, copy_inputs=False)
    monkeypatch.setattr(LogReader, "raw_chunks", lambda self, *a, **k: None)
    for n in (7, 4096):
        slow = tmp_path / f"slow{n}.mcap"
        res = run_log(log2, chain, slow, batch_size=n, copy_inputs=False)
        assert slow.read_bytes() == fast.read_bytes(), n
        assert res.read == ref.read > 0


def test_run_log_columns_and_errors(log2):
    res = run_log(log2, [("window_mean", {"window": 1})])
    cols = res.columns("/window_mean/imu/pelvis")
    with LogReader(log2) as r:
        raw = r.channel("/imu/pelvis")
    assert np.array_equal(cols["log_time"], raw.log_time)
    assert np.array_equal(cols["linear_acceleration"], raw["linear_acceleration"])
    with pytest.raises(MotionlogError, match="no output topic /nope"):
        res.columns("/nope")
    with pytest.raises(MotionlogError, match="processor window_mean given twice"):
        run_log(log2, ["window_mean", "window_mean"])
    with pytest.raises(MotionlogError, match="batch size must be 1..4096"):
        run_log(log2, ["window_mean"], batch_size=0)


def test_param_types():
    p = Param("mode", ("a", "b"), "a", "m")
    assert p.parse("b", "x") == "b" and p.to_json()["choices"] == ["a", "b"]
    with pytest.raises(MotionlogError, match=r"parameter mode='c' is not one of a, b"):
        p.parse("c", "x")
    assert Param("tags", list, [], "t").parse(" a, b ,,c", "x") == ["a", "b", "c"]
    path = Param("model", "path", None, "m")
    assert path.parse(str(MODEL), "x") == MODEL and path.coerce(None, "x") is None
    with pytest.raises(MotionlogError, match="parameter model='/no/such' is not a file"):
        path.parse("/no/such", "x")
    proc = lookup(CENTRED)({"model": str(MODEL), "tags": "p,q", "half": 1})
    assert proc.params["tags"] == ["p", "q"] and proc.model() == MODEL
    with pytest.raises(MotionlogError, match="parameter mode='median' is not one of"):
        lookup(CENTRED)({"mode": "median"})


def test_built_ins_come_from_entry_points():
    from importlib.metadata import entry_points

    eps = {e.name: e.value for e in entry_points(group="motionlog.processors")}
    assert eps["window_mean"] == "motionlog.processors.window_mean:WindowMean"
    assert {"echo", "window_mean", "robot.retarget"} <= set(registry())
    routes = {e.name for e in entry_points(group="motionlog.view_routes")}
    assert "builtin" in routes


def test_encode_columns_matches_row_by_row():
    rng = np.random.default_rng(0)
    n = 50
    cols = {
        "log_time": np.arange(n, dtype=np.int64) * 10,
        "stamp": np.arange(n, dtype=np.int64) * 10 + 3,
        "frame_id": np.array(["f"] * n, dtype=object),
        "linear_acceleration": rng.normal(size=(n, 3)),
        "angular_velocity": rng.normal(size=(n, 3)),
        "orientation": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
    }
    lt, pt, data = encode_columns(c.IMU, cols)
    assert np.array_equal(lt, pt)
    for i in range(n):
        row = {k: v[i] for k, v in cols.items() if k != "log_time"}
        assert data[i] == encode(build(c.IMU, row), c.IMU)
    cols["frame_id"] = np.array([f"f{i}" for i in range(n)], dtype=object)  # not fixed
    _, _, data2 = encode_columns(c.IMU, cols)
    assert data2[7] == encode(build(c.IMU, {k: v[7] for k, v in cols.items()}), c.IMU)


def test_time_window_and_resampling():
    w = TimeWindow(0.03, 1)  # 30 ms
    ts = np.array([0, 10, 20, 30, 45, 80]) * 1_000_000
    got = [w.push(int(t), [float(i)]).ravel().tolist() for i, t in enumerate(ts)]
    assert got == [[0], [0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4], [5]]
    w2 = TimeWindow(0.03, 1)
    w2.extend(ts[:4], np.arange(4.0)[:, None])
    w2.extend(ts[4:], np.arange(4.0, 6.0)[:, None])
    assert w2.values().ravel().tolist() == [5] and w2.times().tolist() == [80_000_000]

    t = np.array([0, 10, 20]) * 1_000_000
    v = np.array([[0.0], [1.0], [4.0]])
    grid = np.array([-5, 0, 5, 15, 20, 25]) * 1_000_000
    lin = resample_to_grid(t, v, grid).ravel()
    assert np.isnan(lin[0]) and np.isnan(lin[-1]) and lin[1:5].tolist() == [0.0, 0.5, 2.5, 4.0]
    prev = resample_to_grid(t, v, grid, "previous").ravel()
    assert np.isnan(prev[0]) and prev[1:5].tolist() == [0.0, 0.0, 1.0, 4.0]
    near = resample_to_grid(t, v, grid[1:5] + 1_000_000, "nearest").ravel()
    assert near[:3].tolist() == [0.0, 1.0, 4.0] and np.isnan(near[3])  # 21 ms: after the last
    gap = resample_to_grid(np.array([0, 100]) * 1_000_000, np.array([[0.0], [1.0]]),
                           np.array([50_000_000]), max_gap_s=0.05)  # fmt: skip
    assert np.isnan(gap[0, 0])


def test_grid_aligner_is_independent_of_batch_boundaries():
    """100 Hz IMU and 120 Hz markers onto a 50 Hz grid, fed in different splits."""
    imu_t = np.arange(300) * 10_000_000 + 1_000_000
    mk_t = np.arange(360) * 8_333_333
    imu_v, mk_v = np.sin(imu_t / 1e8)[:, None], np.cos(mk_t / 1e8)[:, None]

    def feed(step_imu: int, step_mk: int):
        g = GridAligner({"/imu": 1, "/mk": 1}, rate_hz=50)
        times, vals = [], []
        for i in range(0, 400, 1):
            a, b = i * step_imu, i * step_mk
            if a < 300:
                g.push("/imu", imu_t[a : a + step_imu], imu_v[a : a + step_imu])
            if b < 360:
                g.push("/mk", mk_t[b : b + step_mk], mk_v[b : b + step_mk])
            t, v = g.ready()
            times.append(t)
            vals.append(np.hstack([v["/imu"], v["/mk"]]))
        return np.concatenate(times), np.vstack(vals)

    t1, v1 = feed(1, 1)
    t2, v2 = feed(37, 5)
    assert np.array_equal(t1, t2) and np.array_equal(v1, v2)
    assert t1[0] == 20_000_000 and np.all(np.diff(t1) == 20_000_000)
    expect = np.interp(t1, imu_t, imu_v[:, 0])
    assert np.allclose(v1[:, 0], expect, atol=1e-12)


def test_process_in_file_errors_are_one_line(log2, tmp_path):
    res = motionlog("process", "window_mean", "--in", str(tmp_path / "none.mcap"))
    assert res.returncode == 2 and res.stderr.startswith("motionlog: ")
    assert len(res.stderr.strip().splitlines()) == 1
    res = motionlog("process", "window_mean", "-o", str(tmp_path / "x.mcap"))
    assert res.returncode == 2 and "-o needs --in FILE" in res.stderr
    res = motionlog("process", "window_mean", "--in", str(log2), "-o", str(log2))
    assert res.returncode == 2 and "would overwrite the input" in res.stderr
    assert not Path(str(log2) + ".partial").exists()


def test_per_message_samples_give_the_same_file(log2, tmp_path):
    """Batched samples (the default) and --per-message (for other Zenoh clients) on the bus
    write the same file."""
    outs = []
    for k, extra in enumerate(([], ["--per-message"])):
        out = tmp_path / f"pm{k}.mcap"
        res = motionlog("replay", str(log2), "-o", str(out), "--max", "--processors",
                        "echo,window_mean", "--prefix", f"test/pm{k}", *extra)  # fmt: skip
        assert res.returncode == 0, res.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_a_replay_output_replays_again_with_its_chunks_copied(log2, tmp_path):
    """An output (copied input chunks grouped with derived ones) is itself a source whose
    chunks copy: the same messages as re-writing them, in mcap's own order."""
    from mcap.reader import make_reader

    first = tmp_path / "first.mcap"
    run_log(log2, ["echo"], first)
    again, rewritten = tmp_path / "again.mcap", tmp_path / "rewritten.mcap"
    run_log(first, [("window_mean", {"window": "3"})], again)
    run_log(first, [("window_mean", {"window": "3"})], rewritten, copy_inputs=False)
    assert channels(again) == channels(rewritten)
    with open(again, "rb") as f:
        found = make_reader(f, validate_crcs=True).iter_messages(log_time_order=True)
        want = [(c.topic, m.log_time, m.sequence, m.data) for _s, c, m in found]
    with LogReader(again) as r:
        assert any(len(g) > 2 for g in r._ordered)  # derived, echo and input chunks together
        assert [(m.topic, m.log_time, m.sequence, m.data) for m in r.raw_messages()] == want
