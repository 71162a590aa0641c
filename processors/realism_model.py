"""The realism autoencoder of seed 000 (section 5): basic motion B -> realistic features R.

Encoder: dropout, conv1d with 256 filters of width 25 over the 25 DOF, ReLU, max-pool 2
(240 -> 120 frames); decoder: dropout, upsample 2, conv1d back to 25 channels (eq. 6);
trained with Adam on the MSE between the generated and the true R (eq. 7). B and R come
from Algorithm 1 on MEMD windows of 240 frames at 60 Hz (hop 120).

Normalisation (stated with every loss): B is z-scored per DOF with the training set's
mean and standard deviation; R is divided by the training set's per-DOF standard
deviation of R. A loss is therefore the mean squared error in units of R's per-DOF
variance: predicting R = 0 scores about 1 on the training windows.

References
----------
D. Holden, J. Saito, T. Komura, T. Joyce, "Learning motion manifolds with convolutional
autoencoders", SIGGRAPH Asia Technical Briefs 2015.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas.errors import MotionlogError

WINDOW = 240
KERNEL = 25
HIDDEN = 256


def _torch():
    import torch

    return torch


ARCHS = ("seed", "deep")


def build_network(
    dof: int = 25,
    hidden: int = HIDDEN,
    kernel: int = KERNEL,
    dropout: float = 0.25,
    arch: str = "seed",
):
    """The seed's convolutional autoencoder as a torch module (input/output (batch, dof, T)).

    ``arch="deep"`` (a variant for validation, not the seed's): after the pool a second
    encoder conv, 256 -> 128 filters of width 13 with dilation 2 on the 120 pooled frames,
    ReLU, and the decoder conv from 128: the encoder sees 73 frames (1.2 s) instead of 25.
    """
    nn = _torch().nn
    pad = kernel // 2
    if arch not in ARCHS:
        raise MotionlogError(f"realism model: arch {arch!r} is not one of {', '.join(ARCHS)}")
    extra, code = [], hidden
    if arch == "deep":
        code = hidden // 2
        extra = [nn.Conv1d(hidden, code, 13, padding=12, dilation=2), nn.ReLU()]
    return nn.Sequential(
        nn.Dropout(dropout),
        nn.Conv1d(dof, hidden, kernel, padding=pad),
        nn.ReLU(),
        nn.MaxPool1d(2),
        *extra,
        nn.Dropout(dropout),
        nn.Upsample(scale_factor=2),
        nn.Conv1d(code, dof, kernel, padding=pad),
    )


@dataclass
class Windows:
    """Training windows: B, R (W, T, N) in rad, the clip each came from, joint names."""

    basic: np.ndarray
    realistic: np.ndarray
    clip: np.ndarray  # (W,) index into ``clips``
    clips: list[str]
    joint_names: list[str]
    skipped: list[str] = field(default_factory=list)  # clips shorter than one window
    variant: np.ndarray | None = None  # (W,) index into ``variants``; None = all originals
    variants: list[str] = field(default_factory=lambda: [""])  # "" = the clip as recorded

    def __post_init__(self) -> None:
        if self.variant is None:
            self.variant = np.zeros(len(self.clip), dtype=np.int64)

    @property
    def original(self) -> np.ndarray:
        """(W,) bool: the window comes from the clip as recorded (not an augmentation)."""
        return np.asarray([self.variants[v] == "" for v in self.variant], dtype=bool)


@dataclass
class Normalisation:
    b_mean: np.ndarray
    b_std: np.ndarray
    r_std: np.ndarray

    @classmethod
    def fit(cls, basic: np.ndarray, realistic: np.ndarray) -> Normalisation:
        b = basic.reshape(-1, basic.shape[-1])
        r = realistic.reshape(-1, realistic.shape[-1])
        floor = 1e-3  # rad: a DOF that never moves is not blown up
        return cls(b.mean(0), np.maximum(b.std(0), floor), np.maximum(r.std(0), floor))

    def to_json(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("b_mean", "b_std", "r_std")}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Normalisation:
        return cls(*(np.asarray(d[k], dtype=np.float64) for k in ("b_mean", "b_std", "r_std")))


def split_by_clip(n_clips: int, test_fraction: float = 0.1, seed: int = 0) -> np.ndarray:
    """Boolean mask over clips: True = test. Whole clips go to one side (split by motion)."""
    rng = np.random.default_rng(seed)
    n_test = max(1, int(round(test_fraction * n_clips))) if n_clips > 1 else 0
    test = np.zeros(n_clips, dtype=bool)
    test[rng.permutation(n_clips)[:n_test]] = True
    return test


@dataclass
class TrainResult:
    network: Any
    norm: Normalisation
    history: list[dict[str, float]]  # per epoch: train, test (normalised MSE)
    zero_test: float  # loss of predicting R = 0 on the test windows
    zero_train: float
    n_train: int
    n_test: int


def _loss(net, b: np.ndarray, r: np.ndarray, batch: int = 64) -> float:
    torch = _torch()
    net.eval()
    total, count = 0.0, 0
    with torch.no_grad():
        for i in range(0, len(b), batch):
            xb = torch.from_numpy(b[i : i + batch]).float()
            yb = torch.from_numpy(r[i : i + batch]).float()
            total += float(((net(xb) - yb) ** 2).sum())
            count += yb.numel()
    return total / max(count, 1)


def to_network_layout(x: np.ndarray, mean: np.ndarray | None, std: np.ndarray) -> np.ndarray:
    """(W, T, N) rad -> (W, N, T) normalised float32."""
    y = x if mean is None else x - mean
    return np.ascontiguousarray((y / std).transpose(0, 2, 1), dtype=np.float32)


def train(
    windows: Windows,
    epochs: int = 30,
    lr: float = 1e-3,
    batch_size: int = 16,
    test_fraction: float = 0.1,
    seed: int = 0,
    dropout: float = 0.25,
    progress: Callable[[int, dict[str, float]], None] | None = None,
    hidden: int = HIDDEN,
    arch: str = "seed",
    held_out: np.ndarray | None = None,
) -> TrainResult:
    """Train the autoencoder on ``windows`` with a 90/10 split by clip; the losses of
    every epoch (train = on the training windows in eval mode, test = held-out clips).
    ``held_out`` (bool per clip) replaces the seeded split, e.g. with a validation split.
    Augmented windows (``windows.variant``) train only: those of held-out clips are dropped
    and the test is on the held-out clips as recorded."""
    torch = _torch()
    torch.manual_seed(seed)
    if len(windows.basic) < 2:
        raise MotionlogError("train realism: need at least 2 windows of 240 frames")
    test_clip = split_by_clip(len(windows.clips), test_fraction, seed)
    if held_out is not None:
        test_clip = np.asarray(held_out, dtype=bool)
    is_test = test_clip[windows.clip] & windows.original
    is_train = ~test_clip[windows.clip]
    if not is_train.any() or not is_test.any():
        raise MotionlogError("train realism: need clips on both sides of the split (give more)")
    norm = Normalisation.fit(windows.basic[is_train], windows.realistic[is_train])
    b = to_network_layout(windows.basic, norm.b_mean, norm.b_std)
    r = to_network_layout(windows.realistic, None, norm.r_std)
    btr, rtr, bte, rte = b[is_train], r[is_train], b[is_test], r[is_test]
    net = build_network(b.shape[1], hidden=hidden, dropout=dropout, arch=arch)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    history = [{"epoch": 0, "train": _loss(net, btr, rtr), "test": _loss(net, bte, rte)}]
    if progress:
        progress(0, history[-1])
    for epoch in range(1, epochs + 1):
        net.train()
        for idx in np.array_split(rng.permutation(len(btr)), max(1, len(btr) // batch_size)):
            xb = torch.from_numpy(btr[idx])
            yb = torch.from_numpy(rtr[idx])
            opt.zero_grad()
            loss = torch.nn.functional.mse_loss(net(xb), yb)
            loss.backward()
            opt.step()
        history.append(
            {"epoch": epoch, "train": _loss(net, btr, rtr), "test": _loss(net, bte, rte)}
        )
        if progress:
            progress(epoch, history[-1])
    net.eval()
    return TrainResult(net, norm, history, float(np.mean(rte.astype(np.float64) ** 2)),
                       float(np.mean(rtr.astype(np.float64) ** 2)), len(btr), len(bte))  # fmt: skip


def save_model(path: str | Path, result: TrainResult, joint_names: Sequence[str],
               metadata: dict[str, Any]) -> None:  # fmt: skip
    """Write the model (weights, normalisation, joint names, metadata) atomically."""
    torch = _torch()
    path = Path(path)
    doc = {
        "format": "motionlog.realism/1",
        "state_dict": result.network.state_dict(),
        "dof": len(joint_names),
        "hidden": int(result.network[1].out_channels),
        "arch": "deep" if len(result.network) > 7 else "seed",
        "joint_names": list(joint_names),
        "norm": result.norm.to_json(),
        "metadata": metadata,
    }
    tmp = path.with_name(path.name + ".part")
    try:
        torch.save(doc, tmp)
        tmp.replace(path)
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot write model ({exc.strerror})") from None


@dataclass
class RealismModel:
    """A loaded realism model: ``predict(B)`` gives R (both (T, N) rad, T a multiple of 2)."""

    network: Any
    norm: Normalisation
    joint_names: list[str]
    metadata: dict[str, Any]
    sha256: str

    @classmethod
    def load(cls, path: str | Path) -> RealismModel:
        torch = _torch()
        path = Path(path)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise MotionlogError(f"{path}: cannot read model ({exc.strerror})") from None
        try:
            import io

            doc = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
            if doc.get("format") != "motionlog.realism/1":
                raise ValueError("format")
            net = build_network(int(doc["dof"]), hidden=int(doc.get("hidden", HIDDEN)),
                                arch=str(doc.get("arch", "seed")))  # fmt: skip
            net.load_state_dict(doc["state_dict"])
        except Exception:  # noqa: BLE001 - any unreadable file is one clear line
            raise MotionlogError(f"{path}: not a motionlog realism model") from None
        net.eval()
        return cls(net, Normalisation.from_json(doc["norm"]), list(doc["joint_names"]),
                   dict(doc["metadata"]), hashlib.sha256(raw).hexdigest())  # fmt: skip

    def predict(self, basic: np.ndarray) -> np.ndarray:
        """R (W, T, N) or (T, N) rad from B of the same shape."""
        torch = _torch()
        b = np.asarray(basic, dtype=np.float64)
        single = b.ndim == 2
        if single:
            b = b[None]
        if b.shape[-1] != len(self.joint_names) or b.shape[1] % 2:
            raise MotionlogError(
                f"realism model: input {b.shape[1:]} needs an even frame count and "
                f"{len(self.joint_names)} DOF"
            )
        x = torch.from_numpy(to_network_layout(b, self.norm.b_mean, self.norm.b_std))
        with torch.no_grad():
            y = self.network(x).numpy().astype(np.float64)
        r = y.transpose(0, 2, 1) * self.norm.r_std
        return r[0] if single else r
