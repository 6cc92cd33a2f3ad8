"""The denoising score-matching loss on SE(3).

For data poses T (successful grasps), a level sigma_k drawn from the schedule (with probability
proportional to sigma_k ** level_power, vsigd.diffusion.schedule) and
eps ~ N(0, sigma_k^2 I) (scaled Lie algebra), the model's score at Exp(eps) T is matched to the
score of the Lie-group Gaussian there with an L1 loss, averaged over levels and grasps:

    L = E_k E_eps | w(sigma_k) * (s_theta(Exp(eps) T, sigma_k) - grad log q(Exp(eps) T | T)) |_1

``weighting="sigma"`` (the default) uses w = sigma_k: the target's size is ~1/sigma, so without
it the smallest levels (the schedule's 74x range) dominate the loss and the coarse levels that
carry the sampler from its prior go untrained (the lambda(sigma) ~ sigma^2 of NCSN, for an L1 loss).
``weighting="none"`` is the plain average of SE(3)-DiF.

The trivial baseline, a zero score, costs E|w * target|_1: under the sigma weighting that is
E|z|_1 ~ 0.80 (the mean absolute value of a standard normal), at every level; a model's loss
against it at each level says how much of the score it learned there
(benchmarks/dsm_by_level.py).
"""

from __future__ import annotations

import torch

from vsigd.diffusion.lie import gaussian_score, lie_score, perturb
from vsigd.diffusion.schedule import NoiseSchedule

WEIGHTINGS = ("sigma", "none")


def dsm_loss(energy_fn, T: torch.Tensor, schedule: NoiseSchedule, translation_scale: float,
             weighting: str = "sigma", generator: torch.Generator | None = None,
             sigma: float | None = None) -> dict:
    """Loss for data poses ``T`` (..., 4, 4) and ``energy_fn(T_noisy, sigma) -> (...)``.

    ``sigma``: one fixed level for every pose instead of levels drawn from the schedule.
    Returns {"loss", "score_l1" (unweighted, for monitoring), "sigma", "zero_score_loss"
    (the loss of a zero score on the same noise)}.
    """
    if weighting not in WEIGHTINGS:
        raise ValueError(f"dsm weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if sigma is None:
        sigma = schedule.sample(T.shape[:-2], generator=generator, device=T.device)
    else:
        sigma = torch.full(T.shape[:-2], float(sigma), device=T.device)
    T_noisy, eps = perturb(T, sigma, translation_scale, generator=generator)
    target = gaussian_score(eps, sigma)
    score, _ = lie_score(lambda H: energy_fn(H, sigma), T_noisy.detach(), translation_scale,
                         create_graph=True)
    error = score - target
    weight = sigma[..., None] if weighting == "sigma" else 1.0
    return {"loss": (weight * error).abs().mean(), "score_l1": error.abs().mean().detach(),
            "sigma": sigma, "zero_score_loss": (weight * target).abs().mean().detach()}
