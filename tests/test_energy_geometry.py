"""The energy's geometry input is the inferred shape's where the network asks for it: the same
for 128 and 1024 points of one object when the shape model decodes the same SDF from both, while
the raw-cloud distances move with the points (why they break on sparse and partial clouds)."""

from types import SimpleNamespace

import numpy as np
import torch
import trimesh
from torch import nn

from vsigd.diffusion.schedule import NoiseSchedule
from vsigd.geometry.normalization import Normalization
from vsigd.nets.conditioned_energy import ConditionedEnergy, hand_features
from vsigd.nets.grasp_energy import GraspEnergyNet

HALF = np.array([0.04, 0.025, 0.015])  # m


class DecodesOneBox(nn.Module):
    """A shape model whose decoded SDF is one box's, whatever cloud it is given (a stand-in for
    a model that completes perfectly), with features that depend on the query alone."""

    feature_dim = 4

    def __init__(self, half_normalised):
        super().__init__()
        self.register_buffer("half_extents", torch.as_tensor(half_normalised, dtype=torch.float32))

    def encode(self, points):
        return SimpleNamespace(mu=points.new_zeros(len(points), 1))

    def decode(self, z):
        return z

    def sdf(self, code, q):
        d = q.abs() - self.half_extents
        return d.clamp(min=0).norm(dim=-1) + d.max(dim=-1).values.clamp(max=0)

    def features(self, code, q):
        return torch.cat([torch.sin(3 * q), self.sdf(code, q)[..., None]], dim=-1)


def _box_clouds():
    """128 and 1024 surface points of the box, each with its 8 corners: the same bounding box
    and radius, so the same normalisation (Normalization.fit) for both."""
    mesh = trimesh.creation.box(extents=2 * HALF)
    corners = np.asarray(mesh.vertices)
    clouds = [np.concatenate([corners, mesh.sample(n - 8, seed=n)]) for n in (128, 1024)]
    return clouds, [Normalization.fit(c) for c in clouds]


def _poses(rng, n=5):
    T = torch.eye(4).repeat(1, n, 1, 1)
    T[..., :3, 3] = torch.tensor(rng.uniform(-0.03, 0.03, size=(1, n, 3)), dtype=torch.float32)
    return T


def test_the_inferred_shape_reads_the_same_from_128_and_1024_points():
    clouds, norms = _box_clouds()
    assert np.isclose(norms[0].scale, norms[1].scale)  # the plumbing's premise
    torch.manual_seed(0)
    net = GraspEnergyNet(num_points=8, point_dim=4, hidden=32, layers=4, dropout=0.0,
                         sdf_values=True).eval()
    energy = ConditionedEnergy(DecodesOneBox(HALF / norms[0].scale), net, NoiseSchedule())
    rng = np.random.default_rng(0)
    T = _poses(rng)
    with torch.no_grad():
        sparse, dense = (energy.condition([c], [n], rng, "cpu")(T, 0.1)
                         for c, n in zip(clouds, norms, strict=True))
    torch.testing.assert_close(sparse, dense)


def _hand_inputs(with_cloud: bool = False, **kwargs):
    """(the box clouds' normalisations, hand_features of the 128- and 1024-point clouds, with
    the clouds themselves when ``with_cloud``)."""
    clouds, norms = _box_clouds()
    shape = DecodesOneBox(HALF / norms[0].scale)
    T = _poses(np.random.default_rng(0))
    points = GraspEnergyNet(num_points=8).points_gripper
    scale = torch.tensor([norms[0].scale], dtype=torch.float32)
    inputs = []
    for cloud, norm in zip(clouds, norms, strict=True):
        normalised = torch.as_tensor(norm.to_normalized(cloud), dtype=torch.float32)[None]
        inputs.append(hand_features(shape, None, T, scale, points,
                                    cloud=normalised if with_cloud else None, **kwargs))
    return norms, inputs


def test_raw_cloud_distances_move_with_the_points():
    norms, (sparse, dense) = _hand_inputs(positions=False, sdf_values=True, with_cloud=True)
    torch.testing.assert_close(sparse[..., 0], dense[..., 0])  # the decoded SDF: the same
    gap_mm = (sparse[..., 1] - dense[..., 1]).abs().max() * norms[0].scale * 1000
    assert gap_mm > 2.0, gap_mm  # the distance to the cloud: millimetres apart

