"""The one processor loop: merge inputs in log-time order, decode, call, encode.

:class:`StreamRunner` calls one processor on released input messages and turns what it
returns into encoded, stamped outputs (checking topics, delay bound and per-topic time
order). :func:`run_log` drives a chain of them over a log in-process; the Zenoh node
(:mod:`motionlog.processors.busnode`) drives one from the bus. Both release inputs with
:class:`~motionlog.schemas.bus.OrderedMerge`, in ``(log_time, topic, arrival)`` order, so
the outputs are the same bytes on either path (ARCHITECTURE.md, "The processor loop").
"""

from __future__ import annotations

import fnmatch
import subprocess
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from itertools import islice, repeat
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.bus import OrderedMerge, StreamEnd
from motionlog.schemas.chunks import ChunkColumns, groups_in_order, joined_runs
from motionlog.schemas.columns import build, rows
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.layout import encode_fixed
from motionlog.schemas.log import OUTPUT_ZSTD_LEVEL
from motionlog.schemas.replay_output import finish_output, replay_record
from motionlog.schemas.types import decode, encode

from .base import Batch, Binding, Context, Processor, bind, legacy_setup, make_context

MAX_BATCH = 4096
# (log_time, topic, publish_time, data): a released input or an encoded output
Item = tuple[int, str, int, bytes]
Reporter = Callable[[str, int, BaseException], None]


def encode_columns(typename: str, cols: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, list]:
    """``(log_time, publish_time, payloads)`` of output columns, encoded in one go.

    ``cols`` holds ``log_time`` (N,), optionally ``publish_time`` (default: log_time), and
    either ``data`` (already-encoded CDR payloads) or field columns named as in
    :mod:`motionlog.schemas.columns`. Fields of a fixed layout are written into a template
    with numpy (:func:`~motionlog.schemas.layout.encode_fixed`); anything else row by row.
    Both give the same bytes.
    """
    if "log_time" not in cols:
        raise MotionlogError("output columns need a 'log_time' column")
    log_time = np.asarray(cols["log_time"], dtype=np.int64).reshape(-1)
    n = len(log_time)
    pub = cols.get("publish_time")
    publish_time = log_time if pub is None else np.asarray(pub, dtype=np.int64).reshape(-1)
    if len(publish_time) != n:
        raise MotionlogError("output columns: publish_time and log_time differ in length")
    if "data" in cols:
        data = list(cols["data"])
        if len(data) != n:
            raise MotionlogError("output columns: data and log_time differ in length")
        if not all(map(bytes.__instancecheck__, data)):  # bytearray, memoryview: copy once
            data = [bytes(d) for d in data]
        return log_time, publish_time, data
    fields = {k: v for k, v in cols.items() if k not in ("log_time", "publish_time")}
    for k, v in fields.items():
        if len(v) != n:
            raise MotionlogError(f"output columns: {k} has {len(v)} rows, log_time {n}")
    if n == 0:
        return log_time, publish_time, []
    first = {k: v[0] for k, v in fields.items()}
    template = encode(build(typename, first), typename)
    numeric: dict[str, np.ndarray] = {}
    fixed = True
    for k, v in fields.items():
        arr = np.asarray(v) if not isinstance(v, np.ndarray) else v
        if arr.dtype == object or arr.dtype.kind in "US":
            if not _constant(arr, first[k]):
                fixed = False
                break
            continue  # constant: already in the template
        numeric[k] = arr
    out = encode_fixed(template, typename, numeric, n) if fixed else None
    if out is not None:
        return log_time, publish_time, [r.tobytes() for r in out]
    return log_time, publish_time, [encode(build(typename, r), typename) for r in rows(fields)]


def _constant(arr: np.ndarray, first: Any) -> bool:
    """Whether every row of a string/object column equals ``first``."""
    if isinstance(first, (str, bytes)) and arr.ndim == 1:
        return bool(np.all(arr == first))  # one comparison per row, in C
    return all(_same(x, first) for x in arr)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b


def begin_stream(proc: Processor, ctx: Context, first: bool) -> None:
    """``setup(ctx)`` the first time, then ``reset()``; old-style ``setup()`` every stream."""
    if legacy_setup(proc):
        proc.setup()  # type: ignore[call-arg]
        return
    if first:
        proc.setup(ctx)
    proc.reset()


