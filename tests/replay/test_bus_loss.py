"""Messages lost on the bus make the collected file partial, never a silent hole.

A test publisher on a real hub session sends numbered batches (schemas/framing.py) and
leaves one out; the collector (its own Zenoh session, in a thread) must flag the file.
"""

from __future__ import annotations

import json
import threading
import time

import pytest

from motionlog.replay.collector import Collector, CollectorJob
from motionlog.schemas import framing
from motionlog.schemas.bus import (
    DATA,
    END,
    STAMP,
    BusConfig,
    SequenceCheck,
    StreamEnd,
    open_session,
)
from motionlog.schemas.catalogue import IMU
from motionlog.schemas.log import LogReader

from .logs import free_port

TOPIC = "/imu/pelvis"
PAYLOAD = b"\x00\x01\x00\x00" + bytes(60)  # CDR header + body: passes the sample guard


def _collect(tmp_path, send) -> dict:
    """Run a collector on ``TOPIC`` while ``send(hub_session, key)`` publishes; returns the
    replay record and the log times written."""
    port = free_port()
    hub_bus = BusConfig(listen=[f"tcp/127.0.0.1:{port}"], prefix="test/loss")
    hub = open_session(hub_bus, hub=True)
    out = tmp_path / "out.mcap"
    try:
        seen = threading.Event()
        tokens = hub.liveliness().declare_subscriber(
            hub_bus.keys.nodes_pattern, lambda _s: seen.set(), history=True
        )
        job = CollectorJob(
            str(out), BusConfig(connect=[f"tcp/127.0.0.1:{port}"], prefix="test/loss"),
            [(TOPIC, IMU, {})],
        )  # fmt: skip
        collector = Collector(job)
        session = open_session(job.bus, hub=False)
        done: dict = {}
        worker = threading.Thread(target=lambda: done.update(collector.run(session)))
        worker.start()
        assert seen.wait(10), "the collector never came on the bus"
        time.sleep(0.2)
        send(hub, hub_bus.keys.key(TOPIC))
        worker.join(30)
        assert not worker.is_alive(), "the collector did not finish"
        session.close()
        tokens.undeclare()
    finally:
        hub.close()
    with LogReader(out) as r:
        times = [m.log_time for m in r.raw_messages([TOPIC])]
    return {"record": done, "times": times}


def _batches(n: int, per: int) -> list[tuple[int, bytes]]:
    """``n`` messages numbered 0.. in batches of ``per``: (last, first log time, count,
    payload) each."""
    out = []
    for first in range(0, n, per):
        recs = [(1000 + i, 1000 + i, i, PAYLOAD) for i in range(first, min(n, first + per))]
        out.append((recs[-1][0], recs[0][0], len(recs), framing.pack_records(recs)))
    return out


def _end(session, key: str, last: int, sent: int) -> None:
    doc = json.dumps({"complete": True, "reason": "", "errors": 0, "messages": sent})
    session.put(key, doc.encode(), attachment=STAMP.pack(last, 0, sent, END))


@pytest.mark.parametrize("dropped", [3, 9])  # a batch in the middle; the last one, before END
def test_a_dropped_batch_marks_the_file_partial(tmp_path, dropped):
    batches = _batches(100, 10)

    def send(session, key: str) -> None:
        for k, (last, first, count, payload) in enumerate(batches):
            if k != dropped:  # lost on the way
                session.put(key, payload, attachment=STAMP.pack(last, first, count, framing.BATCH))
        _end(session, key, 1099, 100)

    got = _collect(tmp_path, send)
    rec = got["record"]
    assert rec["partial"] is True
    assert rec["reasons"] == [f"{TOPIC}: 10 messages lost on the bus (sequence numbers missing)"]
    lost = set(range(1000 + 10 * dropped, 1010 + 10 * dropped))
    assert got["times"] == [t for t in range(1000, 1100) if t not in lost]  # the rest is kept


def test_a_dropped_single_message_sample_marks_the_file_partial(tmp_path):
    def send(session, key: str) -> None:
        for i in range(20):
            if i != 7:
                session.put(key, PAYLOAD, attachment=STAMP.pack(1000 + i, 1000 + i, i, DATA))
        _end(session, key, 1019, 20)

    rec = _collect(tmp_path, send)["record"]
    assert rec["partial"] is True
    assert rec["reasons"] == [f"{TOPIC}: 1 messages lost on the bus (sequence numbers missing)"]


def test_nothing_lost_is_complete(tmp_path):
    batches = _batches(50, 7)

    def send(session, key: str) -> None:
        for last, first, count, payload in batches:
            session.put(key, payload, attachment=STAMP.pack(last, first, count, framing.BATCH))
        _end(session, key, 1049, 50)

    got = _collect(tmp_path, send)
    assert got["record"]["partial"] is False and got["times"] == list(range(1000, 1050))


def test_sequence_check_of_a_late_joiner_counts_from_its_first_message():
    check = SequenceCheck(["/a"], from_zero=False)
    for s in (40, 41, 42):
        check.data("/a", s)
    check.end("/a", StreamEnd(True, "", 0, messages=43))
    assert check.lost == {}
    check.end("/a", StreamEnd(True, "", 0, messages=45))
    assert check.reasons() == ["/a: 2 messages lost on the bus (sequence numbers missing)"]


