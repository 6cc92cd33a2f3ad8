"""GrOpt: test-time costs that refine sampled grasps (the paper's values: beta = 10,
gamma_1 = gamma_2 = 200).

- Collision: mean over the object's points x of max(exp(-beta d(x | H)) - 1, 0), d the learned
  gripper SDF (Omega_G) at x seen from the grasp's frame. The paper writes a sum; a mean keeps
  gamma_1 independent of how many points the cloud has. Points outside the hand (d > 0) cost 0,
  so a clean grasp is never pushed off the object; inside, the cost grows exponentially.
- Table (where the object stands on a known support plane): max(exp(-beta h) - 1, 0), h the
  height above the plane of the hand's lowest point (palm, fingers and the closing region:
  vsigd.geometry.gripper.hand_extreme_points): the collision cost's form, with the table as the
  obstacle, so a candidate that reaches below the table is lifted off it instead of dropped.
- Pinch: |c_bbox - c_pinch|^2, c_bbox the centre of the axis-aligned box (gripper frame) of the
  object points in and near the closing region, c_pinch the Panda's pinch centre: it centres
  the object between the pads and draws it to the pinch depth. 0 when no point is near.

Distances are in the sampler's scaled units (metres x translation_scale, SE(3)-DiF's data scale,
which the paper's beta and gammas were set for): beta = 10 is a 1.25 cm decay length.

Only points inside the boxes of the hand's three parts (palm, two fingers) are sent through
Omega_G, at most ``nearest`` per grasp, the deepest first: a point outside every part's box
is outside the hand and costs nothing, so the cost is exact whenever at most ``nearest`` points
are in the boxes.
(Until Dec 18 the ``nearest`` points to the box around the whole hand were sent: that box also
holds the closing region, whose points, many for a good grasp, could crowd a finger's collision
out of the 64.)

Both costs depend on a few points per grasp: those and the six that bound the pinch box (the
lowest and highest along each axis). The whole cloud is seen from every grasp without a graph,
to choose them, and only they are seen again with one, so the backward pass and the SDF run
over a few points per grasp instead of ``num_points`` (an extreme held by two copies of one
point sends its gradient through one of them instead of half through each: the same sum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from vsigd.geometry import gripper


@dataclass
class GrOptConfig:
    # whether GrOpt refines the noise-free steps; the rest are its settings when it does
    enabled: bool = False
    beta: float = 10.0  # paper
    gamma_collision: float = 200.0  # paper
    gamma_pinch: float = 200.0  # paper
    num_points: int = 512  # object points kept (a random subset of the cloud)
    nearest: int = 64  # per grasp, at most this many points in the hand's part boxes get an SDF
    # query (a bound on the work for a grasp deep in the object)
    near_margin: float = 0.01  # m the closing region is grown by for the pinch box
    # with a viewpoint (a single view): the costs also see the view's mirrored far side
    # (vsigd.geometry.mirror_completion, at the selection's mirror_quantile): more of the
    # grasps GrOpt refines on the ACRONYM validation views hold (docs/journal, "The far side
    # of a single view")
    far_side: bool = True
    # with a support plane: the table cost's weight. 0: lifting candidates off the table lifts
    # them off a flat object too (they close on nothing); on the ACRONYM validation split's
    # table tops GrOpt held 0.369 at 0, 0.324 at 50 and 0.282 at 200 (docs/journal, "GrOpt's
    # table cost"). An object whose grasps all reach into the table is drawn again with
    # TABLE_RESCUE_GAMMA (vsigd.grasping)
    gamma_table: float = 0.0

    def __post_init__(self):
        for name in ("beta", "gamma_collision", "gamma_pinch", "near_margin", "gamma_table"):
            if getattr(self, name) < 0:
                raise ValueError(f"gropt: {name} must be >= 0, got {getattr(self, name)}")
        for name in ("num_points", "nearest"):
            if getattr(self, name) < 1:
                raise ValueError(f"gropt: {name} must be positive, got {getattr(self, name)}")


class GrOpt(nn.Module):
    """Callable costs of grasps ``T`` (B, N, 4, 4) for centred object points (B, P, 3), and
    optionally each object's support plane (B, 4): (normal, offset) in the centred frame,
    metres, ``x @ normal + offset`` the height above it (an object without one: a zero normal
    and a positive offset).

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
        parts = np.array([part.bounds for part in gripper.gripper_meshes()])  # (3, 2, 3)
        near_lo, near_hi = gripper.closing_region_bounds()
        m = self.config.near_margin
        for name, value in (("parts_centre", parts.mean(axis=1)),
                            ("parts_half", (parts[:, 1] - parts[:, 0]) / 2),
                            ("near_lo", near_lo - m), ("near_hi", near_hi + m),
                            ("pinch", gripper.PINCH_CENTRE),
                            ("hand", gripper.hand_extreme_points())):
            self.register_buffer(name, torch.as_tensor(value, dtype=torch.float32))

    def _chosen(self, T: torch.Tensor, points: torch.Tensor) -> tuple:
        """What each grasp's costs read: indices (B, N, k + 6) of the k points deepest in (or
        nearest to) the hand's part boxes, then of the lowest and the highest along x, y, z
        among those in the pinch box (any point where none is); (B, N, k) whether each of the
        k lies in a part box; (B, N, 1) whether any point lies in the pinch box."""
        with torch.no_grad():
            local = gripper.points_in_gripper_frame(points, T)  # (B, N, P, 3)
            # the signed distance to the nearest part's box (< 0 inside): deepest points first
            q = (local[..., None, :] - self.parts_centre).abs() - self.parts_half  # (B,N,P,3,3)
            box = q.clamp(min=0).norm(dim=-1) + q.amax(dim=-1).clamp(max=0)
            k = min(self.config.nearest, local.shape[-2])
            box, nearest = box.amin(dim=-1).topk(k, dim=-1, largest=False)  # (B, N, k)
            inside = gripper.in_box(local, self.near_lo, self.near_hi)[..., None]
            inf = torch.tensor(float("inf"), dtype=local.dtype, device=local.device)
            lowest = torch.where(inside, local, inf).argmin(dim=-2)  # (B, N, 3)
            highest = torch.where(inside, local, -inf).argmax(dim=-2)
            index = torch.cat([nearest, lowest, highest], dim=-1)
            return index, box <= 0, inside.any(dim=-2)

    def costs(self, T: torch.Tensor, points: torch.Tensor,
              planes: torch.Tensor | None = None) -> dict:
        index, in_part, any_inside = self._chosen(T, points)
        B, N, K = index.shape
        chosen = torch.gather(points[:, None].expand(B, N, -1, 3), 2,
                              index[..., None].expand(-1, -1, -1, 3))  # (B, N, K, 3)
        local = (chosen - T[..., None, :3, 3]) @ T[..., :3, :3]  # as points_in_gripper_frame
        k = K - 6
        d = self.sdf(local[..., :k, :][in_part]) * self.s  # (M,): the points in a part's box
        per_point = torch.relu(torch.exp(-self.config.beta * d) - 1)
        grasp = torch.div(in_part.flatten().nonzero()[:, 0], k, rounding_mode="floor")
        collision = per_point.new_zeros(B * N).index_add(0, grasp, per_point).view(B, N)
        axes = torch.arange(3, device=local.device)
        lo, hi = local[..., k + axes, axes], local[..., k + 3 + axes, axes]  # (B, N, 3)
        centre = torch.where(any_inside, (lo + hi) / 2, self.pinch)
        pinch = (((centre - self.pinch) * self.s) ** 2).sum(-1)
        out = {"collision": collision / points.shape[-2], "pinch": pinch}
        if planes is not None:
            out["table"] = self.table_cost(T, planes)
        return out

    def table_cost(self, T: torch.Tensor, planes: torch.Tensor) -> torch.Tensor:
        """(B, N) the table cost of grasps ``T`` (B, N, 4, 4) over support ``planes`` (B, 4)."""
        normal, offset = planes[:, None, :3], planes[:, None, 3]  # (B, 1, 3), (B, 1)
        # height of R p + t for each hand point p: p . (R^T n) + t . n + offset
        tilted = (T[..., :3, :3] * normal[..., :, None]).sum(-2)  # (B, N, 3): R^T n
        lowest = ((self.hand @ tilted.transpose(-1, -2)).amin(-2)  # (B, N)
                  + (T[..., :3, 3] * normal).sum(-1) + offset)
        # the exponent bounded: a candidate 25 cm under the table is not pushed to infinity
        return torch.relu(torch.exp((-self.config.beta * self.s * lowest).clamp(max=20)) - 1)

    def forward(self, T: torch.Tensor, points: torch.Tensor,
                planes: torch.Tensor | None = None) -> torch.Tensor:
        if not self.config.gamma_table:  # weighed by 0 (the default): not computed
            planes = None
        c = self.costs(T, points, planes)
        return (self.config.gamma_collision * c["collision"]
                + self.config.gamma_pinch * c["pinch"]
                + (self.config.gamma_table * c["table"] if planes is not None else 0.0))
