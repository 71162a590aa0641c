"""``motionlog replay``: processors as subprocesses, the player here, the collector aside.

Everything is checked before anything starts (processors exist, parameters parse, inputs
are in the log with the right types, outputs collide with nothing). Then: this process opens
the hub session, starts the collector and the processors (or waits for ``--attach``-ed
ones), waits until each has declared its subscriptions (liveliness tokens), plays the log
and waits for the collector to close the output. A processor that dies is named, its
outputs are ended as incomplete so the others finish, and the output is flagged partial.
Ctrl-C ends every stream as incomplete and still leaves a valid, closed file.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from motionlog.processors.loop import model_attachments
from motionlog.processors.registry import lookup, node_name
from motionlog.processors.runtime import (
    FAIL_FAST_EXIT,
    Binding,
    Processor,
    bind,
    code_version,  # noqa: F401 - re-exported (older callers import it from here)
    make_context,
    provenance,
)
from motionlog.schemas import bus as busmod
from motionlog.schemas import catalogue
from motionlog.schemas.bus import BusConfig, TopicPublisher
from motionlog.schemas.chunkcopy import copyable
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import OUTPUT_ZSTD_LEVEL, LogReader, check_writable
from motionlog.schemas.outputs import guard_outputs

from . import forkserver
from .collector import CollectorJob
from .player import Player, PlayOptions, select_topics

READY_TIMEOUT_S = 60.0
FINISH_GRACE_S = 30.0  # after an interrupt, how long the collector may take to close


@dataclass
class ReplayRequest:
    source: str
    out: str | None
    processors: list[str]
    params: dict[str, dict[str, str]] = field(default_factory=dict)
    play: PlayOptions = field(default_factory=PlayOptions)
    include: list[str] = field(default_factory=list)
    exclude: list[str] = field(default_factory=list)
    derived_only: bool = False
    attach: bool = False
    fail_fast: bool = False
    bus: BusConfig = field(default_factory=BusConfig)
    progress: bool | None = None  # None: only on a terminal
    ready_timeout_s: float = READY_TIMEOUT_S
    zstd_level: int = OUTPUT_ZSTD_LEVEL  # the output's chunk compression (--zstd-level)
    copy_inputs: bool = True  # keep inputs by copying the source's chunks where it can


@dataclass
class PlannedProcessor:
    spec: str  # as given: a registry name or module:Class
    name: str  # node name
    proc: Processor
    binding: Binding
    params: dict[str, str]

    def provenance(self) -> dict[str, Any]:
        return provenance(self.name, self.proc, self.binding, make_context(self.proc))


@dataclass
class Plan:
    played: list[str]  # topics the player publishes
    types: dict[str, str]  # every topic of the run -> type
    processors: list[PlannedProcessor]
    job: CollectorJob | None


@dataclass
class ReplayResult:
    messages_played: int
    written: int
    partial: bool
    died: list[str]
    wall_s: float
    log_span_s: float
    startup_s: float = 0.0  # from the start to the first message played (processes ready)
    forked_cpu_s: float = 0.0  # CPU of the processes the fork server started (not children)


def plan(req: ReplayRequest) -> Plan:
    """Check everything and work out topics, bindings and the collector job (no side effects)."""
    if req.play.loop and req.out is not None:
        raise MotionlogError("replay: --loop never ends, so it cannot write -o; drop one")
    if req.out is not None:
        check_writable(req.out)
        guard_outputs("replay", [req.source], [req.out])
    with LogReader(req.source) as reader:
        selected = select_topics(reader, req.include, req.exclude)
        file_types = {t: reader.channels[t].type for t in reader.topics}
        chan_meta = {t: reader.channels[t].metadata for t in reader.topics}
        start, end = reader.start_time, reader.end_time
        whole = req.play.start is None and req.play.end is None
        copy = req.copy_inputs and req.out is not None and not req.derived_only and whole
        copy = copy and copyable(reader, selected)
    available = {t: file_types[t] for t in selected if not catalogue.is_truth(t)}
    planned: list[PlannedProcessor] = []
    seen: set[str] = set()
    unknown_params = (
        set(req.params) - set(req.processors) - {node_name_safe(s) for s in req.processors}
    )
    if unknown_params:
        raise MotionlogError(
            f"replay: --param for {sorted(unknown_params)[0]}, which is not in --processors"
        )
    for spec in req.processors:
        cls = lookup(spec)
        name = node_name(spec)
        if name in seen:
            raise MotionlogError(f"replay: processor {name} given twice")
        seen.add(name)
        params = dict(req.params.get(spec, {}) or req.params.get(name, {}))
        proc = cls(params)
        binding = bind(proc, available, f"{req.source} (after --include/--exclude)")
        for port in binding.outputs:
            if port.topic in available or port.topic in file_types:
                raise MotionlogError(
                    f"processor {name}: output {port.topic} already exists in {req.source} "
                    "(--exclude it or replay the original log)"
                )
            available[port.topic] = port.type
        planned.append(PlannedProcessor(spec, name, proc, binding, params))
    if not planned:
        raise MotionlogError("replay: give --processors (see `motionlog processors`)")
    consumed = {p.topic for pp in planned for p in pp.binding.inputs}
    kept = [] if req.derived_only else list(selected)  # input channels of the output
    # copied inputs need not reach the collector: the player sends only what is consumed
    played = [t for t in selected if t in consumed] if req.derived_only or copy else kept
    types = {t: file_types[t] for t in played}
    derived = [(p.topic, p.type, pp.name) for pp in planned for p in pp.binding.outputs]
    types.update({t: ty for t, ty, _ in derived})
    job = None
    if req.out is not None:
        channels = [(t, file_types[t], dict(chan_meta[t])) for t in kept]
        channels += [(t, ty, {"processor": n}) for t, ty, n in derived]
        records = {f"motionlog.processor.{pp.name}": pp.provenance() for pp in planned}
        for pp in planned:
            records[f"motionlog.processor.{pp.name}"]["attached"] = req.attach
        job = CollectorJob(
            out=str(req.out),
            bus=req.bus,
            channels=channels,
            source=str(req.source),
            records=records,
            attach=[(n, str(p)) for n, p in model_attachments(pp.proc for pp in planned)],
            replay={
                "source": Path(req.source).name,
                "processors": [pp.name for pp in planned],
                "derived_only": req.derived_only,
                "start": req.play.start if req.play.start is not None else start,
                "end": req.play.end if req.play.end is not None else end,
            },
            parent_pid=os.getpid(),
            zstd_level=req.zstd_level,
            copied=kept if copy else [],
        )
    return Plan(played, types, planned, job)


def node_name_safe(spec: str) -> str:
    try:
        return node_name(spec)
    except MotionlogError:
        return spec


class Replay:
    """One run of a plan."""

    def __init__(self, req: ReplayRequest, plan_: Plan) -> None:
        self.req = req
        self.plan = plan_
        self.children: dict[str, subprocess.Popen | forkserver.ForkedProcess] = {}
        self.tokens: set[str] = set()
        self.lost: set[str] = set()
        self.died: dict[str, str] = {}
        self._cond = threading.Condition()
        self._tmp = tempfile.TemporaryDirectory(prefix="motionlog-replay-")
        self.playing = False
        self.stop_play = threading.Event()  # set when the collector dies mid-replay
        self.collector_lost: str | None = None
        self._server: forkserver.ForkServer | None = None  # where the children are forked
        # the bus admits only this session's nodes: a secret per replay, handed to children
        self.secret = busmod.session_secret(req.bus)
        if self.secret is None and not req.attach:
            self.secret = busmod.new_secret()

    # -- bus -------------------------------------------------------------------------
    def _hub_bus(self) -> tuple[BusConfig, BusConfig]:
        """(the hub's own config, the config children get)."""
        b = self.req.bus
        s = self.secret
        if b.connect or b.config_file:
            hub = BusConfig(
                list(b.connect), list(b.listen), b.config_file, b.prefix, batch=b.batch, secret=s
            )
            return hub, BusConfig(
                list(b.connect), [], b.config_file, b.prefix, batch=b.batch, secret=s
            )
        listen = list(b.listen) or (
            [busmod.DEFAULT_ENDPOINT] if self.req.attach else [f"tcp/127.0.0.1:{_free_port()}"]
        )
        child = [ep.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]") for ep in listen]
        return (
            BusConfig([], listen, None, b.prefix, batch=b.batch, secret=s),
            BusConfig(child[:1], [], None, b.prefix, batch=b.batch, secret=s),
        )

    def _on_token(self, sample: Any) -> None:
        import zenoh

        key = str(sample.key_expr).rsplit("/@node/", 1)[-1]
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.tokens.add(key)
            else:
                self.tokens.discard(key)
                self.lost.add(key)
            self._cond.notify_all()

    def _wait_tokens(self, wanted: list[str], what: str) -> None:
        deadline = time.monotonic() + self.req.ready_timeout_s
        with self._cond:
            while not all(w in self.tokens for w in wanted):
                self._check_children(starting=True)
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = [w.split("/", 1)[1] for w in wanted if w not in self.tokens]
                    raise MotionlogError(
                        f"replay: {what} not ready after {self.req.ready_timeout_s:g} s: "
                        + ", ".join(missing)
                    )
                self._cond.wait(min(left, 0.1))

    # -- children ------------------------------------------------------------------------
    def _spawn(self, name: str, argv: list[str]) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
        if self.secret is not None:  # never on the command line (ps shows it)
            env[busmod.SECRET_ENV] = self.secret
        server = self._server
        if server is not None:
            try:
                self.children[name] = server.spawn(argv, env, f"ml {name}")
                return
            except OSError:  # the server is gone: start the process anew
                pass
        self.children[name] = subprocess.Popen(
            [sys.executable, *argv], env=env, start_new_session=True, stdin=subprocess.DEVNULL
        )

    def _check_children(self, starting: bool = False) -> None:
        for name, proc in self.children.items():
            code = proc.poll()
            if code is None or name in self.died:
                continue
            if name == "collector":
                if starting or code != 0:
                    raise MotionlogError(self._collector_gone(code))
                continue
            if starting:
                raise MotionlogError(
                    f"replay: processor {name} exited before it was ready (status {code})"
                )
            if code != 0:
                self.died[name] = (
                    f"processor {name} stopped at its first error (--fail-fast)"
                    if code == FAIL_FAST_EXIT and self.req.fail_fast
                    else f"processor {name} died (exit status {code})"
                )

    # -- run -------------------------------------------------------------------------------
    def run(self) -> ReplayResult:
        t0 = time.monotonic()
        hub_bus, child_bus = self._hub_bus()
        self._server = forkserver.for_replay()  # before our session: a fork must precede it
        session = busmod.open_session(hub_bus, hub=True)
        keys = hub_bus.keys
        interrupted = False
        try:
            self._live_sub = session.liveliness().declare_subscriber(
                keys.nodes_pattern, self._on_token, history=True
            )
            job = self.plan.job
            if job is not None:
                job.bus = child_bus
                job.error_file = str(Path(self._tmp.name) / "collector.error")
                path = Path(self._tmp.name) / "collector.json"
                path.write_text(json.dumps(job.to_json()))
                self._spawn("collector", ["-m", "motionlog.replay.collector", str(path)])
            for pp in self.plan.processors:
                if self.req.attach:
                    continue
                argv = [
                    "-m",
                    "motionlog.processors.node",
                    pp.spec,
                    *([] if self.req.play.loop else ["--once"]),
                    "--node-name",
                    pp.name,
                    "--parent-pid",
                    str(os.getpid()),
                    "--inputs",
                    ",".join(p.topic for p in pp.binding.inputs),
                    *child_bus.args(),
                ]
                for k, v in pp.params.items():
                    argv += ["--param", f"{k}={v}"]
                if self.req.fail_fast:
                    argv.append("--fail-fast")
                self._spawn(pp.name, argv)
            if self.req.attach and self.secret is None:
                print(
                    f"motionlog: replay: warning: the bus admits any client; set "
                    f"{busmod.SECRET_ENV} here and for the attached processors to lock it",
                    file=sys.stderr,
                )
            if self.req.attach:
                print(
                    "replay: waiting for attached processors: "
                    + ", ".join(pp.name for pp in self.plan.processors),
                    file=sys.stderr,
                )
            if job is not None:  # started alongside the processors: they load in parallel
                self._wait_tokens(["collector/collector"], "the collector")
            self._wait_tokens([f"processor/{pp.name}" for pp in self.plan.processors], "processors")
            with LogReader(self.req.source) as reader:
                player = Player(
                    session,
                    keys,
                    reader,
                    self.plan.played,
                    self.req.play,
                    announce=self.plan.types,
                    context=stream_context(reader, self.plan.processors),
                    batch=self.req.bus.batch,
                )
                self.playing = True
                stop = threading.Event()
                monitor = threading.Thread(
                    target=self._monitor, args=(session, keys, stop), daemon=True
                )
                monitor.start()
                bar = _bar(player.total(), self.req.progress)
                startup = time.monotonic() - t0
                try:
                    player.play(self.stop_play, progress=bar.update if bar else None)
                except KeyboardInterrupt:
                    interrupted = True
                finally:
                    if bar is not None:
                        bar.close()
                first = max(reader.start_time, self.req.play.start or reader.start_time)
                last = min(reader.end_time, self.req.play.end or reader.end_time)
                span = max(0, last - first) * 1e-9
            if self.collector_lost is not None:
                raise MotionlogError(self.collector_lost)
            written, partial = self._finish(interrupted)
            stop.set()
            played = player.sent
        finally:
            self._terminate_all(abort=not self.playing)
            session.close()
            self._tmp.cleanup()
        if interrupted:
            raise KeyboardInterrupt
        forked = sum(
            p.cpu_s for p in self.children.values() if isinstance(p, forkserver.ForkedProcess)
        )
        return ReplayResult(
            played, written, partial, list(self.died.values()), time.monotonic() - t0, span,
            startup, forked,
        )  # fmt: skip

    def _monitor(self, session: Any, keys: busmod.KeyMap, stop: threading.Event) -> None:
        """Watch the processors; end the outputs of one that died so the rest can finish."""
        while not stop.wait(0.1):
            before = set(self.died)
            try:
                self._check_children()
            except MotionlogError as exc:  # the collector died: nothing more can be written
                self.collector_lost = str(exc)
                self.stop_play.set()
                return
            if self.req.attach:
                for pp in self.plan.processors:
                    if f"processor/{pp.name}" in self.lost and pp.name not in self.died:
                        self.died[pp.name] = f"processor {pp.name} left the bus"
            for name in set(self.died) - before:
                print(f"motionlog: replay: {self.died[name]}", file=sys.stderr, flush=True)
                pp = next(p for p in self.plan.processors if p.name == name)
                for port in pp.binding.outputs:
                    pub = TopicPublisher(session, keys, port.topic, port.type)
                    pub.end(False, self.died[name])

    def _finish(self, interrupted: bool) -> tuple[int, bool]:
        """Wait for the collector (and processors) to finish; returns (written, partial)."""
        collector = self.children.get("collector")
        if collector is None:
            for proc in self.children.values():
                proc.wait()
            return 0, interrupted
        deadline = time.monotonic() + FINISH_GRACE_S if interrupted else None
        while collector.poll() is None:
            try:
                wait_exit(collector, 0.05)
            except KeyboardInterrupt:
                interrupted = True
                deadline = time.monotonic()
            if deadline is not None and time.monotonic() > deadline:
                collector.send_signal(signal.SIGTERM)
                deadline = None
                collector.wait()
        for name, proc in self.children.items():
            if name != "collector":
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    pass
        self._check_children()
        if collector.returncode != 0:
            raise MotionlogError(self._collector_gone(collector.returncode))
        out = Path(self.plan.job.out)  # type: ignore[union-attr]
        with LogReader(out) as reader:
            rec = reader.metadata().get("motionlog.replay", {})
            refused = sum(sum(r.values()) for r in (rec.get("rejected") or {}).values())
            if refused:
                print(
                    f"motionlog: replay: warning: {refused} malformed bus samples refused, "
                    f"not written (see motionlog.replay in {out})",
                    file=sys.stderr,
                )
            return reader.message_count, bool(rec.get("partial"))

    def _collector_gone(self, code: int) -> str:
        """One line: why the collector stopped and what it left on disk."""
        job = self.plan.job
        err = Path(job.error_file) if job is not None and job.error_file else None
        why = err.read_text().strip() if err is not None and err.exists() else ""
        how = f"signal {-code}" if code < 0 else f"status {code}"
        msg = f"replay: the collector stopped ({why or how})"
        partial = Path(job.out + ".partial") if job is not None else None
        if partial is not None and partial.exists():
            msg += (
                f"; it left {partial}: `motionlog recover {partial} -o FIXED.mcap` keeps "
                "what reached the disk"
            )
        elif job is not None:
            msg += f"; {job.out} was not written"
        return msg

    def _terminate_all(self, abort: bool) -> None:
        """Stop every child; ``abort`` (nothing was played) makes the collector leave no file."""
        for name, proc in self.children.items():
            if proc.poll() is None:
                proc.send_signal(
                    signal.SIGUSR1 if abort and name == "collector" else signal.SIGTERM
                )
        for proc in self.children.values():
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()


def wait_exit(proc: subprocess.Popen | forkserver.ForkedProcess, timeout: float) -> None:
    """Wait up to ``timeout`` s for ``proc`` to exit, waking the moment it does: on a forked
    process's status socket, or a pidfd where Linux has one (``Popen.wait``'s polling sleeps
    up to 50 ms past the exit, on the path of every replay's end)."""
    if isinstance(proc, forkserver.ForkedProcess):
        select.select([proc], [], [], timeout)
        return
    try:
        fd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):  # not Linux >= 5.3, or already reaped
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        return
    try:
        select.select([fd], [], [], timeout)
    finally:
        os.close(fd)


def stream_context(reader: LogReader, planned: list[PlannedProcessor]) -> dict[str, Any] | None:
    """The attachments and metadata records the processors ask for (``Processor.context``),
    for the stream announcement; None when none asks."""
    import base64

    wanted = {w for pp in planned for w in type(pp.proc).context}
    if not wanted:
        return None
    meta = {k: v for k, v in reader.metadata().items() if k in wanted}
    att = {
        k: base64.b64encode(data).decode()
        for k, (_media, data) in reader.attachments().items()
        if k in wanted
    }
    return {"attachments": att, "metadata": meta}


def replay(req: ReplayRequest) -> ReplayResult:
    """Plan (all checks) then run."""
    p = plan(req)
    return Replay(req, p).run()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bar(total: int, enabled: bool | None) -> Any:
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    return tqdm(total=total or None, unit="msg", unit_scale=True, desc="replay", leave=False)
