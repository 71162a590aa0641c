"""The networks of seed 004 (Fig. 2): an LSTM VAE, frame-wise and sequence-wise
discriminators, and an LSTM GAN generator for the baseline.

Every encoder, decoder and discriminator is one 256-D LSTM layer plus MLP layers; the latent
(VAE) and noise (GAN) spaces are 128-D, as in the seed (Sec. 4, implementation details).
Motions are fixed-length sequences ``(batch, frames, features)`` of normalised features
(:mod:`.motion`, time-normalised to ``frames``).

References
----------
Kingma, D. P., Welling, M. (2014). Auto-encoding variational Bayes. ICLR.
Goodfellow, I. et al. (2014). Generative adversarial nets. NeurIPS.
"""

from __future__ import annotations

import torch
from torch import nn

HIDDEN = 256
LATENT = 128


class MotionEncoder(nn.Module):
    """LSTM over the frames; the last hidden state gives the posterior's mean and log-variance."""

    def __init__(self, dim: int, hidden: int = HIDDEN, latent: int = LATENT) -> None:
        super().__init__()
        self.lstm = nn.LSTM(dim, hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.LeakyReLU(0.2),
                                  nn.Linear(hidden, 2 * latent))  # fmt: skip

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        _, (h, _) = self.lstm(x)
        mu, logvar = self.head(h[-1]).chunk(2, dim=-1)
        return mu, logvar.clamp(-12.0, 6.0)


class MotionDecoder(nn.Module):
    """A latent code -> a motion of ``frames`` frames: the code sets the LSTM's initial state
    and, with the normalised frame time, is its input at every step."""

    def __init__(self, dim: int, frames: int, hidden: int = HIDDEN, latent: int = LATENT) -> None:
        super().__init__()
        self.frames = frames
        self.init = nn.Sequential(nn.Linear(latent, 2 * hidden), nn.Tanh())
        self.lstm = nn.LSTM(latent + 1, hidden, batch_first=True)
        self.out = nn.Sequential(nn.Linear(hidden, hidden), nn.LeakyReLU(0.2),
                                 nn.Linear(hidden, dim))  # fmt: skip

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        b = z.shape[0]
        h0, c0 = self.init(z).chunk(2, dim=-1)
        t = torch.linspace(0.0, 1.0, self.frames, device=z.device)
        inp = torch.cat([z[:, None, :].expand(b, self.frames, -1),
                         t[None, :, None].expand(b, -1, 1)], dim=-1)  # fmt: skip
        y, _ = self.lstm(inp, (h0[None].contiguous(), c0[None].contiguous()))
        return self.out(y)


class FrameDiscriminator(nn.Module):
    """Dis^f: real or generated, one frame at a time (logits per frame)."""

    def __init__(self, dim: int, hidden: int = HIDDEN) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.LeakyReLU(0.2),
                                 nn.Linear(hidden, hidden), nn.LeakyReLU(0.2),
                                 nn.Linear(hidden, 1))  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer, (batch, frames, hidden): what feature matching compares."""
        return self.net[:-1](x)


class SequenceDiscriminator(nn.Module):
    """Dis^s: real or generated, a whole sequence (an LSTM's last state, one logit)."""

    def __init__(self, dim: int, hidden: int = HIDDEN) -> None:
        super().__init__()
        self.lstm = nn.LSTM(dim, hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.LeakyReLU(0.2),
                                  nn.Linear(hidden, 1))  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head[-1](self.features(x)).squeeze(-1)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer, (batch, hidden)."""
        _, (h, _) = self.lstm(x)
        return self.head[:-1](h[-1])


class MotionVAE(nn.Module):
    """Encoder + decoder; ``forward`` returns the reconstruction, mean and log-variance."""

    def __init__(self, dim: int, frames: int, hidden: int = HIDDEN, latent: int = LATENT) -> None:
        super().__init__()
        self.latent = latent
        self.encoder = MotionEncoder(dim, hidden, latent)
        self.decoder = MotionDecoder(dim, frames, hidden, latent)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return self.decoder(z), mu, logvar


class MotionGAN(nn.Module):
    """The baseline: a decoder-shaped generator fed with 128-D Gaussian noise."""

    def __init__(self, dim: int, frames: int, hidden: int = HIDDEN, latent: int = LATENT) -> None:
        super().__init__()
        self.latent = latent
        self.generator = MotionDecoder(dim, frames, hidden, latent)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.generator(z)
