"""The end of a replay's output file, written the one way both transports write it.

A replay over the bus (the collector) and one in-process (``run_log``) must write the same
bytes, so the records after the messages come from here: the ``motionlog.replay`` record
(what ran, whether the file is partial and why, messages per channel), the source's
metadata and attachments, the processors' model files and provenance records.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

REPLAY_RECORD = "motionlog.replay"


def replay_record(
    base: Mapping[str, Any], reasons: list[str], errors: dict[str, int], counts: dict[str, int]
) -> dict[str, Any]:
    """``base`` (what ran) with the outcome: partial and why (each reason once), message
    errors per processor, messages per channel."""
    return dict(
        base,
        partial=bool(reasons),
        reasons=list(dict.fromkeys(reasons)),
        message_errors=errors,
        counts=counts,
    )


def finish_output(
    writer: Any,
    source: Any,
    records: Mapping[str, Any],
    record: Mapping[str, Any],
    models: Iterable[tuple[str, str | Path]] = (),
) -> None:
    """After the messages: ``source``'s metadata (less its own replay record and the records
    these replace) and attachments, the model files (``(name, path)``) not attached yet, the
    processors' ``records``, the replay ``record``; then close the ``writer``."""
    have: set[str] = set()
    if source is not None:
        for name, doc in source.metadata().items():
            if name != REPLAY_RECORD and name not in records:
                writer.add_metadata(name, doc)
        attachments = source.attachments()
        have = set(attachments)
        for name, (media_type, data) in attachments.items():
            writer.add_attachment(name, media_type, data)
    for name, path in models:
        if name not in have:
            have.add(name)
            writer.add_attachment(name, "application/octet-stream", Path(path).read_bytes())
    for name, doc in records.items():
        writer.add_metadata(name, doc)
    writer.add_metadata(REPLAY_RECORD, record)
    writer.close()
