"""The build as a whole: bad input, --strict, resuming, kill -9, determinism, slices + index."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from data_prep.build import BuildError, BuildOptions, build
from data_prep.cli import main
from data_prep.config import load_config
from data_prep.grasps import grasp_poses
from vsigd.data.manifest import load_manifest, object_ids, open_object

REPO = Path(__file__).resolve().parents[1]
ACRONYM_CONFIG = str(REPO / "configs" / "data" / "acronym.yaml")
TINY_CONFIG = str(REPO / "configs" / "data" / "tiny.yaml")
SMALL = ["sdf.near_coarse=500", "sdf.near_fine=500", "sdf.uniform=200",
         "sdf.surface_samples=10000", "pointcloud.full_points=4096", "views.points=64",
         "views.width=48", "views.height=36", "shards.objects_per_shard=2"]
# three quick synthetic objects, one per shard, for the runs that are killed or repeated
FEW = ["source.families=[box,cylinder,sphere]", "source.objects_per_family=1",
       "source.mesh_dirs=[]", "grasps.num_candidates=10", "shards.objects_per_shard=1",
       "splits.val=0", "splits.test=0"]


def _box_grasps(n: int) -> np.ndarray:
    """Pinches across a 4 cm box's x sides, approaching from +z, at spread heights."""
    rng = np.random.default_rng(0)
    z = rng.uniform(-0.02, 0.03, n)
    p = np.stack([np.full(n, -0.02), np.zeros(n), z], 1)
    q = np.stack([np.full(n, 0.02), np.zeros(n), z], 1)
    return grasp_poses(p, q, np.full(n, np.pi), np.zeros(n))


def _write_grasp_file(path: Path, mesh_file: str, success, n: int = 40):
    with h5py.File(path, "w") as f:
        f["grasps/transforms"] = _box_grasps(n)
        f["grasps/qualities/flex/object_in_gripper"] = np.resize(success, n).astype(np.int64)
        f["object/file"] = mesh_file.encode()
        f["object/scale"] = 1.0
        f["object/mass"] = 0.05
        f["object/friction"] = 0.8
        f["object/com"] = np.zeros(3)


@pytest.fixture
def bad_root(tmp_path) -> Path:
    """An ACRONYM-layout root: one good object and one of each kind of bad input."""
    root = tmp_path / "acronym"
    (root / "meshes" / "Box").mkdir(parents=True)
    (root / "grasps").mkdir()
    box = trimesh.creation.box(extents=[0.04, 0.06, 0.1])
    box.export(root / "meshes" / "Box" / "good.obj")
    lines = trimesh.exchange.obj.export_obj(box).splitlines()
    first_vertex = next(i for i, line in enumerate(lines) if line.startswith("v "))
    lines[first_vertex] = "v nan 0.0 0.0"
    (root / "meshes" / "Box" / "nan.obj").write_text("\n".join(lines) + "\n")
    tube = trimesh.creation.cylinder(0.02, 0.1)
    trimesh.Trimesh(tube.vertices, tube.faces[np.abs(tube.face_normals[:, 2]) < 0.5]).export(
        root / "meshes" / "Box" / "open.obj")
    g = root / "grasps"
    _write_grasp_file(g / "Box_good_1.0.h5", "meshes/Box/good.obj", [1, 0])
    _write_grasp_file(g / "Box_missing_1.0.h5", "meshes/Box/absent.obj", [1, 0])
    _write_grasp_file(g / "Box_nan_1.0.h5", "meshes/Box/nan.obj", [1, 0])
    _write_grasp_file(g / "Box_open_1.0.h5", "meshes/Box/open.obj", [1, 0])
    _write_grasp_file(g / "Box_nosuccess_1.0.h5", "meshes/Box/good.obj", [0])
    (g / "Box_corrupt_1.0.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + os.urandom(600))
    return root


EXPECTED_FAILURES = {
    "Box_missing_1.0": "absent.obj",
    "Box_nan_1.0": "NaN",
    "Box_open_1.0": "not watertight",
    "Box_nosuccess_1.0": "0 successful grasps",
    "Box_corrupt_1.0": "cannot read grasp file",
}


def test_bad_input_is_recorded_and_the_build_goes_on(bad_root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["build", "--config", ACRONYM_CONFIG, "--out", str(out), "--no-progress",
            f"source.root={bad_root}", *SMALL]
    assert main(args) == 0
    printed = capsys.readouterr().out
    manifest = load_manifest(out)
    assert object_ids(manifest) == ["Box_good_1.0"]
    failures = json.loads((out / "failures.json").read_text())
    assert sorted(failures) == sorted(EXPECTED_FAILURES)
    for oid, words in EXPECTED_FAILURES.items():
        rec = manifest["objects"][oid]
        assert rec["status"] == "failed" and rec["shard"] is None and words in rec["reason"]
        assert words in failures[oid] and f"FAILED {oid}" in printed
    with open_object(out, "Box_good_1.0", manifest) as obj:
        assert obj["grasps/success"][()].tolist() == [1, 0] * 20
        assert obj["physics/friction"][()] == 0.8
    assert main(["inspect", str(out)]) == 0
    # --strict turns the first failure into a failed run
    assert main([*args[:4], str(tmp_path / "strict"), *args[5:], "--strict"]) == 2


def test_rerun_skips_finished_shards_and_rebuilds_a_damaged_one(bad_root, tmp_path):
    cfg = load_config(ACRONYM_CONFIG, [f"source.root={bad_root}", *SMALL])
    out = tmp_path / "out"
    first = build(cfg, out, BuildOptions(progress=False))
    assert first["_built_now"] == 6
    shas = {k: v["sha256"] for k, v in load_manifest(out)["shards"].items()}
    assert build(cfg, out, BuildOptions(progress=False))["_built_now"] == 0
    name = load_manifest(out)["objects"]["Box_good_1.0"]["shard"]
    with open(out / "shards" / name, "r+b") as f:  # damage the shard with the good object
        f.seek(-64, 2)
        f.write(b"\0" * 64)
    assert main(["inspect", str(out)]) == 1
    rebuilt = build(cfg, out, BuildOptions(progress=False))
    assert rebuilt["_built_now"] == 2  # the two objects of that shard, nothing else
    assert {k: v["sha256"] for k, v in load_manifest(out)["shards"].items()} == shas
    other = load_config(ACRONYM_CONFIG, [f"source.root={bad_root}", *SMALL, "seed=1"])
    with pytest.raises(BuildError, match="another config"):
        build(other, out, BuildOptions(progress=False))


def test_slices_then_index_equal_a_single_build(bad_root, tmp_path):
    cfg = load_config(ACRONYM_CONFIG, [f"source.root={bad_root}", *SMALL])
    build(cfg, tmp_path / "one", BuildOptions(progress=False))
    sliced = tmp_path / "sliced"
    build(cfg, sliced, BuildOptions(shard_index=1, num_shards=2, progress=False))
    assert not (sliced / "manifest.json").exists()
    assert main(["index", str(sliced)]) == 2  # slice 0 has not run yet
    build(cfg, sliced, BuildOptions(shard_index=0, num_shards=2, progress=False))
    assert main(["index", str(sliced)]) == 0
    one, merged = load_manifest(tmp_path / "one"), load_manifest(sliced)
    assert merged["shards"] == one["shards"]
    assert {k: (v["split"], v["status"]) for k, v in merged["objects"].items()} == \
        {k: (v["split"], v["status"]) for k, v in one["objects"].items()}


def _manifest_digest(out: Path) -> tuple[list[str], dict[str, str]]:
    manifest = load_manifest(out)
    return (object_ids(manifest), {k: v["sha256"] for k, v in manifest["shards"].items()})


@pytest.fixture(scope="module")
def few_reference(tmp_path_factory) -> Path:
    """An uninterrupted one-worker build of the FEW objects."""
    out = tmp_path_factory.mktemp("few") / "reference"
    build(load_config(TINY_CONFIG, FEW), out, BuildOptions(progress=False))
    return out


def test_a_build_killed_midway_resumes_to_identical_shards(few_reference, tmp_path):
    args = [sys.executable, "-m", "data_prep", "build", "--config", TINY_CONFIG,
            "--no-progress", *FEW]
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*args, "--out", str(killed)], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if list((killed / "shards").glob("shard_*.h5")):  # one shard done, others in flight
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "manifest.json").exists(), "the build ended before it was killed"
    for shard in (killed / "shards").glob("*.h5"):  # every finished-looking shard is whole
        with h5py.File(shard, "r") as f:
            assert f.attrs["schema_version"] == 1
    subprocess.run([*args, "--out", str(killed)], check=True, cwd=REPO, capture_output=True)
    assert _manifest_digest(killed) == _manifest_digest(few_reference)
    assert not [p for p in (killed / "shards").iterdir() if p.name.endswith(".tmp")]


