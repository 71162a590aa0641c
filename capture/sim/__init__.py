"""The simulated rig of seed 003: a subject walking back and forth, seen by nine devices."""

from .rig import simulate

__all__ = ["simulate"]
