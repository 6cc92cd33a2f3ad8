"""``python -m vsigd grasp`` and vsigd.grasping.GraspGenerator on point-cloud files and depth
images, and the errors that bad input gets."""

import json
import warnings

import numpy as np
import pytest
from depth_helpers import T_WORLD_CAMERA, box_distance, box_mesh, intrinsics, render, table_mesh

from vsigd.cli import main
from vsigd.data.shards import ShardReader, load_manifest
from vsigd.geometry.transforms import transform_points, validate_transforms
from vsigd.grasping import DepthGrasps, FrameWarning, GraspGenerator

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def clouds(tiny_dataset):
    manifest = load_manifest(tiny_dataset)
    reader = ShardReader(tiny_dataset)
    objects = [(o, r["shard"]) for o, r in sorted(manifest["objects"].items())
               if r["status"] == "ok"][:2]
    return [reader.group(s, o)["pointcloud/full/points"][()][:512].astype(np.float64)
            for o, s in objects]


def _grasp(ckpt, cloud_file, out, *extra):
    return main(["grasp", "--ckpt", str(ckpt), "--pointcloud", str(cloud_file), "--out", str(out),
                 *extra])


def test_grasp_command_writes_grasps_energies_and_config(tiny_grasp_ebm_ckpt,
                                                         tiny_gripper_sdf_ckpt, clouds, tmp_path):
    cloud_file = tmp_path / "cloud.npy"
    np.save(cloud_file, clouds[0])
    out = tmp_path / "grasps.npz"
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, out, "--num-grasps", "12", "--gropt",
                  "--gripper-sdf", str(tiny_gripper_sdf_ckpt)) == 0
    with np.load(out) as data:
        grasps, energies = data["grasps"], data["energies"]
        config = json.loads(str(data["config"]))
    assert grasps.shape == (12, 4, 4) and energies.shape == (12,)
    validate_transforms(grasps, "written grasps")
    assert (np.diff(energies) >= 0).all()
    assert config["gropt"] and config["num_grasps"] == 12
    assert config["settings"]["gropt"]["enabled"] and "num_levels" in config["settings"]["sampler"]
    assert not list(tmp_path.glob(".*.tmp")) and not list(tmp_path.glob(".grasps*"))
    # the resolved command line beside it, which --config takes back
    resolved = tmp_path / "grasps.config.yaml"
    assert "num_grasps: 12" in resolved.read_text()
    again = tmp_path / "again.npz"
    assert main(["grasp", "--config", str(resolved), "--out", str(again)]) == 0
    with np.load(out) as a, np.load(again) as b:
        np.testing.assert_array_equal(a["grasps"], b["grasps"])


def test_grasp_command_takes_the_selection_its_refill_and_sampler_settings(tiny_grasp_ebm_ckpt,
                                                                          clouds, tmp_path):
    cloud_file = tmp_path / "cloud.npy"
    np.save(cloud_file, clouds[0])
    out = tmp_path / "grasps.npz"
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, out, "--num-grasps", "6",
                  "selection.oversample=2", "selection.max_oversample=4",
                  "sampler.prune_sigma=0.16", "sampler.prune_keep=0.5") == 0
    with np.load(out) as data:
        assert data["grasps"].shape == (6, 4, 4)
        settings = json.loads(str(data["config"]))["settings"]
    assert settings["selection"]["oversample"] == 2
    assert settings["selection"]["max_oversample"] == 4
    assert settings["sampler"]["prune_sigma"] == 0.16 and settings["sampler"]["prune_keep"] == 0.5


