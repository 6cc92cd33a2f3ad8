"""The paper's shape model: PointNet Psi -> triplanes pi -> VAE Theta -> planes pi_hat -> SIREN Phi.

All coordinates are in the normalised frame (vsigd.geometry.normalization). The interface
shared with the VNN baseline (vsigd.nets.vnn):

- ``encode(points) -> ShapePosterior`` (mu, logvar of the latent),
- ``decode(z) -> code``: what the SDF decoder and the grasp model read (here the planes pi_hat),
- ``sdf(code, queries) -> (B, Q)``, ``features(code, queries) -> (B, Q, feature_dim)``,
- ``forward(points, queries) -> (sdf, kl)``: one training pass with a sampled latent.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from vsigd.nets.local_decoder import LocalDecoder
from vsigd.nets.plane_vae import PlaneVAE, gaussian_kl, reparameterize
from vsigd.nets.pointnet import LocalPoolPointNet
from vsigd.nets.siren import Siren
from vsigd.nets.triplane import sample_planes


@dataclass
class ShapePosterior:
    mu: torch.Tensor
    logvar: torch.Tensor

    def sample(self) -> torch.Tensor:
        return reparameterize(self.mu, self.logvar)

    def kl(self) -> torch.Tensor:
        return gaussian_kl(self.mu, self.logvar)


DECODERS = {"siren": Siren, "relu": LocalDecoder}


class TriplaneShapeVAE(nn.Module):
    """Sizes default to a CPU-trainable model; Diffusion-SDF's are resolution 64, 256 channels.

    Args:
        channels: plane feature channels C.
        resolution: plane resolution R (divisible by 2 ** vae_downsample).
        pointnet_hidden, pointnet_blocks: width and depth of Psi.
        vae_hidden, latent_channels, vae_downsample: Theta (latent is (3, Z, R/2^d, R/2^d)).
        init_logvar: Theta's initial posterior log-variance (vsigd.nets.plane_vae.PlaneVAE).
        decoder: Phi, "siren" (the paper's SIREN, vsigd.nets.siren) or "relu" (ConvONet's
            small ReLU decoder with the features at every block, vsigd.nets.local_decoder).
        decoder_hidden, decoder_layers: Phi's width and depth (SIREN layers or ReLU blocks).
    """

    kind = "triplane"

    def __init__(self, channels: int = 32, resolution: int = 32, pointnet_hidden: int = 64,
                 pointnet_blocks: int = 3, vae_hidden: int = 64, latent_channels: int = 8,
                 vae_downsample: int = 2, decoder: str = "siren", decoder_hidden: int = 128,
                 decoder_layers: int = 4, init_logvar: float = -6.0):
        super().__init__()
        if resolution % (2**vae_downsample):
            raise ValueError(f"resolution {resolution} must be divisible by 2**vae_downsample "
                             f"= {2**vae_downsample}")
        self.channels = channels
        self.encoder = LocalPoolPointNet(channels, pointnet_hidden, resolution, pointnet_blocks)
        self.vae = PlaneVAE(channels, vae_hidden, latent_channels, vae_downsample, init_logvar)
        if decoder not in DECODERS:
            raise ValueError(f"decoder {decoder!r} is not one of {', '.join(DECODERS)}")
        self.decoder = DECODERS[decoder](3, 1, decoder_hidden, decoder_layers,
                                         feature_dim=channels)

    @property
    def feature_dim(self) -> int:
        return 3 * self.channels

    def encode(self, points: torch.Tensor) -> ShapePosterior:
        return ShapePosterior(*self.vae.encode(self.encoder(points)))

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.vae.decode(z)

    def sdf(self, code: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        feats = sample_planes(code, queries).sum(dim=2)  # (B, Q, C): the planes' features add
        return self.decoder(queries, feats).squeeze(-1)

    def features(self, code: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """(B, Q, 3C) per-plane features at the queries, for the grasp energy model."""
        return sample_planes(code, queries).flatten(2)

    def mapped_planes(self, code: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
        """(B, 3, C, R, R) planes and a linear map's (K, 3C) weight over ``features`` ->
        (B, 3, K, R, R): each plane's channels mapped by its block of the weight. Bilinear
        sampling is linear in the planes, so ``mapped_features`` of these equals ``weight @
        features`` at every query while reading K channels instead of 3C."""
        B, P, C = code.shape[:3]
        return torch.einsum("kpc,bpcuv->bpkuv", weight.reshape(-1, P, C), code)

    def mapped_features(self, mapped: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """(B, Q, K) ``weight @ features(code, queries)`` from ``mapped_planes``' output."""
        return sample_planes(mapped, queries).sum(dim=2)

    def forward(self, points: torch.Tensor, queries: torch.Tensor, sample: bool = True):
        posterior = self.encode(points)
        z = posterior.sample() if sample else posterior.mu
        return self.sdf(self.decode(z), queries), posterior.kl()
