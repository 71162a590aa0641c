"""The CDR codec and the vectorized fixed-layout path, against rosbags and mcap_ros2."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from motionlog.capture.recorder import record_session
from motionlog.schemas import catalogue as c
from motionlog.schemas.columns import build, flatten
from motionlog.schemas.layout import decode_fixed, encode_fixed
from motionlog.schemas.log import LogReader, LogWriter, payloads_to_columns
from motionlog.schemas.types import encode, schema_text
from tests.conftest import small_session

ROWS = {
    c.IMU: {"stamp": 1_767_225_600_123_456_789, "frame_id": "pelvis_imu",
            "linear_acceleration": (0.1, -0.2, 9.81), "angular_velocity": (1.0, 2.0, 3.0),
            "orientation": (0.0, 0.0, 0.6, 0.8)},
    c.JOINT_STATE: {"stamp": 5, "name": list(c.GLOVE_JOINTS), "position": np.linspace(0, 1, 22)},
    c.COMPRESSED_IMAGE: {"stamp": 7, "format": "jpeg", "data": b"\xff\xd8\xff\xd9"},
    c.INSOLE: {"stamp": 9, "cell_names": list(c.INSOLE_CELLS),
               "pressures": np.arange(8, dtype=np.float32) * 10},
    c.MARKERS: {"stamp": 11, "names": ["LASI", "RASI"], "positions": [1.0, 2.0, 3.0, np.nan, 0, 0],
                "visible": [True, False]},
    c.STAMP_EVENT: {"stamp": 13, "device": "left_insole", "device_time": 42_000_000_001,
                    "stamp_index": 3, "confidence": 0.75},
    c.GAIT_STATE: {"stamp": 15, "phase": 0.25, "speed": 1.2, "pelvis_velocity": (1.2, 0, 0.05),
                   "pelvis_position": (3.0, 0.1, 0.95), "heading": 3.14, "left_stance": True,
                   "right_stance": False, "walking": True},
    c.SCALARS: {"stamp": 17, "names": ["a", "b"], "values": [0.5, -1.5]},
}  # fmt: skip


def test_every_type_reads_back_with_an_independent_reader(tmp_path):
    """mcap + mcap_ros2 decode our files from the schema text stored in them alone."""
    path = tmp_path / "types.mcap"
    with LogWriter(path) as w:
        for i, (typename, row) in enumerate(ROWS.items()):
            w.write_message(f"/test/{i}", typename, build(typename, row), 100 + i, row["stamp"])
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        seen = {}
        for schema, channel, message, obj in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.data.decode() == schema_text(schema.name)
            seen[schema.name] = (message, obj)
    assert set(seen) == set(ROWS) and summary.statistics.message_count == len(ROWS)
    for typename, row in ROWS.items():
        message, obj = seen[typename]
        assert message.publish_time == row["stamp"]
        stamp = obj.header.stamp
        assert stamp.sec * 1_000_000_000 + stamp.nanosec == row["stamp"]
    imu = seen[c.IMU][1]
    assert imu.header.frame_id == "pelvis_imu"
    assert (imu.linear_acceleration.x, imu.linear_acceleration.z) == (0.1, 9.81)
    assert imu.orientation.w == 0.8
    assert list(seen[c.JOINT_STATE][1].name) == list(c.GLOVE_JOINTS)
    assert np.allclose(seen[c.JOINT_STATE][1].position, np.linspace(0, 1, 22))
    assert bytes(seen[c.COMPRESSED_IMAGE][1].data) == b"\xff\xd8\xff\xd9"
    assert np.allclose(seen[c.INSOLE][1].pressures, np.arange(8) * 10)
    assert list(seen[c.MARKERS][1].visible) == [True, False]
    assert seen[c.STAMP_EVENT][1].device_time.nanosec == 1
    assert seen[c.GAIT_STATE][1].walking is True
    assert list(seen[c.SCALARS][1].values) == [0.5, -1.5]


@pytest.mark.parametrize("typename", sorted(ROWS))
def test_fixed_layout_is_byte_identical_to_rosbags(typename):
    rng = np.random.default_rng(1)
    row = ROWS[typename]
    n = 50
    numeric = {
        k: np.asarray(v)
        for k, v in row.items()
        if not isinstance(v, (str, bytes, list)) or k in ("positions", "values", "visible")
    }
    cols = {}
    for k, v in numeric.items():
        if v.dtype == bool:
            cols[k] = rng.random((n, *v.shape)) > 0.5
        elif k in ("stamp", "device_time"):
            cols[k] = np.sort(rng.integers(1, 2**31, size=n)) * 1000
        elif k == "stamp_index":
            cols[k] = np.arange(n, dtype=np.uint32)
        else:
            cols[k] = rng.normal(size=(n, *v.shape)).astype(v.dtype)
    static = {k: v for k, v in row.items() if k not in cols}
    rows = [{**static, **{k: col[i] for k, col in cols.items()}} for i in range(n)]
    reference = [encode(build(typename, r), typename) for r in rows]
    fast = encode_fixed(reference[0], typename, cols, n)
    if typename == c.COMPRESSED_IMAGE:  # a blob has no fixed layout
        assert fast is None and decode_fixed(reference, typename) is None
        return
    assert fast is not None
    assert [bytes(p) for p in fast] == reference
    decoded = decode_fixed(reference, typename)
    for k, col in cols.items():
        want = np.asarray(col).reshape(n, -1).astype(decoded[k].dtype)
        assert np.array_equal(decoded[k].reshape(n, -1), want, equal_nan=True), k


def test_varying_layout_falls_back_to_rosbags():
    """Marker names that change between frames defeat the fixed layout, not the reader."""
    payloads = [
        encode(build(c.MARKERS, {"stamp": i, "names": names, "positions": [0.0] * 3 * len(names),
                                 "visible": [True] * len(names)}), c.MARKERS)
        for i, names in enumerate([["A"], ["B"], ["A", "B"]])
    ]  # fmt: skip
    assert decode_fixed(payloads, c.MARKERS) is None
    cols = payloads_to_columns(payloads, c.MARKERS)
    assert [list(n) for n in cols["names"]] == [["A"], ["B"], ["A", "B"]]
    assert list(cols["stamp"]) == [0, 1, 2]


def test_recorded_channels_decode_like_rosbags(tmp_path):
    """LogReader.channel (vectorized) equals decoding every message with rosbags."""
    path = tmp_path / "s.mcap"
    record_session(small_session(3.0), path, progress=False)
    with LogReader(path) as log:
        for topic, info in log.channels.items():
            ch = log.channel(topic)
            objs = [obj for _m, obj in log.messages([topic])]
            assert len(ch) == len(objs) == info.count
            slow = [flatten(o, info.type) for o in objs]
            for key, col in ch.columns.items():
                if topic == "/mocap/markers" and key == "positions":
                    col = col.reshape(len(ch), -1)
                for i in (0, len(ch) // 2, len(ch) - 1):
                    a, b = col[i], slow[i][key]
                    if isinstance(b, (str, bytes, list)):
                        assert a == b, (topic, key)
                    else:
                        assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
