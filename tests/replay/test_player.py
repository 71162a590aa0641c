"""The player and bus config on their own (one real Zenoh session, subscribers in-process)."""

from __future__ import annotations

import json
import threading

from motionlog.replay.player import Player, PlayOptions
from motionlog.schemas.bus import DATA, END, BusConfig, Inbox, StreamEnd, open_session
from motionlog.schemas.log import LogReader

from .logs import channels, free_port, write_log


def test_loop_repeats_the_stream_with_an_end_between_passes(tmp_path):
    src = write_log(tmp_path / "in.mcap", seconds=1.0, seed=4, markers=False)
    bus = BusConfig(listen=[f"tcp/127.0.0.1:{free_port()}"], prefix="test/loop")
    session = open_session(bus, hub=True)
    try:
        with LogReader(src) as reader:
            total = reader.message_count
            inbox = Inbox(session, bus.keys, reader.topics, capacity=100_000)
            stop = threading.Event()
            sent = [0]

            def progress(n: int) -> None:
                sent[0] += n
                if sent[0] > 2 * total:
                    stop.set()

            player = Player(
                session, bus.keys, reader, reader.topics, PlayOptions(rate=None, loop=True)
            )
            result = player.play(stop=stop, progress=progress)
        assert not result.complete
        # split each topic's stream at its own end markers: ordering across topics (keys)
        # is not guaranteed on the bus, only within one
        passes: dict[str, list[list]] = {t: [[]] for t in reader.topics}
        ends: dict[str, list[StreamEnd]] = {t: [] for t in reader.topics}
        while True:
            batch = inbox.get_batch(timeout=2.0)
            if not batch:
                break
            for topic, (lt, pt, _s, kind), data in batch:
                if kind == DATA:
                    passes[topic][-1].append((lt, pt, data))
                elif kind == END:
                    ends[topic].append(StreamEnd.parse(data))
                    passes[topic].append([])
        file = channels(src)
        assert set(passes) == set(file)
        for topic, runs in passes.items():
            assert len(ends[topic]) >= 3, topic
            assert runs[0] == file[topic] and runs[1] == file[topic], topic  # whole passes
            assert ends[topic][0].complete and ends[topic][1].complete
            assert not ends[topic][-1].complete  # the cut pass says so
        assert sum(len(r) for runs in passes.values() for r in runs) == result.messages
        inbox.close()
    finally:
        session.close()


def test_zenoh_config_file_is_used(tmp_path):
    cfg = tmp_path / "z.json5"
    cfg.write_text(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": ["tcp/10.9.9.9:7447"]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    z = BusConfig(config_file=str(cfg), connect=["tcp/127.0.0.1:7000"]).zenoh_config(hub=False)
    assert json.loads(z.get_json("mode")) == "client"
    assert json.loads(z.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7000"]  # flag wins
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: ")
    import pytest

    from motionlog.schemas.errors import MotionlogError

    with pytest.raises(MotionlogError, match="bad Zenoh config"):
        BusConfig(config_file=str(bad)).zenoh_config(hub=False)
