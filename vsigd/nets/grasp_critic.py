"""The grasp critic's network: P(success | grasp, object) from the shape features at the hand.

It reads what the grasp energy reads (vsigd.nets.conditioned_energy): the frozen shape model's
plane features at points attached to the gripper and moved by the grasp into the object's
normalised frame, with the points' normalised coordinates beside them. The task
(vsigd.tasks.grasp_critic) does the querying; this module sees the per-point features:

    (..., P, F) -> a shared linear map to ``point_dim`` -> flattened (which point saw what is
    kept) -> an MLP with SiLU -> one logit (...,)
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from vsigd.geometry import gripper
from vsigd.nets.grasp_energy import check_cloud_inputs, gripper_query_points


def critic_query_points(num_points: int = 64, closing_fraction: float = 0.75,
                        seed: int = 0) -> np.ndarray:
    """(P, 3) gripper-frame points (metres): ``closing_fraction`` of them uniform in the closing
    region, the rest on the hand's surface.

    The energy's ``gripper_query_points`` split half and half; the critic takes that set at
    twice its surface share and adds uniform points between the fingers.
    """
    if not 0.5 <= closing_fraction < 1:
        raise ValueError(f"closing_fraction must be in [0.5, 1), got {closing_fraction}")
    on_surface = round(num_points * (1 - closing_fraction))
    if on_surface < 1:
        raise ValueError(f"num_points {num_points} leaves no point on the hand's surface at "
                         f"closing_fraction {closing_fraction}: use more points")
    points = gripper_query_points("gripper", 2 * on_surface, seed)  # as many inside as on it
    lo, hi = gripper.closing_region_bounds()
    rng = np.random.default_rng([seed, 1])
    extra = lo + rng.random((num_points - 2 * on_surface, 3)) * (hi - lo)
    return np.concatenate([points, extra])


class GraspCriticNet(nn.Module):
    """Point features (..., P, F) -> success logits (...).

    Args:
        num_points, closing_fraction, points_seed: the gripper-attached query cloud
            (``critic_query_points``), kept as a buffer so checkpoints carry it. 64 points, three
            quarters between the fingers: success is decided by what the pads close on (the
            centring and depth of the object between them, a few mm), a collision with the
            palm needs fewer points to see.
        positions: the task appends each query point's normalised coordinates to its shape
            features (the plane features are bilinear on a ~5 mm grid; the coordinates locate
            the hand exactly, as for the energy).
        cloud_distance, cloud_offset: the task also appends each query's distance to the
            nearest cloud point and the vector to it in the gripper's frame, as the grasp energy
            can (vsigd.nets.grasp_energy): where the observed surface is between and around the
            pads, exact to the cloud's spacing.
        point_dim: width of the shared per-point map (F is inferred on the first call).
        hidden, layers: the MLP after the flattened points; 3 layers of 256 keep scoring 200
            candidates at a few ms on 2 CPU cores.
        dropout: after every hidden layer while training; the labels are noisy (FleX's and our
            simulator's disagree on a share of grasps), so the classifier should not memorise.
    """

    def __init__(self, num_points: int = 64, closing_fraction: float = 0.75,
                 points_seed: int = 0, positions: bool = True, cloud_distance: bool = False,
                 cloud_offset: bool = False, point_dim: int = 16,
                 hidden: int = 256, layers: int = 3, dropout: float = 0.1):
        super().__init__()
        if layers < 1:
            raise ValueError(f"the critic's MLP needs at least 1 hidden layer, got {layers}")
        check_cloud_inputs(cloud_distance, cloud_offset)
        points = critic_query_points(num_points, closing_fraction, points_seed)
        self.register_buffer("points_gripper", torch.as_tensor(points, dtype=torch.float32))
        self.positions = positions
        self.cloud_distance, self.cloud_offset = cloud_distance, cloud_offset
        self.point_map = nn.LazyLinear(point_dim)  # F comes from the shape model
        widths = [num_points * point_dim] + [hidden] * layers
        blocks = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            blocks += [nn.Linear(a, b), nn.SiLU(), nn.Dropout(dropout)]
        self.mlp = nn.Sequential(*blocks, nn.Linear(hidden, 1))

    @property
    def num_points(self) -> int:
        return len(self.points_gripper)

    def forward(self, point_features: torch.Tensor) -> torch.Tensor:
        """``point_features`` (..., P, F) -> logits (...) of P(success)."""
        return self.mlp(self.point_map(point_features).flatten(-2)).squeeze(-1)