@dataclass
class Run:
    """Encoded outputs of one topic from one call, in order, as columns."""

    topic: str
    log_time: np.ndarray  # int64 (N,)
    publish_time: np.ndarray  # int64 (N,)
    data: list[bytes]


def run_items(runs: Iterable[Run]) -> list[Item]:
    """Runs as ``(log_time, topic, publish_time, data)`` items, in order."""
    out: list[Item] = []
    for r in runs:
        out.extend(zip(r.log_time.tolist(), repeat(r.topic), r.publish_time.tolist(), r.data))
    return out


class StreamRunner:
    """Calls one bound processor on released inputs; returns encoded outputs.

    ``on_message`` processors get every message in the order released. ``on_batch``
    processors get, per released run of at most ``batch_size`` messages, one batch per
    topic (topics in order of their first message in the run), so a processor combining
    topics must not assume they interleave (the contract test runs batch sizes 1, 7 and
    4096). Outputs keep the order they were returned in. Inputs and outputs go as rows
    (:meth:`process`, :meth:`end`) or as columns (:meth:`process_columns`,
    :meth:`end_columns`, what the bus node uses): the same outputs either way.
    """

    def __init__(
        self,
        proc: Processor,
        binding: Binding,
        *,
        batch_size: int = MAX_BATCH,
        fail_fast: bool = False,
        report: Reporter | None = None,
    ) -> None:
        if not 1 <= batch_size <= MAX_BATCH:
            raise MotionlogError(f"batch size must be 1..{MAX_BATCH}, got {batch_size}")
        self.proc = proc
        self.types = {p.topic: p.type for p in binding.inputs}
        self.out_types = {p.topic: p.type for p in binding.outputs}
        self.columnar = type(proc).columnar()
        self.raw = proc.raw
        self.delay_ns = int(round(float(proc.max_delay) * 1e9))
        self.batch_size = batch_size
        self.fail_fast = fail_fast
        self.report = report
        self.errors = 0
        self.processed = 0
        self.last = (0, 0)  # log_time, publish_time of the last input
        self.last_out = dict.fromkeys(self.out_types, -(2**63))
        self.failed = False

    def bound(self, low: int) -> int:
        """Every later output has log_time >= this, given inputs still to come are >= low."""
        return min(low, self.last[0]) - self.delay_ns

    def process(self, items: Sequence[Item]) -> list[Item]:
        """Outputs of ``items`` (released inputs in order). Stops early on a failure with
        ``fail_fast`` (then :attr:`failed` is set)."""
        if not items:
            return []
        names = list(dict.fromkeys(it[1] for it in items))
        index = {t: k for k, t in enumerate(names)}
        n = len(items)
        return run_items(
            self.process_columns(
                np.fromiter((it[0] for it in items), np.int64, n),
                np.fromiter((index[it[1]] for it in items), np.int64, n),
                names,
                np.fromiter((it[2] for it in items), np.int64, n),
                [it[3] for it in items],
            )
        )

    def process_columns(
        self,
        log_time: np.ndarray,
        topic_index: np.ndarray,
        names: Sequence[str],
        publish_time: np.ndarray,
        data: list[bytes],
    ) -> list[Run]:
        """Outputs of released inputs given as columns (message ``i`` is on topic
        ``names[topic_index[i]]``), as runs."""
        out: list[Run] = []
        for i in range(0, len(data), self.batch_size):
            sl = slice(i, i + self.batch_size)
            piece = (log_time[sl], topic_index[sl], names, publish_time[sl], data[sl])
            if self.columnar:
                self._batches(*piece, out)
            else:
                self._messages(*piece, out)
            if self.failed:
                break
        return out

    def _messages(self, lt, rank, names, pt, data, out: list[Run]) -> None:
        proc, types, raw = self.proc, self.types, self.raw
        for log_time, k, publish_time, d in zip(lt.tolist(), rank.tolist(), pt.tolist(), data,
                                                strict=True):  # fmt: skip
            topic = names[k]
            self.last = (log_time, publish_time)
            try:
                msg = d if raw else decode(d, types[topic])
                res = proc.on_message(topic, msg, log_time)
                if res:
                    self._collect(res, log_time, log_time, publish_time, out)
            except Exception as exc:  # report per message, keep going
                self._error(topic, log_time, exc, 1)
                if self.fail_fast:
                    self.failed = True
                    return
            self.processed += 1

    def _batches(self, lt, rank, names, pt, data, out: list[Run]) -> None:
        for k, sel in groups_in_order(rank):  # topics in order of their first message
            topic = names[k]
            if isinstance(sel, slice):
                glt, gpt, gdata = lt, pt, data
            else:
                glt, gpt, gdata = lt[sel], pt[sel], [data[i] for i in sel.tolist()]
            batch = Batch(topic, self.types[topic], glt, gpt, gdata)
            self.last = (int(glt[-1]), int(gpt[-1]))
            try:
                res = self.proc.on_batch(topic, batch)
                if res:
                    self._collect(res, int(glt[0]), int(glt[-1]), int(gpt[-1]), out)
            except Exception as exc:
                self._error(topic, int(glt[0]), exc, len(gdata))
                if self.fail_fast:
                    self.failed = True
                    return
            self.processed += len(gdata)

    def end(self) -> list[Item]:
        """Outputs of ``on_end`` (stamped with the last input's time)."""
        return run_items(self.end_columns())

    def end_columns(self) -> list[Run]:
        """:meth:`end` as runs."""
        out: list[Run] = []
        try:
            res = self.proc.on_end()
            if res:
                lt, pt = self.last
                self._collect(res, lt, lt, pt, out)
        except Exception as exc:
            self._error("on_end", self.last[0], exc, 1)
            if self.fail_fast:
                self.failed = True
        return out

    def _error(self, topic: str, log_time: int, exc: BaseException, n: int) -> None:
        self.errors += n
        if self.report is not None:
            self.report(topic, log_time, exc)

    def _collect(self, res: Any, first: int, log_time: int, publish_time: int, out: list) -> None:
        """Validate and encode one call's outputs; all or nothing."""
        floor = first - self.delay_ns
        last = dict(self.last_out)
        new: list[Run] = []
        for item in res:
            topic = item[0]
            typename = self.out_types.get(topic)
            if typename is None:
                raise MotionlogError(f"output {topic} is not a declared output")
            if len(item) == 3:
                t = int(item[2])
                lts = pts = np.array([t], dtype=np.int64)
                datas = [self._encode(item[1], typename)]
            elif isinstance(item[1], Mapping):
                lts, pts, datas = encode_columns(typename, item[1])
            else:
                lts = np.array([log_time], dtype=np.int64)
                pts = np.array([publish_time], dtype=np.int64)
                datas = [self._encode(item[1], typename)]
            if not len(lts):
                continue
            early = np.flatnonzero(lts < floor)
            if len(early):
                t = int(lts[early[0]])
                raise MotionlogError(
                    f"output {topic} at {t} is {(first - t) / 1e9:.3f} s before its input; "
                    f"max_delay is {self.proc.max_delay:g} s"
                )
            back = np.flatnonzero(lts[1:] < lts[:-1])
            if lts[0] < last[topic] or len(back):
                at = 0 if lts[0] < last[topic] else int(back[0]) + 1
                prev = last[topic] if at == 0 else int(lts[at - 1])
                raise MotionlogError(
                    f"output {topic} at {int(lts[at])} is before the previous one at {prev} "
                    "(outputs of one topic must be in log-time order)"
                )
            last[topic] = int(lts[-1])
            new.append(Run(topic, lts, pts, datas))
        self.last_out = last
        out.extend(new)

    def _encode(self, msg: Any, typename: str) -> bytes:
        if isinstance(msg, (bytes, bytearray, memoryview)):
            return bytes(msg)
        return encode(msg, typename)


