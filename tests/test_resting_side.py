"""An object lying on a table is drawn on the side a model of upright objects knows."""

import numpy as np
import pytest
import torch
from sampling_helpers import sample_with

from vsigd.geometry import gripper
from vsigd.geometry.transforms import plane_in_frame, transform_points
from vsigd.sampling.langevin import LangevinConfig
from vsigd.sampling.oracle import OracleEnergy
from vsigd.sampling.resting_side import side_rotations

S = 8.0  # translation scale

pytestmark = pytest.mark.usefixtures("one_torch_thread")

HALF = np.array([0.015, 0.02, 0.06])  # a box 3 x 4 x 12 cm, upright: its long axis z


def _box_cloud(half, n=1500, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, (n, 3))
    axis = rng.integers(3, size=n)
    p[np.arange(n), axis] = np.sign(p[np.arange(n), axis])
    return p * half


def _rot(axis, angle):
    import trimesh

    return trimesh.transformations.rotation_matrix(angle, axis)


def _side_grasps():
    """Grasps of the upright box, centred frame: closing across its 3 cm width at three heights,
    approaching along y, and each turned upside down too (the box looks the same)."""
    out = []
    for z in (-0.02, 0.0, 0.02):
        R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # closing x, approach +y
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.array([0, 0, z]) - R @ gripper.PINCH_CENTRE
        out += [T, _rot([1, 0, 0], np.pi) @ T]
    return np.stack(out)


class UprightOnly:
    """A stand-in for a model trained on upright objects: for a cloud that stands tall (its
    longest extent vertical), the oracle energy of the upright box's grasps; for one that does
    not, nothing good (the same energy raised by a constant)."""

    def condition(self, clouds, norms, rng, device):
        fns, raise_by = [], []
        for cloud, norm in zip(clouds, norms, strict=True):
            refs = _side_grasps()
            refs[:, :3, 3] += cloud.mean(axis=0)  # the box's centre in the cloud's frame
            fns.append(OracleEnergy([refs], S).condition([cloud], [norm], rng, device))
            extent = np.ptp(cloud, axis=0)
            raise_by.append(0.0 if extent[2] >= extent.max() - 1e-9 else 100.0)

        def energy_fn(T, sigma):
            return torch.cat([fn(T[b:b + 1], sigma) + raise_by[b] for b, fn in enumerate(fns)])
        return energy_fn


def test_side_rotations_tip_each_horizontal_axis_up_and_turn_the_plane_with_the_cloud():
    lying = transform_points(_rot([0, 1, 0], np.pi / 2), _box_cloud(HALF))  # long axis along x
    turns = side_rotations(lying, np.array([0.0, 0.0, 1.0]))
    assert turns.shape == (6, 4, 4)
    np.testing.assert_allclose(turns[0], np.eye(4))
    heights = [np.ptp(transform_points(A, lying)[:, 2]) for A in turns]
    # identity and upside down keep it 3 cm tall, the tips of the short horizontal axis make
    # it 4 cm, those of the long axis 12 cm (the axes of a sample of its faces, a degree off)
    np.testing.assert_allclose(sorted(heights), [0.03, 0.03, 0.04, 0.04, 0.12, 0.12], atol=4e-3)
    for A in turns:  # rigid, about the cloud's centre
        np.testing.assert_allclose(A[:3, :3] @ A[:3, :3].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(transform_points(A, lying).mean(0), lying.mean(0), atol=1e-12)
        normal, offset = plane_in_frame((np.array([0.0, 0, 1]), 0.015), A)
        on_plane = np.array([[0.1, 0.2, -0.015], [-0.3, 0.05, -0.015]])
        np.testing.assert_allclose(transform_points(A, on_plane) @ normal + offset, 0, atol=1e-12)


def test_a_lying_box_is_drawn_upright_and_its_grasps_come_back_in_its_frame():
    """A model that only knows the box upright gets it lying on a table: without the search
    its energy finds nothing better than anywhere, with it the grasps are the upright box's,
    tipped back onto the table."""
    tip = _rot([0, 1, 0], np.pi / 2)
    tip[:3, 3] = [0.4, -0.1, HALF[0]]  # lying along x on the table z = 0
    lying = transform_points(tip, _box_cloud(HALF))
    plane = (np.array([0.0, 0.0, 1.0]), 0.0)
    # no noise-free steps at the end: the oracle's gradient at an exact hit is not a number
    config = LangevinConfig(final_steps=0)
    grasps, scores = sample_with(UprightOnly(), [lying], 48, config, S, seed=0,
                                 support_planes=[plane], resting_side_search=True)
    # the truth in the table's frame: the upright box's grasps, tipped back either way
    truth = np.concatenate([tip @ _side_grasps(), tip @ _rot([0, 1, 0], np.pi) @ _side_grasps()])
    dt = np.linalg.norm(grasps[0][:, None, :3, 3] - truth[None, :, :3, 3], axis=-1) * 1000
    R_rel = np.swapaxes(truth[None, :, :3, :3], -1, -2) @ grasps[0][:, None, :3, :3]
    deg = np.rad2deg(np.arccos(np.clip((np.trace(R_rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    # the side found is the box's principal axes, a sample of its faces off by about 2 deg: the
    # grasps of the box upright come back that much tilted (3-4 mm at the grasp frames)
    hit = ((dt < 6) & (deg < 4)).any(axis=1)
    assert hit.mean() > 0.7, hit.mean()
    assert scores[0].max() < 50  # drawn where the model knows it, not raised by 100
    _, scores_off = sample_with(UprightOnly(), [lying], 48, config, S, seed=0,
                                support_planes=[plane])
    assert scores_off[0].min() > 50
