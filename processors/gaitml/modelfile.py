"""What a model file carries, and loading one for inference.

A model file is ``torch.save`` of a plain dict: ``format``, ``kind`` (encoder | decoder),
``config`` (network and input settings), ``state_dict``, ``norm`` (input and target mean/std
from the training split), ``labels`` (which channels the labels came from), ``sessions``
(file name, sha256, subject, seed of every training log), ``report`` (split sizes, epochs,
losses, validation and test errors), ``licence`` and, for a decoder, ``fourier`` (the mode-II
generator's coefficients). Nothing in it depends on wall time, so the same data and
``--seed`` give the same bytes.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from motionlog.schemas.errors import MotionlogError

from .nets import BiLstmEncoder, DecoderMlp
from .session import BODY_FIELDS

FORMAT = "motionlog.gaitml/1"
LICENCE = "MIT (motionlog); trained on simulated sessions of the motionlog rig"
INFER_BATCH = 4096


CONDITIONS = ("none", "body")


def n_condition(config: dict[str, Any]) -> int:
    """Width of the per-window conditioning vector: the body record's fields, or none."""
    cond = config.get("condition", "none")
    if cond not in CONDITIONS:
        raise MotionlogError(f"condition must be one of {', '.join(CONDITIONS)}, got {cond!r}")
    return len(BODY_FIELDS) if cond == "body" else 0


def build_net(kind: str, config: dict[str, Any]) -> torch.nn.Module:
    if kind == "encoder":
        return BiLstmEncoder(
            n_inputs=6,
            hidden=int(config["hidden"]),
            dense=tuple(config["dense"]),
            phase_head=str(config["phase_head"]),
            n_condition=n_condition(config),
        )
    if kind == "decoder":
        return DecoderMlp(
            n_inputs=4 if config["phase_input"] == "sincos" else 3,
            length=int(config["window"]),
            widths=tuple(config["widths"]),
            dropout=float(config["dropout"]),
            n_condition=n_condition(config),
        )
    raise MotionlogError(f"unknown model kind {kind!r}")


def to_bytes(doc: dict[str, Any]) -> bytes:
    buf = io.BytesIO()
    torch.save(doc, buf)
    return buf.getvalue()


@dataclass
class GaitModel:
    """A loaded model: the network in eval mode plus its normalisation."""

    kind: str
    config: dict[str, Any]
    net: torch.nn.Module
    norm: dict[str, np.ndarray]
    doc: dict[str, Any]
    sha256: str = ""  # of the model file

    @staticmethod
    def load(path: str | Path, kind: str | None = None) -> GaitModel:
        path = Path(path)
        if not path.is_file():
            raise MotionlogError(f"{path}: no such model file")
        raw = path.read_bytes()
        try:
            doc = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is one clear line
            raise MotionlogError(f"{path}: not a model file ({type(exc).__name__})") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise MotionlogError(f"{path}: not a motionlog gait model (format {FORMAT})")
        if kind is not None and doc["kind"] != kind:
            raise MotionlogError(f"{path}: is a {doc['kind']} model, expected {kind}")
        net = build_net(doc["kind"], doc["config"])
        net.load_state_dict(doc["state_dict"])
        net.eval()
        norm = {k: np.asarray(v, dtype=np.float32) for k, v in doc["norm"].items()}
        return GaitModel(
            doc["kind"], doc["config"], net, norm, doc, hashlib.sha256(raw).hexdigest()
        )

    @property
    def conditioned(self) -> bool:
        """Whether the network takes the subject's body record."""
        return n_condition(self.config) > 0

    def condition_of(self, body: np.ndarray | None, where: str) -> np.ndarray | None:
        """The normalised conditioning vector for a body record (None: unconditioned)."""
        if not self.conditioned:
            return None
        if body is None:
            raise MotionlogError(
                f"{where}: no skeleton.json body record, which this model conditions on "
                f"({', '.join(BODY_FIELDS)})"
            )
        c = (np.asarray(body, dtype=np.float32) - self.norm["c_mean"]) / self.norm["c_std"]
        return c.astype(np.float32)

    def forward_raw(self, x: np.ndarray, condition: np.ndarray | None = None) -> list[np.ndarray]:
        """Run the network on windows (B, T, C) already in model input units, batched;
        ``condition`` is the normalised vector of :meth:`condition_of` (one per session)."""
        xn = (np.asarray(x, dtype=np.float32) - self.norm["x_mean"]) / self.norm["x_std"]
        cond = None if condition is None else torch.from_numpy(np.asarray(condition, np.float32))
        outs: list[list[np.ndarray]] = []
        with torch.inference_mode():
            for i in range(0, len(xn), INFER_BATCH):
                xb = torch.from_numpy(np.ascontiguousarray(xn[i : i + INFER_BATCH]))
                cb = None if cond is None else cond.expand(len(xb), -1)
                r = self.net(xb, cb)
                r = r if isinstance(r, tuple) else (r,)
                outs.append([t.numpy() for t in r])
        if not outs:
            return []
        return [np.concatenate([o[k] for o in outs]) for k in range(len(outs[0]))]
