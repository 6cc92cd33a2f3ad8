"""Scenes of several objects on a table (vsigd.data.scene_segmentation,
GraspGenerator.generate_for_scene): instances found, grasps checked against the neighbours."""

import numpy as np
import pytest
import trimesh
from depth_helpers import T_WORLD_CAMERA, intrinsics, render, table_mesh

from vsigd.data.camera import depth_to_points
from vsigd.data.scene_segmentation import MAX_OBJECT_EXTENT_M, scene_objects, unservable
from vsigd.geometry import gripper
from vsigd.geometry.transforms import invert, transform_points
from vsigd.sampling.selection import clear_of, clear_of_scene

# two boxes 4 x 4 x 8 cm standing on the table, 3 cm apart along x
CENTRES = np.array([[-0.035, 0.0, 0.04], [0.035, 0.0, 0.04]])
SIZE = np.array([0.04, 0.04, 0.08])


def boxes():
    out = []
    for centre in CENTRES:
        box = trimesh.creation.box(SIZE)
        box.apply_translation(centre)
        out.append(box)
    return out


@pytest.fixture(scope="module")
def two_boxes():
    return render([*boxes(), table_mesh()])


def _inside(points_world, centre, tolerance=1e-3):
    return (np.abs(points_world - centre) <= SIZE / 2 + tolerance).all(axis=1)


def test_two_boxes_a_few_centimetres_apart_are_two_objects(two_boxes):
    depth, owner = two_boxes
    for instances in (None, np.where(owner <= 1, owner + 1, 0)):
        found = scene_objects(depth, intrinsics(), instances, camera_pose=T_WORLD_CAMERA)
        assert sorted(found.ids) == [1, 2] and not found.skipped
        np.testing.assert_allclose(found.table_plane[0], T_WORLD_CAMERA[2, :3], atol=1e-3)
        # each object's cloud is one box's, and holds most of what the camera sees of it
        for cloud in found.clouds:
            world = transform_points(T_WORLD_CAMERA, cloud)
            which = [_inside(world, c).all() for c in CENTRES]
            assert sum(which) == 1
            seen = ((owner == int(np.argmax(which))) & (depth > 0)).sum()
            assert len(cloud) >= 0.8 * seen


def test_the_scene_check_rejects_a_grasp_through_the_neighbour(two_boxes):
    depth, owner = two_boxes
    left = CENTRES[0]
    right_points = transform_points(T_WORLD_CAMERA, depth_to_points(
        depth, intrinsics(), mask=owner == 1))

    def side_grasp(approach_x: float):
        """The left box between the pads, the hand coming along x from the side ``approach_x``
        (+1: from the right box's side, the palm in it), closing along y."""
        z = np.array([-approach_x, 0.0, 0.0])  # gripper z: the approach direction
        x = np.array([0.0, 1.0, 0.0])
        T = np.eye(4)
        T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        T[:3, 3] = left + [0, 0, 0.02] - T[:3, :3] @ gripper.PINCH_CENTRE
        return T

    grasps = np.stack([side_grasp(-1.0), side_grasp(1.0)])
    assert clear_of(right_points, grasps).tolist() == [True, False]
    table = ([0.0, 0.0, 1.0], 0.0)
    assert clear_of_scene(grasps, table, right_points).tolist() == [True, False]
    # the same grasps lowered 5 cm put the palm's edge 2 cm into the table
    low = grasps.copy()
    low[:, 2, 3] -= 0.05
    assert not clear_of_scene(low, table, None).any()


def test_scene_grasps_clear_the_table_and_the_neighbours(tiny_grasp_ebm_ckpt, two_boxes,
                                                         one_torch_thread):
    from vsigd.grasping import GraspGenerator

    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt)
    depth, _ = two_boxes
    result = generator.generate_for_scene(depth, intrinsics(), camera_pose=T_WORLD_CAMERA,
                                          num=8, seed=0)
    assert set(result.object_ids.tolist()) <= {1, 2} and len(result.object_ids) > 0
    assert len(result.grasps_world) == len(result.object_ids) == len(result.energies)
    assert (np.diff(result.energies) >= 0).all()  # ranked across the objects
    np.testing.assert_allclose(invert(T_WORLD_CAMERA) @ result.grasps_world,
                               result.grasps_camera, atol=1e-9)
    clouds = {i: transform_points(T_WORLD_CAMERA, c)
              for i, c in zip(result.objects.ids, result.objects.clouds, strict=True)}
    for object_id in clouds:
        mine = result.grasps_world[result.object_ids == object_id]
        others = np.concatenate([c for i, c in clouds.items() if i != object_id])
        assert clear_of_scene(mine, ([0, 0, 1.0], 0.0), others, 0.005 + 1e-3).all()
        assert result.scene_rejected[object_id] == 8 - len(mine)
    # without the check the neighbours are not asked about: more grasps come back
    unchecked = generator.generate_for_scene(depth, intrinsics(), camera_pose=T_WORLD_CAMERA,
                                             num=8, seed=0, scene_check=False)
    assert len(unchecked.object_ids) == 16 and not any(unchecked.scene_rejected.values())


