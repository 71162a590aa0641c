"""The processor contract: ports, typed parameters, context, batches (ARCHITECTURE.md).

A processor is declared, then loaded:

* the class declares its ports (:class:`Port`), parameters (:class:`Param`), an optional
  delay bound for outputs stamped at their own instant (``max_delay``), the attachments
  and metadata records it wants (``context``) and an optional shipped model file
  (``model_file``);
* ``Processor(params)`` only parses and checks parameters (cheap, no state), so planning,
  probing and listing never load a model;
* :meth:`Processor.setup` gets a :class:`Context` once per process (models, buffers);
  :meth:`Processor.reset` runs before every stream;
* :meth:`Processor.on_message` (one decoded message) or :meth:`Processor.on_batch`
  (a :class:`Batch` of one topic's messages as numpy columns) return outputs.

The loop that calls them (merge, decode, call, encode) is :mod:`motionlog.processors.loop`.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from motionlog.schemas.errors import MotionlogError

# An output item: (topic, msg) | (topic, msg, log_time) | (topic, columns)
Outputs = Iterable[tuple[Any, ...]] | None
PATH = "path"  # Param type: a file path (checked to exist)
MODEL_PACKAGE = "motionlog.processors"  # shipped models live in its models/ folder
_TRUE = ("1", "true", "yes", "on")
_BOOL_WORDS = _TRUE + ("0", "false", "no", "off")


@dataclass(frozen=True)
class Port:
    """One input or output channel of a processor."""

    topic: str
    type: str
    optional: bool = False  # an optional input absent from the stream is simply not bound

    def to_json(self) -> dict[str, Any]:
        return {"topic": self.topic, "type": self.type, "optional": self.optional}


@dataclass(frozen=True)
class Param:
    """A typed parameter with a default and a one-line help.

    ``type`` is a Python type (``int``, ``float``, ``str``, ``bool``), ``list`` (a list of
    strings; text form comma-separated), ``"path"`` (a file that must exist; ``None``
    allowed as default) or a tuple of allowed strings (a choice).
    """

    name: str
    type: Any
    default: Any
    help: str = ""

    @property
    def type_name(self) -> str:
        if isinstance(self.type, tuple):
            return "choice"
        if self.type == PATH:
            return "path"
        return self.type.__name__

    def to_json(self) -> dict[str, Any]:
        default = self.default
        if isinstance(default, Path):
            default = str(default)
        elif isinstance(default, tuple):
            default = list(default)
        doc = {"name": self.name, "type": self.type_name, "default": default, "help": self.help}
        if isinstance(self.type, tuple):
            doc["choices"] = list(self.type)
        return doc

    def _fail(self, value: Any, owner: str, what: str) -> MotionlogError:
        return MotionlogError(f"processor {owner}: parameter {self.name}={value!r} {what}")

    def parse(self, text: str, owner: str) -> Any:
        """A value from its text form (command line, ``--param k=v``)."""
        if isinstance(self.type, tuple) or self.type in (PATH, str):
            return self.coerce(text, owner)
        if self.type is list:
            return [t.strip() for t in text.split(",") if t.strip()]
        if self.type is bool:
            low = text.strip().lower()
            if low not in _BOOL_WORDS:
                raise self._fail(text, owner, "is not a bool")
            return low in _TRUE
        try:
            return self.type(text)
        except ValueError:
            raise self._fail(text, owner, f"is not a {self.type.__name__}") from None

    def coerce(self, value: Any, owner: str) -> Any:
        """Check a value given as an object (Python callers) and normalise it."""
        if isinstance(self.type, tuple):
            if value not in self.type:
                raise self._fail(value, owner, f"is not one of {', '.join(self.type)}")
            return value
        if self.type == PATH:
            if value is None or value == "":
                return None
            path = Path(value).expanduser()
            if not path.is_file():
                raise self._fail(str(value), owner, "is not a file")
            return path
        if self.type is list:
            if isinstance(value, str):
                return self.parse(value, owner)
            if not isinstance(value, (list, tuple)):
                raise self._fail(value, owner, "is not a list")
            return list(value)
        if self.type is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and self.type is not str:
            return self.parse(value, owner)
        return value


@dataclass
class Context:
    """What a processor may know about the session beyond its inputs.

    ``attachments`` and ``metadata`` hold the entries the processor named in
    ``Processor.context`` that the session has (from the log in-process, from the stream
    announcement on the bus). ``model_path`` is the ``model`` parameter or the shipped
    default (``Processor.model_file``); ``model_sha256`` its hash (also in provenance).
    The runtime keeps one Context per process and refreshes it before each stream's
    :meth:`Processor.reset`.
    """

    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    model_path: Path | None = None
    model_sha256: str | None = None
    topics: dict[str, str] = field(default_factory=dict)  # the stream's topics -> types

    def update(
        self, attachments: Mapping[str, bytes], metadata: Mapping[str, Any], wanted: Sequence[str]
    ) -> None:
        """Take the wanted entries of a session's attachments and metadata records."""
        self.attachments = {k: attachments[k] for k in wanted if k in attachments}
        self.metadata = {k: metadata[k] for k in wanted if k in metadata}


