"""The shape model learns to decode whole surfaces: trained for a few hundred steps on
procedural boxes, it decodes a closed surface from a 128-point cloud of a box it never saw, and
completes the far side of a box seen from one side only."""

import numpy as np
import pytest
import torch
import trimesh

from vsigd.geometry.normalization import Normalization
from vsigd.nets.shape_vae import TriplaneShapeVAE
from vsigd.shape.evaluate import evaluate_reconstruction
from vsigd.shape.reconstruct import encode_point_cloud
from vsigd.tasks.shape_vae import clamped_l1

HELD_OUT_HALF = np.array([0.04, 0.025, 0.015])  # m: an 8 x 5 x 3 cm box, not a training box
VIEW = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)  # a camera towards +x+y+z sees three faces


def box_sdf(q, half):
    d = np.abs(q) - half
    return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(axis=-1), 0)


def box_cloud(half, n, rng, view=None):
    """n points on a box's surface, or only on the faces a camera along ``view`` sees."""
    mesh = trimesh.creation.box(extents=2 * half)
    points, faces = trimesh.sample.sample_surface(mesh, 8 * n, seed=int(rng.integers(1 << 30)))
    if view is not None:
        points = points[mesh.face_normals[faces] @ view > 0.1]
    return points[rng.choice(len(points), n, replace=False)]


def training_item(rng, partial: bool, n_points=128, n_queries=1024):
    half = rng.uniform(0.012, 0.05, size=3)
    view = None
    if partial:  # a random octant: the camera sees three faces, never the far three
        view = rng.choice([-1.0, 1.0], size=3) / np.sqrt(3)
    cloud = box_cloud(half, n_points, rng, view)
    surface = box_cloud(half, n_queries // 2, rng)
    # DeepSDF's two noise levels: 1.5 mm resolves the surface, 6 mm its surroundings
    sigma = np.where(np.arange(len(surface)) % 2, 0.0015, 0.006)[:, None]
    near = surface + rng.normal(size=surface.shape) * sigma
    extent = np.linalg.norm(half) * 1.2
    queries = np.concatenate([near, rng.uniform(-extent, extent, size=(n_queries // 2, 3))])
    norm = Normalization.fit(cloud)
    return (norm.to_normalized(cloud), norm.to_normalized(queries),
            box_sdf(queries, half) / norm.scale)


def train_on_boxes(partial_prob: float, steps: int = 450, seed: int = 0):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = TriplaneShapeVAE(channels=16, resolution=32, pointnet_hidden=32, vae_hidden=32,
                           latent_channels=8, vae_downsample=1, decoder="relu",
                           decoder_hidden=64, decoder_layers=4)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    # the rate decays to zero, as the training schedule's cosine does: a constant rate leaves
    # the decoded surface jittering by a millimetre about the true one
    decay = torch.optim.lr_scheduler.LambdaLR(opt, lambda step: 1 - step / steps)
    for _ in range(steps):
        items = [training_item(rng, rng.random() < partial_prob) for _ in range(8)]
        points, queries, sdf = (torch.as_tensor(np.stack(x), dtype=torch.float32)
                                for x in zip(*items, strict=True))
        pred = net.sdf(net.decode(net.encode(points).mu), queries)
        loss = clamped_l1(pred, sdf, 0.1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        decay.step()
    return net.eval()


@torch.no_grad()
def decoded_sdf_m(net, cloud, points):
    """The decoded SDF (metres) at metric ``points`` for the metric ``cloud``."""
    code, norm = encode_point_cloud(net, cloud)
    q = torch.as_tensor(norm.to_normalized(points), dtype=torch.float32)[None]
    return net.sdf(code, q)[0].numpy() * norm.scale


@pytest.fixture(scope="module")
def box_model():
    return train_on_boxes(partial_prob=0.5)


def test_decodes_a_closed_box_surface_from_128_points(box_model):
    rng = np.random.default_rng(1)
    cloud = box_cloud(HELD_OUT_HALF, 128, rng)
    mesh = trimesh.creation.box(extents=2 * HELD_OUT_HALF)
    r = evaluate_reconstruction(box_model, cloud, mesh, resolution=48, samples=5000)
    assert not r["failed"]
    assert r["components"] == 1 and r["closed"], r["components"]
    assert r["cd"] < 0.003, r["cd"]  # metres: within 3 mm of an 8 cm box on average
    assert r["fscore_5mm"] > 0.8, r["fscore_5mm"]
    # the sign 2 mm inside and outside each face, away from the edges
    surface = box_cloud(HELD_OUT_HALF, 400, rng)
    inner = np.all(np.abs(surface) < HELD_OUT_HALF - 0.006, axis=1) | \
        (np.sum(np.isclose(np.abs(surface), HELD_OUT_HALF), axis=1) == 1)
    surface = surface[inner]
    normal = np.where(np.isclose(np.abs(surface), HELD_OUT_HALF), np.sign(surface), 0.0)
    inside = decoded_sdf_m(box_model, cloud, surface - 0.002 * normal)
    outside = decoded_sdf_m(box_model, cloud, surface + 0.002 * normal)
    assert (inside < 0).mean() > 0.9, (inside < 0).mean()
    assert (outside > 0).mean() > 0.9, (outside > 0).mean()


def test_completes_the_far_side_of_a_box_seen_from_one_side(box_model):
    rng = np.random.default_rng(2)
    cloud = box_cloud(HELD_OUT_HALF, 128, rng, view=VIEW)
    assert not np.isclose(cloud, -HELD_OUT_HALF).any(), "the far faces must be unseen"
    # inside the box, in the octant behind what the camera sees
    far = rng.uniform(-0.9, -0.1, size=(500, 3)) * HELD_OUT_HALF
    assert (decoded_sdf_m(box_model, cloud, far) < 0).mean() > 0.9
    # and 5 mm outside each unseen face, the decoded shape has ended
    behind = rng.uniform(-0.8, 0.8, size=(300, 3)) * HELD_OUT_HALF
    axis = np.arange(300) % 3
    behind[np.arange(300), axis] = -HELD_OUT_HALF[axis] - 0.005
    assert (decoded_sdf_m(box_model, cloud, behind) > 0).mean() > 0.9


def test_decoded_far_side_lies_on_the_unseen_faces(box_model):
    """The decoded surface's points away from a one-sided view lie on the box's far faces (the
    points the selection and GrOpt check a single view's grasps against)."""
    from vsigd.shape.completion import decoded_far_side, decoded_surface_points

    rng = np.random.default_rng(3)
    cloud = box_cloud(HELD_OUT_HALF, 128, rng, view=VIEW)
    surface = decoded_surface_points(box_model, cloud)
    # 1 cm: beyond the gaps between a 128-point view's own points (about 6 mm apart), so what
    # is left is what the camera did not see, not the surface between the points it did
    far = decoded_far_side(box_model, cloud, min_distance=0.01)
    assert len(surface) > 200 and 0 < len(far) < len(surface)
    # on the surface: within 3 mm of the true box's (the reconstruction's CD bound above; the
    # decoded box's rounded edges lie farther), and on the faces the camera did not see
    assert np.abs(box_sdf(far, HELD_OUT_HALF)).mean() < 0.003
    face = np.argmax(np.abs(far) / HELD_OUT_HALF, axis=1)  # the face each point is nearest
    assert (far[np.arange(len(far)), face] < 0).mean() > 0.8  # -x, -y, -z: the unseen three
