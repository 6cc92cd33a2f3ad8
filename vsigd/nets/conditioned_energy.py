"""The conditioned grasp energy E(T_ctr_grasp, sigma | object) of the paper, assembled.

The pieces, each readable alone (as NVlabs/edm keeps its preconditioning apart from the network):

1. the shape code: the shape model encodes the object's normalised cloud to its posterior mean
   and decodes the planes pi_hat, once per object (``encode``);
2. queries: the energy network's gripper-attached points moved by the pose ``T_ctr_grasp``
   (metres) and divided by the object's normalisation scale, so the model reads the same
   features for a 4 cm and a 20 cm object while grasps stay metric;
3. features: the shape model's plane features at the queries, with the queries' normalised
   coordinates when the network asks for them (``positions``);
4. noise features: log sigma normalised to [0, 1] over the training range;
5. the network E_theta, and the output scaling E = E_theta / sigma (NCSNv2's choice, Song &
   Ermon 2020): the target score is ~ z / sigma, so the network's own gradient stays O(1) at
   every level instead of spanning the schedule's 74x range of sigma.

It holds references to modules the training task owns (their weights live in the task's state
dict), so building one is free: the task builds one over its EMA network to sample with.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

from vsigd.diffusion.schedule import NoiseSchedule
from vsigd.geometry import se3

# Clouds bigger than this are subsampled before encoding: the encoder trains on at most 2048
# points (configs/grasp_ebm.yaml) and pools per cell, so more points add time, not information.
MAX_ENCODER_POINTS = 2048


def input_width(shape_net, positions: bool, sdf_values: bool = False,
                cloud_distance: bool = False, cloud_offset: bool = False) -> int:
    """Per-point width of what hand_features returns: shape features (+ 3 coordinates)
    (+ the decoded SDF value) (+ the distance to the cloud) (+ the offset to it, 3)."""
    return (shape_net.feature_dim + (3 if positions else 0) + (1 if sdf_values else 0)
            + (1 if cloud_distance else 0) + (3 if cloud_offset else 0))


def offset_to_cloud(queries: torch.Tensor, cloud: torch.Tensor) -> torch.Tensor:
    """(B, Q, 3) queries, (B, M, 3) points -> (B, Q, 3) vector from each query to its nearest
    point, differentiable in the queries almost everywhere.

    The nearest point is found without autograd and the offset to it alone is differentiated:
    the same values and gradients as through a min over all distances, without a (B, Q, M)
    backward (the sampler's 200 candidates x 46 queries x 1024 points would be 9.4 M per step)."""
    nearest = nearest_indices(queries.detach(), cloud.detach())  # (B, Q)
    return torch.gather(cloud, 1, nearest[..., None].expand(-1, -1, 3)) - queries


def nearest_indices(queries: torch.Tensor, cloud: torch.Tensor) -> torch.Tensor:
    """(B, Q) index of each query's nearest cloud point: a k-d tree on the CPU (faster than
    the full distance matrix for the sampler's 18,400 queries), the distance matrix on a GPU.
    The tree is queried on as many threads as torch uses: the search runs between torch's
    operations, not beside them (13 -> 9 ms a step on two; docs/benchmarks.md, "The nearest
    cloud points on torch's threads")."""
    if queries.device.type != "cpu":
        return torch.cdist(queries, cloud).argmin(dim=-1)
    workers = torch.get_num_threads()
    found = [cKDTree(c).query(q, workers=workers)[1]
             for q, c in zip(queries.float().numpy(), cloud.float().numpy(), strict=True)]
    return torch.as_tensor(np.stack(found), dtype=torch.long)


def hand_features(shape_net, code, T_ctr_grasp: torch.Tensor, scale: torch.Tensor,
                  points_gripper: torch.Tensor, positions: bool,
                  sdf_values: bool = False, cloud: torch.Tensor | None = None,
                  cloud_offset: bool = False) -> torch.Tensor:
    """The shape features at gripper-attached points moved by the poses: (B, N, 4, 4)
    T_ctr_grasp of B objects (code, scale (B,)) and (P, 3) gripper-frame points -> (B, N, P, F),
    with the queries' normalised coordinates first when ``positions``, then the shape model's
    decoded signed distance at each query (normalised units) when ``sdf_values``, then, given
    the objects' normalised clouds ``cloud`` (B, M, 3), each query's distance to the nearest
    cloud point (normalised units), and with ``cloud_offset`` the vector to that point in the
    gripper's frame (which side of a pad the surface lies on: an unsigned distance reads the
    same for a pad just outside a wall and one just inside it)."""
    flat, parts = _query_inputs(shape_net, code, T_ctr_grasp, scale, points_gripper, positions,
                                sdf_values, cloud, cloud_offset)
    parts.append(shape_net.features(code, flat).view(*T_ctr_grasp.shape[:2],
                                                      len(points_gripper), -1))
    return torch.cat(parts, dim=-1) if len(parts) > 1 else parts[0]


def _query_inputs(shape_net, code, T_ctr_grasp, scale, points_gripper, positions, sdf_values,
                  cloud, cloud_offset):
    """hand_features' pieces before the shape features: (the queries (B, N * P, 3) in the
    normalised frame, the list of (B, N, P, k) inputs that precede the features)."""
    B, N = T_ctr_grasp.shape[:2]
    # the queries' positions in float32 even under mixed precision: bf16 would round them to
    # ~1 mm at the noise levels the sampler ends on
    with torch.autocast(T_ctr_grasp.device.type, enabled=False):
        queries = se3.transform_points(T_ctr_grasp.float(), points_gripper.float())  # (B,N,P,3) m
        queries = queries / scale.float().view(B, 1, 1, 1)
    flat = queries.reshape(B, -1, 3)
    parts = [queries] if positions else []
    if sdf_values:
        parts.append(shape_net.sdf(code, flat).view(B, N, len(points_gripper), 1))
    if cloud is not None:
        with torch.autocast(T_ctr_grasp.device.type, enabled=False):
            offset = offset_to_cloud(flat, cloud.float()).view(B, N, len(points_gripper), 3)
            parts.append(offset.norm(dim=-1, keepdim=True))
            if cloud_offset:  # R^T v: the offsets in the gripper's frame
                parts.append(offset @ T_ctr_grasp[..., :3, :3].float())
    return flat, parts


def normalized_clouds(clouds, norms, rng, device) -> list[torch.Tensor]:
    """Each cloud (P_b, 3 metres) in its normalised frame, subsampled to MAX_ENCODER_POINTS:
    a list of (1, P_b, 3) tensors."""
    out = []
    for cloud, norm in zip(clouds, norms, strict=True):
        if len(cloud) > MAX_ENCODER_POINTS:
            cloud = cloud[rng.choice(len(cloud), MAX_ENCODER_POINTS, replace=False)]
        out.append(torch.as_tensor(norm.to_normalized(cloud), dtype=torch.float32,
                                   device=device)[None])
    return out


def padded(clouds: list[torch.Tensor]) -> torch.Tensor:
    """(1, P_b, 3) clouds -> one (B, max P_b, 3) batch, the shorter ones padded with their own
    first points (repeats change no nearest-point distance)."""
    size = max(c.shape[1] for c in clouds)
    return torch.cat([c[:, torch.arange(size, device=c.device) % c.shape[1]] for c in clouds])


def conditioning_inputs(encode, clouds, norms, rng, device):
    """What a network reading B objects needs, once per call: (their codes through ``encode``,
    their scales (B,), their normalised clouds padded to one (B, M, 3) batch), each cloud
    (P_b, 3 metres) in its normalised frame ``norms`` and subsampled to MAX_ENCODER_POINTS."""
    normalized = normalized_clouds(clouds, norms, rng, device)
    code = torch.cat([encode(c) for c in normalized])
    scale = torch.tensor([n.scale for n in norms], dtype=torch.float32, device=device)
    return code, scale, padded(normalized)


class ConditionedEnergy:
    def __init__(self, shape_net, net, schedule: NoiseSchedule, finetune_shape: bool = False):
        self.shape_net, self.net, self.schedule = shape_net, net, schedule
        self.finetune_shape = finetune_shape

    @property
    def input_width(self) -> int:
        """Per-point input width of the network: shape features (+ 3 coordinates) (+ SDF)
        (+ distance to the cloud) (+ offset to it)."""
        return input_width(self.shape_net, self.net.positions, self.net.sdf_values,
                           self.net.cloud_distance, self.net.cloud_offset)

    def encode(self, points_norm: torch.Tensor) -> torch.Tensor:
        """(B, P, 3) normalised clouds -> the shape code (pi_hat) that the energy reads."""
        with torch.set_grad_enabled(self.finetune_shape and torch.is_grad_enabled()):
            return self.shape_net.decode(self.shape_net.encode(points_norm).mu)

    def __call__(self, code, T_ctr_grasp: torch.Tensor, scale: torch.Tensor,
                 sigma, cloud: torch.Tensor | None = None) -> torch.Tensor:
        """E for (B, N, 4, 4) poses of B objects (code, scale (B,)) at noise ``sigma``, (B, N);
        ``cloud``: the objects' normalised clouds (B, M, 3), needed by a network that reads
        the distance to them."""
        B, N = T_ctr_grasp.shape[:2]
        if self.net.cloud_distance and cloud is None:
            raise ValueError("this energy network reads distances to the cloud: pass cloud=")
        features = hand_features(self.shape_net, code, T_ctr_grasp, scale,
                                 self.net.points_gripper, self.net.positions,
                                 self.net.sdf_values,
                                 cloud if self.net.cloud_distance else None,
                                 self.net.cloud_offset)
        sigma, level = self._noise_level(sigma, features, B, N)
        return self.net(features, level) / sigma

    def _noise_level(self, sigma, like: torch.Tensor, B: int, N: int):
        """(sigma as a tensor like ``like``, the network's (B, N) noise input): the energy is
        the network's output divided by sigma (the module's note, 5)."""
        sigma = torch.as_tensor(sigma, dtype=like.dtype, device=like.device)
        return sigma, self.schedule.normalized_log(sigma).expand(B, N)

    def condition(self, clouds: list[np.ndarray], norms, rng, device):
        """The energy of B objects for the sampler: ``energy_fn(T_ctr_grasp, sigma) -> (B, N)``.

        ``clouds``: each object's cloud (P_b, 3) in metres; ``norms``: their normalisations
        (vsigd.geometry.normalization), which define each object's centred frame.
        """
        code, scale, cloud = conditioning_inputs(self.encode, clouds, norms, rng, device)
        if hasattr(self.shape_net, "mapped_planes"):
            return self._mapped_energy(code, scale, cloud)
        return lambda T, sigma: self(code, T, scale, sigma, cloud)

    def _mapped_energy(self, code, scale, cloud):
        """The same energy as ``self(code, ...)``, with the network's per-point map applied to
        the shape planes once instead of to every query's features: the sampler's queries read
        point_dim (16) channels instead of the planes' 3C (96), and neither the wide features
        nor their map's backward are formed at each step (docs/benchmarks.md, "Grasp
        sampling"). The weights are read now: the energy is for sampling, not training."""
        net = self.net
        weight, bias = net.point_map.weight, net.point_map.bias
        feature_dim = self.shape_net.feature_dim
        mapped = self.shape_net.mapped_planes(code, weight[:, -feature_dim:])
        other_weight = weight[:, :-feature_dim]
        if not net.cloud_distance:
            cloud = None

        def energy_fn(T, sigma):
            B, N = T.shape[:2]
            flat, parts = _query_inputs(self.shape_net, code, T, scale, net.points_gripper,
                                        net.positions, net.sdf_values, cloud, net.cloud_offset)
            codes = self.shape_net.mapped_features(mapped, flat).view(B, N, net.num_points, -1)
            if parts:
                codes = codes + torch.cat(parts, dim=-1) @ other_weight.T
            codes = codes + bias
            sigma, level = self._noise_level(sigma, codes, B, N)
            return net.energy_of_point_codes(codes, level) / sigma

        return energy_fn
