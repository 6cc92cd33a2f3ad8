"""GrOpt: test-time costs that refine sampled grasps (the paper's values: beta = 10,
gamma_1 = gamma_2 = 200).

- Collision: mean over the object's points x of max(exp(-beta d(x | H)) - 1, 0), d the learned
  gripper SDF (Omega_G) at x seen from the grasp's frame. The paper writes a sum; a mean keeps
  gamma_1 independent of how many points the cloud has. Points outside the hand (d > 0) cost 0,
  so a clean grasp is never pushed off the object; inside, the cost grows exponentially.
- Pinch: |c_bbox - c_pinch|^2, c_bbox the centre of the axis-aligned box (gripper frame) of the
  object points in and near the closing region, c_pinch the Panda's pinch centre: it centres
  the object between the pads and draws it to the pinch depth. 0 when no point is near.

Distances are in the sampler's scaled units (metres x translation_scale, SE(3)-DiF's data scale,
which the paper's beta and gammas were set for): beta = 10 is a 1.25 cm decay length.

Only the ``nearest`` object points closest to the hand's bounding box are sent through Omega_G
for each grasp; points outside that box are outside the hand and cost nothing, so the cost is
exact whenever at most ``nearest`` points are in the box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from vsigd.geometry import gripper


@dataclass
class GrOptConfig:
    beta: float = 10.0  # paper
    gamma_collision: float = 200.0  # paper
    gamma_pinch: float = 200.0  # paper
    num_points: int = 512  # object points kept (a random subset of the cloud)
    nearest: int = 64  # per grasp, points nearest the hand's box that get an SDF query
    near_margin: float = 0.01  # m the closing region is grown by for the pinch box
    # with a viewpoint (a single view): the costs also see the view's mirrored far side
    # (vsigd.geometry.mirror_completion, at the selection's mirror_quantile). On the ACRONYM
    # validation views ours + GrOpt 0.657 -> 0.683, + critic 0.683 either way (docs/results.md,
    # "The far side of a single view")
    far_side: bool = True

    def __post_init__(self):
        for name in ("beta", "gamma_collision", "gamma_pinch", "near_margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"gropt: {name} must be >= 0, got {getattr(self, name)}")
        for name in ("num_points", "nearest"):
            if getattr(self, name) < 1:
                raise ValueError(f"gropt: {name} must be positive, got {getattr(self, name)}")


class GrOpt(nn.Module):
    """Callable costs of grasps ``T`` (B, N, 4, 4) for centred object points (B, P, 3).

    ``gripper_sdf``: gripper-frame points (..., 3) in metres -> signed distance (...) in metres,
    e.g. a trained vsigd.nets.gripper_sdf.GripperSDFNet. The hand's boxes are buffers, so
    ``.to(device)`` (or ``.to(dtype)``) moves them with the SDF.
    """

    def __init__(self, gripper_sdf, config: GrOptConfig | None = None,
                 translation_scale: float = 8.0):
        super().__init__()
        self.sdf = gripper_sdf
        self.config = config or GrOptConfig()
        self.s = translation_scale
        lo, hi = np.array(gripper.gripper_mesh().bounds)
        near_lo, near_hi = gripper.closing_region_bounds()
        m = self.config.near_margin
        for name, value in (("hand_lo", lo), ("hand_hi", hi), ("near_lo", near_lo - m),
                            ("near_hi", near_hi + m), ("pinch", gripper.PINCH_CENTRE)):
            self.register_buffer(name, torch.as_tensor(value, dtype=torch.float32))

    def collision(self, local: torch.Tensor) -> torch.Tensor:
        """(B, N, P, 3) gripper-frame points -> (B, N) collision cost."""
        P = local.shape[-2]
        with torch.no_grad():
            box_gap = (local - local.clamp(self.hand_lo, self.hand_hi)).norm(dim=-1)
            k = min(self.config.nearest, P)
            index = box_gap.topk(k, dim=-1, largest=False).indices  # (B, N, k)
        near = torch.gather(local, 2, index[..., None].expand(-1, -1, -1, 3))
        d = self.sdf(near) * self.s
        return torch.relu(torch.exp(-self.config.beta * d) - 1).sum(-1) / P

    def pinch_cost(self, local: torch.Tensor) -> torch.Tensor:
        """(B, N, P, 3) gripper-frame points -> (B, N) pinch cost."""
        inside = gripper.in_box(local, self.near_lo, self.near_hi)[..., None]
        inf = torch.tensor(float("inf"), dtype=local.dtype, device=local.device)
        lo = torch.where(inside, local, inf).amin(dim=-2)
        hi = torch.where(inside, local, -inf).amax(dim=-2)
        any_inside = inside.any(dim=-2)  # (B, N, 1)
        centre = torch.where(any_inside, (lo + hi) / 2, self.pinch)
        return (((centre - self.pinch) * self.s) ** 2).sum(-1)

    def costs(self, T: torch.Tensor, points: torch.Tensor) -> dict:
        local = gripper.points_in_gripper_frame(points, T)  # (B, N, P, 3)
        return {"collision": self.collision(local), "pinch": self.pinch_cost(local)}

    def forward(self, T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        c = self.costs(T, points)
        return (self.config.gamma_collision * c["collision"]
                + self.config.gamma_pinch * c["pinch"])
