"""The tiny dataset (built once per session by data_prep itself): its contents meet the
contract, and the geometry in it is right."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import trimesh

from data_prep.cli import main
from vsigd.data.manifest import ManifestError, load_manifest, object_ids, open_object, shard_path
from vsigd.data.schema import SCHEMA
from vsigd.geometry import gripper
from vsigd.geometry.transforms import validate_transforms


def _mesh(obj) -> trimesh.Trimesh:
    return trimesh.Trimesh(obj["mesh/vertices"][()], obj["mesh/faces"][()], process=False)


@pytest.fixture(scope="module")
def manifest(tiny_dataset):
    return load_manifest(tiny_dataset)


def test_inspect_passes_and_reports_every_split(tiny_dataset, capsys):
    assert main(["inspect", str(tiny_dataset)]) == 0
    out = capsys.readouterr().out
    for split in ("train", "val", "test"):
        assert f"{split}" in out
    assert "valid: every shard" in out


def test_manifest_lists_objects_splits_and_checksums(tiny_dataset, manifest):
    assert manifest["schema_version"] == 1
    assert manifest["config"]["source"]["kind"] == "synthetic"
    ok = object_ids(manifest)
    assert len(ok) == len(manifest["objects"]) == 10  # 9 families + the bunny scan
    assert {manifest["objects"][o]["split"] for o in ok} == {"train", "val", "test"}
    assert {manifest["objects"][o]["category"] for o in ok} >= {"mug", "bowl", "bunny"}
    for oid in ok:
        rec = manifest["objects"][oid]
        assert rec["status"] == "ok" and rec["reason"] is None
        assert oid in manifest["shards"][rec["shard"]]["objects"]
        assert rec["counts"]["grasps"] == 16 and rec["counts"]["views"] == 8
        assert rec["counts"]["successes"] >= 1
    assert json.loads((tiny_dataset / "failures.json").read_text()) == {}
    assert (tiny_dataset / "config.yaml").read_text().startswith("seed: 0")
    assert not list((tiny_dataset / "staging").iterdir())  # nothing left half-done


def test_every_object_has_the_contract_datasets(tiny_dataset, manifest):
    for oid in object_ids(manifest):
        with open_object(tiny_dataset, oid, manifest) as obj:
            for name, (dtype, _) in SCHEMA.items():
                assert obj[name].dtype == np.dtype(dtype), name
            assert obj.attrs["category"] == manifest["objects"][oid]["category"]
            assert obj["grasps"].attrs["label_source"] == "vsigd.sim"
            G = len(obj["grasps/success"])
            assert obj["grasps/view_mask"].shape == (8, G)
            validate_transforms(obj["grasps/transforms"][()])
            assert 0 < obj["grasps/success"][()].sum()
            vertices = obj["mesh/vertices"][()]
            assert _mesh(obj).is_watertight
            centre = obj["normalization/center"][()]
            scale = obj["normalization/scale"][()]
            assert np.allclose(centre, (vertices.min(0) + vertices.max(0)) / 2, atol=1e-6)
            assert np.linalg.norm(vertices - centre, axis=1).max() * 1.1 == pytest.approx(
                scale, rel=1e-5)
            assert obj["physics/mass"][()] == pytest.approx(_mesh(obj).volume * 150.0, rel=1e-3)


def test_sdf_signs_agree_with_containment(tiny_dataset, manifest):
    for oid in object_ids(manifest):
        with open_object(tiny_dataset, oid, manifest) as obj:
            mesh = _mesh(obj)
            scale = obj["normalization/scale"][()]
            centre = obj["normalization/center"][()]
            points = obj["sdf/points"][()] * scale + centre  # metric
            values = obj["sdf/values"][()] * scale
            kind = obj["sdf/kind"][()]
        assert set(np.unique(kind)) == {0, 1, 2}
        far = np.abs(values) > 0.001
        inside = mesh.contains(points[far])
        assert np.mean((values[far] < 0) == inside) >= 0.99, oid
        _, exact, _ = trimesh.proximity.closest_point(mesh, points[:300])
        assert np.abs(np.abs(values[:300]) - exact).max() < 0.002, oid  # metres


def test_surface_points_lie_on_the_mesh_with_outward_normals(tiny_dataset, manifest):
    for oid in object_ids(manifest):
        with open_object(tiny_dataset, oid, manifest) as obj:
            mesh = _mesh(obj)
            points = obj["pointcloud/full/points"][()].astype(np.float64)
            normals = obj["pointcloud/full/normals"][()]
            subsets = {n: obj[f"pointcloud/sparse/{n}"][()] for n in (128, 256, 512, 1024, 2048)}
        _, dist, _ = trimesh.proximity.closest_point(mesh, points[:1000])
        assert dist.max() < 1e-6, oid
        assert np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-5)
        outside = mesh.contains(points[:500] + 1e-4 * normals[:500])
        assert outside.mean() < 0.01, oid
        assert set(subsets[128]) <= set(subsets[2048])


def test_every_partial_point_is_visible_from_its_camera(tiny_dataset, manifest):
    for oid in object_ids(manifest)[:6]:
        with open_object(tiny_dataset, oid, manifest) as obj:
            mesh = _mesh(obj)
            views = obj["pointcloud/partial/points"][()].astype(np.float64)
            poses = obj["pointcloud/partial/camera_poses"][()]
            counts = obj["pointcloud/partial/visible_counts"][()]
        assert views.shape[0] >= 8 and (counts > 0).all()
        for points, T in zip(views, poses, strict=True):
            eye = T[:3, 3]
            directions = points - eye
            length = np.linalg.norm(directions, axis=1)
            hits, ray, _ = mesh.ray.intersects_location(
                np.broadcast_to(eye, points.shape), directions / length[:, None],
                multiple_hits=False)
            first = np.full(len(points), np.inf)
            first[ray] = np.linalg.norm(hits - eye, axis=1)
            # nothing lies between the camera and the point: its ray's first hit is the point
            assert np.all(np.abs(first - length) < 1e-4 * length), oid


def test_view_masks_follow_the_closing_region_rule(tiny_dataset, manifest):
    for oid in object_ids(manifest):
        with open_object(tiny_dataset, oid, manifest) as obj:
            views = obj["pointcloud/partial/points"][()].astype(np.float64)
            T = obj["grasps/transforms"][()].astype(np.float64)
            masks = obj["grasps/view_mask"][()]
        expected = np.stack([gripper.closing_region_counts(v, T) > 0 for v in views])
        assert np.array_equal(masks, expected), oid


def test_reader_api_errors_are_clear(tiny_dataset, manifest, tmp_path):
    with pytest.raises(KeyError, match="not in the manifest"):
        shard_path(tiny_dataset, manifest, "teapot_000")
    with pytest.raises(ManifestError, match="no manifest.json"):
        load_manifest(tmp_path)
    bad = dict(manifest, schema_version=99)
    (tmp_path / "manifest.json").write_text(json.dumps(bad))
    with pytest.raises(ManifestError, match="schema_version 99.*schema version 1"):
        load_manifest(tmp_path)
    with h5py.File(shard_path(tiny_dataset, manifest, object_ids(manifest)[0]), "r") as f:
        assert f.attrs["schema_version"] == 1 and f.attrs["created_by"] == "data_prep"
