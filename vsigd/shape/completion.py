"""Points on the shape model's decoded surface: what the model infers of the parts of an object
its cloud did not see, for the checks and costs that would otherwise see only the cloud.

The SDF is decoded on a coarse grid over the normalised cube; the grid points near its zero
level are moved onto it along the SDF's gradient (one Newton step, x - f(x) grad f / |grad f|^2),
which places them within a fraction of a cell of the decoded surface at a 32^3 grid's cost
(32,768 decoder queries, tens of milliseconds on a CPU).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

from vsigd.shape.reconstruct import encode_point_cloud, grid_points, sdf_grid

# Grid points within this many cells of the zero level are projected onto it: a band one cell
# wide on each side keeps every part of the surface at least one point per cell.
BAND_CELLS = 1.0


def decoded_surface_points(net, cloud_obj: np.ndarray, grid: int = 32,
                           device="cpu") -> np.ndarray:
    """(M, 3) metric points on the surface that ``net`` decodes from ``cloud_obj`` (metres);
    empty when the decoded SDF has no zero crossing."""
    code, norm = encode_point_cloud(net, cloud_obj, device)
    points = grid_points(grid, code.device)
    sdf = torch.as_tensor(sdf_grid(net, code, grid), device=code.device).reshape(-1)
    band = sdf.abs() < BAND_CELLS * 2 / (grid - 1)
    if not band.any():
        return np.zeros((0, 3))
    near = points[band][None].clone().requires_grad_(True)
    with torch.enable_grad():
        value = net.sdf(code, near)
        (grad,) = torch.autograd.grad(value.sum(), near)
    step = value.detach()[..., None] * grad / grad.pow(2).sum(-1, keepdim=True).clamp_min(1e-12)
    on_surface = (near.detach() - step)[0]
    inside_cube = (on_surface.abs() <= 1).all(dim=-1)
    return norm.to_metric(on_surface[inside_cube].double().cpu().numpy())


def decoded_far_side(net, cloud_obj: np.ndarray, min_distance: float = 0.005,
                     grid: int = 32, device="cpu") -> np.ndarray:
    """The decoded surface's points farther than ``min_distance`` (m) from every point of the
    cloud: the part of the object the model infers and the cloud does not show."""
    surface = decoded_surface_points(net, cloud_obj, grid, device)
    if len(surface) == 0:
        return surface
    distance = cKDTree(np.asarray(cloud_obj)).query(surface)[0]
    return surface[distance > min_distance]