def test_grasp_command_checks_a_collision_cloud(tiny_grasp_ebm_ckpt, clouds, tmp_path, capsys):
    """--collision-cloud is what the selection checks: the object's own points again, with
    far-away scene points beside them, select the very grasps of a run without it; a bad one
    is named."""
    cloud_file, scene_file = tmp_path / "cloud.npy", tmp_path / "scene.npy"
    np.save(cloud_file, clouds[0])
    np.save(scene_file, np.concatenate([clouds[0], clouds[1] + [2.0, 0.0, 0.0]]))
    plain, checked = tmp_path / "plain.npz", tmp_path / "checked.npz"
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, plain, "--num-grasps", "6",
                  "selection.oversample=4") == 0
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, checked, "--num-grasps", "6",
                  "selection.oversample=4", "--collision-cloud", str(scene_file)) == 0
    with np.load(plain) as a, np.load(checked) as b:
        np.testing.assert_array_equal(a["grasps"], b["grasps"])
        assert json.loads(str(b["config"]))["collision_cloud"] == str(scene_file)
    bad = clouds[0].copy()
    bad[5] = np.nan
    np.save(tmp_path / "bad.npy", bad)
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, tmp_path / "g.npz",
                  "--collision-cloud", str(tmp_path / "bad.npy")) == 1
    assert "collision points: 1 of 512 points are NaN" in capsys.readouterr().err


def test_grasp_command_mirrors_the_far_side_of_a_view(tiny_grasp_ebm_ckpt, clouds, tmp_path):
    """--viewpoint: the grasps the mirror check keeps come first, by the check the sampler
    ran; --no-mirror returns the very grasps of a run without a viewpoint."""
    from vsigd.sampling.selection import far_side, feasible

    camera = clouds[0].mean(axis=0) + [0.0, 0.0, 0.5]
    view = clouds[0][clouds[0][:, 2] > np.median(clouds[0][:, 2])]  # the half facing it
    cloud_file = tmp_path / "view.npy"
    np.save(cloud_file, view)
    runs = {"plain": [], "mirror": ["--viewpoint", ",".join(map(str, camera))],
            "off": ["--viewpoint", ",".join(map(str, camera)), "--no-mirror"]}
    out = {}
    for name, extra in runs.items():
        assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, tmp_path / f"{name}.npz",
                      "--num-grasps", "8", "selection.oversample=4",
                      "selection.view_oversample=null", *extra) == 0
        with np.load(tmp_path / f"{name}.npz") as data:
            out[name] = (data["grasps"], json.loads(str(data["config"])))
    grasps, config = out["mirror"]
    np.testing.assert_allclose(config["viewpoint"], camera)
    selection = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt).settings.selection
    assert config["settings"]["selection"]["mirror_tolerance"] == 0.01
    ok = feasible(view, grasps, selection, far_side(view, camera, selection))
    assert (np.diff(ok.astype(int)) <= 0).all()  # the kept ones first
    np.testing.assert_array_equal(out["off"][0], out["plain"][0])
    assert config["mirror"] and not out["off"][1]["mirror"]


def test_generator_batches_objects_and_answers_in_the_cloud_frame(tiny_grasp_ebm_ckpt, clouds):
    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt,
                                               overrides={"sampler.num_levels": 2})
    assert generator.settings.sampler.num_levels == 2
    grasps, energies = generator.generate(clouds[0], num=5, seed=3)
    assert grasps.shape == (5, 4, 4) and energies.shape == (5,)
    both, both_energies = generator.generate(clouds, num=5, seed=3)
    assert both.shape == (2, 5, 4, 4) and both_energies.shape == (2, 5)
    # the same cloud 1 m away gets the same grasps, 1 m away: grasps live in the cloud's frame
    offset = np.array([1.0, -0.5, 0.25])
    moved, moved_energies = generator.generate(clouds[0] + offset, num=5, seed=3)
    np.testing.assert_allclose(moved[:, :3, 3], grasps[:, :3, 3] + offset, atol=1e-4)
    np.testing.assert_allclose(moved[:, :3, :3], grasps[:, :3, :3], atol=1e-5)
    np.testing.assert_allclose(moved_energies, energies, rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match="gripper SDF"):
        generator.generate(clouds[0], num=5,
                           settings=generator.settings.override({"gropt.enabled": True}))
    with pytest.raises(ValueError, match="unknown setting"):
        GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt, overrides={"sampler.levels": 2})


