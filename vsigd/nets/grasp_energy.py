"""The grasp energy network E_theta(H, sigma | object) of the paper.

The object enters through the frozen (or fine-tuned) shape model's features, queried at a fixed
cloud of points attached to the gripper and moved by the grasp H (vsigd.tasks.grasp_ebm does the
querying; this module sees the features):

- per-point features (P, F) -> a shared linear map to ``point_dim`` -> flattened: the
  "input features" c, which keep which gripper point saw what;
- the noise level (log sigma normalised to [0, 1] over the training range) -> Gaussian Fourier
  features;
- a feature extractor of ``layers`` fully-connected layers with an activation (the paper's
  ReLU, or a smooth SiLU / Softplus), weight normalisation and dropout, entered with
  [c, noise features], and FiLM-modulated (h <- (1 + gamma) h + beta, from [c, noise features])
  at every even layer;
- an energy head: a two-layer MLP to a scalar, with the same activation.

Why a smooth activation: with ReLU the energy is piecewise linear in the features, which are
bilinear in the query positions, so its score is piecewise constant in the pose and has no
curvature near a mode for the noise-free steps to settle into.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.nn.utils.parametrizations import weight_norm

from vsigd.geometry import gripper

QUERY_POINT_KINDS = ("gripper", "pads", "box")
# "pads": a regular grid in the closing region, 5 along the closing axis (both pads' faces, the
# pinch centre and between), 2 across the finger width and 3 along the approach: the grid
# steps (2 cm, 1.2 cm, 1.7 cm) are a few plane cells apart, so neighbouring queries read
# different features, and the pads themselves are always sampled.
PAD_GRID = (np.linspace(-0.04, 0.04, 5), np.array([-0.006, 0.006]),
            np.array([0.075, 0.092, 0.109]))
ACTIVATIONS = {"relu": nn.ReLU, "silu": nn.SiLU, "softplus": nn.Softplus}
# SE(3)-DiF's 30 query points: a box around the hand centred 0.5 units (6.25 cm) above its base,
# half-extents (0.7, 0.5, 0.7) units, in its x8 scaled units -> metres here.
BOX_CENTRE = np.array([0.0, 0.0, 0.5]) / 8
BOX_HALF_EXTENTS = np.array([0.7, 0.5, 0.7]) / 8


def gripper_query_points(kind: str = "gripper", num_points: int = 32, seed: int = 0) -> np.ndarray:
    """(P, 3) points in the gripper frame (metres) at which the object's features are read.

    "gripper": half on the hand's surface (what it would collide with), half uniform in the
    closing region (what it would hold). "pads": ``num_points`` on the hand's surface and the
    fixed PAD_GRID (30 points) in the closing region. "box": uniform in the box SE(3)-DiF's
    points span.
    """
    if kind not in QUERY_POINT_KINDS:
        raise ValueError(f"query points kind must be one of {QUERY_POINT_KINDS}, got {kind!r}")
    if num_points < 1:
        raise ValueError(f"num_points must be positive, got {num_points}")
    rng = np.random.default_rng(seed)
    if kind == "box":
        return BOX_CENTRE + rng.uniform(-1, 1, (num_points, 3)) * BOX_HALF_EXTENTS
    if kind == "pads":
        grid = np.stack(np.meshgrid(*PAD_GRID, indexing="ij"), -1).reshape(-1, 3)
        return np.concatenate([gripper.surface_points(num_points, seed=seed), grid])
    on_surface = num_points // 2
    lo, hi = gripper.closing_region_bounds()
    inside = lo + rng.random((num_points - on_surface, 3)) * (hi - lo)
    return np.concatenate([gripper.surface_points(on_surface, seed=seed), inside])


class GaussianFourierFeatures(nn.Module):
    """x (...,) -> [sin(2 pi W x), cos(2 pi W x)] (..., dim) with fixed W ~ N(0, scale^2)."""

    def __init__(self, dim: int = 64, scale: float = 4.0, seed: int = 0):
        super().__init__()
        if dim % 2:
            raise ValueError(f"Fourier feature dim must be even, got {dim}")
        g = torch.Generator().manual_seed(seed)
        self.register_buffer("W", torch.randn(dim // 2, generator=g) * scale)

    def forward(self, x):
        proj = 2 * math.pi * x[..., None] * self.W
        return torch.cat([torch.sin(proj), torch.cos(proj)], dim=-1)


def check_cloud_inputs(cloud_distance: bool, cloud_offset: bool) -> None:
    """The offset to the nearest cloud point comes with its distance (vsigd.nets.conditioned_energy
    appends both), so a network cannot ask for the offset alone."""
    if cloud_offset and not cloud_distance:
        raise ValueError("cloud_offset extends cloud_distance: set cloud_distance: true too")


class GraspEnergyNet(nn.Module):
    """Point features (B, N, P, F) and noise levels (B, N) -> energies (B, N).

    Args:
        query_points, num_points, points_seed: the gripper-attached query cloud
            (``gripper_query_points``); kept as a buffer so checkpoints carry it.
        positions: the caller appends each query point's normalised coordinates to its shape
            features (vsigd.tasks.grasp_ebm): the plane features are bilinear on a ~5 mm grid,
            the coordinates locate the hand exactly.
        sdf_values: the caller also appends the shape model's decoded signed distance at each
            query point: the one feature that says directly whether a pad touches, clears or
            enters the surface, which the energy otherwise has to learn from the raw planes.
        cloud_distance: the caller also appends each query point's distance to the nearest
            point of the object's cloud: where the observed surface is, exact to the cloud's
            spacing, however well or badly the shape model decodes it.
        cloud_offset: with ``cloud_distance``, also the vector from each query to that nearest
            point in the gripper's frame: on which side of a pad the surface lies (inside the
            closing region or past the finger), which the unsigned distance cannot say.
        point_dim: width of the shared per-point map (F is inferred on the first call).
        hidden: width of the feature extractor; 256 keeps one sampler step for 100 grasps at
            ~10 ms on 2 CPU cores (SE(3)-DiF uses 512 on a GPU).
        layers: fully-connected layers of the feature extractor (the paper's 10).
        dropout: after every layer while training; lighter than SE(3)-DiF's 0.2, for short CPU
            trainings.
        noise_dim, fourier_scale: the noise level's Gaussian Fourier features; scale 4 spans a
            few periods over the range: enough to tell the levels apart, smooth between them.
        head_hidden: width of the two-layer energy head.
        activation: "relu" (the paper's), "silu" or "softplus" (smooth: see the module's note).
        film_rank: None: gamma and beta are one linear map of [c, noise features];
            an integer r: through a rank-r bottleneck (two linear maps). With 46 query points
            the full map (800 -> 2560 for 10 layers of 256) is ~70% of the network's
            multiply-adds; r = 128 sampled 25-30% faster and scored ~1 point lower
            (docs/journal, "A cheaper sampler step").
    """

    def __init__(self, query_points: str = "gripper", num_points: int = 32, points_seed: int = 0,
                 positions: bool = True, sdf_values: bool = False,
                 cloud_distance: bool = False, cloud_offset: bool = False,
                 point_dim: int = 16,
                 hidden: int = 256, layers: int = 10, dropout: float = 0.1, noise_dim: int = 64,
                 fourier_scale: float = 4.0, head_hidden: int = 256, activation: str = "relu",
                 film_rank: int | None = None):
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got "
                             f"{activation!r}")
        if layers < 2:
            raise ValueError(f"the feature extractor needs at least 2 layers, got {layers}")
        check_cloud_inputs(cloud_distance, cloud_offset)
        if film_rank is not None and (isinstance(film_rank, bool) or film_rank < 1):
            raise ValueError(f"film_rank must be a positive integer or null, got {film_rank!r}")
        points = gripper_query_points(query_points, num_points, points_seed)
        self.register_buffer("points_gripper", torch.as_tensor(points, dtype=torch.float32))
        self.positions = positions
        self.sdf_values = sdf_values
        self.cloud_distance = cloud_distance
        self.cloud_offset = cloud_offset
        self.point_map = nn.LazyLinear(point_dim)  # F comes from the shape model
        self.noise_features = GaussianFourierFeatures(noise_dim, fourier_scale)
        cond_dim = len(points) * point_dim + noise_dim
        self.layers = nn.ModuleList([weight_norm(nn.Linear(cond_dim, hidden))] + [
            weight_norm(nn.Linear(hidden, hidden)) for _ in range(layers - 1)])
        self.film_layers = list(range(1, layers, 2))  # 0-based: the 2nd, 4th, ... layers
        film_out = nn.Linear(cond_dim if film_rank is None else film_rank,
                             2 * hidden * len(self.film_layers))
        nn.init.zeros_(film_out.weight)  # start as the identity modulation
        nn.init.zeros_(film_out.bias)
        self.film = film_out if film_rank is None else nn.Sequential(
            nn.Linear(cond_dim, film_rank), film_out)
        self.dropout = nn.Dropout(dropout)
        self.activation = ACTIVATIONS[activation]()
        self.head = nn.Sequential(nn.Linear(hidden, head_hidden), ACTIVATIONS[activation](),
                                  nn.Linear(head_hidden, 1))
        # Trained through its gradient in the pose (DSM) and ranked within a draw, the energy's
        # output bias is a constant nothing sees: it is kept (checkpoints hold it) but frozen,
        # as DDP stops a run one of whose parameters never gets a gradient.
        self.head[-1].bias.requires_grad_(False)

    @property
    def num_points(self) -> int:
        return len(self.points_gripper)

    def forward(self, point_features: torch.Tensor, noise_level: torch.Tensor) -> torch.Tensor:
        """``point_features`` (..., P, F); ``noise_level`` (...) normalised log sigma in [0, 1]."""
        return self.energy_of_point_codes(self.point_map(point_features), noise_level)

    def energy_of_point_codes(self, codes: torch.Tensor, noise_level: torch.Tensor) -> torch.Tensor:
        """The network after its per-point map: ``codes`` (..., P, point_dim), which a caller
        may compute another way (vsigd.nets.conditioned_energy maps the shape planes once per
        object instead of every query's features)."""
        c = codes.flatten(-2)
        cond = torch.cat([c, self.noise_features(noise_level).expand(*c.shape[:-1], -1)], -1)
        gammas_betas = self.film(cond).chunk(2 * len(self.film_layers), dim=-1)
        h = cond
        for i, layer in enumerate(self.layers):
            h = layer(h)
            if i in self.film_layers:
                j = self.film_layers.index(i)
                h = (1 + gammas_betas[2 * j]) * h + gammas_betas[2 * j + 1]
            h = self.dropout(self.activation(h))
        return self.head(h).squeeze(-1)
