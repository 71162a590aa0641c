"""File importers: each turns one file into a Session (streams, devices, metadata).

``import_files`` merges several files into one session, each file its own device with its
own clock. When two files produce the same topic, the later one is published under
``<topic>/<device>`` so nothing is overwritten.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from pathlib import Path

from motionlog.schemas.errors import MotionlogError

from ..samples import Session

FORMATS = {
    ".bvh": "bvh",
    ".c3d": "c3d",
    ".trc": "trc",
    ".xdf": "xdf",
    ".xdfz": "xdf",
    ".csv": "csv",
    ".tsv": "csv",
    ".txt": "csv",
    ".mp4": "video",
    ".avi": "video",
    ".mov": "video",
    ".mkv": "video",
    ".webm": "video",
}


def file_format(path: Path) -> str:
    """The importer for ``path``, from its extension."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        known = ", ".join(sorted(FORMATS))
        raise MotionlogError(f"{path}: unknown file type {path.suffix!r} (known: {known})")
    return fmt


def import_file(
    path: str | Path,
    device: str | None = None,
    mapping: str | Path | None = None,
    bvh_unit: str = "auto",
) -> Session:
    """One file as a session."""
    path = Path(path)
    if not path.is_file():
        raise MotionlogError(f"{path}: no such file")
    fmt = file_format(path)
    if fmt == "bvh":
        from .bvh import import_bvh

        return import_bvh(path, device, bvh_unit)
    if fmt == "c3d":
        from .c3d import import_c3d

        return import_c3d(path, device)
    if fmt == "trc":
        from .trc import import_trc

        return import_trc(path, device)
    if fmt == "xdf":
        from .xdf import import_xdf

        return import_xdf(path, device)
    if fmt == "csv":
        from .csv import import_csv

        if mapping is None:
            raise MotionlogError(f"{path}: a CSV import needs --map mapping.toml")
        return import_csv(path, mapping, device)
    from .video import import_video

    return import_video(path, device)


def merge(sessions: Sequence[Session]) -> Session:
    """One session from several; device names and colliding topics are made unique."""
    out = Session(streams=[], devices=[])
    topics: set[str] = set()
    names: set[str] = set()
    for s in sessions:
        for dev in s.devices:
            if dev.name in names:
                raise MotionlogError(
                    f"device {dev.name!r} comes from two files; name them with --device"
                )
            names.add(dev.name)
        renamed: dict[tuple[str, str], str] = {}
        for st in s.streams:
            topic = st.topic
            if topic in topics:
                topic = f"{st.topic}/{st.device.replace('.', '_')}"
                renamed[(st.device, st.topic)] = topic
                st.topic = topic
            topics.add(topic)
        for dev in s.devices:
            dev.topics = [renamed.get((dev.name, t), t) for t in dev.topics]
        out.streams += s.streams
        out.devices += s.devices
        out.metadata.update(s.metadata)
        out.attachments += s.attachments
    return out


def _guarded(path, name: str, mapping, bvh_unit: str) -> Session:
    """One file's import; a damaged file that trips a reader library is one line too."""
    try:
        session = import_file(path, name, mapping, bvh_unit)
    except MotionlogError:
        raise
    except Exception as exc:  # noqa: BLE001 - ezc3d, pyxdf, av raise many kinds on bad bytes
        fmt = file_format(Path(path))
        why = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise MotionlogError(f"{path}: damaged {fmt.upper()} file ({why})") from None
    from .verify import verify_session

    verify_session(session, Path(path))
    return session


def import_files(
    paths: Sequence[str | Path],
    device: str | None = None,
    mapping: str | Path | None = None,
    bvh_unit: str = "auto",
) -> Session:
    """Several files as one session (``device`` names the first file's device, then
    ``<device>_2``, ...)."""
    if not paths:
        raise MotionlogError("import: no input files")
    from .common import device_name

    sessions = []
    used: set[str] = set()
    for k, p in enumerate(paths):
        given = device
        if given is None and mapping is not None and file_format(Path(p)) == "csv":
            from .csv import load_mapping

            given = load_mapping(mapping).get("device", {}).get("name")
        base = device_name(Path(p), given)
        name = base if device is None or k == 0 else f"{base}_{k + 1}"
        n = 2
        while name in used:  # two files with the same stem
            name, n = f"{base}_{n}", n + 1
        used.add(name)
        sessions.append(_guarded(p, name, mapping, bvh_unit))
    session = merge(sessions)
    from .bvh import add_bone_segments

    add_bone_segments(session)
    session.metadata["motionlog.session"] = {
        "source": "import",
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "files": [{"path": str(p), "format": file_format(Path(p))} for p in paths],
        "time_base": "host time = file time (t = 0 at a file's first sample) unless the "
        "format records a recorder clock (XDF clock offsets); each file is its own device",
    }
    return session
