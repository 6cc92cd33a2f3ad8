"""Reconstruct a metric mesh from a point cloud with a trained shape model.

The cloud is normalised with ``Normalization.fit`` (as in training), encoded to the posterior
mean, decoded, and the SDF is evaluated on a grid over the normalised cube [-1, 1]^3; marching
cubes (scikit-image) extracts the zero level set, which is mapped back to metres.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from vsigd.geometry.normalization import Normalization


class SurfaceExtractionError(RuntimeError):
    """The predicted SDF has no zero crossing on the grid: no surface to extract."""


@torch.no_grad()
def encode_point_cloud(net, points_obj: np.ndarray, device="cpu"):
    """Normalise, encode (posterior mean) and decode: returns (code, Normalization)."""
    norm = Normalization.fit(points_obj)
    pts = torch.as_tensor(norm.to_normalized(points_obj), dtype=torch.float32, device=device)
    code = net.decode(net.encode(pts[None]).mu)
    return code, norm


def grid_points(resolution: int, device="cpu") -> torch.Tensor:
    """(R^3, 3) points of a regular grid over [-1, 1]^3, indexed [x, y, z] (x slowest)."""
    axis = torch.linspace(-1, 1, resolution, device=device)
    return torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), dim=-1).reshape(-1, 3)


@torch.no_grad()
def sdf_grid(net, code, resolution: int = 64, chunk: int = 65536) -> np.ndarray:
    """(R, R, R) SDF (normalised units) at the grid points of [-1, 1]^3, indexed [x, y, z]."""
    grid = grid_points(resolution, code.device)
    values = [net.sdf(code, part[None])[0] for part in grid.split(chunk)]
    return torch.cat(values).reshape(resolution, resolution, resolution).float().cpu().numpy()


def mesh_from_sdf_grid(values: np.ndarray, norm: Normalization) -> trimesh.Trimesh:
    from skimage.measure import marching_cubes

    if not (values.min() < 0 < values.max()):
        raise SurfaceExtractionError(
            f"the predicted SDF has no zero crossing (range {values.min():.3f} to "
            f"{values.max():.3f}); the shape model found no surface for this cloud")
    R = values.shape[0]
    # skimage's default winding faces out of the low (negative, inside) side: positive volume
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(2 / (R - 1),) * 3)
    verts = verts - 1.0  # grid index 0 sits at -1
    return trimesh.Trimesh(norm.to_metric(verts), faces, process=True)


def reconstruct(net, points_obj: np.ndarray, resolution: int = 64, device="cpu"):
    """Point cloud (P, 3) in metres -> reconstructed trimesh in metres."""
    code, norm = encode_point_cloud(net, points_obj, device)
    return mesh_from_sdf_grid(sdf_grid(net, code, resolution), norm)
