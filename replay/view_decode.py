"""Batches of raw messages as columns (vectorized through :mod:`motionlog.schemas.layout`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motionlog.schemas.log import Channel, decodable_columns


def decode_batch(
    topic: str,
    typename: str,
    log_time: Sequence[int] | np.ndarray,
    publish_time: Sequence[int] | np.ndarray,
    data: Sequence[bytes],
) -> Channel:
    """A batch of one channel's CDR messages as a :class:`Channel`, sorted by log time."""
    log_time = np.asarray(log_time, dtype=np.int64)
    publish_time = np.asarray(publish_time, dtype=np.int64)
    order = np.argsort(log_time, kind="stable")
    if not np.array_equal(order, np.arange(len(order))):
        log_time, publish_time = log_time[order], publish_time[order]
        data = [data[i] for i in order]
    cols, keep = decodable_columns(list(data), typename)
    if keep is not None:  # undecodable messages are skipped (the view counts them)
        SKIPPED[topic] = SKIPPED.get(topic, 0) + len(data) - len(keep)
        log_time, publish_time = log_time[keep], publish_time[keep]
    return Channel(topic, typename, log_time, publish_time, cols)


SKIPPED: dict[str, int] = {}  # per topic: messages no batch could decode, this process
