"""Stage 1: ShapeVAE, trained on L1 SDF error plus beta * KL(q(z | pi) || N(0, I))."""

from __future__ import annotations

import torch
from torch import nn

from vsigd.tasks.base import BaseTask

# Queries closer to the surface than this (normalised units, ~1% of the object's radius) are
# left out of the sign accuracy: their sign is ambiguous at the data's own precision.
SIGN_MARGIN = 0.01


def clamped_l1(pred: torch.Tensor, target: torch.Tensor, clamp: float | None) -> torch.Tensor:
    """|pred - target| where |target| < clamp; beyond it, how far pred falls short of the
    clamp on the target's side (0 once past it). None: |pred - target| everywhere."""
    error = (pred - target).abs()
    if clamp is None:
        return error
    beyond = target.abs() >= clamp
    short = torch.relu(clamp - torch.sign(target) * pred)
    return torch.where(beyond, short, error)


class ShapeVAETask(BaseTask):
    stage = "shape_vae"
    monitor = "val/sdf_l1"

    def __init__(self, net: nn.Module, beta_kl: float = 1e-5, lr: float = 1e-4,
                 weight_decay: float = 0.0, lr_schedule: str = "cosine", warmup_steps: int = 100,
                 kl_warmup_steps: int = 300, sdf_clamp: float | None = None):
        """
        Args:
            net: a shape model (vsigd.nets.shape_vae.TriplaneShapeVAE, vsigd.nets.vnn.VNNShapeVAE).
            beta_kl: weight of the KL term; 1e-5 is the paper's value.
            kl_warmup_steps: for this many steps the model trains as an autoencoder on the
                posterior mean (no noise, no KL); over as many more the sampled latent is
                back and the KL's weight ramps linearly up to ``beta_kl``. Trained as a VAE
                from the first step, the posterior collapsed onto the prior before the decoder
                learned to read it (on the ACRONYM subset the KL fell from 110 to 0.04 and
                swapping two objects' latents changed no prediction); as an autoencoder the
                decoder learns to read it within a few hundred steps. 0: a VAE from the first
                step.
        """
        super().__init__(lr, weight_decay, lr_schedule, warmup_steps)
        self.save_hyperparameters()
        self.net = net
        self.beta_kl = beta_kl
        if kl_warmup_steps < 0:
            raise ValueError(f"kl_warmup_steps must be >= 0, got {kl_warmup_steps}")
        self.kl_warmup_steps = kl_warmup_steps
        if sdf_clamp is not None and sdf_clamp <= 0:
            raise ValueError(f"sdf_clamp must be > 0 or null, got {sdf_clamp}")
        self.sdf_clamp = sdf_clamp

    def kl_weight(self, step: int) -> float:
        """The KL term's weight at a training step: 0 while an autoencoder, then a ramp."""
        if self.kl_warmup_steps == 0:
            return self.beta_kl
        ramp = (step - self.kl_warmup_steps) / self.kl_warmup_steps
        return self.beta_kl * min(1.0, max(0.0, ramp))

    def _losses(self, batch, sample: bool, beta: float):
        pred, kl = self.net(batch["points"], batch["queries"], sample=sample)
        target = batch["sdf"]
        l1 = clamped_l1(pred, target, self.sdf_clamp).mean()
        far = target.abs() > SIGN_MARGIN
        sign_acc = ((pred < 0) == (target < 0))[far].float().mean()
        return {"loss": l1 + beta * kl, "sdf_l1": l1, "kl": kl, "sign_acc": sign_acc}

    def training_step(self, batch, batch_idx):
        step = self.global_step
        out = self._losses(batch, sample=step >= self.kl_warmup_steps, beta=self.kl_weight(step))
        self.log_dict({f"train/{k}": v for k, v in out.items()}, prog_bar=False,
                      batch_size=len(batch["points"]))
        self.log("loss", out["loss"], prog_bar=True, logger=False)
        return out["loss"]

    def _evaluate(self, batch, prefix: str):
        # the posterior mean, as at inference; the loss at the full KL weight
        out = self._losses(batch, sample=False, beta=self.beta_kl)
        self.log_dict({f"{prefix}/{k}": v for k, v in out.items()}, prog_bar=prefix == "val",
                      batch_size=len(batch["points"]), sync_dist=True)

    def validation_step(self, batch, batch_idx):
        self._evaluate(batch, "val")

    def test_step(self, batch, batch_idx):
        self._evaluate(batch, "test")

    @torch.no_grad()
    def predict_step(self, batch, batch_idx):
        """Posterior-mean SDF at the batch's queries (normalised units)."""
        pred, _ = self.net(batch["points"], batch["queries"], sample=False)
        return {"object_id": batch["object_id"], "sdf": pred}
