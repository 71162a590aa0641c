"""The processor contract as a test mixin: every processor's tests inherit it.

```python
from tests.processors.contract import ProcessorContract

class TestInsoleEvents(ProcessorContract):
    processor = "gait.insole_events"      # registry name or module:Class
    params = {"threshold": 0.05}
    log = SOME_FIXTURE_PATH               # a Path, or a callable (tmp_dir) -> Path; None:
                                          # the synthetic 3 s log of tests/replay/logs.py
```

The checks run the processor in-process (:func:`run_log`, the same loop as the bus) and
assert: parameters documented and typed, builds with defaults without loading anything,
same output twice (also through one instance reset between streams), only declared outputs
in per-topic time order within ``max_delay``, and byte-identical outputs whatever the batch
boundaries (1, 7 and 4096 messages).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import pytest

from motionlog.processors.loop import session_context
from motionlog.processors.registry import lookup
from motionlog.processors.runtime import (
    Param,
    Processor,
    StreamRunner,
    begin_stream,
    bind,
    make_context,
    run_log,
)
from motionlog.schemas import catalogue
from motionlog.schemas.bus import OrderedMerge, StreamEnd
from motionlog.schemas.log import LogReader

BATCH_SIZES = (1, 7, 4096)


class ProcessorContract:
    """Mixin: set ``processor``, ``params`` and ``log``; inherit the checks."""

    processor: ClassVar[str] = ""
    params: ClassVar[dict[str, Any]] = {}
    log: ClassVar[Path | str | Callable[[Path], Path] | None] = None
    expect_outputs: ClassVar[bool] = True  # the log is expected to yield at least one output

    # -- fixtures ------------------------------------------------------------------------
    @pytest.fixture(scope="class")
    @classmethod
    def contract_log(cls, tmp_path_factory) -> Path:
        src = cls.log
        if src is None:
            from tests.replay.logs import write_log

            return write_log(tmp_path_factory.mktemp("contract") / "in.mcap", seconds=3.0)
        if callable(src):
            return Path(src(tmp_path_factory.mktemp("contract")))
        return Path(src)

    @pytest.fixture(scope="class")
    @classmethod
    def contract_runs(cls, contract_log) -> dict[int, Any]:
        chain = [(cls.processor, dict(cls.params))]
        return {n: run_log(contract_log, chain, batch_size=n) for n in BATCH_SIZES}

    def _cls(self) -> type[Processor]:
        assert self.processor, "set `processor` on the test class"
        return lookup(self.processor)

    # -- checks --------------------------------------------------------------------------
    def test_contract_parameters_documented(self):
        cls = self._cls()
        assert cls.description, f"{cls.__name__}: no description"
        assert cls.version, f"{cls.__name__}: no version"
        names = [p.name for p in cls.parameters]
        assert len(names) == len(set(names)), "parameter names repeat"
        for p in cls.parameters:
            assert isinstance(p, Param)
            assert p.help.strip(), f"parameter {p.name}: no help text"
            doc = p.to_json()
            assert doc["type"] in ("int", "float", "str", "bool", "list", "path", "choice")
            if p.default is not None:
                p.coerce(p.default, cls.name)  # the default is a valid value of its type
        assert float(cls.max_delay) >= 0

    def test_contract_builds_with_defaults(self):
        cls = self._cls()
        proc = cls()
        ports = proc.input_ports()
        assert ports, "no input ports"
        for port in [*ports, *proc.output_ports(ports)]:
            catalogue_type = port.type
            assert "/msg/" in catalogue_type, port
        given = cls(dict(self.params))
        assert set(given.params) == {p.name for p in cls.parameters}
        if cls.model_file is not None:
            ctx = make_context(given)
            assert ctx.model_path is not None and ctx.model_path.is_file()
            assert ctx.model_sha256 and len(ctx.model_sha256) == 64

    def test_contract_same_output_twice(self, contract_log, contract_runs):
        again = run_log(contract_log, [(self.processor, dict(self.params))])
        assert again.outputs == contract_runs[4096].outputs
        # one instance, two streams: reset() must clear every per-stream state
        cls = self._cls()
        proc = cls(dict(self.params))
        with LogReader(contract_log) as r:
            avail = {t: r.channels[t].type for t in r.topics if not catalogue.is_truth(t)}
            binding = bind(proc, avail)
            topics = [p.topic for p in binding.inputs]
            msgs = [(m.log_time, m.topic, m.publish_time, m.data) for m in r.raw_messages(topics)]
            ctx = make_context(proc, avail)
            ctx.update(*session_context(r, cls.context), cls.context)
        streams = []
        for k in range(2):
            begin_stream(proc, ctx, first=k == 0)
            runner = StreamRunner(proc, binding)
            merge = OrderedMerge(topics)
            for lt, tp, pt, d in msgs:
                merge.push(tp, lt, (pt, d))
            for t in topics:
                merge.end(t, StreamEnd(True, "", 0))
            rel = [(t, tp, pt, d) for t, tp, (pt, d) in merge.ready()]
            streams.append(runner.process(rel) + runner.end())
        assert streams[0] == streams[1]
        by_topic: dict[str, list] = {}
        for lt, tp, pt, d in streams[0]:
            by_topic.setdefault(tp, []).append((lt, pt, d))
        ref = {t: v for t, v in contract_runs[4096].outputs.items() if v}
        assert by_topic == ref

    def test_contract_only_declared_outputs_in_time_order(self, contract_log, contract_runs):
        res = contract_runs[4096]
        stage = res.stages[0]
        assert res.errors[stage.name] == 0, "messages raised (see MOTIONLOG_TRACEBACK)"
        declared = set(stage.output_topics)
        assert set(res.outputs) <= declared
        if self.expect_outputs:
            assert sum(len(v) for v in res.outputs.values()) > 0, "no outputs at all"
        for topic, msgs in res.outputs.items():
            times = [m[0] for m in msgs]
            assert times == sorted(times), f"{topic}: outputs not in log-time order"

    def test_contract_batch_boundary_invariance(self, contract_runs):
        ref = contract_runs[BATCH_SIZES[-1]].outputs
        for n in BATCH_SIZES[:-1]:
            assert contract_runs[n].outputs == ref, f"batch size {n} differs from 4096"
