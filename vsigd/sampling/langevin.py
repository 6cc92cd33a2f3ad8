"""Annealed Langevin dynamics on SE(3), batched over objects and grasps.

From poses drawn from the prior q_L, for each level sigma_k of a decreasing geometric schedule
and ``steps_per_level`` steps at each:

    T <- Exp(1/2 alpha_k^2 s_theta(T, sigma_k) + alpha_k z) @ T,   z ~ N(0, I),
    alpha_k = sqrt(step_scale) * sigma_k

(scaled Lie algebra, left perturbations: vsigd.diffusion.lie), then ``final_steps`` noise-free
steps at sigma_min, T <- Exp(-1/2 alpha_f^2 grad(E + extra cost)) @ T, where GrOpt's costs
join when given. Each step is one energy evaluation and one autograd call; the object's shape
features are computed once, by whoever builds ``energy_fn``.

alpha_k proportional to sigma_k is NCSN's rule (Song & Ermon, 2019): on a Gaussian of std sigma
a step moves a fraction step_scale / 2 of the way to the mean and the chain's stationary std is
sigma / sqrt(1 - step_scale / 4), so 0.5-1 mixes in a few steps and stays within 15% of sigma.

Pruning (``prune_sigma``, an option for speed): at the first step whose level is at most
prune_sigma, each object keeps only its ``keep`` candidates of lowest energy at that step (the
energy that step computes anyway; the sampler's selection passes a key that puts the feasible
ones first) and the later steps move those alone. Candidates evolve independently, so the kept
ones follow the same dynamics as without pruning; what is lost is the chance that a candidate
poor at that level ends best (its cost in SR: docs/journal, "Pruning the candidates").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from vsigd.diffusion.lie import apply_twist, lie_score
from vsigd.geometry import gripper, se3


@dataclass
class LangevinConfig:
    """The sampler's schedule (scaled units; see vsigd.diffusion.schedule).

    Defaults are chosen for this project's models (each one's reason: docs/grasp_model.md; their
    cost: docs/benchmarks.md): fewer levels than the training schedule, each visited briefly,
    spend the evaluations where they matter.
    """

    sigma_max: float = 0.74  # the training schedule's top: where the prior's samples live
    sigma_min: float = 0.02  # ~2.5 mm and 1.1 deg: below the simulator's tolerance
    num_levels: int = 20
    steps_per_level: int = 2
    step_scale: float = 0.5  # alpha_k^2 / sigma_k^2
    noise_scale: float = 0.5  # the injected noise is noise_scale * alpha_k z: SE(3)-DiF's 0.5
    final_steps: int = 10  # noise-free steps at sigma_min (GrOpt's stage)
    final_step_scale: float = 2.0  # alpha_f^2 / sigma_min^2 of the noise-free steps: on a
    # Gaussian of std sigma_min one step lands on its mean, and GrOpt's costs move the grasp
    # four times as far per step as at the noisy steps' 0.5
    max_step: float = 0.5  # largest drift per step (scaled units): the prior's samples start
    # far from any data the network has seen, where its score can be arbitrarily large
    prune_sigma: float | None = None  # keep the best prune_keep of the candidates from the
    # first step at this level or below (None: all candidates run every step)
    prune_keep: float = 0.5  # the fraction kept (of at least the grasps asked for)
    # the energy network's precision in the steps (``step_dtype``): "bfloat16" (autocast),
    # "float32", or "auto" (bfloat16 where the device computes it natively: a GPU that
    # supports it, a CPU with AVX512-BF16; else float32). The poses, the Lie maps, GrOpt and
    # the final energies the grasps are ranked by stay float32. "auto": on 2 cores with
    # AVX512-BF16 half the sampling time, the ACRONYM validation split's SR within -1.0 to
    # +1.4 points of float32's (s.e. 0.5-0.7; docs/benchmarks.md, "The energy in bfloat16")
    precision: str = "auto"

    def __post_init__(self):
        if not 0 < self.sigma_min <= self.sigma_max:
            raise ValueError(f"sampler: need 0 < sigma_min <= sigma_max, got {self.sigma_min}, "
                             f"{self.sigma_max}")
        if self.num_levels < 1:
            raise ValueError(f"sampler: num_levels must be at least 1, got {self.num_levels}")
        for name in ("steps_per_level", "final_steps"):  # 0 noisy steps: refine given poses
            if getattr(self, name) < 0:
                raise ValueError(f"sampler: {name} must be >= 0, got {getattr(self, name)}")
        if self.prune_sigma is not None and not self.prune_sigma > 0:
            raise ValueError(f"sampler: prune_sigma must be positive or null (no pruning), "
                             f"got {self.prune_sigma}")
        if not 0 < self.prune_keep <= 1:
            raise ValueError(f"sampler: prune_keep must be in (0, 1] (the fraction of the "
                             f"candidates kept), got {self.prune_keep}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"sampler: precision must be one of {', '.join(PRECISIONS)}, got "
                             f"{self.precision!r}")
        if self.noise_scale < 0:
            raise ValueError(f"sampler: noise_scale must be >= 0, got {self.noise_scale}")
        for name in ("step_scale", "final_step_scale", "max_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"sampler: {name} must be positive, got {getattr(self, name)}")

    @property
    def sigmas(self) -> list[float]:
        """Levels, largest first."""
        if self.num_levels == 1:
            return [self.sigma_max]
        ratio = (self.sigma_min / self.sigma_max) ** (1 / (self.num_levels - 1))
        return [self.sigma_max * ratio**k for k in range(self.num_levels)]

    def kept(self, candidates: int, at_least: int) -> int:
        """Candidates per object left after pruning ``candidates``: the prune_keep fraction,
        never fewer than ``at_least`` (the grasps asked for) nor more than there are."""
        if self.prune_sigma is None:
            return candidates
        return min(candidates, max(at_least, math.ceil(self.prune_keep * candidates)))

    @property
    def evaluations(self) -> int:
        """Energy gradients one sample costs."""
        return self.num_levels * self.steps_per_level + self.final_steps


PRECISIONS = ("float32", "bfloat16", "auto")


def step_dtype(precision: str, device) -> torch.dtype | None:
    """The autocast dtype of the sampler's energy steps on ``device`` (None: float32), as
    LangevinConfig.precision says."""
    device = torch.device(device)
    if precision == "float32":
        return None
    if precision == "bfloat16":
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    # a CPU without native bf16 emulates it, slower than float32
    native = getattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)()
    return torch.bfloat16 if device.type == "cpu" and native else None


def sample_prior(num_objects: int, num: int, radius: torch.Tensor,
                 generator: torch.Generator | None = None) -> torch.Tensor:
    """q_L: (B, N, 4, 4) T_ctr_grasp with uniform rotations and the pinch centre ~ N(0, r^2 I)
    about the object's centre, r = each object's radius (B,) in metres."""
    R = se3.random_rotations(num_objects * num, generator=generator)
    R = R.view(num_objects, num, 3, 3)
    pinch = torch.randn(num_objects, num, 3, generator=generator) * radius.view(-1, 1, 1)
    pinch_local = torch.as_tensor(gripper.PINCH_CENTRE, dtype=torch.float32)
    t = pinch - R @ pinch_local  # hand base such that R @ PINCH + t = pinch
    return se3.from_rotation_translation(R, t)


def _keep_lowest(key: torch.Tensor, keep: int, *tensors: torch.Tensor):
    """Each object's ``keep`` candidates of lowest ``key`` (B, N): the tensors (B, N, ...)
    indexed alike, in the candidates' original order."""
    index = key.topk(keep, dim=1, largest=False).indices.sort(dim=1).values
    return [torch.gather(t, 1, index.view(*index.shape, *[1] * (t.dim() - 2)).expand(
        *index.shape, *t.shape[2:])) for t in tensors]


