"""A convolutional VAE on triplanes: planes -> (mu, log sigma^2) of a latent -> planes."""

from __future__ import annotations

import torch
from torch import nn


def _conv(c_in, c_out, stride=1):
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1), nn.GroupNorm(
        min(8, c_out), c_out), nn.SiLU())


class PlaneVAE(nn.Module):
    """Encode (B, 3, C, R, R) planes to a latent (B, 3, Z, R/4, R/4) and decode back.

    The three planes share the weights (they are stacked into the batch) and are told apart by
    a learned per-plane embedding added to the input; the latent keeps their layout, so the
    decoder's output is a plane set of the input's shape.
    """

    def __init__(self, channels: int = 32, hidden: int = 64, latent_channels: int = 8,
                 downsample: int = 2, init_logvar: float = -6.0):
        """
        Args:
            init_logvar: the untrained encoder's log sigma^2. -6 (sigma 0.05) keeps the sampled
                noise below the latent's small initial means; at 0 (sigma 1) it drowns them
                and the decoder has nothing to read.
        """
        super().__init__()
        self.plane_embedding = nn.Parameter(torch.zeros(3, channels, 1, 1))
        enc = [_conv(channels, hidden)]
        for _ in range(downsample):
            enc.append(_conv(hidden, hidden, stride=2))
        self.encoder = nn.Sequential(*enc)
        self.to_moments = nn.Conv2d(hidden, 2 * latent_channels, 1)
        with torch.no_grad():
            self.to_moments.bias[latent_channels:].fill_(init_logvar)
        dec = [_conv(latent_channels, hidden)]
        for _ in range(downsample):
            dec += [nn.Upsample(scale_factor=2, mode="nearest"), _conv(hidden, hidden)]
        dec.append(nn.Conv2d(hidden, channels, 3, padding=1))
        self.decoder = nn.Sequential(*dec)

    def encode(self, planes: torch.Tensor):
        B, P, C, R, _ = planes.shape
        h = self.encoder((planes + self.plane_embedding).reshape(B * P, C, R, R))
        mu, logvar = self.to_moments(h).chunk(2, dim=1)
        shape = (B, P, *mu.shape[1:])
        # clamp: exp(logvar) of an untrained encoder can overflow float16/bfloat16
        return mu.reshape(shape), logvar.clamp(-30, 20).reshape(shape)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        B, P = z.shape[:2]
        out = self.decoder(z.reshape(B * P, *z.shape[2:]))
        return out.reshape(B, P, *out.shape[1:])


def reparameterize(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    return mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) summed over each sample's latent, averaged over the batch."""
    kl = -0.5 * (1 + logvar - mu.pow(2) - logvar.exp())
    return kl.flatten(1).sum(dim=1).mean()
