"""Validation callback of stage 2: sample grasps for held-out objects, simulate, log SR / EMD.

Every ``every_n_epochs`` the task samples ``num_grasps`` grasps for each of ``num_objects``
validation objects (from their ``num_points``-point fixed clouds, all objects in one batch),
the simulator judges them in ``workers`` processes, and ``val/sr``, ``val/emd`` and
``val/emd_self`` (the reference-against-itself floor) are logged, with a picture of the grasps
(green held, red lost) in ``run_dir/previews`` and in wandb when it logs; wandb also gets
each drawn object as a 3D scene (its cloud and the grasps' hands and closing boxes, coloured by
outcome) under ``val/grasps_3d``.
"""

from __future__ import annotations

import lightning as L
import numpy as np

from vsigd.callbacks.common import (
    due,
    log_figure,
    log_objects3d,
    log_on_rank_zero,
    preview_path,
)
from vsigd.data.objects import read_object
from vsigd.grasping import GraspGenerator
from vsigd.metrics.emd import emd_episodes
from vsigd.plots.grasps import plot_grasp_panels


class GraspValidationCallback(L.Callback):
    def __init__(self, every_n_epochs: int = 10, num_objects: int = 4, num_grasps: int = 50,
                 num_points: int = 1024, workers: int = 1, render: int = 4,
                 sim_config: dict | None = None):
        self.every_n_epochs = every_n_epochs
        self.num_objects = num_objects
        self.num_grasps = num_grasps
        self.num_points = num_points
        self.workers = workers
        self.render = render
        self.sim_config = sim_config

    def on_validation_epoch_end(self, trainer, pl_module):
        if not due(trainer, self.every_n_epochs):
            return
        from vsigd.sim import GraspSimulator

        dataset = trainer.datamodule.val_set
        objects = [read_object(dataset.reader.group(shard, oid), oid)
                   for oid, shard in dataset.objects[: self.num_objects]]
        clouds = [obj.cloud(num_points=self.num_points) for obj in objects]
        grasps, _ = GraspGenerator(pl_module).generate(clouds, self.num_grasps)
        simulator = GraspSimulator(self.sim_config)
        srs, emds, floors, panels = [], [], [], []
        for obj, cloud, G in zip(objects, clouds, grasps, strict=True):
            result = simulator.evaluate(obj.mesh, G, mass=obj.mass, friction=obj.friction,
                                        workers=self.workers)
            scores = emd_episodes(G, obj.successful_grasps, episodes=5)
            srs.append(result.success_rate)
            emds.append(scores["emd"])
            floors.append(scores["emd_self"])
            if len(panels) < self.render:
                panels.append({"title": f"{obj.object_id}\nSR {result.success_rate:.2f}",
                               "mesh": obj.mesh, "grasps": G, "success": result.success,
                               "cloud": cloud})
        log_on_rank_zero(trainer, pl_module, "simulated grasps",
                         {"val/sr": float(np.mean(srs)), "val/emd": float(np.nanmean(emds)),
                          "val/emd_self": float(np.nanmean(floors))})
        path = plot_grasp_panels(panels, preview_path(trainer, "grasps"))
        log_figure(trainer, "val/grasps", path)
        log_objects3d(trainer, "val/grasps_3d",
                      [(p["cloud"], p["grasps"], p["success"]) for p in panels])
