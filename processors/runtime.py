"""The processor runtime: the public face of the processor contract (ARCHITECTURE.md).

Everything a processor author needs is importable from here::

    from motionlog.processors.runtime import (
        Processor, Port, Param, Batch, Context, Outputs, SlidingWindow, TimeWindow,
        resample_to_grid, run_log,
    )

* :mod:`.base` -- the contract: :class:`Processor` (declare, then load: ``__init__`` parses
  parameters, ``setup(ctx)`` once per process, ``reset()`` per stream), :class:`Port`,
  :class:`Param` (``int``/``float``/``str``/``bool``, ``list``, ``"path"``, choices),
  :class:`Context` (attachments, metadata, model file), :class:`Batch` (columnar input);
* :mod:`.windows` -- helpers: count and time windows, aligned frames, resampling to a grid;
* :mod:`.loop` -- the one merge/decode/call/encode loop and :func:`run_log` (in-process);
* :mod:`.busnode` -- the same loop driven from the Zenoh bus (:class:`ProcessorNode`).

Outputs are items of ``(topic, msg)`` (stamped at the triggering input),
``(topic, msg, log_time)`` (own time, at most ``max_delay`` s before the input) or
``(topic, columns)`` (``columns["log_time"]`` plus field columns, encoded at once).
"""

from __future__ import annotations

from motionlog.schemas.types import msg_class

from .base import (
    PATH,
    Batch,
    Binding,
    Context,
    Outputs,
    Param,
    Port,
    Processor,
    bind,
    file_sha256,
    legacy_setup,
    make_context,
)
from .busnode import FAIL_FAST_EXIT, NodeOptions, ProcessorNode
from .loop import (
    MAX_BATCH,
    RunResult,
    StreamRunner,
    begin_stream,
    code_version,
    encode_columns,
    provenance,
    run_log,
)
from .windows import AlignedFrames, GridAligner, SlidingWindow, TimeWindow, resample_to_grid

__all__ = [
    "FAIL_FAST_EXIT",
    "MAX_BATCH",
    "PATH",
    "AlignedFrames",
    "Batch",
    "Binding",
    "Context",
    "GridAligner",
    "NodeOptions",
    "Outputs",
    "Param",
    "Port",
    "Processor",
    "ProcessorNode",
    "RunResult",
    "SlidingWindow",
    "StreamRunner",
    "TimeWindow",
    "begin_stream",
    "bind",
    "code_version",
    "encode_columns",
    "file_sha256",
    "legacy_setup",
    "make_context",
    "provenance",
    "resample_to_grid",
    "run_log",
    "type_check",
]


def type_check(typename: str) -> None:
    msg_class(typename)
