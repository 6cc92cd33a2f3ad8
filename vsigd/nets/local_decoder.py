"""A small ReLU SDF decoder over local plane features (Convolutional Occupancy Networks' decoder).

``h = W_p x``; per block ``h = block(h + W_c,i f)``; ``sdf = W_out relu(h)``. The plane
features ``f`` join at every block (ConvONet's choice), so the query's local features steer the
whole network, not only the first layer's phase as in the SIREN decoder. ConvONet's local
features with such a decoder generalise from few training shapes; the SIREN decoder trained on
the ACRONYM subset decoded blobs a centimetre off (docs/journal, "A shape model that
completes").
"""

from __future__ import annotations

import torch
from torch import nn

from vsigd.nets.pointnet import ResnetBlockFC


class LocalDecoder(nn.Module):
    """(..., 3) queries and (..., feature_dim) features -> (..., size_out)."""

    def __init__(self, size_in: int = 3, size_out: int = 1, hidden: int = 64, blocks: int = 4,
                 feature_dim: int = 32):
        super().__init__()
        self.fc_p = nn.Linear(size_in, hidden)
        self.fc_c = nn.ModuleList(nn.Linear(feature_dim, hidden) for _ in range(blocks))
        self.blocks = nn.ModuleList(ResnetBlockFC(hidden) for _ in range(blocks))
        self.fc_out = nn.Linear(hidden, size_out)

    def forward(self, x: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        h = self.fc_p(x)
        for fc_c, block in zip(self.fc_c, self.blocks, strict=True):
            h = block(h + fc_c(features))
        return self.fc_out(torch.relu(h))
