"""Exact signed distances of the open Panda hand, and the DataModule that trains Omega_G on them.

The hand is three watertight parts (palm, two fingers; vsigd.geometry.gripper); the SDF of their
union is the minimum of the parts' SDFs, each exact from trimesh (closest surface point, sign by
containment). Where two parts overlap (the finger bases sit 7 mm inside the palm) an inside value
is a slight underestimate of the depth; outside, where collisions are decided, it is exact.

Samples live in memory (a few seconds to compute, no shards): points near the surface at two
noise scales, and uniform points in the box around the hand that the network covers.
"""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
import trimesh
from torch.utils.data import DataLoader, TensorDataset

from vsigd.data.distributed import DrawsWithReplacement, ddp_ranks
from vsigd.geometry import gripper
from vsigd.nets.gripper_sdf import BOX_MARGIN, gripper_box

# m, near-surface noise: 2 mm resolves the finger pads' edges, 1 cm the shell where GrOpt acts
NEAR_SIGMAS = (0.002, 0.01)


def exact_gripper_sdf(points: np.ndarray, opening: float = gripper.MAX_OPENING) -> np.ndarray:
    """(N,) signed distance (metres, negative inside) of gripper-frame points to the hand."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    # trimesh's signed distance is positive inside; flip to the project's convention
    per_part = [-trimesh.proximity.signed_distance(part, points)
                for part in gripper.gripper_meshes(opening)]
    return np.min(per_part, axis=0)


def sample_gripper_sdf(num_near: int, num_uniform: int, seed: int = 0,
                       margin: float = BOX_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3), sdf (N,)): ``num_near`` split over NEAR_SIGMAS, plus uniform box points."""
    rng = np.random.default_rng(seed)
    per_sigma = [num_near // len(NEAR_SIGMAS)] * len(NEAR_SIGMAS)
    per_sigma[0] += num_near - sum(per_sigma)
    near = [gripper.surface_points(n, seed=seed + i) + rng.normal(0, s, (n, 3))
            for i, (n, s) in enumerate(zip(per_sigma, NEAR_SIGMAS, strict=True))]
    lo, hi = gripper_box(margin)
    uniform = lo + rng.random((num_uniform, 3)) * (hi - lo)
    points = np.concatenate(near + [uniform])
    points = np.clip(points, lo, hi)  # near samples at the box's edge stay where the net trains
    return points, exact_gripper_sdf(points)


class GripperSDFDataModule(L.LightningDataModule):
    """Batches of (points, sdf) in the gripper frame, metres.

    Args:
        num_near, num_uniform: training samples near the surface / uniform in the box.
        num_val: validation samples (drawn like the training ones, another seed).
        batch_size: points per step.
        steps_per_epoch: batches per epoch, drawn with replacement from the cached samples.
    """

    def __init__(self, num_near: int = 120_000, num_uniform: int = 30_000, num_val: int = 20_000,
                 batch_size: int = 4096, steps_per_epoch: int = 250, seed: int = 0):
        super().__init__()
        self.save_hyperparameters()

    def setup(self, stage: str | None = None):
        h = self.hparams
        if not hasattr(self, "train_set"):
            points, sdf = sample_gripper_sdf(h.num_near, h.num_uniform, h.seed)
            self.train_set = TensorDataset(torch.as_tensor(points, dtype=torch.float32),
                                           torch.as_tensor(sdf, dtype=torch.float32))
            frac = h.num_near / max(1, h.num_near + h.num_uniform)
            n_near = int(round(h.num_val * frac))
            points, sdf = sample_gripper_sdf(n_near, h.num_val - n_near, h.seed + 1000)
            self.val_set = TensorDataset(torch.as_tensor(points, dtype=torch.float32),
                                         torch.as_tensor(sdf, dtype=torch.float32))

    def train_dataloader(self):
        h = self.hparams
        draws = h.batch_size * h.steps_per_epoch
        ranks = ddp_ranks(self)
        if ranks is None:
            sampler = torch.utils.data.RandomSampler(self.train_set, replacement=True,
                                                     num_samples=draws)
        else:  # steps_per_epoch steps on every rank, each rank its own draws
            sampler = DrawsWithReplacement(self.train_set, draws, *ranks)
        return DataLoader(self.train_set, batch_size=h.batch_size, sampler=sampler)

    def val_dataloader(self):
        return DataLoader(self.val_set, batch_size=len(self.val_set), shuffle=False)

    test_dataloader = val_dataloader
