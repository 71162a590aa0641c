"""A rig config file lists live sources; ``record_live`` records them into one raw log.

``rig.toml``::

    [session]                 # optional, copied into the motionlog.session record
    subject = "S01"

    [[sources]]
    kind = "bvh_tcp"          # Axis Neuron's BVH broadcast
    device = "axis_neuron"
    host = "127.0.0.1"
    port = 7001
    hierarchy = "skeleton.bvh"   # a BVH file of the same skeleton (relative to this file)
    frame_rate = 60.0         # default: the hierarchy file's Frame Time
    unit = "cm"

    [[sources]]
    kind = "lsl"
    name = "BioSemi"          # or type = "EEG", source_id = "..."
    device = "eeg"
"""

from __future__ import annotations

import datetime as _dt
import time
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from motionlog.schemas.errors import MotionlogError

from ..samples import Session
from .base import LiveSource

KINDS = ("bvh_tcp", "lsl")


def load_config(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        cfg = tomllib.loads(path.read_text())
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise MotionlogError(f"{path}: bad TOML ({exc})") from None
    cfg["_path"] = str(path)
    return cfg


def make_sources(cfg: dict[str, Any], sinks: Sequence[Any] = ()) -> list[LiveSource]:
    """The source objects a config lists (not yet started)."""
    where = cfg.get("_path", "rig config")
    base = Path(where).parent
    specs = cfg.get("sources", [])
    if not specs:
        raise MotionlogError(f"{where}: no [[sources]]")
    out: list[LiveSource] = []
    for k, spec in enumerate(specs):
        spec = dict(spec)
        kind = spec.pop("kind", None)
        if kind not in KINDS:
            raise MotionlogError(f"{where}: sources[{k}].kind {kind!r} not one of {KINDS}")
        try:
            if kind == "bvh_tcp":
                from .bvh_tcp import BvhTcpSource

                hier = Path(spec.pop("hierarchy"))
                out.append(BvhTcpSource(hierarchy=hier if hier.is_absolute() else base / hier,
                                        sinks=sinks, **spec))  # fmt: skip
            else:
                from .lsl import LslInletSource

                out.append(LslInletSource(sinks=sinks, **spec))
        except (TypeError, KeyError) as exc:
            raise MotionlogError(f"{where}: sources[{k}] ({kind}): {exc}") from None
    names = [s.device for s in out]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise MotionlogError(f"{where}: device {sorted(dup)[0]!r} listed twice")
    return out


def capture(
    sources: Sequence[LiveSource],
    duration: float,
    sink_factory: Callable[[dict[str, str]], Any] | None = None,
) -> Session:
    """Run the sources for ``duration`` seconds and merge what they received.

    ``sink_factory(topics)`` (e.g. the bus publisher) is made once every source is connected
    and gets every sample as it arrives."""
    from ..importers import merge

    started: list[LiveSource] = []
    sink = None
    try:
        for s in sources:
            s.connect()
        if sink_factory is not None:
            topics: dict[str, str] = {}
            for s in sources:
                topics.update(s.live_topics())
            sink = sink_factory(topics)
            for s in sources:
                s.sinks.append(sink)
        for s in sources:
            s.start()
            started.append(s)
        end = time.monotonic() + duration
        while time.monotonic() < end:
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
            if any(s.error for s in started):
                break
    finally:
        for s in sources:
            s.stop()
        if sink is not None:
            sink.close()
    for s in started:
        if s.error is not None:
            raise MotionlogError(f"{s.kind} {s.device}: {s.error}")
    return merge([s.session() for s in sources])


def record_live(
    config: str | Path | dict[str, Any],
    path: str | Path,
    duration: float,
    sinks: Sequence[Any] = (),
    publish: Any = None,
    wait_for: Sequence[str] = (),
) -> Any:
    """Record the sources of a rig config for ``duration`` s into ``path``; the recorder's stats.

    ``sinks`` receive every sample as it arrives; ``publish`` (a ``schemas.bus.BusConfig``)
    puts them on the Zenoh bus live (after ``wait_for`` processors are there)."""
    from ..recorder import record_session

    cfg = config if isinstance(config, dict) else load_config(config)
    if duration <= 0:
        raise MotionlogError(f"record: duration must be positive, got {duration}")
    from ..importers.bvh import add_bone_segments

    factory = None
    if publish is not None:
        from motionlog.schemas.bus import BusSink

        def factory(topics: dict[str, str]) -> Any:
            return BusSink(publish, topics, wait_for=wait_for)

    session = capture(make_sources(cfg, sinks), duration, factory)
    add_bone_segments(session)
    session.metadata["motionlog.session"] = {
        **cfg.get("session", {}),
        "source": "live",
        "config": cfg.get("_path", ""),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    return record_session(session, path, progress=False)