# -- provenance --------------------------------------------------------------------------
@cache
def code_version() -> str:
    """``git describe`` of the source tree when there is one, else the package version."""
    here = Path(__file__).resolve().parent
    try:
        res = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--tags"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        if res.returncode == 0 and res.stdout.strip():
            return "git " + res.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    from importlib.metadata import PackageNotFoundError, version

    try:
        return "motionlog " + version("motionlog")
    except PackageNotFoundError:
        return "unknown"


def jsonable(params: Mapping[str, Any]) -> dict[str, Any]:
    def one(v: Any) -> Any:
        if isinstance(v, (int, float, str, bool)) or v is None:
            return v
        if isinstance(v, (list, tuple)):
            return [one(x) for x in v]
        return str(v)

    return {k: one(v) for k, v in params.items()}


def model_attachments(procs: Iterable[Processor]) -> list[tuple[str, Path]]:
    """``(attachment name, model file)`` of every processor with ``attach_model``."""
    out = []
    for proc in procs:
        path = proc.model() if type(proc).attach_model else None
        if path is not None:
            out.append((path.name, path))
    return out


def provenance(name: str, proc: Processor, binding: Binding, ctx: Context) -> dict[str, Any]:
    """The ``motionlog.processor.<name>`` record of an output file."""
    cls = type(proc)
    doc: dict[str, Any] = {
        "name": name,
        "class": f"{cls.__module__}:{cls.__qualname__}",
        "version": cls.version,
        "parameters": jsonable(proc.params),
        "inputs": [p.topic for p in binding.inputs],
        "outputs": [p.topic for p in binding.outputs],
        "code_version": code_version(),
    }
    if ctx.model_path is not None:
        doc["model"] = {"file": ctx.model_path.name, "sha256": ctx.model_sha256}
    if cls.max_delay:
        doc["max_delay_s"] = float(cls.max_delay)
    return doc


