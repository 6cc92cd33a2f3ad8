"""The tabletop evaluation (vsigd.evaluation.tabletop, ``evaluate --table``): objects resting
on a table in stable poses, seen by a camera above it, grasps judged with the table there."""

import csv
import json

import numpy as np
import pytest
import trimesh

from vsigd import cli
from vsigd.data.camera import depth_to_points
from vsigd.data.segmentation import table_top_object
from vsigd.evaluation.tabletop import (
    DISTANCE_M,
    ELEVATION_DEG,
    camera_above,
    stable_pose,
    table_collisions,
    table_view,
)
from vsigd.geometry import gripper
from vsigd.geometry.transforms import transform_points

EXTENTS = np.array([0.02, 0.04, 0.08])


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box(EXTENTS)


def test_a_box_rests_on_a_face_over_the_origin(box):
    for seed in range(5):
        pose = stable_pose(box, np.random.default_rng(seed))
        resting = box.copy()
        resting.apply_transform(pose)
        low, high = resting.bounds
        assert abs(low[2]) < 1e-9  # on the table
        # a face down: its height is one of the box's extents, and it stands over the origin
        assert np.isclose(high[2] - low[2], EXTENTS, atol=1e-6).any()
        np.testing.assert_allclose((low + high)[:2] / 2, 0.0, atol=1e-6)


def test_the_camera_looks_at_the_object_from_above():
    target = np.array([0.0, 0.0, 0.03])
    for seed in range(5):
        T = camera_above(target, np.random.default_rng(seed))
        eye = T[:3, 3]
        distance = np.linalg.norm(eye - target)
        elevation = np.degrees(np.arcsin((eye - target)[2] / distance))
        assert DISTANCE_M[0] <= distance <= DISTANCE_M[1]
        assert ELEVATION_DEG[0] - 1e-9 <= elevation <= ELEVATION_DEG[1] + 1e-9
        np.testing.assert_allclose(T[:3, 2], (target - eye) / distance, atol=1e-9)  # z forward


def test_the_depth_pipeline_finds_the_object_on_the_table(box):
    view = table_view(box, seed=0, object_id="box")
    assert view.object_pixels > 200  # a 640 x 480 camera 0.6 m away sees it well
    found, (normal, offset) = table_top_object(depth_to_points(view.depth, view.K),
                                               view.T_world_camera)
    world = transform_points(view.T_world_camera, found)
    resting = box.copy()
    resting.apply_transform(view.T_world_obj)
    assert (world >= resting.bounds[0] - 2e-3).all() and (world <= resting.bounds[1] + 2e-3).all()
    # the same scene from the same seed; another view number is another scene
    again = table_view(box, seed=0, object_id="box")
    np.testing.assert_array_equal(again.depth, view.depth)
    assert not np.array_equal(table_view(box, seed=0, object_id="box", view=1).depth, view.depth)


def test_a_hand_into_the_table_is_a_collision():
    # from above (gripper z = -world z), the fingertips 5 mm into the table or 0.5 mm above it
    tip = gripper.FINGERTIP_Z
    grasps = np.tile(np.eye(4), (2, 1, 1))
    grasps[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
    grasps[:, 2, 3] = [tip - 0.005, tip + 0.0005]
    assert table_collisions(grasps).tolist() == [True, False]


def test_evaluate_on_a_table_counts_every_object(tiny_grasp_ebm_ckpt, tiny_dataset, tmp_path):
    out = tmp_path / "table"
    assert cli.main(["evaluate", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data", str(tiny_dataset),
                     "--split", "train", "--limit", "2", "--num-grasps", "4",
                     "--num-points", "none", "--table", "--oracle", "--render-objects", "0",
                     "--no-progress", "--out", str(out)]) == 0
    with open(out / "per_object.csv") as f:
        rows = list(csv.DictReader(f))
    table = [r for r in rows if r["setting"] == "table"]
    # two objects x (ours, oracle, the label replay on the table)
    assert len(table) == 2 * 3 and {r["label"] for r in table} == {"on a table, view 0"}
    for r in table:
        assert 0.0 <= float(r["sr"]) <= 1.0  # counted, with or without grasps
        assert (int(r["num_grasps"]) == 0) == bool(r["no_grasp"])
    summary = json.loads((out / "summary.json").read_text())
    groups = [g for g in summary["groups"] if g["setting"] == "table"]
    assert all(g["objects"] == 2 and "objects_without_grasps" in g for g in groups)
