"""Cloud variants (GraspDataModule's ``cloud_variants``): each object shows K clouds an epoch,
and the task encodes each once an epoch. The cached codes must be the codes a fresh encoding
gives, the items of a variant must show one cloud, and training must run through the CLI."""

from pathlib import Path

import numpy as np
import pytest
import torch

from vsigd.cli import main
from vsigd.data.grasp_data import GraspDataModule
from vsigd.data.items import PadCollate
from vsigd.tasks.checkpoints import load_task

REPO = Path(__file__).resolve().parents[1]
TINY = str(REPO / "tests" / "configs" / "grasp_ebm_tiny.yaml")

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _module(root, variants: int, **kw) -> GraspDataModule:
    torch.manual_seed(0)
    dm = GraspDataModule(str(root), batch_size=4, num_grasps=8, num_points=[64, 256],
                         cloud="mixed", rotate="z", repeats=6, cloud_variants=variants, **kw)
    dm.setup("fit")
    return dm


def _original_points(item) -> np.ndarray:
    """An item's cloud back in the object's metric frame, as a set (sorted rows)."""
    p = item["points"].double().numpy() * float(item["scale"]) + item["center"].double().numpy()
    return p[np.lexsort(p.T)]


def test_items_of_one_variant_show_one_cloud_with_their_own_grasps(tiny_dataset):
    dm = _module(tiny_dataset, variants=2)
    ds = dm.train_set
    n_objects = len(ds.objects)
    # object 0's items in epoch 3, then in epoch 4: six items each, two variants
    epoch3 = [ds[(3, 0 + n_objects * r)] for r in range(6)]
    by_variant = {}
    for item in epoch3:
        assert item["variant"].startswith(item["object_id"] + "@3.")
        assert len(item["points"]) == item["num_points"]
        by_variant.setdefault(item["variant"], []).append(item)
    assert 1 <= len(by_variant) <= 2
    for items in by_variant.values():
        first = _original_points(items[0])
        for other in items[1:]:
            np.testing.assert_allclose(_original_points(other), first, atol=1e-5)
    same = [items for items in by_variant.values() if len(items) > 1]
    assert same, "six items of two variants: one variant shows twice"
    a, b = same[0][:2]
    assert not torch.allclose(a["T_ctr_grasp"], b["T_ctr_grasp"])  # grasps of their own draw
    epoch4 = {item["variant"]: item for item in (ds[(4, n_objects * r)] for r in range(6))}
    for key, item in epoch4.items():
        assert key.startswith(item["object_id"] + "@4.")
        old = by_variant.get(key.replace("@4.", "@3."))
        if old is not None and len(old[0]["points"]) == len(item["points"]):
            assert not np.allclose(_original_points(old[0]), _original_points(item))


def test_the_loader_tags_epochs_and_pads_each_cloud_with_its_own_points(tiny_dataset):
    dm = _module(tiny_dataset, variants=1)
    loader = dm.train_dataloader()
    loader.sampler.set_epoch(5)
    batch = next(iter(loader))
    assert all(key.split("@")[1].startswith("5.") for key in batch["variant"])
    sizes = batch["num_points"].tolist()
    assert batch["points"].shape[1] == max(sizes) and len(set(sizes)) > 1
    for b, n in enumerate(sizes):
        own, pad = batch["points"][b, :n], batch["points"][b, n:]
        # padding repeats the cloud's own points, so no nearest-point distance changes
        assert torch.equal(pad, own[torch.arange(len(pad)) % n])
    with pytest.raises(RuntimeError, match="epoch"):
        dm.train_set[0]  # an untagged index


def test_cached_codes_equal_fresh_ones_and_give_the_same_loss(tiny_dataset, tiny_grasp_ebm_ckpt):
    task = load_task(tiny_grasp_ebm_ckpt, "grasp_ebm")
    task.train()
    dm = _module(tiny_dataset, variants=2)
    ds = dm.train_set
    n_objects = len(ds.objects)
    collate = PadCollate()
    batch = collate([ds[(0, j)] for j in range(min(4, n_objects))])
    energy = task.conditioned_energy()
    cached = task.shape_codes(energy, batch)
    for b, n in enumerate(batch["num_points"].tolist()):
        fresh = energy.encode(batch["points"][b:b + 1, :n])
        torch.testing.assert_close(cached[b:b + 1], fresh)
    # a second batch of the same variants reads the cache: the same codes, no new entries
    keys = len(task._codes)
    torch.testing.assert_close(task.shape_codes(energy, batch), cached)
    assert len(task._codes) == keys
    # and the loss through the cache equals the loss of the fresh codes, step for step
    torch.manual_seed(1)  # the energy's dropout
    with_cache = task._loss(batch, torch.Generator().manual_seed(1))["loss"]
    task._codes.clear()
    fresh = {k: v for k, v in batch.items() if k not in ("variant", "num_points")}
    one_by_one = [energy.encode(batch["points"][b:b + 1, :n])
                  for b, n in enumerate(batch["num_points"].tolist())]
    task.shape_codes = lambda energy, batch: torch.cat(one_by_one)  # the fresh codes
    torch.manual_seed(1)
    without = task._loss(fresh, torch.Generator().manual_seed(1))["loss"]
    torch.testing.assert_close(with_cache, without)
    task.on_train_epoch_start()
    assert task._codes == {}


def test_a_bad_variant_count_is_named(tiny_dataset):
    with pytest.raises(ValueError, match="cloud_variants must be a whole number"):
        GraspDataModule(str(tiny_dataset), cloud_variants=-1)


def test_joined_datasets_take_epoch_tagged_indices(tiny_dataset):
    dm = _module(tiny_dataset, variants=1, extra_train_roots=[str(tiny_dataset)])
    first, second = dm.train_set.datasets
    item = dm.train_set[(2, len(first) + 1)]  # the second folder's item 1, epoch 2
    assert item["variant"].startswith(second.objects[1][0] + "@2.")
    # each folder draws its own variants: the item is the second's, not the first's
    np.testing.assert_allclose(_original_points(item), _original_points(second[(2, 1)]))
    assert first.variant_seed != second.variant_seed
    loader = dm.train_dataloader()
    assert len(next(iter(loader))["variant"]) == 4


def test_fit_with_cloud_variants_through_the_cli(tiny_dataset, tiny_shape_vae_ckpt, tmp_path):
    assert main(["fit", "--config", TINY, f"--data.init_args.root={tiny_dataset}",
                 f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}",
                 f"--run_dir={tmp_path / 'run'}", "--data.init_args.cloud_variants=2",
                 "--trainer.max_epochs=2", "--trainer.enable_progress_bar=false",
                 "--wandb=false"]) == 0
    ckpt = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)
    assert ckpt["epoch"] == 1 and ckpt["datamodule_hyper_parameters"]["cloud_variants"] == 2
    assert not any("_codes" in key for key in ckpt["state_dict"])  # codes are not saved
    task = load_task(tmp_path / "run" / "checkpoints" / "last.ckpt", "grasp_ebm")
    assert task._codes == {}
