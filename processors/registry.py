"""The processor registry: entry points of group ``motionlog.processors``.

Every processor, the built-in ones included, is registered in its package's
``pyproject.toml``::

    [project.entry-points."motionlog.processors"]
    window_mean = "motionlog.processors.window_mean:WindowMean"

so a lab's own package adds processors without editing motionlog. A ``module:Class`` name
loads a processor that is not registered at all (tests, notebooks).
"""

from __future__ import annotations

import importlib
from functools import cache
from importlib.metadata import entry_points

from motionlog.schemas.errors import MotionlogError

from .base import Processor

GROUP = "motionlog.processors"
# Used only when motionlog runs from a source tree that was never installed (no metadata).
BUILTIN: dict[str, str] = {
    "echo": "motionlog.processors.echo:Echo",
    "robot.retarget": "motionlog.processors.robot_retarget:RetargetProcessor",
    "window_mean": "motionlog.processors.window_mean:WindowMean",
    # issue 14 (MEMD, realism)
    "decompose.memd": "motionlog.processors.decompose_memd:MemdDecomposer",
    "synth.realism": "motionlog.processors.synth_realism:RealismSynthesizer",
}


@cache
def registry() -> dict[str, str]:
    """name -> ``module:Class`` of every registered processor (imported only on use)."""
    found = {ep.name: ep.value for ep in entry_points(group=GROUP)}
    if not any(v.startswith("motionlog.processors.") for v in found.values()):
        found = {**BUILTIN, **found}
    return found


def names() -> list[str]:
    return sorted(registry())


def lookup(name: str) -> type[Processor]:
    """The class of processor ``name`` (a registered name or ``package.module:Class``)."""
    spec = registry().get(name)
    if spec is None and ":" not in name:
        raise MotionlogError(f"unknown processor {name!r} (known: {', '.join(names())})")
    module, _, attr = (spec or name).partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise MotionlogError(f"processor {name}: cannot load {module}:{attr} ({exc})") from None
    if not (isinstance(cls, type) and issubclass(cls, Processor)):
        raise MotionlogError(f"processor {name}: {module}:{attr} is not a Processor")
    return cls


def node_name(name: str) -> str:
    """The name a processor goes by on the bus and in provenance."""
    if name in registry():
        return name
    cls = lookup(name)
    return cls.name or name.rpartition(":")[2]
