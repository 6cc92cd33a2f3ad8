"""Noise levels of the denoising loss and the sampler.

Noise is a Gaussian in the Lie algebra of SE(3), in *scaled* coordinates: rotations in radians,
translations in metres times ``translation_scale`` (see vsigd.diffusion.lie). The levels are a
geometric sequence sigma_1 < ... < sigma_L, as in NCSN (Song & Ermon, 2019).

Default range: SE(3)-DiffusionFields draws t ~ U(1e-5, 1) and sigma(t) = sqrt((0.5^(2t) - 1) /
(2 ln 0.5)), i.e. sigma from 0.0032 to 0.74 in the same scaled units (translations x 8). The top,
0.74, is kept. The bottom is raised to 0.01 (1.25 mm, 0.6 deg): the grasp model reads plane
features on a ~5 mm grid, which cannot resolve SE(3)-DiF's 0.4 mm, and the sampler stops at
0.02 anyway.

Levels are drawn with probability proportional to sigma_k ** ``level_power``. The default 0.5
draws the coarse levels, whose scores carry samples in from the prior, more often than the
uniform choice (power 0) does, without starving the fine levels as a power of 1 would; the
known-distribution test (tests/test_sampling.py) checks that samples reach both modes with it.
"""

from __future__ import annotations

import math

import torch

SIGMA_MIN = 0.01  # scaled units; SE(3)-DiF's sigma(t = 1e-5) is 0.0032 (see above)
SIGMA_MAX = 0.74  # SE(3)-DiF's sigma(t = 1), scaled units: ~42 deg and ~9 cm at scale 8


class NoiseSchedule:
    """A geometric sequence of ``num_levels`` noise levels from ``sigma_min`` to ``sigma_max``."""

    def __init__(self, sigma_min: float = SIGMA_MIN, sigma_max: float = SIGMA_MAX,
                 num_levels: int = 50, level_power: float = 0.5):
        if not 0 < sigma_min < sigma_max:
            raise ValueError(f"noise schedule: need 0 < sigma_min < sigma_max, got sigma_min="
                             f"{sigma_min}, sigma_max={sigma_max}")
        if num_levels < 2:
            raise ValueError(f"noise schedule: num_levels must be at least 2, got {num_levels}")
        self.sigma_min, self.sigma_max, self.num_levels = sigma_min, sigma_max, num_levels
        self.level_power = level_power

    @property
    def sigmas(self) -> torch.Tensor:
        """(L,) float64 levels, smallest first."""
        return torch.logspace(math.log10(self.sigma_min), math.log10(self.sigma_max),
                              self.num_levels, dtype=torch.float64)

    @property
    def probabilities(self) -> torch.Tensor:
        """(L,) chance of each level in the loss (power 0: the plain average over k)."""
        w = self.sigmas ** self.level_power
        return w / w.sum()

    def sample(self, shape, generator: torch.Generator | None = None, device=None) -> torch.Tensor:
        """Levels (float32, ``shape``) drawn with ``probabilities``."""
        shape = torch.Size(shape)
        index = torch.multinomial(self.probabilities, max(1, shape.numel()), replacement=True,
                                  generator=generator)[: shape.numel()].view(shape)
        return self.sigmas.float()[index].to(device)

    def normalized_log(self, sigma: torch.Tensor) -> torch.Tensor:
        """log sigma mapped to [0, 1] over the schedule's range: the network's noise input."""
        lo, hi = math.log(self.sigma_min), math.log(self.sigma_max)
        return (torch.log(sigma) - lo) / (hi - lo)

    def __repr__(self):
        return (f"NoiseSchedule(sigma_min={self.sigma_min}, sigma_max={self.sigma_max}, "
                f"num_levels={self.num_levels}, level_power={self.level_power})")
