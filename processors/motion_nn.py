"""A small neural sequence classifier: the modern baseline beside the per-class HMMs.

A temporal convolutional network (two dilated 1-D convolutions, masked mean and max
pooling over time, a linear layer) on the same standardised feature frames as
:class:`~motionlog.processors.motion_classifier.MotionClassifier`. Discriminative and
trained end to end with cross-entropy (Adam), it is what a researcher would try next to
an HMM (cf. Bai, Kolter & Koltun 2018, "An empirical evaluation of generic convolutional
and recurrent networks for sequence modeling").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motionlog.schemas.errors import MotionlogError


class SequenceCNNClassifier:
    """Dilated 1-D CNN over feature frames; one class per sequence.

    Parameters
    ----------
    channels
        Convolution width.
    epochs, lr, batch_size
        Adam training schedule.
    stretch
        Training-time augmentation: every epoch each training sequence is resampled in
        time by a factor drawn log-uniformly from [1/stretch, stretch] (a slower or faster
        performance of the same motion); 1 turns it off.
    random_state
        Torch seed (training is deterministic on CPU for a seed).

    Attributes
    ----------
    classes_ : list of str
    net_ : torch.nn.Module
    mean_, scale_ : feature standardisation
    """

    def __init__(
        self,
        channels: int = 48,
        epochs: int = 30,
        lr: float = 3e-3,
        batch_size: int = 32,
        stretch: float = 2.0,
        random_state: int = 0,
    ) -> None:
        self.channels = channels
        self.epochs = epochs
        self.lr = lr
        self.batch_size = batch_size
        self.stretch = stretch
        self.random_state = random_state

    def _net(self, d: int, n_classes: int):
        import torch
        from torch import nn

        c = self.channels

        class Net(nn.Module):
            def __init__(self) -> None:
                super().__init__()
                self.conv1 = nn.Conv1d(d, c, 5, padding=2)
                self.conv2 = nn.Conv1d(c, c, 5, padding=4, dilation=2)
                self.out = nn.Linear(2 * c, n_classes)

            def forward(self, x, mask):  # x (B, D, T), mask (B, 1, T)
                h = torch.relu(self.conv1(x))
                h = torch.relu(self.conv2(h)) + h
                mean = (h * mask).sum(2) / mask.sum(2).clamp(min=1)
                mx = (h + (mask - 1) * 1e4).amax(2)
                return self.out(torch.cat([mean, mx], 1))

        return Net()

    def _batch(self, xs: list[np.ndarray]):
        import torch

        t = max(len(x) for x in xs)
        b = np.zeros((len(xs), xs[0].shape[1], t), np.float32)
        m = np.zeros((len(xs), 1, t), np.float32)
        for i, x in enumerate(xs):
            b[i, :, : len(x)] = ((x - self.mean_) / self.scale_).T
            m[i, 0, : len(x)] = 1
        return torch.from_numpy(b), torch.from_numpy(m)

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[str]) -> SequenceCNNClassifier:
        import torch

        if not sequences:
            raise MotionlogError("nn classifier: no training sequences")
        torch.manual_seed(self.random_state)
        rng = np.random.default_rng(self.random_state)
        self.classes_ = sorted(set(labels))
        y = np.array([self.classes_.index(v) for v in labels])
        frames = np.concatenate(sequences)
        self.mean_ = frames.mean(0)
        self.scale_ = frames.std(0)
        self.scale_[self.scale_ < 1e-6] = 1.0
        self.net_ = self._net(frames.shape[1], len(self.classes_))
        opt = torch.optim.Adam(self.net_.parameters(), lr=self.lr, weight_decay=1e-4)
        order = np.argsort([len(s) for s in sequences])  # similar lengths batch together
        batches = [order[i : i + self.batch_size] for i in range(0, len(order), self.batch_size)]
        self.net_.train()
        for _ in range(self.epochs):
            factors = np.exp(rng.uniform(-1, 1, len(sequences)) * np.log(self.stretch))
            for bi in rng.permutation(len(batches)):
                idx = batches[bi]
                x, m = self._batch([_time_stretch(sequences[i], factors[i]) for i in idx])
                loss = torch.nn.functional.cross_entropy(self.net_(x, m), torch.from_numpy(y[idx]))
                opt.zero_grad()
                loss.backward()
                opt.step()
        self.net_.eval()
        return self

    def predict(self, sequences: Sequence[np.ndarray]) -> list[str]:
        import torch

        out = []
        with torch.no_grad():
            for s in sequences:
                x, m = self._batch([s])
                out.append(self.classes_[int(self.net_(x, m).argmax(1)[0])])
        return out


def _time_stretch(x: np.ndarray, factor: float) -> np.ndarray:
    """``x`` (frames, D) linearly resampled to ``factor`` times as many frames."""
    n = len(x)
    m = max(2, int(round(n * factor)))
    if m == n:
        return x
    pos = np.linspace(0, n - 1, m)
    lo = np.minimum(pos.astype(int), n - 2)
    w = (pos - lo)[:, None]
    return x[lo] * (1 - w) + x[lo + 1] * w