class Processor:
    """Base class of every processor (see the module docstring)."""

    name: ClassVar[str] = ""
    version: ClassVar[str] = "1"
    description: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    parameters: ClassVar[tuple[Param, ...]] = ()
    raw: ClassVar[bool] = False  # True: on_message gets and returns CDR bytes, no decoding
    max_delay: ClassVar[float] = 0.0  # s: outputs may be stamped this much before their input
    context: ClassVar[tuple[str, ...]] = ()  # attachment / metadata record names wanted
    model_file: ClassVar[str | None] = None  # default model in processors/models/
    attach_model: ClassVar[bool] = False  # the model file also goes into every output log

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        known = {p.name: p for p in self.parameters}
        values = {p.name: p.default for p in self.parameters}
        for key, value in (params or {}).items():
            if key not in known:
                names = ", ".join(known) or "none"
                raise MotionlogError(
                    f"processor {self.name}: unknown parameter {key!r} (parameters: {names})"
                )
            p = known[key]
            values[key] = (
                p.parse(value, self.name) if isinstance(value, str) else p.coerce(value, self.name)
            )
        self.params: dict[str, Any] = values
        self.check()

    # -- declaration (may read self.params only) -----------------------------------
    def check(self) -> None:
        """Validate parameters (raise MotionlogError naming the parameter)."""

    def input_ports(self) -> list[Port]:
        return list(self.inputs)

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        """Outputs given the bound inputs (a processor may emit one output per input)."""
        return list(self.outputs)

    @classmethod
    def columnar(cls) -> bool:
        """Whether the class implements :meth:`on_batch` (else :meth:`on_message`)."""
        return cls.on_batch is not Processor.on_batch

    def model(self) -> Path | None:
        """The model file: the ``model`` parameter if set, else the shipped default."""
        given = self.params.get("model")
        if given is not None:
            return Path(given)
        if self.model_file is None:
            return None
        res = resources.files(MODEL_PACKAGE).joinpath("models", self.model_file)
        path = Path(str(res))
        if not path.is_file():
            raise MotionlogError(f"processor {self.name}: shipped model {path} is missing")
        return path

    # -- behaviour -----------------------------------------------------------------
    def setup(self, ctx: Context) -> None:
        """Load models and create buffers (once per process, before the first stream)."""

    def reset(self) -> None:
        """Clear per-stream state (before every stream)."""

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        raise NotImplementedError(f"processor {self.name}: implement on_message or on_batch")

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        raise NotImplementedError

    def on_end(self) -> Outputs:
        """Outputs once every input has ended (stamped with the last input's time)."""
        return None


def legacy_setup(proc: Processor) -> bool:
    """True for a processor written against the old API: ``setup(self)`` without a context,
    which created per-stream state. The runtime then calls ``setup()`` before each stream."""
    fn = type(proc).setup
    if fn is Processor.setup:
        return False
    return len(inspect.signature(fn).parameters) == 1


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def make_context(proc: Processor, topics: Mapping[str, str] | None = None) -> Context:
    """A processor's context before any session data: its model file and hash."""
    path = proc.model()
    return Context(
        model_path=path,
        model_sha256=file_sha256(path) if path is not None else None,
        topics=dict(topics or {}),
    )


class Batch:
    """Consecutive messages of one topic, in log-time order.

    ``log_time`` and ``publish_time`` are int64 (N,); ``payloads`` the CDR bytes;
    :attr:`columns` decodes them on first use into numpy columns named as in
    :mod:`motionlog.schemas.columns` (e.g. ``stamp``, ``linear_acceleration`` (N, 3)).
    """

    __slots__ = ("topic", "type", "log_time", "publish_time", "payloads", "_columns")

    def __init__(
        self,
        topic: str,
        typename: str,
        log_time: np.ndarray,
        publish_time: np.ndarray,
        payloads: list[bytes],
    ) -> None:
        self.topic = topic
        self.type = typename
        self.log_time = log_time
        self.publish_time = publish_time
        self.payloads = payloads
        self._columns: dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.payloads)

    @property
    def columns(self) -> dict[str, np.ndarray]:
        if self._columns is None:
            from motionlog.schemas.log import payloads_to_columns

            self._columns = payloads_to_columns(self.payloads, self.type)
        return self._columns

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise MotionlogError(f"{self.topic}: no field {name!r}") from None


@dataclass(frozen=True)
class Binding:
    """A processor's ports resolved against what a stream carries."""

    inputs: list[Port]
    outputs: list[Port]


def bind(proc: Processor, available: Mapping[str, str] | None, where: str = "the log") -> Binding:
    """Resolve inputs against ``available`` topics (None: take every declared input)."""
    bound: list[Port] = []
    for port in proc.input_ports():
        if available is None:
            bound.append(port)
            continue
        have = available.get(port.topic)
        if have is None:
            if port.optional:
                continue
            raise MotionlogError(
                f"processor {proc.name}: input topic {port.topic} is not in {where}"
            )
        if have != port.type:
            raise MotionlogError(
                f"processor {proc.name}: input {port.topic} is {have} in {where}, "
                f"expected {port.type}"
            )
        bound.append(port)
    if not bound:
        raise MotionlogError(f"processor {proc.name}: none of its inputs is in {where}")
    return Binding(bound, proc.output_ports(bound))