def test_bad_input_gets_an_error_that_names_it(tiny_grasp_ebm_ckpt, tiny_shape_vae_ckpt, clouds,
                                               tmp_path, capsys):
    out = tmp_path / "g.npz"
    good = tmp_path / "good.npy"
    np.save(good, clouds[0])
    nan = clouds[0].copy()
    nan[3] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    np.save(tmp_path / "few.npy", clouds[0][:10])
    np.save(tmp_path / "huge.npy", clouds[0] * 1000)  # millimetres: ~100 m wide in metres
    cases = [
        (tiny_grasp_ebm_ckpt, tmp_path / "nan.npy", [], "NaN"),
        (tiny_grasp_ebm_ckpt, tmp_path / "few.npy", [], "10 points"),
        (tiny_grasp_ebm_ckpt, tmp_path / "huge.npy", [], "millimetres"),
        (tiny_grasp_ebm_ckpt, tmp_path / "missing.npy", [], "does not exist"),
        (tiny_shape_vae_ckpt, good, [], "'grasp_ebm' checkpoint is needed"),
        (tiny_grasp_ebm_ckpt, good, ["--num-grasps", "0"], "--num-grasps must be at least 1"),
        (tiny_grasp_ebm_ckpt, good, ["--gropt"], "--gropt needs --gripper-sdf"),
        (tiny_grasp_ebm_ckpt, good, ["selection.oversample=4", "selection.max_oversample=2"],
         "max_oversample must be an integer of at least oversample (4)"),
        (tiny_grasp_ebm_ckpt, good, ["--viewpoint", "0,0,nan"], "viewpoint: expected the "
         "camera centre as 3 finite numbers"),
        (tiny_grasp_ebm_ckpt, good, ["sampler.prune_sigm=0.16"], "prune_sigm"),  # a typo
        # an earlier release's syntax names the form that replaced it
        (tiny_grasp_ebm_ckpt, good, ["--sampler", "prune_sigma=0.16,prune_keep=0.5"],
         "write sampler.prune_sigma=0.16 sampler.prune_keep=0.5"),
        (tiny_grasp_ebm_ckpt, good, ["--oversample", "4"], "write selection.oversample=N"),
        (tiny_grasp_ebm_ckpt, good, ["--num", "4"], "write --num-grasps N"),
    ]
    for ckpt, cloud, extra, message in cases:
        assert _grasp(ckpt, cloud, out, *extra) == 1, message
        assert message in capsys.readouterr().err
    assert not out.exists()


def test_mesh_gets_simulated_success(tiny_grasp_ebm_ckpt, tiny_dataset, clouds, tmp_path):
    # the project's own simulator: a broken import (pybullet) fails this test, it never skips
    from vsigd.sim import GraspSimulator  # noqa: F401

    manifest = load_manifest(tiny_dataset)
    object_id, rec = sorted(manifest["objects"].items())[0]
    group = ShardReader(tiny_dataset).group(rec["shard"], object_id)
    import trimesh

    mesh = trimesh.Trimesh(group["mesh/vertices"][()], group["mesh/faces"][()])
    mesh.export(tmp_path / "object.obj")
    np.save(tmp_path / "cloud.npy", group["pointcloud/full/points"][()][:512])
    out = tmp_path / "grasps.npz"
    page, picture = tmp_path / "grasps.html", tmp_path / "grasps.png"
    assert _grasp(tiny_grasp_ebm_ckpt, tmp_path / "cloud.npy", out, "--num-grasps", "4", "--mesh",
                  str(tmp_path / "object.obj"), "--view", str(page),
                  "--render", str(picture)) == 0
    with np.load(out) as data:
        assert data["success"].shape == (4,) and data["success"].dtype == bool
        assert data["reason"].shape == (4,)
        success = data["success"].tolist()
    # the page and the picture show the grasps, coloured by their simulated outcome
    text = page.read_text()
    held = sum(success)
    assert "grasps.npz: 4 grasps" in text and "cloud (512 points)" in text
    assert (f"held ({held})" in text) == (held > 0) and (f"lost ({4 - held})" in text) == (held < 4)
    assert picture.stat().st_size > 10_000


