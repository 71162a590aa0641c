"""``motionlog train MODEL ...``: train a shipped model; one module per model kind.

Each entry of ``TRAINERS`` is ``module`` (its ``register(kinds)``) or ``module:function``,
called with the ``train`` command's sub-parsers; add yours there.
"""

from __future__ import annotations

import argparse
import importlib

TRAINERS = (
    "motionlog.cmd_train_realism",
    "motionlog.cmd_augment:register_trainer",
    "motionlog.cmd_train_classify",  # issue 15
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a model that a processor or command ships")
    kinds = p.add_subparsers(dest="model", required=True, metavar="MODEL")
    for entry in TRAINERS:
        module, _, function = entry.partition(":")
        getattr(importlib.import_module(module), function or "register")(kinds)