# -- in-process runs ---------------------------------------------------------------------
ChainItem = str | tuple[str, Mapping[str, Any]] | Processor


@dataclass
class Stage:
    """One processor of a chain, bound, with its own ordered merge of inputs."""

    name: str
    proc: Processor
    binding: Binding
    ctx: Context
    runner: StreamRunner | None = None
    merge: OrderedMerge | None = None

    @property
    def input_topics(self) -> list[str]:
        return [p.topic for p in self.binding.inputs]

    @property
    def output_topics(self) -> list[str]:
        return [p.topic for p in self.binding.outputs]


@dataclass
class RunResult:
    """What :func:`run_log` produced: every output message, per topic, in order."""

    outputs: dict[str, list[tuple[int, int, bytes]]]  # topic -> (log_time, publish_time, data)
    types: dict[str, str]
    errors: dict[str, int]  # processor name -> messages that raised
    processed: dict[str, int]  # processor name -> input messages processed
    read: int = 0  # messages read from the log
    out: Path | None = None
    stages: list[Stage] = field(default_factory=list)

    def columns(self, topic: str) -> dict[str, np.ndarray]:
        """An output topic as numpy columns, with ``log_time`` and ``publish_time``."""
        from motionlog.schemas.log import payloads_to_columns

        if topic not in self.outputs:
            raise MotionlogError(f"no output topic {topic} (have {', '.join(self.outputs)})")
        msgs = self.outputs[topic]
        cols = payloads_to_columns([m[2] for m in msgs], self.types[topic])
        cols["log_time"] = np.array([m[0] for m in msgs], dtype=np.int64)
        cols["publish_time"] = np.array([m[1] for m in msgs], dtype=np.int64)
        return cols

    def messages(self, topic: str) -> list[Any]:
        """An output topic as decoded message objects."""
        return [decode(d, self.types[topic]) for _, _, d in self.outputs[topic]]


def select(topics: Sequence[str], include: Sequence[str], exclude: Sequence[str], where: str):
    """Topics matching any ``include`` pattern (all if none) and no ``exclude`` pattern."""
    for pat in list(include) + list(exclude):
        if not any(fnmatch.fnmatchcase(t, pat) for t in topics):
            raise MotionlogError(f"{where}: no channel matches {pat!r}")
    out = [t for t in topics if not include or any(fnmatch.fnmatchcase(t, p) for p in include)]
    return [t for t in out if not any(fnmatch.fnmatchcase(t, p) for p in exclude)]


