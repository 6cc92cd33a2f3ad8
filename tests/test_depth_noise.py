"""Depth-sensor noise of single views: the model's numbers, its edges and offsets, and the
places that use it (the build config, training data, the evaluate flag)."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from data_prep.config import ConfigError, fingerprint, load_config, to_container
from data_prep.views import cast, look_at, pixel_rays, render_views
from vsigd.data.camera import depth_to_points, pinhole_intrinsics, points_to_depth
from vsigd.data.depth_noise import (
    DepthNoise,
    apply_depth_noise,
    dataset_view_camera,
    edge_pixels,
    noisy_view,
    registration_offset,
)

WIDTH, HEIGHT, FOV = 200, 150, 45.0
K = pinhole_intrinsics(WIDTH, HEIGHT, FOV)
AXIAL_ONLY = DepthNoise(lateral_px=0, edge_dropout=0, dropout=0, shift_max=0, turn_max_deg=0)


@pytest.fixture(scope="module")
def box_view():
    """A ray-cast view of a 6 x 4 x 10 cm box from 25 cm: (hits (N, 3) object frame,
    T_obj_cam)."""
    mesh = trimesh.creation.box(extents=[0.06, 0.04, 0.1])
    T = look_at(np.array([0.2, 0.1, 0.1]), np.zeros(3))
    hits = cast(mesh, T, pixel_rays(WIDTH, HEIGHT, FOV))
    assert len(hits) > 1000
    return hits, T


def _nearest_mm(points, reference):
    return cKDTree(reference).query(points)[0] * 1000


def test_level_zero_returns_the_view_and_the_depth_round_trip_is_exact(box_view):
    hits, T = box_view
    rng = np.random.default_rng(0)
    view = hits[rng.choice(len(hits), 512, replace=False)].astype(np.float32)
    out = noisy_view(view, T, K, (HEIGHT, WIDTH), rng=rng, level=0.0)
    np.testing.assert_allclose(out, view, atol=1e-7)
    # the same path with noise on, all terms of the noise at zero: the view's own points
    depth = points_to_depth((view - T[:3, 3]) @ T[:3, :3], K, (HEIGHT, WIDTH))
    np.testing.assert_array_equal(apply_depth_noise(depth, rng=rng, level=0.0), depth)
    back = depth_to_points(depth, K) @ T[:3, :3].T + T[:3, 3]
    assert len(back) == len(view) and _nearest_mm(back, view).max() < 1e-3
    resampled = noisy_view(view, T, K, (HEIGHT, WIDTH), rng=rng, level=0.0, num_points=700)
    assert resampled.shape == (700, 3) and _nearest_mm(resampled, view).max() < 1e-3


def test_axial_noise_grows_with_depth_squared_as_the_model_says():
    rng = np.random.default_rng(1)
    measured = {}
    for z in (0.5, 1.0):
        plane = np.full((HEIGHT, WIDTH), z)  # fronto-parallel: lateral jitter changes nothing
        noisy = apply_depth_noise(plane, DepthNoise(), rng)
        kept = noisy > 0
        measured[z] = float(np.std(noisy[kept] - z))
        assert measured[z] == pytest.approx(DepthNoise().sigma_z(z), rel=0.03)
        assert 0.005 < 1 - kept.mean() < 0.02  # the 1% random dropout, no edges on a plane
    # the D435 model: 1.2 mm at 0.5 m, 3.9 mm at 1 m
    assert 1.0e-3 < measured[0.5] < 1.4e-3 and 3.5e-3 < measured[1.0] < 4.3e-3
    quadratic = DepthNoise(sigma_z_const=0.0)  # the z^2 term alone: 4x the std at 2x the depth
    stds = []
    for z in (0.5, 1.0):
        noisy = apply_depth_noise(np.full((HEIGHT, WIDTH), z), quadratic, rng)
        stds.append(np.std(noisy[noisy > 0] - z))
    assert stds[1] / stds[0] == pytest.approx(4.0, rel=0.05)
    twice = apply_depth_noise(np.full((HEIGHT, WIDTH), 1.0), AXIAL_ONLY, rng, level=2.0)
    assert np.std(twice - 1.0) == pytest.approx(2 * AXIAL_ONLY.sigma_z(1.0), rel=0.03)


def _step_image():
    """Two flat halves, 0.5 m (left) and 0.6 m (right): one depth step at column 100."""
    depth = np.full((HEIGHT, WIDTH), 0.5)
    depth[:, WIDTH // 2:] = 0.6
    return depth


def test_edge_dropout_removes_the_step_not_the_flat_interior():
    depth = _step_image()
    edges = edge_pixels(depth, jump=0.01)
    cols = np.flatnonzero(edges.any(axis=0))
    assert set(cols) == {WIDTH // 2 - 1, WIDTH // 2}  # the pixels either side of the step
    only_edges = DepthNoise(sigma_z_const=0, sigma_z_quad=0, lateral_px=0, edge_dropout=1.0,
                            dropout=0, shift_max=0, turn_max_deg=0)
    out = apply_depth_noise(depth, only_edges, np.random.default_rng(2))
    assert (out[:, WIDTH // 2 - 1: WIDTH // 2 + 1] == 0).all()
    interior = np.ones_like(edges)
    interior[:, WIDTH // 2 - 1: WIDTH // 2 + 1] = False
    np.testing.assert_array_equal(out[interior], depth[interior])
    # a view that keeps a random 30% of its pixels: the step is found, the interior is left
    rng = np.random.default_rng(3)
    sparse = np.where(rng.random(depth.shape) < 0.3, depth, 0.0)
    found = np.flatnonzero(edge_pixels(sparse, jump=0.01).any(axis=0))
    assert found.min() >= WIDTH // 2 - 4 and found.max() <= WIDTH // 2 + 3
    assert (WIDTH // 2 - 1) in found and (WIDTH // 2) in found


def test_edge_pixels_include_the_silhouette(box_view):
    hits, T = box_view
    depth = points_to_depth((hits - T[:3, 3]) @ T[:3, :3], K, (HEIGHT, WIDTH))
    edges = edge_pixels(depth, jump=0.01)
    outside = ~(depth > 0)
    silhouette = (depth > 0) & (np.roll(outside, 1, 0) | np.roll(outside, -1, 0)
                                | np.roll(outside, 1, 1) | np.roll(outside, -1, 1))
    assert edges[silhouette].all()
    assert 0.02 < edges[depth > 0].mean() < 0.3  # a band, not the whole view


@pytest.mark.parametrize("level", [1.0, 2.0])
def test_the_registration_offset_is_bounded_by_its_setting(box_view, level):
    noise = DepthNoise()
    rng = np.random.default_rng(4)
    offsets = np.stack([registration_offset(noise, rng, level) for _ in range(300)])
    shift = np.linalg.norm(offsets[:, :3, 3], axis=1)
    turn = np.rad2deg(np.linalg.norm(Rotation.from_matrix(offsets[:, :3, :3]).as_rotvec(),
                                     axis=1))
    assert shift.max() <= noise.shift_max * level + 1e-12
    assert turn.max() <= noise.turn_max_deg * level + 1e-9
    assert shift.max() > 0.8 * noise.shift_max * level  # the bound is reached, not far below
    # the whole view moves rigidly by no more than shift + angle x distance to the camera
    hits, T = box_view
    view = hits[:: max(1, len(hits) // 800)]
    only_offset = DepthNoise(sigma_z_const=0, sigma_z_quad=0, lateral_px=0, edge_dropout=0,
                             dropout=0)
    moved = noisy_view(view, T, K, (HEIGHT, WIDTH), only_offset, rng, level)
    reach = np.linalg.norm(view - T[:3, 3], axis=1).max()
    bound = (noise.shift_max + np.deg2rad(noise.turn_max_deg) * reach) * level
    assert _nearest_mm(moved, view).max() / 1000 <= bound + 1e-6


def test_noisy_views_are_mm_off_the_clean_ones(box_view):
    hits, T = box_view
    rng = np.random.default_rng(5)
    view = hits[rng.choice(len(hits), 1024, replace=False)]
    out = noisy_view(view, T, K, (HEIGHT, WIDTH), DepthNoise(), rng)
    assert out.shape == view.shape
    off = _nearest_mm(out, hits)
    assert 0.1 < np.median(off) < 5.0 and off.max() < 20.0
    again = noisy_view(view, T, K, (HEIGHT, WIDTH), DepthNoise(), np.random.default_rng(5))
    assert not np.allclose(again, out)  # a different draw of the same view
    with pytest.raises(ValueError, match="level"):
        noisy_view(view, T, K, (HEIGHT, WIDTH), level=-1.0)
    with pytest.raises(ValueError, match="no reading"):
        noisy_view(view, T, K, (HEIGHT, WIDTH), DepthNoise(dropout=1.0), rng)
    with pytest.raises(ValueError, match="in front of its camera"):
        noisy_view(view, T @ np.diag([-1.0, 1.0, -1.0, 1.0]), K, (HEIGHT, WIDTH), rng=rng)


def test_bad_noise_settings_are_named():
    with pytest.raises(ValueError, match="DepthNoise.dropout"):
        DepthNoise(dropout=1.5)
    with pytest.raises(ValueError, match="DepthNoise.sigma_z_quad"):
        DepthNoise(sigma_z_quad=-1e-3)
    with pytest.raises(ValueError, match="views.height, views.fov_deg"):
        dataset_view_camera("old_data", {"config": {"views": {"width": 96}}})


# --- the build: views.noise ---------------------------------------------------------------------

@pytest.mark.parametrize("overrides, names", [
    (["views.noise=-1"], ["views.noise", ">= 0", "-1"]),
    (["views.noise=loud"], ["views.noise"]),
    (["views.nosie=1"], ["views.nosie", "not a known key"]),
])
def test_bad_view_noise_settings_name_the_key(overrides, names):
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    assert all(name in str(err.value) for name in names), str(err.value)


def test_clean_views_keep_the_fingerprint_of_a_config_without_the_key():
    cfg = load_config(None)
    doc = to_container(cfg)
    del doc["views"]["noise"]
    before = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]
    assert fingerprint(cfg) == before
    assert fingerprint(load_config(None, ["views.noise=1"])) != before


def test_noisy_builds_store_noisy_views_from_the_same_cameras():
    mesh = trimesh.creation.box(extents=[0.06, 0.04, 0.1])
    small = ["views.width=96", "views.height=72", "views.points=256"]
    clean_cfg, noisy_cfg = (load_config(None, small + [f"views.noise={n}"]).views for n in (0, 1))
    clean = render_views(mesh, np.zeros(3), 0.07, clean_cfg, np.random.default_rng(0))
    noisy = render_views(mesh, np.zeros(3), 0.07, noisy_cfg, np.random.default_rng(0),
                         noise_rng=np.random.default_rng(1))
    np.testing.assert_array_equal(noisy.T_obj_cam, clean.T_obj_cam)
    assert noisy.points.shape == clean.points.shape
    _, dist, _ = trimesh.proximity.closest_point(mesh, noisy.points.reshape(-1, 3))
    assert 1e-4 < np.median(dist) < 5e-3 and dist.max() < 0.02


# --- training and evaluation ---------------------------------------------------------------------

def test_the_evaluate_flag_needs_partial_views(tmp_path, capsys):
    from vsigd import cli

    base = ["evaluate", "--ckpt", str(tmp_path / "none.ckpt"), "--data", str(tmp_path),
            "--out", str(tmp_path / "r")]
    assert cli.main(base + ["--noise", "1"]) == 1
    assert "--noise applies to single views and tables: add --partial or --table" in \
        capsys.readouterr().err
    assert cli.main(base + ["--noise", "-0.5", "--partial"]) == 1
    assert "--noise must be a level >= 0" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_evaluation_settings_name_the_noise_and_draw_it_per_object_and_view(tiny_dataset,
                                                                             tmp_path, capsys):
    from vsigd import cli
    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, split_objects
    from vsigd.evaluation.runner import plan_settings

    settings = plan_settings([128], 2, noise=1.0)
    assert [s.label for s in settings] == ["128 points", "partial view 0, noise 1",
                                           "partial view 1, noise 1"]
    assert plan_settings([128], 1)[1].label == "partial view 0"
    manifest = load_manifest(tiny_dataset)
    camera = dataset_view_camera(tiny_dataset, manifest)
    oid, shard = split_objects(manifest, "train")[0]
    obj = read_object(ShardReader(tiny_dataset).group(shard, oid), oid)
    first = settings[1].cloud(obj, camera, seed=0)
    np.testing.assert_array_equal(settings[1].cloud(obj, camera, seed=0), first)  # reruns agree
    assert not np.allclose(settings[1].cloud(obj, camera, seed=1), first)
    assert 0.05 < np.median(_nearest_mm(first, obj.partial_points[0])) < 5.0
    assert first.shape == obj.partial_points[0].shape

    ckpt = tmp_path / "model.ckpt"
    ckpt.write_bytes(b"")
    rc = cli.main(["evaluate", "--ckpt", str(ckpt), "--data", str(tiny_dataset), "--out",
                   str(tmp_path / "r"), "--partial", "--partial-views", "1", "--noise", "1",
                   "--dry-run"])
    assert rc == 0 and "partial view 0, noise 1" in capsys.readouterr().out


def _view_offsets_mm(dataset, index: int) -> float:
    """Median distance (mm) of item ``index``'s cloud to the nearest stored view it came from."""
    item = dataset[index]
    points = (item["points"].double() * item["scale"].double() + item["center"].double())
    object_id, shard = dataset.objects[index % len(dataset.objects)]
    group = dataset.reader.group(shard, object_id)
    views = group["pointcloud/partial/points"][()].astype(np.float64)
    return min(float(np.median(_nearest_mm(points.numpy(), v))) for v in views)


def test_training_with_view_noise_sees_mm_noisy_views(tiny_dataset, one_torch_thread):
    from vsigd.data.critic_data import GraspCriticDataModule
    from vsigd.data.grasp_data import GraspDataModule

    def val_set(module, level):
        data = module(root=str(tiny_dataset), cloud="partial", num_points=256, num_grasps=4,
                      view_noise=level)
        data.setup("validate")
        return data.val_set

    clean, noisy = val_set(GraspDataModule, 0.0), val_set(GraspDataModule, 1.0)
    assert _view_offsets_mm(clean, 0) < 1e-3  # the stored view itself
    offset = _view_offsets_mm(noisy, 0)
    assert 0.05 < offset < 5.0, offset
    assert _view_offsets_mm(noisy, 0) == offset  # validation items are the same every time
    assert 0.05 < _view_offsets_mm(val_set(GraspCriticDataModule, 1.0), 0) < 5.0
    with pytest.raises(ValueError, match="view_noise must be >= 0"):
        val_set(GraspDataModule, -1.0)
