"""Training the encoder and decoder from labelled sessions (``motionlog train``).

Datasets are walking windows only. Split: contiguous time blocks 75/10/15 within each
session (a window belongs to a block only if it lies wholly inside it), or by subject
(subjects sorted by name, the first ~75 % train, then validation, then test). Adam with an
exponentially decaying learning rate from 5e-4, batch 32, early stopping on the validation
loss (the best epoch's weights are kept). Deterministic for a given ``seed``: one CPU
thread, seeded initialisation and shuffling, deterministic algorithms.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from motionlog.schemas.errors import MotionlogError

from .fourier import FourierGait
from .inference import circular_error, decoder_features, encoder_inputs
from .modelfile import FORMAT, LICENCE, build_net, n_condition
from .session import DECODER_JOINTS, SessionData
from .windows import block_of, gather, whole_window, window_ends

ENCODER_DEFAULTS: dict[str, Any] = {
    "window": 10,
    "hidden": 64,
    "dense": [128, 64],
    "phase_head": "sincos",
    "frame": "sensor",
    "stride": 1,  # keep every stride-th training window
    "condition": "none",  # or "body": the subject's body record (skeleton.json)
    "condition_noise": 0.0,  # training-time jitter of the body record (normalised units)
    "bias_noise": [0.0, 0.0],  # per-window IMU offsets drawn in training: m/s^2, rad/s
}
DECODER_DEFAULTS: dict[str, Any] = {
    "window": 10,
    "widths": [256, 128, 64],
    "dropout": 0.3,
    "phase_input": "sincos",
    "stride": 1,
    "condition": "none",
    "condition_noise": 0.0,
}
DECODER_OUTPUTS = (*DECODER_JOINTS, "pelvis_dx", "pelvis_dz")


@dataclass
class TrainOptions:
    seed: int = 0
    epochs: int = 40
    patience: int = 5
    lr: float = 5e-4
    decay: float = 0.95  # learning-rate factor per epoch
    batch: int = 32
    split: str = "time"  # time | subject
    progress: bool = True
    max_train: int | None = None  # cap on training windows (evenly thinned)


@dataclass
class Windows:
    x: np.ndarray  # (M, T, C) float32, model input units
    y: np.ndarray  # (M, K) float32 targets
    block: np.ndarray  # (M,) 0 train, 1 validation, 2 test
    session: np.ndarray  # (M,) index into the sessions
    end: np.ndarray  # (M,) sample index of the window's last frame
    condition: np.ndarray  # (M, K) float32: the session's body record per window (K may be 0)


def _blocks(sessions: list[SessionData], split: str) -> list[np.ndarray]:
    if split == "time":
        return [block_of(s.t_ns) for s in sessions]
    if split != "subject":
        raise MotionlogError(f"--split must be 'time' or 'subject', got {split!r}")
    subjects = sorted({s.subject for s in sessions})
    if len(subjects) < 3:
        raise MotionlogError(
            f"--split subject needs sessions of >= 3 subjects, got {len(subjects)}: "
            + ", ".join(subjects)
        )
    n = len(subjects)
    n_test = max(1, round(0.15 * n))
    n_val = max(1, round(0.10 * n))
    role = {}
    for i, subj in enumerate(subjects):
        role[subj] = 0 if i < n - n_val - n_test else (1 if i < n - n_test else 2)
    return [np.full(len(s), role[s.subject], dtype=np.int8) for s in sessions]


def build_windows(
    kind: str, sessions: list[SessionData], config: dict[str, Any], split: str
) -> Windows:
    """Walking windows of every session with their targets and split blocks."""
    w = int(config["window"])
    k_cond = n_condition(config)
    parts: list[tuple] = []
    for i, (s, blk) in enumerate(zip(sessions, _blocks(sessions, split), strict=True)):
        if k_cond and s.body is None:
            raise MotionlogError(
                f"{s.path}: no skeleton.json body record (needed with condition=body)"
            )
        phase_ok = s.walking & np.isfinite(s.phase)
        if kind == "encoder":
            valid = phase_ok & np.isfinite(s.velocity).all(axis=1)
            feats = encoder_inputs(s.imu, s.quat, config["frame"])
            target = np.column_stack([s.velocity, s.phase])
        else:
            lab = phase_ok & np.isfinite(s.velocity).all(axis=1)
            valid = whole_window(lab, w) & np.isfinite(s.joints).all(axis=1)
            valid &= np.isfinite(s.delta).all(axis=1)
            feats = decoder_features(
                np.nan_to_num(s.velocity), np.nan_to_num(s.phase), config["phase_input"]
            )
            target = np.column_stack([s.joints, s.delta])
        ends = window_ends(valid, w)
        same = blk[ends] == blk[ends - (w - 1)]
        ends = ends[same]
        if len(ends) == 0:
            continue
        body = np.tile(s.body if k_cond else np.zeros(0), (len(ends), 1))
        parts.append(
            (gather(feats, ends, w), target[ends], blk[ends], np.full(len(ends), i), ends, body)
        )
    if not parts:
        raise MotionlogError("no labelled walking windows in the sessions given")
    x, y, b, si, e, c = (np.concatenate([p[k] for p in parts]) for k in range(6))
    return Windows(x.astype(np.float32), y.astype(np.float32), b, si, e, c.astype(np.float32))


def _thin(idx: np.ndarray, stride: int, cap: int | None) -> np.ndarray:
    idx = idx[::stride]
    if cap is not None and len(idx) > cap:
        idx = idx[np.linspace(0, len(idx) - 1, cap).round().astype(int)]
    return idx


class _Objective:
    """Loss on normalised targets; errors in physical units."""

    def __init__(self, kind: str, config: dict[str, Any], y_mean, y_std) -> None:
        self.kind, self.config = kind, config
        self.y_mean, self.y_std = y_mean, y_std

    def targets(self, y: np.ndarray) -> torch.Tensor:
        if self.kind == "encoder":
            v = (y[:, :2] - self.y_mean) / self.y_std
            if self.config["phase_head"] == "sincos":
                a = 2 * np.pi * y[:, 2:3]
                p = np.column_stack([np.sin(a), np.cos(a)])
            else:
                p = y[:, 2:3]
            return torch.from_numpy(np.column_stack([v, p]).astype(np.float32))
        return torch.from_numpy(((y - self.y_mean) / self.y_std).astype(np.float32))

    def loss(self, out, target: torch.Tensor) -> torch.Tensor:
        if self.kind == "encoder":
            vel, ph = out
            scale = 1.0 if self.config["phase_head"] == "sincos" else 10.0
            return nn.functional.mse_loss(vel, target[:, :2]) + scale * nn.functional.mse_loss(
                ph, target[:, 2:]
            )
        return nn.functional.mse_loss(out, target)

    def errors(self, net: nn.Module, x, c, y: np.ndarray) -> dict[str, Any]:
        """MAE per output in physical units (m/s, phase units, degrees, mm)."""
        net.eval()
        with torch.inference_mode():
            outs = [net(x[i : i + 4096], _rows(c, i, 4096)) for i in range(0, len(x), 4096)]
        if self.kind == "encoder":
            vel = torch.cat([o[0] for o in outs]).numpy() * self.y_std + self.y_mean
            ph = torch.cat([o[1] for o in outs])
            phase = net.phase_of(ph).numpy()
            return {
                "vx_mae": float(np.mean(np.abs(vel[:, 0] - y[:, 0]))),
                "vz_mae": float(np.mean(np.abs(vel[:, 1] - y[:, 1]))),
                "phase_mae": float(np.mean(circular_error(phase, y[:, 2]))),
            }
        pred = torch.cat(outs).numpy() * self.y_std + self.y_mean
        err = np.mean(np.abs(pred - y), axis=0)
        out = {n: float(np.degrees(e)) for n, e in zip(DECODER_JOINTS, err[:4], strict=True)}
        return {
            "joint_mae_deg": out,
            "pelvis_dx_mae_mm": float(1e3 * err[4]),
            "pelvis_dz_mae_mm": float(1e3 * err[5]),
        }


class Augment:
    """Training-time perturbations that a new subject or sensor brings and a training set of
    a few dozen subjects under-samples (off by default; the config records them).

    * ``condition_noise``: Gaussian jitter (in units of the training subjects' spread) on
      the body record, so a network cannot use the record's exact values as the name of a
      training subject and must depend smoothly on the segment lengths.
    * ``bias_noise`` (encoder): a constant accelerometer / gyroscope offset per window
      (m/s^2, rad/s std per axis), as a sensor's turn-on bias differs from session to session.
    """

    def __init__(
        self, kind: str, cfg: dict[str, Any], x_std: np.ndarray, gen: torch.Generator
    ) -> None:
        self.gen = gen
        self.c_noise = float(cfg.get("condition_noise") or 0.0)
        b = np.asarray(cfg.get("bias_noise") or [0.0, 0.0], dtype=float)
        if self.c_noise < 0 or b.shape != (2,) or np.any(b < 0):
            raise MotionlogError("condition_noise >= 0 and bias_noise [acc, gyro] >= 0 needed")
        bias = np.zeros(len(x_std))
        if kind == "encoder":  # inputs: acceleration (3), angular velocity (3)
            bias = np.repeat(b, 3)
        elif np.any(b):
            raise MotionlogError("bias_noise is an encoder option")
        self.x_scale = torch.from_numpy((bias / x_std).astype(np.float32))
        self.bias = bool(np.any(bias))

    def __call__(self, x: torch.Tensor, c: torch.Tensor | None):
        if self.bias:
            x = x + torch.randn((x.shape[0], 1, x.shape[2]), generator=self.gen) * self.x_scale
        if self.c_noise and c is not None:
            c = c + self.c_noise * torch.randn(c.shape, generator=self.gen)
        return x, c


def _rows(c: torch.Tensor | None, i: int, n: int) -> torch.Tensor | None:
    return None if c is None else c[i : i + n]


def train(
    kind: str,
    sessions: list[SessionData],
    config: dict[str, Any] | None = None,
    options: TrainOptions | None = None,
    loss_png: str | Path | None = None,
) -> dict[str, Any]:
    """Train an encoder or decoder; returns the model document (see :mod:`.modelfile`)."""
    if kind not in ("encoder", "decoder"):
        raise MotionlogError(f"train: kind must be encoder or decoder, got {kind!r}")
    opt = options or TrainOptions()
    cfg = dict(ENCODER_DEFAULTS if kind == "encoder" else DECODER_DEFAULTS)
    cfg.update(config or {})
    torch.manual_seed(opt.seed)
    np.random.seed(opt.seed)
    torch.use_deterministic_algorithms(True)
    data = build_windows(kind, sessions, cfg, opt.split)
    idx = {b: np.flatnonzero(data.block == b) for b in (0, 1, 2)}
    if len(idx[0]) == 0 or len(idx[1]) == 0:
        raise MotionlogError("train: the split left no training or no validation windows")
    tr = _thin(idx[0], int(cfg.get("stride", 1)), opt.max_train)
    xs = data.x[tr]
    x_mean = xs.reshape(-1, xs.shape[2]).mean(axis=0)
    x_std = xs.reshape(-1, xs.shape[2]).std(axis=0) + 1e-6
    ycols = data.y[tr][:, :2] if kind == "encoder" else data.y[tr]
    y_mean, y_std = ycols.mean(axis=0), ycols.std(axis=0) + 1e-9
    c_mean, c_std = data.condition[tr].mean(axis=0), data.condition[tr].std(axis=0) + 1e-3
    obj = _Objective(kind, cfg, y_mean, y_std)

    def tensor(ix: np.ndarray) -> torch.Tensor:
        return torch.from_numpy((data.x[ix] - x_mean) / x_std)

    def cond(ix: np.ndarray) -> torch.Tensor | None:
        if data.condition.shape[1] == 0:
            return None
        return torch.from_numpy((data.condition[ix] - c_mean) / c_std)

    x_tr, c_tr, t_tr = tensor(tr), cond(tr), obj.targets(data.y[tr])
    x_va, c_va, t_va = tensor(idx[1]), cond(idx[1]), obj.targets(data.y[idx[1]])
    net = build_net(kind, cfg)
    adam = torch.optim.Adam(net.parameters(), lr=opt.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(adam, gamma=opt.decay)
    gen = torch.Generator().manual_seed(opt.seed)
    aug = Augment(kind, cfg, x_std, gen)
    n_batches = math.ceil(len(tr) / opt.batch)
    history: list[dict[str, float]] = []
    best = (math.inf, -1, None)
    bar = None
    if opt.progress:
        from tqdm import tqdm

        bar = tqdm(
            total=opt.epochs * n_batches, desc=f"train {kind}", unit="batch", dynamic_ncols=True
        )
    for epoch in range(opt.epochs):
        net.train()
        perm = torch.randperm(len(tr), generator=gen)
        run, seen = 0.0, 0
        for b in range(n_batches):
            sel = perm[b * opt.batch : (b + 1) * opt.batch]
            adam.zero_grad()
            xb, cb = aug(x_tr[sel], None if c_tr is None else c_tr[sel])
            loss = obj.loss(net(xb, cb), t_tr[sel])
            loss.backward()
            adam.step()
            run += loss.item() * len(sel)
            seen += len(sel)
            if bar is not None:
                bar.update(1)
                if b % 50 == 0:
                    bar.set_postfix(
                        epoch=epoch + 1,
                        loss=f"{run / seen:.4f}",
                        val=f"{history[-1]['val']:.4f}" if history else "-",
                    )
        sched.step()
        net.eval()
        with torch.inference_mode():
            val = float(
                sum(
                    obj.loss(net(x_va[i : i + 4096], _rows(c_va, i, 4096)), t_va[i : i + 4096])
                    * len(x_va[i : i + 4096])
                    for i in range(0, len(x_va), 4096)
                )
                / len(x_va)
            )
        history.append({"epoch": epoch + 1, "train": run / seen, "val": val})
        if val < best[0]:
            best = (val, epoch + 1, copy.deepcopy(net.state_dict()))
        elif epoch + 1 - best[1] >= opt.patience:
            break
    if bar is not None:
        bar.set_postfix(
            epoch=len(history),
            loss=f"{history[-1]['train']:.4f}",
            val=f"{history[-1]['val']:.4f}",
            best=best[1],
        )
        bar.close()
    net.load_state_dict(best[2])
    report: dict[str, Any] = {
        "split": opt.split,
        "windows": {
            "train": int(len(tr)),
            "validation": int(len(idx[1])),
            "test": int(len(idx[2])),
        },
        "epochs_run": len(history),
        "best_epoch": best[1],
        "history": history,
        "seed": opt.seed,
        "optimiser": f"Adam lr {opt.lr} x {opt.decay}/epoch, batch {opt.batch}, "
        f"early stop patience {opt.patience}",
        "validation": obj.errors(net, x_va, c_va, data.y[idx[1]]),
        "baseline_mean_validation": _mean_baseline(kind, data.y[tr], data.y[idx[1]]),
    }
    if len(idx[2]):
        report["test"] = obj.errors(net, tensor(idx[2]), cond(idx[2]), data.y[idx[2]])
    doc: dict[str, Any] = {
        "format": FORMAT,
        "kind": kind,
        "config": cfg,
        "state_dict": net.state_dict(),
        "norm": {
            "x_mean": x_mean.tolist(),
            "x_std": x_std.tolist(),
            "y_mean": y_mean.tolist(),
            "y_std": y_std.tolist(),
            "c_mean": c_mean.tolist(),
            "c_std": c_std.tolist(),
        },
        "labels": _sources(sessions),
        "sessions": [
            {
                "file": Path(s.path).name,
                "sha256": s.sha256,
                "subject": s.subject,
                "seed": s.seed,
                "body": None if s.body is None else s.body.tolist(),
            }
            for s in sessions
        ],
        "outputs": ["v_x", "v_z", "phase"] if kind == "encoder" else list(DECODER_OUTPUTS),
        "report": report,
        "licence": LICENCE,
    }
    if kind == "decoder":
        doc["fourier"] = fit_fourier(sessions, [b == 0 for b in _blocks(sessions, opt.split)])
    if loss_png is not None:
        plot_losses(history, best[1], loss_png, f"{kind} ({cfg})")
    return doc


def _mean_baseline(kind: str, y_train: np.ndarray, y_val: np.ndarray) -> dict[str, Any]:
    """Errors of predicting the training mean (phase: the circular mean)."""
    if kind == "encoder":
        a = 2 * np.pi * y_train[:, 2]
        mean_phase = np.mod(np.arctan2(np.sin(a).mean(), np.cos(a).mean()) / (2 * np.pi), 1)
        m = y_train[:, :2].mean(axis=0)
        return {
            "vx_mae": float(np.mean(np.abs(y_val[:, 0] - m[0]))),
            "vz_mae": float(np.mean(np.abs(y_val[:, 1] - m[1]))),
            "phase_mae": float(np.mean(circular_error(mean_phase, y_val[:, 2]))),
        }
    err = np.mean(np.abs(y_val - y_train.mean(axis=0)), axis=0)
    return {
        "joint_mae_deg": {
            n: float(np.degrees(e)) for n, e in zip(DECODER_JOINTS, err[:4], strict=True)
        }
    }


def _sources(sessions: list[SessionData]) -> dict[str, str]:
    out: dict[str, str] = {}
    for s in sessions:
        for k, v in s.sources.items():
            out.setdefault(k, v)
    return out


def fit_fourier(sessions: list[SessionData], train_masks: list[np.ndarray]) -> dict:
    """Mode-II coefficients from the training block's labelled walking."""
    ph, vel, walk, t = [], [], [], []
    offset = 0.0
    for s, m in zip(sessions, train_masks, strict=True):
        ph.append(np.nan_to_num(s.phase))
        vel.append(s.velocity)
        walk.append(s.walking & m)
        ts = (s.t_ns - s.t_ns[0]) / 1e9 + offset
        t.append(ts)
        offset = ts[-1] + 100.0
    g = FourierGait().fit(
        np.concatenate(ph), np.concatenate(vel), np.concatenate(walk), np.concatenate(t)
    )
    return g.to_json()


def plot_losses(history: list[dict[str, float]], best_epoch: int, path: str | Path, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(ep, [h["train"] for h in history], label="train")
    ax.plot(ep, [h["val"] for h in history], label="validation")
    ax.axvline(best_epoch, color="grey", ls=":", label=f"best (epoch {best_epoch})")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (normalised MSE)")
    ax.set_yscale("log")
    ax.set_title(title[:90], fontsize=7)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
