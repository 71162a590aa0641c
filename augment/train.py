"""Training and sampling the seed-004 generators: the VAE (both tricks switchable) and the GAN.

:class:`MotionGenerator` is the estimator: the constructor stores parameters only; ``fit``
trains on clips of one skeleton (time-normalised to ``frames`` frames, features standardised)
and sets ``model_``, ``losses_`` (per-epoch curves), ``latents_`` (the training clips'
posterior means and log-variances, for sampling near samples); ``sample`` generates motions;
``save``/``load`` keep everything, with the training files and the data licence, in one file.

The two tricks of seed 004 (Sec. 3.1):

* ``adversarial`` - frame-wise and sequence-wise discriminators judge reconstructions (the
  seed's Fig. 2) and decoded prior samples (as in VAE-GAN, Larsen et al. 2016) against the real
  clips (binary cross-entropy); the VAE minimises the feature-matching loss on their last
  hidden layers (Salimans et al. 2016: the non-saturating loss at small weights made every
  sample worse in our validation runs), its weight ``adv_weight`` ramped up linearly over the
  first half of the epochs (so the reconstruction is learnt first).
* ``near_sampling`` (a sampling choice, so one trained model serves both ablation rows) -
  ``z ~ N(mean mu, mean sigma^2)`` over ``near_n`` random training clips instead of
  ``N(0, I)``; the generated length is the mean of theirs.

Phase alignment (``phase="auto"``, ours, not the seed's): when the content is periodic
(:mod:`.phase`: most training clips hold 3 or more whole cycles, e.g. walks), the networks
learn single cycles cut at a common event instead of whole clips squeezed to ``frames``
frames (which aliases a 6-13 cycle walk and lets near sampling average two swings of
different phase into a near-standing walk). A generated motion is then a chain of decoded
cycles (near sampling: cycle k of each of the two source clips), stitched (:func:`.phase.stitch`)
to a training clip's length. An epoch draws as many cycles as there are clips, so the schedule
and cost are the clip mode's.

References
----------
Seed 004: "Data Augmentation for Human Motion Prediction", Sec. 3.1 and 4.
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from motionlog.capture.importers.bvh import parse_bvh
from motionlog.schemas.errors import MotionlogError

from .bvh_writer import bvh_text
from .metrics import resample
from .models import (
    FrameDiscriminator,
    MotionGAN,
    MotionVAE,
    SequenceDiscriminator,
)
from .motion import Clip, MotionFormat
from .phase import PhaseSignal, cycles, is_periodic, relative_xz, stitch

BANDAI_LICENCE = "CC BY-NC 4.0 (Bandai-Namco-Research-Motiondataset)"


@dataclass
class Generated:
    """One generated motion: features at the clip rate, and where it came from."""

    features: np.ndarray  # (frames, dim)
    sources: list[str]  # training clips it was sampled near ([] for prior/noise sampling)
    start: np.ndarray  # (translating joints, 2) x, z start, file units


class MotionGenerator:
    """The seed-004 generative augmenter (VAE or GAN) for one content class.

    Parameters
    ----------
    kind : {"vae", "gan"}
    adversarial : bool
        VAE only: train with the frame-wise and sequence-wise discriminators.
    near_sampling : bool
        VAE only: default sampling near training samples (``sample`` can override).
    epochs, batch_size, lr : training schedule (Adam).
    frames : int
        Time-normalised sequence length the networks see.
    beta : float
        KL weight (per feature element, the reconstruction being a per-element MSE).
    adv_weight : float
        Weight of the adversarial term in the VAE loss.
    near_n : int
        Training clips averaged for sampling near samples (seed: 2).
    phase : {"auto", "off"}
        ``auto``: learn phase-aligned cycles when the training clips are periodic.
    seed : int
        Torch and numpy seed (training is reproducible on one machine).
    """

    def __init__(
        self,
        kind: str = "vae",
        adversarial: bool = True,
        near_sampling: bool = True,
        epochs: int = 500,
        batch_size: int = 8,
        lr: float | None = None,
        frames: int = 32,
        beta: float = 0.05,
        adv_weight: float = 0.005,
        adv_loss: str = "features",
        adv_start: float = 0.5,
        adv_near: bool = True,
        dis_lr: float = 2e-4,
        near_n: int = 2,
        phase: str = "auto",
        seed: int = 0,
    ) -> None:
        self.kind = kind
        self.adversarial = adversarial
        self.near_sampling = near_sampling
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.frames = frames
        self.beta = beta
        self.adv_weight = adv_weight
        self.adv_loss = adv_loss
        self.adv_start = adv_start
        self.adv_near = adv_near
        self.dis_lr = dis_lr
        self.near_n = near_n
        self.phase = phase
        self.seed = seed

    def params(self) -> dict[str, Any]:
        keys = ("kind", "adversarial", "near_sampling", "epochs", "batch_size", "lr", "frames",
                "beta", "adv_weight", "adv_loss", "adv_start", "adv_near", "dis_lr", "near_n",
                "phase", "seed")  # fmt: skip
        return {k: getattr(self, k) for k in keys}

    # ----------------------------------------------------------------------------- training
    def _prepare(self, clips: list[Clip]) -> torch.Tensor:
        if self.kind not in ("vae", "gan"):
            raise MotionlogError(f"augment model: kind must be vae or gan, got {self.kind!r}")
        if self.phase not in ("auto", "off"):
            raise MotionlogError(f"augment model: phase must be auto or off, got {self.phase!r}")
        if len(clips) < 2:
            raise MotionlogError("augment training needs at least 2 clips")
        self.format_ = MotionFormat(clips[0])
        feats = [self.format_.features(c) for c in clips]
        rots = [self.format_.rotations(f) for f in feats]
        self.phase_ = PhaseSignal().fit(rots)
        self.cycles_ = self.phase == "auto" and is_periodic(self.phase_, rots)
        self.lengths_ = np.array([len(f) for f in feats])
        self.starts_ = np.stack([self.format_.start(c) for c in clips])
        self.train_files_ = [c.source for c in clips]
        self.frame_time_ = float(np.median([c.bvh.frame_time for c in clips]))
        seq = self._units(feats)
        self.mean_ = seq.reshape(-1, seq.shape[-1]).mean(0)
        self.std_ = np.maximum(seq.reshape(-1, seq.shape[-1]).std(0), 1e-2)
        return torch.tensor((seq - self.mean_) / self.std_, dtype=torch.float32)

    def _xz(self) -> list[int]:
        """Feature columns of the translating joints' horizontal positions."""
        n = self.format_.n_rot
        return [n + 3 * k + a for k in range(len(self.format_.pos_joints)) for a in (0, 2)]

    def _units(self, feats: list[np.ndarray]) -> np.ndarray:
        """The training sequences ``(units, frames, dim)``: whole clips, or (cycle mode) every
        clip's cycles; sets ``unit_clip_`` and ``unit_lengths_`` (frames, end inclusive)."""
        if not self.cycles_:
            self.unit_clip_ = np.arange(len(feats))
            self.unit_lengths_ = np.array([len(f) for f in feats])
            return np.stack([resample(f, self.frames) for f in feats])
        units, owner = [], []
        for i, f in enumerate(feats):
            for a, b in cycles(self.phase_.events(self.format_.rotations(f))):
                units.append(relative_xz(f[a : b + 1], self._xz()))
                owner.append(i)
        if len(units) < 2:
            raise MotionlogError("augment: fewer than 2 whole cycles found in the clips")
        self.unit_clip_ = np.array(owner)
        self.unit_lengths_ = np.array([len(u) for u in units])
        return np.stack([resample(u, self.frames) for u in units])

    def fit(self, clips: list[Clip], progress: bool = False) -> MotionGenerator:
        """Train on ``clips`` (one skeleton); returns self."""
        from tqdm import tqdm

        torch.manual_seed(self.seed)
        x = self._prepare(clips)
        dim = x.shape[-1]
        t0 = time.perf_counter()
        vae = self.kind == "vae"
        self.model_ = MotionVAE(dim, self.frames) if vae else MotionGAN(dim, self.frames)
        use_dis = not vae or self.adversarial
        dis = nn.ModuleList([FrameDiscriminator(dim), SequenceDiscriminator(dim)])
        lr = self.lr if self.lr is not None else (2e-3 if vae else 2e-4)
        betas = (0.9, 0.999) if vae else (0.5, 0.999)
        opt_g = torch.optim.Adam(self.model_.parameters(), lr=lr, betas=betas)
        opt_d = torch.optim.Adam(dis.parameters(), lr=self.dis_lr, betas=(0.5, 0.999))
        gen = torch.Generator().manual_seed(self.seed)
        curves: dict[str, list[float]] = {}
        bar = tqdm(range(self.epochs), desc=f"train {self._label()}", disable=not progress,
                   unit="epoch")  # fmt: skip
        for epoch in bar:
            sums: dict[str, float] = {}
            # cycle mode: as many units per epoch as there are clips (the clip mode's schedule)
            order = torch.randperm(len(x), generator=gen)[: len(self.lengths_)]
            bs = self.batch_size
            batches = [order[i : i + bs] for i in range(0, len(order), bs)]
            adv_w = self._adv_ramp(epoch) if vae else 1.0
            for idx in batches:
                real = x[idx]
                if vae:
                    fake, mu, logvar = self.model_(real)
                    recon = ((fake - real) ** 2).mean()
                    kl = -0.5 * (1 + logvar - mu**2 - logvar.exp()).sum(1).mean()
                    kl = kl / (real.shape[1] * real.shape[2])
                    loss = recon + self.beta * kl
                    parts = {"recon": recon.item(), "kl": kl.item()}
                    fakes = [fake, self.model_.decoder(self._prior(len(real), gen))]
                    if self.adv_near and len(real) > 1:
                        fakes.append(self.model_.decoder(self._near(mu, logvar, gen)))
                else:
                    fakes = [self.model_(self._prior(len(real), gen))]
                    loss, parts = torch.zeros(()), {}
                if use_dis and adv_w > 0:
                    d_loss = sum(self._dis_loss(dis, real, f.detach()) for f in fakes)
                    opt_d.zero_grad()
                    d_loss.backward()
                    opt_d.step()
                    adv = sum(self._gen_loss(dis, real, f) for f in fakes)
                    loss = loss + adv_w * self.adv_weight * adv
                    parts.update({"adv_g": adv.item(), "dis": d_loss.item()})
                opt_g.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.model_.parameters(), 5.0)
                opt_g.step()
                parts["loss"] = loss.item()
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + v * len(idx)
            for k, v in sums.items():
                curves.setdefault(k, [float("nan")] * epoch).append(v / len(order))
            bar.set_postfix(loss=f"{curves['loss'][-1]:.4f}")
        self.losses_ = curves
        self.train_seconds_ = time.perf_counter() - t0
        self.model_.eval()
        if vae:
            with torch.no_grad():
                mu, logvar = self.model_.encoder(x)
            self.latents_ = (mu.numpy().astype(np.float64), logvar.numpy().astype(np.float64))
        return self

    def _prior(self, n: int, gen: torch.Generator) -> torch.Tensor:
        return torch.randn(n, self.model_.latent, generator=gen)

    @staticmethod
    def _near(mu: torch.Tensor, logvar: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        """Codes sampled near pairs of the batch's clips (the seed's Eq. 2 with n = 2)."""
        other = torch.roll(torch.arange(len(mu)), 1)
        m = 0.5 * (mu + mu[other])
        var = 0.5 * (logvar.exp() + logvar[other].exp())
        return m + var.sqrt() * torch.randn(m.shape, generator=gen)

    def _adv_ramp(self, epoch: int) -> float:
        """The VAE's adversarial weight factor: 0 before ``adv_start`` (the reconstruction is
        learnt first), then linear to 1 over the next tenth of the epochs."""
        start = self.adv_start * self.epochs
        return float(np.clip((epoch + 1 - start) / max(1.0, 0.1 * self.epochs), 0.0, 1.0))

    def _dis_loss(self, dis: nn.ModuleList, real: torch.Tensor, fake: torch.Tensor
                  ) -> torch.Tensor:  # fmt: skip
        """Binary cross-entropy of both discriminators, real labels smoothed to 0.9."""
        out = torch.zeros(())
        for d in dis:
            lr_, lf = d(real), d(fake)
            out = out + F.binary_cross_entropy_with_logits(lr_, torch.full_like(lr_, 0.9))
            out = out + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf))
        return out

    def _gen_loss(self, dis: nn.ModuleList, real: torch.Tensor, fake: torch.Tensor
                  ) -> torch.Tensor:  # fmt: skip
        """The generator's adversarial loss: non-saturating BCE (``adv_loss="bce"``) or the
        squared distance between mean discriminator features of real and generated motions
        (``"features"``: per frame for Dis^f, per sequence for Dis^s)."""
        out = torch.zeros(())
        for d in dis:
            if self.adv_loss == "bce":
                lf = d(fake)
                out = out + F.binary_cross_entropy_with_logits(lf, torch.ones_like(lf))
            else:
                fr, ff = d.features(real), d.features(fake)
                dims = tuple(range(fr.dim() - 1))
                out = out + ((fr.mean(dims).detach() - ff.mean(dims)) ** 2).mean()
        return out

    def _label(self) -> str:
        if self.kind == "gan":
            return "gan"
        return "vae+adv" if self.adversarial else "vae"

    # ----------------------------------------------------------------------------- sampling
    def sample(self, n: int, rng: np.random.Generator | int | None = None,
               near_sampling: bool | None = None) -> list[Generated]:  # fmt: skip
        """``n`` motions at the training clips' frame rate."""
        if not hasattr(self, "model_"):
            raise MotionlogError("augment model: sample() before fit()")
        rng = np.random.default_rng(rng)
        near = self.near_sampling if near_sampling is None else near_sampling
        near = near and self.kind == "vae"
        eligible = np.unique(self.unit_clip_)  # clips with at least one unit
        units_of = {int(c): np.flatnonzero(self.unit_clip_ == c) for c in eligible}
        zs, plans = [], []
        for _ in range(n):
            size = min(self.near_n, len(eligible)) if near else 1
            pick = eligible[rng.choice(len(eligible), size=size, replace=False)]
            length = max(2, int(round(self.lengths_[pick].mean())))
            steps: list[int] = []  # frames of each unit, end inclusive
            while not steps or sum(steps) - len(steps) + 1 < length:
                k = len(steps)
                units = [units_of[int(p)][k % len(units_of[int(p)])] for p in pick]
                if near:
                    mu = self.latents_[0][units].mean(0)
                    var = np.exp(self.latents_[1][units]).mean(0)
                    zs.append(mu + np.sqrt(var) * rng.standard_normal(len(mu)))
                else:
                    zs.append(rng.standard_normal(self.model_.latent))
                steps.append(length if not self.cycles_ else
                             max(2, int(round(self.unit_lengths_[units].mean()))))  # fmt: skip
            plans.append((pick, length, steps))
        z = torch.tensor(np.stack(zs), dtype=torch.float32)
        with torch.no_grad():
            dec = self.model_.decoder if self.kind == "vae" else self.model_.generator
            y = dec(z).numpy().astype(np.float64) * self.std_ + self.mean_
        out, used = [], 0
        pool = getattr(self, "pool_files_", self.train_files_)
        for pick, length, steps in plans:
            parts = [resample(y[used + k], m) for k, m in enumerate(steps)]
            used += len(steps)
            motion = stitch(parts, self._xz())[:length] if self.cycles_ else parts[0]
            sources = [Path(pool[p]).name for p in pick] if near else []
            out.append(Generated(motion, sources, self.starts_[pick[0]]))
        return out

    def use_pool(self, clips: list[Clip]) -> MotionGenerator:
        """Sample near ``clips`` (encoded by this model) instead of the training clips."""
        if self.kind != "vae":
            raise MotionlogError("augment: only a VAE samples near given motions")
        for c in clips:
            self.format_.check(c)
        feats = [self.format_.features(c) for c in clips]
        seq = self._units(feats)
        x = torch.tensor((seq - self.mean_) / self.std_, dtype=torch.float32)
        with torch.no_grad():
            mu, logvar = self.model_.encoder(x)
        self.latents_ = (mu.numpy().astype(np.float64), logvar.numpy().astype(np.float64))
        self.lengths_ = np.array([len(f) for f in feats])
        self.starts_ = np.stack([self.format_.start(c) for c in clips])
        self.pool_files_ = [c.source for c in clips]
        return self

    # ----------------------------------------------------------------------------- files
    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """Everything needed to sample, plus provenance, in one torch file."""
        path = Path(path)
        meta = {
            "params": self.params(),
            "train_files": self.train_files_,
            "train_seconds": self.train_seconds_,
            "final_losses": {k: v[-1] for k, v in self.losses_.items()},
            "licence": BANDAI_LICENCE
            if any("dataset-" in f for f in self.train_files_)
            else "as the training files",  # fmt: skip
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        meta.update(extra or {})
        doc = {
            "meta": meta,
            "state": self.model_.state_dict(),
            "dim": int(self.mean_.shape[0]),
            "mean": self.mean_,
            "std": self.std_,
            "lengths": self.lengths_,
            "starts": self.starts_,
            "frame_time": self.frame_time_,
            "losses": self.losses_,
            "latents": getattr(self, "latents_", None),
            "cycles": self.cycles_,
            "phase_direction": self.phase_.direction_,
            "unit_clip": self.unit_clip_,
            "unit_lengths": self.unit_lengths_,
            "template_bvh": bvh_text(self.format_.template.bvh),
            "template_source": self.format_.template.source,
        }
        buf = io.BytesIO()
        torch.save(doc, buf)
        tmp = path.with_name(path.name + ".partial")
        tmp.write_bytes(buf.getvalue())
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> MotionGenerator:
        """A trained generator from :meth:`save`'s file."""
        path = Path(path)
        if not path.is_file():
            raise MotionlogError(f"{path}: no such model file")
        try:
            doc = torch.load(path, weights_only=False, map_location="cpu")
            params = doc["meta"]["params"]
        except Exception as exc:  # torch raises many kinds for a foreign file
            raise MotionlogError(f"{path}: not an augment model ({type(exc).__name__})") from None
        self = cls(**params)
        model_cls = MotionVAE if self.kind == "vae" else MotionGAN
        self.model_ = model_cls(doc["dim"], self.frames)
        self.model_.load_state_dict(doc["state"])
        self.model_.eval()
        self.mean_, self.std_ = doc["mean"], doc["std"]
        self.lengths_, self.starts_ = doc["lengths"], doc["starts"]
        self.cycles_ = bool(doc.get("cycles", False))
        self.phase_ = PhaseSignal()
        if doc.get("phase_direction") is not None:
            self.phase_.direction_ = doc["phase_direction"]
        self.unit_clip_ = doc.get("unit_clip", np.arange(len(self.lengths_)))
        self.unit_lengths_ = doc.get("unit_lengths", self.lengths_)
        self.frame_time_ = doc["frame_time"]
        self.losses_ = doc["losses"]
        self.train_files_ = doc["meta"]["train_files"]
        self.train_seconds_ = doc["meta"]["train_seconds"]
        if doc["latents"] is not None:
            self.latents_ = doc["latents"]
        src = doc["template_source"]
        bvh = parse_bvh(Path(src), text=doc["template_bvh"])
        self.format_ = MotionFormat(Clip(Path(src).stem, bvh, src))
        self.meta_ = doc["meta"]
        self.path_ = path
        return self


def plot_losses(losses: dict[str, list[float]], path: str | Path, title: str = "") -> Path:
    """Loss curves per epoch as a PNG (log scale where all values are positive)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    for name, values in losses.items():
        ax.plot(np.arange(1, len(values) + 1), values, label=name)  # nan before a term starts
    if all(np.nanmin(v) > 0 for v in losses.values() if v):
        ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (per element / per logit)")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def losses_json(losses: dict[str, list[float]]) -> str:
    """The curves as JSON (null for the epochs before a term starts)."""
    return json.dumps({k: [round(x, 6) if np.isfinite(x) else None for x in v]
                       for k, v in losses.items()})  # fmt: skip
