"""The scene simulator (vsigd.evaluation.scenes): objects dropped on a table, grasps judged with
the neighbours there, and the clearance of pick-remove-replan rounds."""

import numpy as np
import pytest
import trimesh

from vsigd.evaluation.scenes import Scene, SceneJudge, clear_table, drop_scene, render_scene
from vsigd.geometry import gripper
from vsigd.sim import GraspSimulator

BOX = (0.04, 0.04, 0.08)


def _at(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def _top_down(centre, height_above=0.0):
    """A grasp from above (gripper z = -world z), the pinch centre at ``centre`` + height."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = np.asarray(centre) + [0, 0, height_above] - T[:3, :3] @ gripper.PINCH_CENTRE
    return T


def _side(centre, from_x: float):
    """A grasp along x from the side ``from_x`` (+1: the hand comes from +x), closing along y."""
    z = np.array([-from_x, 0.0, 0.0])
    x = np.array([0.0, 1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = np.asarray(centre) - T[:3, :3] @ gripper.PINCH_CENTRE
    return T


@pytest.fixture(scope="module")
def box_by_a_wall():
    box = trimesh.creation.box(BOX)
    wall = trimesh.creation.box((0.02, 0.3, 0.15))
    # the box stands at the origin; the wall 6 cm away along +x (its near face at x = 0.05)
    return Scene([box, wall], np.stack([_at(0, 0, 0.04), _at(0.06, 0, 0.075)]), ["box", "wall"],
                 [0.1, 1.0], [1.0, 1.0])


def test_a_grasp_through_the_wall_fails_naming_it(box_by_a_wall):
    judge = SceneJudge(box_by_a_wall, GraspSimulator())
    grasps = np.stack([_side([0, 0, 0.05], from_x=1.0),  # the palm through the wall
                       _side([0, 0, 0.05], from_x=-1.0),  # from the open side
                       _top_down([0, 0, 0.0])])  # the fingertips 4 cm into the table
    verdict = judge.judge(0, grasps)
    assert verdict.reason[0] == "collision" and verdict.neighbour[0] == 1
    assert not verdict.success[0]
    assert verdict.reason[1] not in ("collision", "table_collision") and verdict.neighbour[1] == -1
    assert verdict.reason[2] == "table_collision"
    # without the wall the first grasp is the simulator's to judge
    alone = judge.judge(0, grasps[:1], present=[0])
    assert alone.reason[0] != "collision"


def test_clearance_of_a_scene_whose_grasps_are_known():
    box = trimesh.creation.box(BOX)
    scene = Scene([box, box.copy(), box.copy()],
                  np.stack([_at(x, 0, 0.04) for x in (-0.15, 0.0, 0.15)]), ["a", "b", "c"],
                  [0.1] * 3, [1.0] * 3)
    judge = SceneJudge(scene, GraspSimulator())

    def plan(depth, instances, camera, round_number):
        # a grasp from above of each box still on the table (the rendered instances agree)
        present = [i for i in range(3) if not done[i]]
        assert len(np.unique(instances[instances > 0])) == len(present) == 3 - round_number
        return np.stack([_top_down(scene.poses[i][:3, 3] + [0, 0, 0.02]) for i in present])

    done = [False] * 3
    original = judge.judge

    def judging(target, grasps, present=None, workers=1):
        verdict = original(target, grasps, present, workers)
        done[target] = done[target] or bool(verdict.success[0])
        return verdict

    judge.judge = judging
    result = clear_table(scene, judge, plan, seed=0)
    assert result.objects == 3 and result.removed == 3 and result.rate == 1.0
    assert len(result.attempts) == 3 and result.attempts_per_object == 1.0
    assert {a["object"] for a in result.attempts} == {"a", "b", "c"}


def test_dropped_objects_come_to_rest_on_the_table():
    box = trimesh.creation.box(BOX)
    cylinder = trimesh.creation.cylinder(0.03, 0.06)
    scene = drop_scene([box, cylinder, box.copy()], ["a", "b", "c"], [0.1, 0.1, 0.1],
                       [1.0, 1.0, 1.0], seed=3)
    assert len(scene.meshes) == 3
    for mesh in scene.world_meshes():
        assert mesh.bounds[0, 2] > -0.003  # on the table (or on another object), not in it
        assert mesh.bounds[0, 2] < 0.15  # not left in the air
    # the same seed, the same scene
    again = drop_scene([box, cylinder, box.copy()], ["a", "b", "c"], [0.1] * 3, [1.0] * 3, 3)
    np.testing.assert_allclose(again.poses, scene.poses, atol=1e-9)
    depth, instances = render_scene(scene, np.array([[1, 0, 0, 0], [0, -1, 0, 0],
                                                      [0, 0, -1, 0.8], [0, 0, 0, 1.0]]))
    assert set(np.unique(instances)) <= {0, 1, 2, 3} and (instances > 0).sum() > 100
    # blades 3 mm thin, dropped flat and on edge: each at rest on the table, none through it
    blade = trimesh.creation.box([0.2, 0.02, 0.003])
    for seed in range(4):
        thin = drop_scene([blade, blade.copy(), box], ["k1", "k2", "a"], [0.05, 0.05, 0.1],
                          [0.5, 0.5, 1.0], seed=seed)
        lowest = [m.bounds[0, 2] for m in thin.world_meshes()]
        assert len(lowest) >= 2 and min(lowest) > -0.003, (seed, lowest)


@pytest.mark.slow  # a minute or more: scenes dropped, planned three ways, cleared
def test_evaluate_scenes_writes_its_report(tiny_grasp_ebm_ckpt, tiny_dataset, tmp_path,
                                           one_torch_thread):
    import csv
    import json

    from vsigd.cli import main

    out = tmp_path / "scenes"
    assert main(["evaluate-scenes", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data",
                 str(tiny_dataset), "--split", "train", "--scenes", "1", "--objects", "3",
                 "--num-grasps", "4", "--judged", "2", "--noise", "0", "--no-progress",
                 "--methods", "ours,ours-no-check", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["methods"]) == {"ours", "ours-no-check"}
    for m in summary["methods"].values():
        assert 0 <= m["grasp_sr"] <= 1 and 0 <= m["neighbour_hits"] <= 1
        assert 0 <= m["clearance"] <= 1
    with open(out / "per_scene.csv") as f:
        assert len(list(csv.DictReader(f))) == 2
    assert (out / "index.html").is_file() and (out / "per_attempt.csv").is_file()
    assert main(["evaluate-scenes", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data",
                 str(tiny_dataset), "--objects", "5,2", "--out", str(out)]) == 1
