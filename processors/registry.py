"""The processor registry: name -> class, plus ``module:Class`` for processors kept elsewhere."""

from __future__ import annotations

import importlib

from motionlog.schemas.errors import MotionlogError

from .runtime import Processor

# name -> "module:Class" (imported on use so listing the registry stays cheap)
REGISTRY: dict[str, str] = {
    "echo": "motionlog.processors.echo:Echo",
    "robot.retarget": "motionlog.processors.robot_retarget:RetargetProcessor",
    "window_mean": "motionlog.processors.window_mean:WindowMean",
    # issue 14 (MEMD, realism)
    "decompose.memd": "motionlog.processors.decompose_memd:MemdDecomposer",
    "synth.realism": "motionlog.processors.synth_realism:RealismSynthesizer",
}


def names() -> list[str]:
    return sorted(REGISTRY)


def lookup(name: str) -> type[Processor]:
    """The class of processor ``name`` (a registry name or ``package.module:Class``)."""
    spec = REGISTRY.get(name)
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
    if name in REGISTRY:
        return name
    cls = lookup(name)
    return cls.name or name.rpartition(":")[2]