def _instantiate(item: ChainItem) -> tuple[str, Processor]:
    from .registry import lookup, node_name

    if isinstance(item, Processor):
        return type(item).name or type(item).__name__, item
    spec, params = (item, {}) if isinstance(item, str) else item
    return node_name(spec), lookup(spec)(dict(params))


def plan_chain(
    chain: Sequence[ChainItem], available: Mapping[str, str], existing: Iterable[str], where: str
) -> list[Stage]:
    """Bind a chain: each processor sees the log's topics plus earlier outputs."""
    avail = dict(available)
    existing = set(existing)
    stages: list[Stage] = []
    seen: set[str] = set()
    for item in chain:
        name, proc = _instantiate(item)
        if name in seen:
            raise MotionlogError(f"processor {name} given twice")
        seen.add(name)
        binding = bind(proc, avail, where)
        for port in binding.outputs:
            if port.topic in avail or port.topic in existing:
                raise MotionlogError(
                    f"processor {name}: output {port.topic} already exists in {where} "
                    "(--exclude it or use the original log)"
                )
            avail[port.topic] = port.type
        stages.append(Stage(name, proc, binding, make_context(proc, avail)))
    if not stages:
        raise MotionlogError("no processors given")
    return stages


class _Sink:
    """Writes inputs and outputs to a new log in the collector's order (and records); with
    ``source``, its channels (registered first) are copied chunk by chunk, as the collector
    does with ``copy_inputs``."""

    def __init__(
        self,
        out: Path,
        channels: list[tuple[str, str, dict[str, str]]],
        zstd_level: int,
        source: Path | None = None,
    ) -> None:
        from motionlog.schemas.chunkcopy import InputChunks
        from motionlog.schemas.log import LogWriter

        self.writer = LogWriter(
            out, atomic=True, flush_interval_s=float("inf"), zstd_level=zstd_level
        )
        self.cids = {t: self.writer.add_channel(t, ty, meta) for t, ty, meta in channels}
        self.copier = None if source is None else InputChunks(self.writer, source)
        copied = self.copier.counts if self.copier is not None else {}
        self.merge = OrderedMerge([t for t in self.cids if t not in copied])
        self._channel_of = np.array([self.cids[t] for t in self.merge.names], dtype=np.int64)
        self._totals = np.zeros(len(self.merge.names), dtype=np.int64)  # written, per name
        self._write = self.writer.write_batch if self.copier is None else self.copier.write_batch

    def write(self, released: tuple[np.ndarray, np.ndarray, np.ndarray, list[bytes]]) -> None:
        """Released messages (:meth:`OrderedMerge.ready_columns`) into the log's chunks at
        once, as the collector does."""
        lts, rank, pts, datas = released
        if datas:
            self._write(self._channel_of[rank], lts, pts, datas)
            self._totals += np.bincount(rank, minlength=len(self._totals))

    def counts(self) -> dict[str, int]:
        """Messages written per channel, in channel order (as the collector's record)."""
        counts = dict.fromkeys(self.cids, 0)
        counts.update(self.copier.counts if self.copier is not None else {})
        counts.update(zip(self.merge.names, self._totals.tolist(), strict=True))
        return counts

    def abort(self) -> None:
        if self.copier is not None:
            self.copier.close()
        self.writer.abort()

    def write_ready(self) -> None:
        self.write(self.merge.ready_columns())


def session_context(reader: Any, wanted: Iterable[str]) -> tuple[dict[str, bytes], dict]:
    """The attachments and metadata records of a log named in ``wanted``."""
    wanted = set(wanted)
    if not wanted:
        return {}, {}
    metadata = {k: v for k, v in reader.metadata().items() if k in wanted}
    attachments = {k: v for k, (_m, v) in reader.attachments().items() if k in wanted}
    return attachments, metadata


