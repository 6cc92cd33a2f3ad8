"""Stage 1': Omega_G, the gripper's SDF, trained on exact distances with L1 + Eikonal losses.

    python -m vsigd fit --config configs/gripper_sdf.yaml
"""

from __future__ import annotations

import torch

from vsigd.nets.gripper_sdf import GripperSDFNet
from vsigd.tasks.base import BaseTask

NEAR_SURFACE = 0.05  # m: the accuracy target (mean |error| < 1 mm) holds within this distance


class GripperSDFTask(BaseTask):
    stage = "gripper_sdf"
    monitor = "val/mae_5cm_mm"

    def __init__(self, net: GripperSDFNet, eikonal_weight: float = 0.1, lr: float = 1e-4,
                 weight_decay: float = 0.0, lr_schedule: str = "cosine", warmup_steps: int = 100):
        """
        Args:
            net: vsigd.nets.gripper_sdf.GripperSDFNet.
            eikonal_weight: weight of mean | |grad sdf| - 1 |; 0.1 is IGR's (Gropp et al., 2020).
        """
        super().__init__(lr, weight_decay, lr_schedule, warmup_steps)
        self.save_hyperparameters()
        self.net = net
        self.eikonal_weight = eikonal_weight

    def _losses(self, batch, eikonal: bool):
        points, sdf = batch
        x = self.net.normalize(points).requires_grad_(eikonal)
        with torch.enable_grad():
            pred = self.net.forward_normalized(x)  # normalised units
            out = {"l1": (pred - sdf / self.net.scale).abs().mean()}
            if eikonal:
                (grad,) = torch.autograd.grad(pred.sum(), x, create_graph=True)
                out["eikonal"] = (grad.norm(dim=-1) - 1).abs().mean()
                out["loss"] = out["l1"] + self.eikonal_weight * out["eikonal"]
        error_mm = (pred.detach() * self.net.scale - sdf).abs() * 1e3
        near = sdf.abs() <= NEAR_SURFACE
        out["mae_5cm_mm"] = error_mm[near].mean()
        return out

    def training_step(self, batch, batch_idx):
        out = self._losses(batch, eikonal=True)
        self.log_dict({f"train/{k}": v for k, v in out.items()}, batch_size=len(batch[0]))
        self.log("loss", out["loss"], prog_bar=True, logger=False)
        return out["loss"]

    def validation_step(self, batch, batch_idx):
        out = self._losses(batch, eikonal=False)
        self.log_dict({f"val/{k}": v for k, v in out.items()}, prog_bar=True,
                      batch_size=len(batch[0]), sync_dist=True)  # DDP: over every rank's share

    def test_step(self, batch, batch_idx):
        out = self._losses(batch, eikonal=False)
        self.log_dict({f"test/{k}": v for k, v in out.items()}, batch_size=len(batch[0]),
                      sync_dist=True)