# --- depth images -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def depth_scene():
    """A ray-cast depth image (metres) of a box on a table, and the box's pixels."""
    depth, owner = render([box_mesh(), table_mesh()])
    return depth, owner == 0


def _intrinsics_text(k=None):
    k = intrinsics() if k is None else k
    return f"{k[0, 0]},{k[1, 1]},{k[0, 2]},{k[1, 2]}"


def _save_png(path, array):
    from PIL import Image

    Image.fromarray(array).save(path)
    return str(path)


def test_depth_command_writes_camera_and_world_grasps(tiny_grasp_ebm_ckpt, depth_scene, tmp_path):
    depth, _ = depth_scene
    png = _save_png(tmp_path / "depth.png", np.round(depth * 1000).astype(np.uint16))
    np.save(tmp_path / "pose.npy", T_WORLD_CAMERA)
    out = tmp_path / "grasps.npz"
    assert main(["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--depth", png, "--intrinsics",
                 _intrinsics_text(), "--camera-pose", str(tmp_path / "pose.npy"),
                 "--num-grasps", "4", "--out", str(out)]) == 0
    with np.load(out) as data:
        grasps, world, points = data["grasps"], data["grasps_world"], data["points"]
        config = json.loads(str(data["config"]))
        assert data["energies"].shape == (4,)
    validate_transforms(grasps, "camera-frame grasps")
    np.testing.assert_allclose(world, T_WORLD_CAMERA @ grasps, atol=1e-6)
    # the segmented object: the box (the 16-bit PNG's millimetres move points < 1.5 mm)
    assert len(points) > 100 and box_distance(transform_points(T_WORLD_CAMERA, points)).max() \
        < 1.5e-3
    assert config["depth_scale"] == 0.001 and config["depth_scale_auto"]
    assert config["segmentation"] == "table plane" and config["frame"] == "world"
    assert config["pointcloud"] is None and config["depth"] == png
    np.testing.assert_allclose(config["T_world_camera"], T_WORLD_CAMERA)
    # the fitted table (world z = 0, camera frame) the grasps were kept above
    assert config["table_filter"] and config["table_dropped"] >= 0
    np.testing.assert_allclose(config["table_plane"]["normal"], T_WORLD_CAMERA[2, :3], atol=0.02)
    np.testing.assert_allclose(config["table_plane"]["offset"], T_WORLD_CAMERA[2, 3], atol=2e-3)


def test_generate_from_depth_answers_in_the_camera_and_the_world_frame(tiny_grasp_ebm_ckpt,
                                                                       depth_scene):
    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt)
    depth, on_box = depth_scene
    # the table filter (tests/test_camera.py) off: these are the sampler's grasps as they come
    result = generator.generate_from_depth(depth, intrinsics(), mask=on_box,
                                           camera_pose=T_WORLD_CAMERA, num=5, seed=2,
                                           table_clearance=False)
    assert isinstance(result, DepthGrasps) and result.grasps_camera.shape == (5, 4, 4)
    assert len(result.points_camera) == on_box.sum()
    np.testing.assert_allclose(result.grasps_world, T_WORLD_CAMERA @ result.grasps_camera,
                               atol=1e-6)
    # the grasps are those of the world-frame cloud, where a rotate: z model needs them
    direct, energies = generator.generate(transform_points(T_WORLD_CAMERA, result.points_camera),
                                          num=5, seed=2)
    np.testing.assert_allclose(result.grasps_world, direct, atol=1e-6)
    np.testing.assert_allclose(result.energies, energies, atol=1e-6)
    # without a pose: sampled in the camera frame; the tiny model was trained with any rotation
    assert generator.training_rotation == "so3"
    with warnings.catch_warnings():
        warnings.simplefilter("error", FrameWarning)
        plain = generator.generate_from_depth(depth, intrinsics(), mask=on_box, num=5, seed=2)
    assert plain.grasps_world is None
    camera_direct, _ = generator.generate(result.points_camera, num=5, seed=2)
    np.testing.assert_allclose(plain.grasps_camera, camera_direct, atol=1e-6)
    generator.training_rotation = "z"
    with pytest.warns(FrameWarning, match="give the camera pose"):
        generator.generate_from_depth(depth, intrinsics(), mask=on_box, num=5, seed=2)