def test_two_builds_of_one_config_are_identical(few_reference, tmp_path):
    build(load_config(TINY_CONFIG, FEW), tmp_path / "b", BuildOptions(progress=False, workers=2))
    assert _manifest_digest(tmp_path / "b") == _manifest_digest(few_reference)
    for path in sorted((few_reference / "shards").iterdir()):  # labels included, byte for byte
        assert path.read_bytes() == (tmp_path / "b" / "shards" / path.name).read_bytes()


def test_splits_are_seeded_by_object_with_held_out_categories():
    from data_prep.sources import ObjectSpec
    from data_prep.splits import assign_splits

    specs = [ObjectSpec(f"{c}_{i}", c, "synthetic", "") for c in ("mug", "box", "bowl")
             for i in range(10)] + [ObjectSpec("bunny", "bunny", "mesh_dir", "", split="test")]
    cfg = load_config(None, ["splits.val=0.2", "splits.test=0.1",
                             "splits.holdout_categories=[bowl]"])
    splits = assign_splits(specs, cfg)
    assert all(splits[f"bowl_{i}"] == "test" for i in range(10)) and splits["bunny"] == "test"
    rest = [splits[s.object_id] for s in specs if s.category in ("mug", "box")]
    assert (rest.count("val"), rest.count("test"), rest.count("train")) == (4, 2, 14)
    assert assign_splits(list(reversed(specs)), cfg) == splits  # by id, not by order
    other = assign_splits(specs, load_config(None, ["seed=1", "splits.val=0.2",
                                                    "splits.test=0.1"]))
    assert other != splits


def test_splits_keep_an_object_at_two_scales_together_and_follow_categories():
    from data_prep.sources import ObjectSpec
    from data_prep.splits import assign_splits

    specs = [ObjectSpec(f"{c}_{i}_{scale}", c, "acronym", "", group=f"{c}_{i}")
             for c, n in (("Mug", 20), ("Knife", 10)) for i in range(n) for scale in (1, 2)]
    splits = assign_splits(specs, load_config(None, ["splits.val=0.2", "splits.test=0.2"]))
    for c, n in (("Mug", 20), ("Knife", 10)):
        for i in range(n):
            assert splits[f"{c}_{i}_1"] == splits[f"{c}_{i}_2"]  # one shape, one split
    # 30 shapes: 6 test and 6 val shapes, each split's categories in proportion (Mug 2:1 Knife)
    for which in ("test", "val"):
        shapes = {s.group for s in specs if splits[s.object_id] == which}
        assert len(shapes) == 6 and sum(g.startswith("Mug") for g in shapes) == 4
