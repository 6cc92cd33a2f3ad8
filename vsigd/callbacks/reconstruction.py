"""Validation callback of stage 1: reconstruct held-out objects, log CD / UHD / failures."""

from __future__ import annotations

import lightning as L
import numpy as np

from vsigd.callbacks.common import due, log_figure, log_on_rank_zero, preview_path
from vsigd.data.objects import read_object
from vsigd.plots.shapes import plot_reconstructions
from vsigd.shape.evaluate import evaluate_reconstruction


class ReconstructionCallback(L.Callback):
    """Every ``every_n_epochs``, reconstruct ``num_objects`` validation objects from clouds of
    ``num_points`` points and log ``val/cd_mm``, ``val/uhd_mm``, ``val/extraction_failures``,
    with a picture in ``run_dir/previews`` (and in wandb when it logs)."""

    def __init__(self, every_n_epochs: int = 5, num_objects: int = 4, num_points: int = 1024,
                 resolution: int = 48, samples: int = 5000):
        self.every_n_epochs = every_n_epochs
        self.num_objects = num_objects
        self.num_points = num_points
        self.resolution = resolution
        self.samples = samples

    def on_validation_epoch_end(self, trainer, pl_module):
        if not due(trainer, self.every_n_epochs):
            return
        dataset = trainer.datamodule.val_set
        rng = np.random.default_rng(0)
        items, results = [], []
        was_training = pl_module.training
        pl_module.eval()
        for object_id, shard in dataset.objects[: self.num_objects]:
            obj = read_object(dataset.reader.group(shard, object_id), object_id)
            cloud = obj.full_points[rng.choice(len(obj.full_points), self.num_points)]
            out = evaluate_reconstruction(pl_module.net, cloud, obj.mesh, self.resolution,
                                          self.samples, device=pl_module.device)
            results.append(out)
            label = "failed" if out["failed"] else f"CD {out['cd'] * 1e3:.1f} mm"
            items.append({"title": f"{object_id}\n{label}", "true_points": obj.full_points,
                          "mesh": out["mesh"]})
        pl_module.train(was_training)
        ok = [r for r in results if not r["failed"]]
        metrics = {"val/extraction_failures": float(len(results) - len(ok))}
        if ok:
            metrics["val/cd_mm"] = float(np.mean([r["cd"] for r in ok]) * 1e3)
            metrics["val/uhd_mm"] = float(np.mean([r["uhd"] for r in ok]) * 1e3)
        log_on_rank_zero(trainer, pl_module, "reconstructions", metrics)
        path = plot_reconstructions(items, preview_path(trainer, "recon"))
        log_figure(trainer, "val/reconstructions", path)