def test_depth_command_without_a_pose_warns_a_rotate_z_model(tiny_grasp_ebm_ckpt, depth_scene,
                                                             tmp_path, capsys, monkeypatch):
    import vsigd.tasks.checkpoints

    monkeypatch.setattr(vsigd.tasks.checkpoints, "training_rotation", lambda path: "z")
    depth, on_box = depth_scene
    np.save(tmp_path / "depth.npy", depth.astype(np.float32))
    np.save(tmp_path / "mask.npy", on_box)
    out = tmp_path / "grasps.npz"
    assert main(["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--depth",
                 str(tmp_path / "depth.npy"), "--mask", str(tmp_path / "mask.npy"),
                 "--intrinsics", _intrinsics_text(), "--num-grasps", "3", "--out", str(out)]) == 0
    assert "warning: the model was trained on objects turned about a vertical z only" \
        in capsys.readouterr().err
    with np.load(out) as data:
        assert data["grasps"].shape == (3, 4, 4) and "grasps_world" not in data
        assert len(data["points"]) == on_box.sum()
        config = json.loads(str(data["config"]))
    assert config["depth_scale"] == 1.0 and config["frame"] == "camera"
    assert config["segmentation"] == "mask"
    assert config["table_plane"] is None and config["table_dropped"] == 0  # mask, no pose


def test_bad_depth_input_gets_an_error_that_names_it(tiny_grasp_ebm_ckpt, depth_scene, clouds,
                                                     tmp_path, capsys):
    depth, on_box = depth_scene
    png = _save_png(tmp_path / "depth.png", np.round(depth * 1000).astype(np.uint16))
    np.save(tmp_path / "cloud.npy", clouds[0])
    small = _save_png(tmp_path / "small.png", np.full((30, 40), 255, np.uint8))
    empty = _save_png(tmp_path / "empty.png", np.where(depth > 0, 0, 255).astype(np.uint8))
    sheared = T_WORLD_CAMERA.copy()
    sheared[0, 1] += 0.2
    np.save(tmp_path / "sheared.npy", sheared)
    k = _intrinsics_text()
    out = tmp_path / "g.npz"
    cases = [
        (["--pointcloud", str(tmp_path / "cloud.npy"), "--depth", png, "--intrinsics", k],
         "give one of --pointcloud and --depth, not both"),
        ([], "give the object as --pointcloud <cloud file>, or as --depth"),
        (["--depth", png], "--depth needs --intrinsics"),
        (["--pointcloud", str(tmp_path / "cloud.npy"), "--mask", small],
         "--mask apply to --depth only"),
        (["--depth", png, "--intrinsics", k, "--camera-pose", str(tmp_path / "sheared.npy")],
         "are not rigid"),
        (["--depth", png, "--intrinsics", "60,60,320,240"],
         "intrinsics do not fit the 80 x 60 depth image"),
        (["--depth", png, "--intrinsics", k, "--mask", small],
         "mask: 40 x 30 pixels, the depth image 80 x 60"),
        (["--depth", png, "--intrinsics", k, "--mask", empty], "no valid pixel inside the mask"),
        (["--depth", png, "--intrinsics", k, "--depth-scale", "1"], "plainly in millimetres"),
        (["--depth", png, "--intrinsics", k, "--crop", "5,5,5,6,6,6"],
         "no point of the depth image lies inside the box"),
        (["--depth", png, "--intrinsics", k, "--crop", "1,2,3"], "expected 6 finite numbers"),
    ]
    for extra, message in cases:
        assert main(["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--out", str(out),
                     *extra]) == 1, message
        assert message in capsys.readouterr().err, message
    assert not out.exists()