def run_log(
    log: str | Path,
    chain: Sequence[ChainItem],
    out: str | Path | None = None,
    *,
    batch_size: int = MAX_BATCH,
    include: Sequence[str] = (),
    exclude: Sequence[str] = (),
    derived_only: bool = False,
    fail_fast: bool = False,
    report: Callable[[str, str, int, BaseException], None] | None = None,
    progress: Callable[[int], None] | None = None,
    zstd_level: int = OUTPUT_ZSTD_LEVEL,
    copy_inputs: bool = True,
) -> RunResult:
    """Run a chain of processors over a log in this process; later processors see earlier
    outputs. With ``out``, writes the same file ``motionlog replay -o`` writes (inputs +
    derived channels, or derived only). ``batch_size`` caps how many input messages one
    processor call gets (results must not depend on it); ``zstd_level`` the
    output's chunk compression, as the collector's; ``copy_inputs`` keeps a whole log's
    channels by copying its chunks where it can
    (:func:`~motionlog.schemas.chunkcopy.copyable`, as ``replay -o`` does)."""
    from motionlog.schemas.chunkcopy import copyable
    from motionlog.schemas.log import LogReader, check_writable

    log = Path(log)
    if out is not None:
        out = check_writable(out)
        if out.resolve() == log.resolve():
            raise MotionlogError(f"{out}: output would overwrite the input")
    with LogReader(log) as reader:
        selected = select(reader.topics, include, exclude, str(log))
        file_types = {t: reader.channels[t].type for t in reader.topics}
        available = {t: file_types[t] for t in selected if not catalogue.is_truth(t)}
        stages = plan_chain(chain, available, file_types, f"{log} (after --include/--exclude)")
        wanted = {w for s in stages for w in type(s.proc).context}
        if wanted:
            attachments, metadata = session_context(reader, wanted)
            for s in stages:
                s.ctx.update(attachments, metadata, type(s.proc).context)
        consumed = {t for s in stages for t in s.input_topics if t in available}
        played = [t for t in selected if t in consumed] if derived_only else list(selected)
        types = {p.topic: p.type for s in stages for p in s.binding.outputs}
        result = RunResult({t: [] for t in types}, types, {}, {}, out=out, stages=stages)
        sink = None
        if out is not None:
            channels = (
                []
                if derived_only
                else [(t, file_types[t], dict(reader.channels[t].metadata)) for t in played]
            )
            channels += [(p.topic, p.type, {"processor": s.name}) for s in stages
                         for p in s.binding.outputs]  # fmt: skip
            copy = copy_inputs and not derived_only and copyable(reader, selected)
            sink = _Sink(out, channels, zstd_level, log if copy else None)
        try:
            logged = played if sink is not None and sink.copier is None else []
            _drive(reader, stages, sink, logged, consumed, result, batch_size, fail_fast,
                   report, progress)  # fmt: skip
            if sink is not None:
                _close_sink(sink, reader, stages, log, derived_only)
        except BaseException:
            if sink is not None:
                sink.abort()
            raise
    return result


