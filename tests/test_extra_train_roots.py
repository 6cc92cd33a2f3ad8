"""Training on more than one dataset folder: ``extra_train_roots`` joins their training splits,
validation stays the main root's."""

import json
import shutil

import pytest

from vsigd.data.manifest import ManifestError


@pytest.fixture
def second_root(tiny_dataset, tmp_path):
    """A copy of the tiny dataset whose every object is in the training split."""
    copy = tmp_path / "all_train"
    shutil.copytree(tiny_dataset, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    for record in manifest["objects"].values():
        record["split"] = "train"
    (copy / "manifest.json").write_text(json.dumps(manifest))
    usable = sum(r["status"] == "ok" for r in manifest["objects"].values())
    return copy, usable


@pytest.mark.parametrize("module", ["grasp", "shape"])
def test_extra_roots_join_the_training_split_only(module, tiny_dataset, second_root):
    from vsigd.data.grasp_data import GraspDataModule
    from vsigd.data.shape_data import ShapeDataModule

    cls = {"grasp": GraspDataModule, "shape": ShapeDataModule}[module]
    copy, usable = second_root
    alone = cls(root=str(tiny_dataset), num_points=256)
    alone.setup("fit")
    both = cls(root=str(tiny_dataset), num_points=256, extra_train_roots=[str(copy)])
    both.setup("fit")
    n_main = len(alone.train_set)
    assert n_main > 0
    # the copy brings all its objects (its own manifest's splits), once each (repeats 1)
    copied = both.train_set.datasets[1]
    assert len(both.train_set) == n_main + len(copied.objects)
    # (GraspDataset leaves out objects without a successful grasp, and says which)
    assert len(copied.objects) + len(getattr(copied, "skipped", [])) == usable
    assert [o for o, _ in both.val_set.objects] == [o for o, _ in alone.val_set.objects]
    item = both.train_set[n_main]  # the first item of the copy
    assert item["points"].shape[-1] == 3


def test_a_missing_extra_root_is_named(tiny_dataset, tmp_path):
    from vsigd.data.grasp_data import GraspDataModule

    data = GraspDataModule(root=str(tiny_dataset), extra_train_roots=[str(tmp_path / "nope")])
    with pytest.raises(ManifestError, match="nope"):
        data.setup("fit")