def test_bad_scenes_get_a_message_that_names_them(two_boxes):
    depth, owner = two_boxes
    with pytest.raises(ValueError, match="instances: 40 x 30 pixels, the depth image 80 x 60"):
        scene_objects(depth, intrinsics(), np.zeros((30, 40), np.uint8))
    with pytest.raises(ValueError, match="the mask holds no object id"):
        scene_objects(depth, intrinsics(), np.zeros_like(owner))
    with pytest.raises(ValueError, match="expected integer ids"):
        scene_objects(depth, intrinsics(), owner.astype(float))
    # no table in view: clusters need one; an instance mask with a pose takes the level plane
    alone, alone_owner = render(boxes())
    with pytest.raises(ValueError, match="the top of an object is taken for it"):
        scene_objects(alone, intrinsics(), camera_pose=T_WORLD_CAMERA)
    masked = scene_objects(alone, intrinsics(), np.where(alone_owner >= 0, alone_owner + 1, 0),
                           camera_pose=T_WORLD_CAMERA)
    assert sorted(masked.ids) == [1, 2]
    # a cluster wider than any object the model learned is named, the others still served
    wide = np.random.default_rng(0).uniform(-0.3, 0.3, (500, 3))
    assert f"wider than any object the model learned ({MAX_OBJECT_EXTENT_M} m)" in unservable(wide)
    instances = np.where(owner == 0, 1, 0) + np.where(owner == 1, 2, 0)
    instances[0, 0] = 3  # one pixel: too few points for the model
    found = scene_objects(depth, intrinsics(), instances, camera_pose=T_WORLD_CAMERA)
    assert found.ids == [1, 2] and "fewer than the 32 the model needs" in found.skipped[3]


def test_the_grasp_command_writes_grasps_per_object_of_a_scene(tiny_grasp_ebm_ckpt, two_boxes,
                                                              tmp_path, capsys):
    import json

    from PIL import Image

    from vsigd.cli import main

    depth, owner = two_boxes
    Image.fromarray(np.round(depth * 1000).astype(np.uint16)).save(tmp_path / "depth.png")
    Image.fromarray(np.where(owner <= 1, owner + 1, 0).astype(np.uint8)).save(
        tmp_path / "instances.png")
    np.save(tmp_path / "pose.npy", T_WORLD_CAMERA)
    k = intrinsics()
    common = ["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--depth", str(tmp_path / "depth.png"),
              "--intrinsics", f"{k[0, 0]},{k[1, 1]},{k[0, 2]},{k[1, 2]}",
              "--camera-pose", str(tmp_path / "pose.npy"), "--num-grasps", "4", "--scene"]
    for extra, segmentation in (([], "table plane"),
                                (["--instances", str(tmp_path / "instances.png")], "instances")):
        out = tmp_path / f"{segmentation.replace(' ', '_')}.npz"
        assert main([*common, *extra, "--out", str(out)]) == 0
        with np.load(out) as data:
            ids, grasps, points = data["object_ids"], data["grasps_world"], data["points"]
            point_ids = data["point_ids"]
            config = json.loads(str(data["config"]))
        assert len(ids) == len(grasps) and set(ids.tolist()) <= {1, 2}
        assert config["segmentation"] == segmentation
        assert set(config["scene"]["objects"]) == {"1", "2"}
        # each grasp clear of the other object's points and of the table
        world = transform_points(T_WORLD_CAMERA, points)
        for i in (1, 2):
            assert clear_of_scene(grasps[ids == i], ([0, 0, 1.0], 0.0), world[point_ids != i],
                                  0.005 + 2e-3).all()
        assert "2 objects" in capsys.readouterr().out
    # a scene with --mask is refused, naming what --scene takes instead
    assert main([*common, "--mask", str(tmp_path / "instances.png"),
                 "--out", str(tmp_path / "x.npz")]) == 1
    assert "--scene finds every object itself (or takes --instances)" in capsys.readouterr().err