def _drive(
    reader: Any,
    stages: list[Stage],
    sink: _Sink | None,
    played: list[str],
    consumed: set[str],
    result: RunResult,
    batch_size: int,
    fail_fast: bool,
    report: Any,
    progress: Any,
) -> None:
    """Read the log once; release and run in slices of ``batch_size`` messages."""
    log_topics = set(reader.topics)
    routes: dict[str, list[OrderedMerge]] = {}
    for s in stages:
        s.merge = OrderedMerge(s.input_topics)

        def rep(topic, log_time, exc, name=s.name):
            if report is not None:
                report(name, topic, log_time, exc)

        s.runner = StreamRunner(
            s.proc, s.binding, batch_size=batch_size, fail_fast=fail_fast, report=rep
        )
        begin_stream(s.proc, s.ctx, first=True)
        for t in s.input_topics:
            routes.setdefault(t, []).append(s.merge)
    if sink is not None:
        for t in sink.cids:
            if t in log_topics and t not in played:
                continue
            routes.setdefault(t, []).append(sink.merge)
    sink_log = [t for t in played if t in sink.cids] if sink is not None else []
    stage_log = [[t for t in s.input_topics if t in log_topics] for s in stages]
    read_topics = [t for t in reader.topics if t in consumed or t in set(played)]
    outputs = result.outputs

    def route(runs: list[Run]) -> None:
        for r in runs:
            outputs[r.topic].extend(
                zip(r.log_time.tolist(), r.publish_time.tolist(), r.data, strict=True)
            )
            for m in routes.get(r.topic, ()):
                m.push_columns(r.topic, r.log_time, r.publish_time, r.data)

    def pump(now: int | None) -> None:
        """Release what every stage may run now (``now``: the log's read position;
        None: the log has ended)."""
        for s, logs in zip(stages, stage_log, strict=True):
            m = s.merge
            for t in logs:
                if now is None:
                    if t not in m.ends:
                        m.end(t, StreamEnd(True, "", 0))
                else:
                    m.advance(t, now)
            lt, rank, pt, data = m.ready_columns()
            if data and not s.runner.failed:
                route(s.runner.process_columns(lt, rank, m.names, pt, data))
            done = now is None and m.done
            if done and not s.runner.failed:
                route(s.runner.end_columns())
            info = StreamEnd(not s.runner.failed, _stop_reason(s), s.runner.errors)
            bound = s.runner.bound(m.low())
            for t in s.output_topics:
                for dst in routes.get(t, ()):
                    if done or s.runner.failed:
                        if t not in dst.ends:
                            dst.end(t, info)
                    else:
                        dst.advance(t, bound)
        if sink is not None:
            for t in sink_log:
                if now is None:
                    if t not in sink.merge.ends:
                        sink.merge.end(t, StreamEnd(True, "", 0))
                else:
                    sink.merge.advance(t, now)
            sink.write_ready()

    # the log a run of chunks at a time (of batch_size messages where chunks cannot be read)
    topic_of = {reader.channels[t].id: t for t in read_topics}
    chunks = reader.raw_chunks(read_topics)
    if chunks is None:
        pieces = _message_runs(reader.raw_messages(read_topics), reader, batch_size)
    else:
        pieces = joined_runs(chunks)
    n = 0
    now = None
    for cols in pieces:
        if not len(cols):
            continue
        for cid, sel in groups_in_order(cols.channel):
            topic = topic_of[cid]
            lt, pt, data = cols.log_time[sel], cols.publish_time[sel], cols.pick(sel)
            for dst in routes.get(topic, ()):
                dst.push_columns(topic, lt, pt, data)
        now = int(cols.log_time[-1])
        n += len(cols)
        pump(now)
        if progress is not None:
            progress(len(cols))
    pump(None)
    result.read = n
    for s in stages:
        result.errors[s.name] = s.runner.errors
        result.processed[s.name] = s.runner.processed


def _message_runs(messages: Iterable[Any], reader: Any, size: int) -> Iterator[ChunkColumns]:
    """Messages (in log-time order) as columns of ``size`` at most."""
    ids = {t: info.id for t, info in reader.channels.items()}
    it = iter(messages)
    while part := list(islice(it, size)):
        n = len(part)
        yield ChunkColumns(
            np.fromiter((m.log_time for m in part), np.int64, n),
            np.fromiter((ids[m.topic] for m in part), np.int64, n),
            np.fromiter((m.sequence for m in part), np.int64, n),
            np.fromiter((m.publish_time for m in part), np.int64, n),
            [m.data for m in part],
        )


def _stop_reason(s: Stage) -> str:
    return f"processor {s.name} stopped on an error (--fail-fast)" if s.runner.failed else ""


def _close_sink(sink: _Sink, reader: Any, stages: list[Stage], log: Path, derived_only: bool):
    """Drain, then write records the way the collector does (same bytes as a bus replay)."""
    merge = sink.merge
    sink.write(merge.ready_columns(drain=True))
    reasons, errors = merge.end_report()
    if sink.copier is not None:
        sink.copier.finish(partial=bool(reasons))
    records = {f"motionlog.processor.{s.name}": provenance(s.name, s.proc, s.binding, s.ctx)
               for s in stages}  # fmt: skip
    for doc in records.values():
        doc["attached"] = False
    base = {
        "source": log.name,
        "processors": [s.name for s in stages],
        "derived_only": derived_only,
        "start": reader.start_time,
        "end": reader.end_time,
    }
    record = replay_record(base, reasons, errors, sink.counts())
    models = model_attachments(s.proc for s in stages)  # attach_model processors
    finish_output(sink.writer, reader, records, record, models)
