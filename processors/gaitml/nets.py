"""The networks of seed 003: a Bi-LSTM encoder (pelvis IMU -> velocity, phase) and an MLP decoder.

Seed 003 (Alemayoh et al., Sensors 2023, 23, 9841), sections 3.1-3.2: the encoder runs 512
LSTM units over a 10 x 6 window, then dense 128 and 64, a 2-unit velocity head and a 1-unit
phase head clipped to 0..1; the decoder maps 10 frames of (v_x, v_z, phase) through dense
256, 128, dropout 0.3, 64 to 6 outputs. Here the widths are parameters (the shipped default
is smaller, see docs/gait_models.md) and the phase head may instead predict (sin, cos) of
the phase angle, which has no discontinuity at the wrap. Either network may also take a
per-window conditioning vector (the subject's body record), joined to the LSTM's final
states or to the decoder's flattened window.
"""

from __future__ import annotations

import math

import torch
from torch import nn

PHASE_HEADS = ("clip", "sincos")


class BiLstmEncoder(nn.Module):
    """Window (B, T, C) [+ condition (B, K)] -> velocity (B, 2) normalised, phase (B, 1 or 2)."""

    def __init__(
        self,
        n_inputs: int = 6,
        hidden: int = 512,
        dense=(128, 64),
        phase_head: str = "clip",
        n_condition: int = 0,
    ) -> None:
        super().__init__()
        if phase_head not in PHASE_HEADS:
            raise ValueError(f"phase_head must be one of {PHASE_HEADS}")
        self.phase_head = phase_head
        self.lstm = nn.LSTM(n_inputs, hidden, batch_first=True, bidirectional=True)
        layers: list[nn.Module] = []
        width = 2 * hidden + n_condition
        for d in dense:
            layers += [nn.Linear(width, d), nn.ReLU()]
            width = d
        self.trunk = nn.Sequential(*layers)
        self.velocity = nn.Linear(width, 2)
        self.phase = nn.Linear(width, 1 if phase_head == "clip" else 2)

    def forward(
        self, x: torch.Tensor, condition: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        _, (h, _) = self.lstm(x)  # h: (2, B, hidden), forward and backward final states
        parts = [h[0], h[1]] if condition is None else [h[0], h[1], condition]
        z = self.trunk(torch.cat(parts, dim=1))
        return self.velocity(z), self.phase(z)

    def phase_of(self, raw: torch.Tensor) -> torch.Tensor:
        """Phase 0..1 from the phase head's output."""
        if self.phase_head == "clip":
            return raw[:, 0].clamp(0.0, 1.0)
        return torch.remainder(torch.atan2(raw[:, 0], raw[:, 1]) / (2 * math.pi), 1.0)


class DecoderMlp(nn.Module):
    """Window (B, T, C) flattened [+ condition (B, K)] -> 6 outputs (normalised joints and
    pelvis displacement)."""

    def __init__(
        self,
        n_inputs: int,
        length: int,
        widths=(256, 128, 64),
        dropout: float = 0.3,
        n_out: int = 6,
        n_condition: int = 0,
    ) -> None:
        super().__init__()
        w1, w2, w3 = widths
        self.net = nn.Sequential(
            nn.Linear(n_inputs * length + n_condition, w1),
            nn.ReLU(),
            nn.Linear(w1, w2),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(w2, w3),
            nn.ReLU(),
            nn.Linear(w3, n_out),
        )

    def forward(self, x: torch.Tensor, condition: torch.Tensor | None = None) -> torch.Tensor:
        flat = x.flatten(1)
        return self.net(flat if condition is None else torch.cat([flat, condition], dim=1))
