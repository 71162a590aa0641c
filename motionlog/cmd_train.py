"""``motionlog train MODEL ...``: train a shipped model; one module per model kind.

Each trainer module has ``register(subparsers)`` like a command module; add yours to
``TRAINERS``.
"""

from __future__ import annotations

import argparse
import importlib

TRAINERS = ("motionlog.cmd_train_realism",)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a model (realism, ...)")
    kinds = p.add_subparsers(dest="model", required=True, metavar="MODEL")
    for name in TRAINERS:
        importlib.import_module(name).register(kinds)
