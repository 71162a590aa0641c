"""Live sources on the Zenoh bus while recording (skips until schemas/bus.py is here)."""

from __future__ import annotations

import importlib.util
import socket
import threading
import time

import numpy as np
import pytest

from motionlog.capture.sources.rig import record_live
from motionlog.schemas.log import LogReader
from tests.capture.test_import_bvh import SMALL
from tests.capture.test_live_sources import FakeAxisNeuron, _frames


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


pytestmark = pytest.mark.skipif(
    not _has("motionlog.schemas.bus"), reason="schemas/bus.py not merged yet"
)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_record_live_publishes_every_frame_on_the_bus(tmp_path):
    import zenoh

    from motionlog.schemas.bus import BusConfig, unpack_stamp
    from motionlog.schemas.types import decode

    sub_ep, hub_ep = f"tcp/127.0.0.1:{_port()}", f"tcp/127.0.0.1:{_port()}"
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", f'["{sub_ep}"]')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    got: list[tuple[bytes, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            got.append((sample.payload.to_bytes(), sample.attachment.to_bytes()))

    session = zenoh.open(cfg)
    sub = session.declare_subscriber("motionlog/mocap/skeleton", on_sample)
    try:
        hier = tmp_path / "skeleton.bvh"
        hier.write_text(SMALL)
        frames = _frames(20)
        sender = FakeAxisNeuron(frames, wait_s=0.8)
        rig = {
            "sources": [
                {
                    "kind": "bvh_tcp",
                    "device": "neuron",
                    "host": "127.0.0.1",
                    "port": sender.port,
                    "hierarchy": str(hier),
                    "frame_rate": 60.0,
                }
            ]
        }
        out = tmp_path / "live.mcap"
        record_live(rig, out, 2.0, publish=BusConfig(connect=[sub_ep], listen=[hub_ep]))
        time.sleep(0.2)
    finally:
        sub.undeclare()
        session.close()
    with LogReader(out) as r:
        skel = r.channel("/mocap/skeleton")
    data = [(p, unpack_stamp(a)) for p, a in got if p and unpack_stamp(a)[3] == 0]
    assert len(data) == len(skel) == 20
    assert [s[0] for _p, s in data] == skel.log_time.tolist()  # host receive time travels
    msg = decode(data[5][0], "sensor_msgs/msg/JointState")
    assert np.allclose(msg.position, skel["position"][5])
