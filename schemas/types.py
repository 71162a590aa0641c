"""ROS 2 message types and their CDR codec (rosbags' typestore, chosen by bench/codec.py).

Standard types come from the ROS 2 Jazzy store; the project's own types are the ``.msg``
files next to this module, registered as package ``motionlog_msgs``.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MSG_DIR = Path(__file__).with_name("msg")
OWN_PACKAGE = "motionlog_msgs"


@cache
def typestore():
    """The shared typestore: ROS 2 Jazzy types plus ``motionlog_msgs``."""
    store = get_typestore(Stores.ROS2_JAZZY)
    defs: dict[str, Any] = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        defs.update(get_types_from_msg(path.read_text(), f"{OWN_PACKAGE}/msg/{path.stem}"))
    store.register(defs)
    return store


def msg_class(typename: str) -> type:
    """The message dataclass for ``typename`` (e.g. ``sensor_msgs/msg/Imu``)."""
    try:
        return typestore().types[typename]
    except KeyError:
        from .errors import MotionlogError

        raise MotionlogError(f"unknown message type {typename!r}") from None


@cache
def schema_text(typename: str) -> str:
    """The concatenated ROS 2 schema text (with dependencies) that MCAP ``ros2msg`` stores."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def encode(msg: Any, typename: str) -> bytes:
    """CDR bytes of one message."""
    return bytes(typestore().serialize_cdr(msg, typename))


def decode(data: bytes | memoryview, typename: str) -> Any:
    """One message from its CDR bytes."""
    return typestore().deserialize_cdr(data, typename)


def time_msg(ns: int):
    """``builtin_interfaces/Time`` for int64 nanoseconds (non-negative)."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return msg_class("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)


def header(ns: int, frame_id: str = ""):
    """``std_msgs/Header`` stamped at ``ns`` nanoseconds."""
    return msg_class("std_msgs/msg/Header")(stamp=time_msg(ns), frame_id=frame_id)


def time_ns(t: Any) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time``."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)
