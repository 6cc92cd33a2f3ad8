"""Axis-aligned feature planes (xy, xz, yz) over the normalised cube [-1, 1]^3.

Planes are stored as (B, 3, C, R, R) tensors. Plane p indexes a point by two of its coordinates
(u, v): xy -> (x, y), xz -> (x, z), yz -> (y, z), with u along the width and v along the height.
Both scattering and sampling use ``align_corners=True``: coordinate -1 is the centre of the first
cell and +1 the centre of the last, so a feature written at a cell is read back exactly there.
Points outside the cube read zeros.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

PLANE_AXES = ((0, 1), (0, 2), (1, 2))  # (u, v) coordinate indices of the xy, xz and yz planes


def plane_coordinates(points: torch.Tensor) -> torch.Tensor:
    """(B, P, 3) normalised points -> (B, 3, P, 2) (u, v) coordinates on each plane."""
    return torch.stack([points[..., list(axes)] for axes in PLANE_AXES], dim=1)


def plane_cell_index(points: torch.Tensor, resolution: int) -> torch.Tensor:
    """(B, P, 3) -> (B, 3, P) flat cell index (v * R + u) of the nearest cell on each plane."""
    uv = plane_coordinates(points).clamp(-1, 1)
    cells = torch.round((uv + 1) / 2 * (resolution - 1)).long()
    return cells[..., 1] * resolution + cells[..., 0]


def scatter_to_planes(features: torch.Tensor, points: torch.Tensor, resolution: int,
                      reduce: str = "mean") -> torch.Tensor:
    """Pool (B, P, C) point features into (B, 3, C, R, R) planes; empty cells hold zeros."""
    B, P, C = features.shape
    index = plane_cell_index(points, resolution)  # (B, 3, P)
    out = features.new_zeros(B, 3, C, resolution * resolution)
    src = features.transpose(1, 2)[:, None].expand(B, 3, C, P)
    out = out.scatter_reduce(3, index[:, :, None].expand(B, 3, C, P), src, reduce=reduce,
                             include_self=False)
    return out.view(B, 3, C, resolution, resolution)


def gather_from_cells(planes: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Read each point's own cell on each plane: (B, 3, C, R, R) -> (B, 3, P, C)."""
    B, _, C, R, _ = planes.shape
    index = plane_cell_index(points, R)  # (B, 3, P)
    flat = planes.reshape(B, 3, C, R * R)
    return flat.gather(3, index[:, :, None].expand(-1, -1, C, -1)).transpose(2, 3)


def sample_planes(planes: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Bilinear features of (B, P, 3) points on (B, 3, C, R, R) planes -> (B, P, 3, C)."""
    B, _, C, R, _ = planes.shape
    grid = plane_coordinates(points)  # (B, 3, P, 2), (u, v) = (width, height)
    flat = planes.reshape(B * 3, C, R, R)
    grid = grid.reshape(B * 3, 1, -1, 2)
    if grid.requires_grad and not planes.requires_grad and torch.is_grad_enabled():
        sampled = _FrozenPlaneSample.apply(flat, grid)
    else:
        sampled = _bilinear(flat, grid)  # (B*3, C, 1, P)
    return sampled.view(B, 3, C, -1).permute(0, 3, 1, 2)


def _bilinear(planes: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    return F.grid_sample(planes, grid, mode="bilinear", padding_mode="zeros", align_corners=True)


class _FrozenPlaneSample(torch.autograd.Function):
    """``_bilinear`` of planes that take no gradient (a frozen shape model's), differentiable
    in the grid through ``_GridGradient``, whose own derivative is cheap.

    The denoising loss differentiates the score, dE/d(pose), in the network's weights: through
    the plane sampling that needs the derivative of the grid gradient in the upstream gradient
    alone (a directional derivative of the bilinear map), where torch's double backward of
    grid_sample also forms the grid's second derivative: 24 ms of a 138 ms training step
    (docs/benchmarks.md, "Stage 2 training"). The second derivative in the grid is left out
    (taken as zero), so a Hessian in the pose through frozen planes is not available here."""

    @staticmethod
    def forward(ctx, planes, grid):
        # in float32 at least, as autocast runs grid_sample (the sampler's bfloat16 steps)
        dtype = torch.promote_types(torch.promote_types(planes.dtype, grid.dtype), torch.float32)
        ctx.grid_dtype = grid.dtype
        planes, grid = planes.to(dtype), grid.to(dtype)
        ctx.save_for_backward(planes, grid)
        with torch.autocast(grid.device.type, enabled=False):
            return _bilinear(planes, grid)

    @staticmethod
    def backward(ctx, grad_out):
        planes, grid = ctx.saved_tensors
        return None, _GridGradient.apply(grad_out, planes, grid).to(ctx.grid_dtype)


class _GridGradient(torch.autograd.Function):
    """The grid gradient of ``_bilinear`` for an upstream gradient, differentiable in that
    upstream gradient: sum_c g_c ds_c/d(u, v), linear in g."""

    @staticmethod
    def forward(ctx, grad_out, planes, grid):
        ctx.save_for_backward(planes, grid)
        return torch.ops.aten.grid_sampler_2d_backward(
            grad_out.to(planes.dtype), planes, grid, 0, 0, True, [False, True])[1]

    @staticmethod
    def backward(ctx, grad_grid_out):
        planes, grid = ctx.saved_tensors
        du, dv = _bilinear_slopes(planes, grid)
        return (du * grad_grid_out[..., 0].unsqueeze(1)
                + dv * grad_grid_out[..., 1].unsqueeze(1)), None, None


def _bilinear_slopes(planes: torch.Tensor, grid: torch.Tensor):
    """(ds/du, ds/dv) of ``_bilinear`` at the grid, each (N, C, H_out, W_out): the difference of
    the samples on the cell's two edges, as grid_sample's own backward takes the slope of the
    cell the point lies in (its lower corner's floor); cells beyond the plane read zeros."""
    _, _, H, W = planes.shape
    u, v = grid[..., 0], grid[..., 1]
    x0 = ((u + 1) * (W - 1) / 2).floor()
    y0 = ((v + 1) * (H - 1) / 2).floor()

    def at(uu, vv):
        return _bilinear(planes, torch.stack([uu, vv], dim=-1))

    u_lo, u_hi = x0 * 2 / (W - 1) - 1, (x0 + 1) * 2 / (W - 1) - 1
    v_lo, v_hi = y0 * 2 / (H - 1) - 1, (y0 + 1) * 2 / (H - 1) - 1
    du = (at(u_hi, v) - at(u_lo, v)) * ((W - 1) / 2)
    dv = (at(u, v_hi) - at(u, v_lo)) * ((H - 1) / 2)
    return du, dv
