"""The shape model's own data: a shapes-only build (no grasps) and the stretch augmentation."""

import numpy as np
import pytest
import trimesh

TINY = "configs/data/tiny.yaml"


@pytest.fixture(scope="module")
def shapes_only_root(tmp_path_factory):
    """Three procedural objects and two of pybullet_data's random ones, built without grasps."""
    from data_prep.cli import main

    out = tmp_path_factory.mktemp("shapes_only") / "shapes"
    rc = main(["build", "--config", TINY, "--out", str(out), "--no-progress",
               "grasps.num_candidates=0", "source.families=[box,mug,torus]",
               "source.mesh_dirs=[{path: '${pybullet_data:}/random_urdfs', "
               "pattern: '*/[0-9][0-9][0-9].obj', category: random_blob, scale: 0.015, "
               "skip: 200, limit: 2}]", "splits.val=0.0", "splits.test=0.0"])
    assert rc == 0
    return out


def test_a_shapes_only_build_holds_every_object_without_grasps(shapes_only_root):
    from data_prep.pipeline import SHAPES_ONLY
    from vsigd.data.schema import validate_shard
    from vsigd.data.shards import ShardReader, load_manifest

    manifest = load_manifest(shapes_only_root)
    records = manifest["objects"]
    assert sorted(records) == ["box_000", "mug_000", "random_blob_200", "random_blob_201",
                               "torus_000"]  # skip 200: the random objects after synthetic.yaml's
    assert all(r["status"] == "ok" and r["split"] == "train" for r in records.values())
    reader = ShardReader(shapes_only_root)
    for object_id, record in records.items():
        group = reader.group(record["shard"], object_id)
        assert group["grasps/transforms"].shape == (0, 4, 4)
        assert group["grasps"].attrs["label_source"] == SHAPES_ONLY
        assert group["pointcloud/partial/points"].shape[0] >= 8
        assert (group["sdf/values"][()] < 0).any()  # the SDF has an inside
    for shard in {r["shard"] for r in records.values()}:
        problems = validate_shard(shapes_only_root / "shards" / shard)
        assert problems and not any(problems.values())


def test_shape_training_takes_it_and_grasp_training_refuses_it(tiny_dataset, shapes_only_root):
    from vsigd.data.grasp_data import GraspDataModule
    from vsigd.data.shape_data import ShapeDataModule

    shapes = ShapeDataModule(root=str(tiny_dataset), num_points=256,
                             extra_train_roots=[str(shapes_only_root)], stretch=0.15)
    shapes.setup("fit")
    extra = shapes.train_set.datasets[1]
    assert len(extra.objects) == 5
    item = extra[0]
    assert item["points"].shape == (256, 3) and item["sdf"].isfinite().all()
    grasps = GraspDataModule(root=str(shapes_only_root), num_points=256)
    with pytest.raises(ValueError, match="no objects with successful grasps"):
        grasps.setup("fit")


def test_a_stretched_box_keeps_its_signs_and_bounds_its_distances():
    """A box stretched along the axes is a box: its exact SDF checks the approximate one."""
    from vsigd.data.shape_data import stretched

    extents, factors = np.array([0.06, 0.04, 0.10]), np.array([1.15, 0.88, 1.05])
    box = trimesh.creation.box(extents=extents)
    rng = np.random.default_rng(0)
    queries = rng.uniform(-0.08, 0.08, (2000, 3))
    sdf = -trimesh.proximity.signed_distance(box, queries)  # trimesh: positive inside
    _, moved, approx = stretched(queries[:5], queries, sdf, np.zeros(3), factors)
    exact = -trimesh.proximity.signed_distance(trimesh.creation.box(extents=extents * factors),
                                               moved)
    far = np.abs(exact) > 1e-4
    assert (np.sign(approx[far]) == np.sign(exact[far])).all()
    ratio = approx[far] / exact[far]
    assert ratio.min() > factors.min() / factors.max() - 1e-6
    assert ratio.max() < factors.max() / factors.min() + 1e-6
    near = far & (np.abs(exact) < 0.005)  # within 5 mm of the surface: off by a fraction
    assert (np.abs(approx[near] - exact[near]) < 0.2 * np.abs(exact[near])).all()


def test_stretch_out_of_range_is_named(tiny_dataset):
    from vsigd.data.shape_data import ShapeSDFDataset

    with pytest.raises(ValueError, match="stretch=1.5"):
        ShapeSDFDataset(tiny_dataset, "train", stretch=1.5)
