"""``python -m vsigd grasp`` and vsigd.grasping.GraspGenerator on point-cloud files, and the
errors that bad input gets."""

import json

import numpy as np
import pytest

from vsigd.cli import main
from vsigd.data.shards import ShardReader, load_manifest
from vsigd.geometry.transforms import validate_transforms
from vsigd.grasping import GraspGenerator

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
    assert _grasp(tiny_grasp_ebm_ckpt, cloud_file, out, "--num", "12", "--gropt",
                  "--gripper-sdf", str(tiny_gripper_sdf_ckpt)) == 0
    with np.load(out) as data:
        grasps, energies = data["grasps"], data["energies"]
        config = json.loads(str(data["config"]))
    assert grasps.shape == (12, 4, 4) and energies.shape == (12,)
    validate_transforms(grasps, "written grasps")
    assert (np.diff(energies) >= 0).all()
    assert config["gropt"] and config["num"] == 12 and "num_levels" in config["sampler"]
    assert not list(tmp_path.glob(".*.tmp")) and not list(tmp_path.glob(".grasps*"))


def test_generator_batches_objects_and_answers_in_the_cloud_frame(tiny_grasp_ebm_ckpt, clouds):
    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt, sampler={"num_levels": 2})
    assert generator.sampler.num_levels == 2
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
        generator.generate(clouds[0], num=5, gropt=True)
    with pytest.raises(ValueError, match="unknown setting"):
        GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt, sampler={"levels": 2})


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
        (tiny_grasp_ebm_ckpt, good, ["--num", "0"], "--num must be at least 1"),
        (tiny_grasp_ebm_ckpt, good, ["--gropt"], "--gropt needs --gripper-sdf"),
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
    assert _grasp(tiny_grasp_ebm_ckpt, tmp_path / "cloud.npy", out, "--num", "4", "--mesh",
                  str(tmp_path / "object.obj")) == 0
    with np.load(out) as data:
        assert data["success"].shape == (4,) and data["success"].dtype == bool