def _clip(drift: torch.Tensor, max_norm: float) -> torch.Tensor:
    norm = drift.norm(dim=-1, keepdim=True)
    return drift * torch.clamp(max_norm / (norm + 1e-12), max=1.0)


@torch.no_grad()
def langevin_sample(energy_fn, T: torch.Tensor, config: LangevinConfig, translation_scale: float,
                    final_cost=None, generator: torch.Generator | None = None,
                    progress: bool = False, keep: int | None = None, prune_key=None
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Run the sampler from initial poses ``T`` (B, N, 4, 4).

    ``energy_fn(T, sigma) -> (B, N)``; ``final_cost(T) -> (B, N)`` (e.g. GrOpt) joins the
    energy in the noise-free steps. Returns (T (B, N, 4, 4), the objective the noise-free steps
    descend at the end: energy at sigma_min, plus the final cost when given (B, N)), so that a
    ranking by it ranks by what was optimised. With ``config.prune_sigma``, ``keep`` (default
    ``config.kept(N, 1)``) candidates per object come back (the module's note): those lowest
    in energy, or in ``prune_key(T, energy) -> (B, N)`` when given.
    """
    from tqdm.auto import tqdm

    steps = [(s, True) for s in config.sigmas for _ in range(config.steps_per_level)]
    steps += [(config.sigma_min, False)] * config.final_steps
    keep = config.kept(T.shape[1], 1) if keep is None else keep
    prune = config.prune_sigma is not None and keep < T.shape[1]

    fast = step_dtype(config.precision, T.device)

    def objective(H, sigma, noisy, dtype=fast):  # the noise-free steps descend GrOpt's too
        with torch.autocast(H.device.type, dtype=dtype, enabled=dtype is not None):
            e = energy_fn(H, sigma)
        e = e.to(H.dtype)
        return e if noisy or final_cost is None else e + final_cost(H)

    for sigma, noisy in tqdm(steps, desc="langevin", disable=not progress, leave=False):
        score, energy = lie_score(lambda H, s=sigma, n=noisy: objective(H, s, n), T,
                                  translation_scale)
        if prune and sigma <= config.prune_sigma:
            energy = energy.detach()
            key = energy if prune_key is None else prune_key(T, energy)
            T, score = _keep_lowest(key, keep, T, score)
            prune = False
        if noisy:
            alpha = math.sqrt(config.step_scale) * sigma
            z = torch.randn(score.shape, generator=generator, dtype=score.dtype).to(score.device)
            delta = _clip(0.5 * alpha**2 * score, config.max_step) + config.noise_scale * alpha * z
        else:
            alpha2 = config.final_step_scale * sigma**2
            delta = _clip(0.5 * alpha2 * score, config.max_step)
        T = apply_twist(delta, T, translation_scale)
    return T, objective(T, config.sigma_min, noisy=False, dtype=None)  # ranked in float32
