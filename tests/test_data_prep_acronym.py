"""The ACRONYM source on the two real objects in ../shared/data/acronym (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import trimesh

from data_prep.cli import main
from data_prep.config import load_config
from data_prep.sources import list_objects, load_object
from vsigd.data.manifest import load_manifest, object_ids, open_object

CONFIG = str(Path(__file__).resolve().parents[1] / "configs" / "data" / "acronym.yaml")
SMALL = ["sdf.near_coarse=2000", "sdf.near_fine=2000", "sdf.uniform=1000",
         "sdf.surface_samples=50000", "pointcloud.full_points=4096", "views.points=256",
         "views.width=80", "views.height=60"]


def _cfg(root, *extra):
    return load_config(CONFIG, [f"source.root={root}", *SMALL, *extra])


def test_lists_categories_and_filters(acronym_root):
    specs = list_objects(_cfg(acronym_root))
    assert [s.category for s in specs] == ["Mug", "Table"]
    assert [s.category for s in list_objects(_cfg(acronym_root, "source.categories=[Table]"))] \
        == ["Table"]
    assert len(list_objects(_cfg(acronym_root, "source.limit=1"))) == 1


def test_loads_scaled_mesh_grasps_labels_and_physics(acronym_root, acronym_grasp_files):
    cfg = _cfg(acronym_root)
    for spec, path in zip(list_objects(cfg), acronym_grasp_files, strict=True):
        raw = load_object(spec, cfg)
        with h5py.File(path, "r") as f:
            scale = f["object/scale"][()]
            assert np.allclose(raw.T_obj_grasp, f["grasps/transforms"][()])
            labels = f["grasps/qualities/flex/object_in_gripper"][()]
            assert np.array_equal(raw.success, labels == 1)
            assert raw.mass == f["object/mass"][()] and raw.friction == f["object/friction"][()]
            assert np.array_equal(raw.com, f["object/com"][()])
            mesh_file = acronym_root / f["object/file"][()].decode()
        unscaled = trimesh.load(mesh_file, force="mesh")
        assert np.allclose(raw.mesh.bounds, unscaled.bounds * scale)
        assert len(raw.T_obj_grasp) == 2000 and raw.label_source == "flex"


def test_build_keeps_all_2000_grasps_and_their_labels(acronym_root, acronym_grasp_files,
                                                       tmp_path):
    out = tmp_path / "acronym"
    assert main(["build", "--config", CONFIG, "--out", str(out),
                 "--no-progress", f"source.root={acronym_root}", *SMALL]) == 0
    manifest = load_manifest(out)
    assert len(object_ids(manifest)) == 2
    for oid, path in zip(object_ids(manifest), acronym_grasp_files, strict=True):
        with h5py.File(path, "r") as f:
            labels = f["grasps/qualities/flex/object_in_gripper"][()]
            transforms = f["grasps/transforms"][()]
            mass, com = f["object/mass"][()], f["object/com"][()]
        with open_object(out, oid, manifest) as obj:
            assert obj["grasps"].attrs["label_source"] == "flex"
            assert np.array_equal(obj["grasps/success"][()], labels.astype(np.uint8))
            assert np.allclose(obj["grasps/transforms"][()], transforms, atol=1e-6)
            assert obj["physics/mass"][()] == mass and np.array_equal(obj["physics/com"][()], com)
            assert obj["grasps/view_mask"].shape == (8, 2000)
            assert obj["grasps/view_mask"][()].any(axis=0).mean() > 0.5
        rec = manifest["objects"][oid]
        assert rec["counts"]["grasps"] == 2000
        assert rec["counts"]["successes"] == int(labels.sum())
    assert main(["inspect", str(out)]) == 0


SUBSET_CONFIG = str(Path(__file__).resolve().parents[1] / "configs" / "data" /
                    "acronym_subset.yaml")


def test_a_slice_of_the_subset_splits_by_object(tmp_path, acronym_subset_root):
    """Four Bowl files, two shapes at two scales each: every file keeps its 2000 FleX labels
    and the two scales of one shape land in one split."""
    out = tmp_path / "slice"
    assert main(["build", "--config", SUBSET_CONFIG, "--out", str(out), "--no-progress",
                 f"source.root={acronym_subset_root}", "source.categories=[Bowl]", "source.limit=4",
                 "splits.val=0.0", "splits.test=0.5", *SMALL]) == 0
    manifest = load_manifest(out)
    ids = object_ids(manifest)
    assert len(ids) == 4
    by_shape = {}
    for oid in ids:
        rec = manifest["objects"][oid]
        assert rec["counts"]["grasps"] == 2000
        by_shape.setdefault(oid.split("_")[1], set()).add(rec["split"])
    assert len(by_shape) == 2 and all(len(s) == 1 for s in by_shape.values())
    assert {next(iter(s)) for s in by_shape.values()} == {"train", "test"}