def test_guard_opens_a_topics_next_stream_only_at_message_zero():
    from motionlog.schemas.bus_guard import SampleGuard

    guard = SampleGuard([TOPIC])
    batch = _batches(3, 3)[0][3]
    end = json.dumps({"complete": True, "messages": 3}).encode()
    assert guard.check(TOPIC, STAMP.pack(1002, 1000, 3, framing.BATCH), batch) is not None
    assert guard.check(TOPIC, STAMP.pack(1002, 0, 3, END), end) is not None
    assert guard.check(TOPIC, STAMP.pack(1003, 1003, 3, DATA), PAYLOAD) is None  # late
    assert guard.rejected == {TOPIC: {"after end of stream": 1}}
    again = guard.check(TOPIC, STAMP.pack(1002, 1000, 3, framing.BATCH), batch)  # a --loop pass
    assert again is not None and again[1].sequence.tolist() == [0, 1, 2]


def test_a_stalled_collector_never_leaves_a_silently_short_file(tmp_path):
    """SIGSTOP the collector for 6 s mid-replay (longer than Zenoh's default 5 s before a
    blocked link is closed): the replay still finishes, and the file is either whole or
    partial naming what was lost, never short and complete."""
    import os
    import signal

    from motionlog.replay.orchestrator import Replay, ReplayRequest, plan
    from motionlog.replay.player import PlayOptions

    from .logs import channels, write_log

    src = write_log(tmp_path / "in.mcap", seconds=60.0, seed=3)
    out = tmp_path / "out.mcap"
    req = ReplayRequest(str(src), str(out), ["echo"], play=PlayOptions(rate=None),
                        bus=BusConfig(prefix="test/stall"), progress=False)  # fmt: skip
    replay = Replay(req, plan(req))

    def stall() -> None:
        while not replay.playing:
            time.sleep(0.01)
        pid = replay.children["collector"].pid
        os.kill(pid, signal.SIGSTOP)
        time.sleep(6.0)
        os.kill(pid, signal.SIGCONT)

    pauser = threading.Thread(target=stall, daemon=True)
    pauser.start()
    done: dict = {}
    worker = threading.Thread(target=lambda: done.update(res=replay.run()), daemon=True)
    worker.start()
    worker.join(90)
    assert not worker.is_alive(), "the replay hung after the collector's stall"
    with LogReader(out) as r:
        rec = r.metadata()["motionlog.replay"]
    got, want = channels(out), channels(src)
    echoed = [t for t in want if "/echo" + t in got]
    whole = all(got[t] == want[t] for t in want)
    whole = whole and all(got["/echo" + t] == want[t] for t in echoed)
    if not rec["partial"]:
        assert whole, "a complete-looking file is missing messages"
    else:
        assert any("lost on the bus" in why for why in rec["reasons"]), rec["reasons"]


@pytest.mark.parametrize("dropped", [None, 3])  # nothing lost; one batch of 10 lost
def test_live_recording_checks_the_numbering_of_the_outputs_it_records(tmp_path, dropped):
    """`record --publish --record-outputs`: the processor outputs the recorder writes into
    the file are numbered per topic like every bus stream; a batch that never arrives
    makes the recording say so (``motionlog.recording`` reasons), the rest is written."""
    from motionlog.capture.recorder import record_session
    from motionlog.schemas.bus import BusSink
    from tests.conftest import small_session

    port = free_port()
    bus = BusConfig(listen=[f"tcp/127.0.0.1:{port}"], prefix="test/liveloss")
    out_topic = "/echo/imu/pelvis"
    sink = BusSink(bus, {TOPIC: IMU}, timeout_s=20.0, outputs={out_topic: IMU})
    node = open_session(BusConfig(connect=[f"tcp/127.0.0.1:{port}"], prefix="test/liveloss"),
                        hub=False)  # fmt: skip
    key = bus.keys.key(out_topic)

    def processor() -> None:  # a node's outputs: numbered batches, then the end of stream
        time.sleep(0.3)
        for k, (last, first, count, payload) in enumerate(_batches(100, 10)):
            if k != dropped:
                node.put(key, payload, attachment=STAMP.pack(last, first, count, framing.BATCH))
        _end(node, key, 1099, 100)

    sender = threading.Thread(target=processor)
    sender.start()
    try:
        stats = record_session(small_session(2.0), tmp_path / "raw.mcap", sinks=[sink],
                               progress=False)  # fmt: skip
    finally:
        sender.join(10)
        node.close()
    with LogReader(tmp_path / "raw.mcap") as r:
        rec = r.metadata()["motionlog.recording"]
        times = [m.log_time for m in r.raw_messages([out_topic])]
    if dropped is None:
        assert stats.reasons == [] and rec == {"complete": True, "error": ""}
        assert times == list(range(1000, 1100))
        return
    why = f"{out_topic}: 10 messages lost on the bus (sequence numbers missing)"
    assert stats.reasons == [why]
    assert rec["complete"] is True and rec["outputs_partial"] is True and rec["reasons"] == [why]
    lost = set(range(1000 + 10 * dropped, 1010 + 10 * dropped))
    assert times == [t for t in range(1000, 1100) if t not in lost]
