"""What the validation callbacks share: when to run, and where their pictures (and, for wandb,
3D scenes) go."""

from __future__ import annotations

import itertools
import re
import warnings
from pathlib import Path

import numpy as np


def due(trainer, every_n_epochs: int) -> bool:
    """True on rank zero at the end of every ``every_n_epochs``-th epoch (not sanity checks)."""
    return (not trainer.sanity_checking and trainer.is_global_zero
            and (trainer.current_epoch + 1) % every_n_epochs == 0)


def log_on_rank_zero(trainer, pl_module, what: str, metrics: dict) -> None:
    """Log the metrics of a validation callback that ran on rank zero alone (``due``), and print
    them on one line naming the rank and epoch (the job's log then shows each validation once).

    Lightning advises ``sync_dist`` for epoch-level metrics under DDP; these were computed once,
    on rank zero, so there is nothing to gather and the advice is silenced for their keys."""
    for key in metrics:
        warnings.filterwarnings(
            "ignore", message=rf"It is recommended to use `self.log\('{re.escape(key)}'")
    pl_module.log_dict(metrics, rank_zero_only=True)
    summary = ", ".join(f"{key} {value:.4g}" for key, value in metrics.items())
    print(f"[rank {trainer.global_rank}] epoch {trainer.current_epoch} {what}: {summary}",
          flush=True)


def preview_path(trainer, name: str) -> Path:
    """``run_dir/previews/<name>_epoch<NNNN>.png``."""
    filename = f"{name}_epoch{trainer.current_epoch:04d}.png"
    return Path(trainer.default_root_dir) / "previews" / filename


def log_figure(trainer, key: str, path: Path) -> None:
    """Send a saved picture to every logger that takes images (wandb)."""
    for logger in trainer.loggers:
        if hasattr(logger, "log_image"):
            logger.log_image(key, [str(path)], step=trainer.global_step)


OBJECT3D_POINTS = 2000  # cloud points per object sent to wandb: its 3D panel slows with many
SEGMENT_SAMPLES = 12  # points along each gripper marker line: reads as a line in wandb's viewer
CLOUD_RGB = (120, 120, 120)  # grey, so the hands' green and red stand out


def object3d_payload(cloud, grasps, success=None, max_points: int = OBJECT3D_POINTS,
                     samples: int = SEGMENT_SAMPLES) -> dict:
    """A wandb.Object3D "lidar/beta" scene of a cloud (P, 3) and its grasps (N, 4, 4), coloured
    by ``success`` (N,) (green held, red lost; blue unknown): ``points`` (min(P, max_points) +
    N * 4 * samples, 6) xyz and RGB 0-255 (the cloud, then each hand's marker lines as points)
    and ``boxes`` (N,) dicts of each grasp's closing region: ``corners`` (8, 3), ``color``
    (RGB 0-255, as the points), ``label``."""
    from matplotlib import colors as mcolors

    from vsigd.geometry.gripper import closing_region_bounds
    from vsigd.plots.grasps import MARKER_SEGMENTS, OUTCOME_COLOURS, gripper_segments

    cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    grasps = np.asarray(grasps, dtype=np.float64).reshape(-1, 4, 4)
    if len(cloud) > max_points:
        cloud = cloud[np.random.default_rng(0).choice(len(cloud), max_points, replace=False)]
    outcome = [None] * len(grasps) if success is None else [bool(s) for s in success]
    if len(outcome) != len(grasps):
        raise ValueError(f"success has {len(outcome)} entries for {len(grasps)} grasps")
    rgb = np.array([np.round(255 * np.array(mcolors.to_rgb(OUTCOME_COLOURS[o])))
                    for o in outcome]).reshape(-1, 3)
    t = np.linspace(0, 1, samples)[:, None]
    segments = gripper_segments(grasps).reshape(len(grasps), len(MARKER_SEGMENTS), 2, 3)
    lines = (segments[:, :, None, 0] * (1 - t) + segments[:, :, None, 1] * t).reshape(
        len(grasps), len(MARKER_SEGMENTS) * samples, 3)
    hand_points = np.concatenate([lines, np.broadcast_to(rgb[:, None], lines.shape)], axis=-1)
    points = np.concatenate([np.hstack([cloud, np.tile(CLOUD_RGB, (len(cloud), 1))]),
                             hand_points.reshape(-1, 6)])
    lo, hi = closing_region_bounds()
    unit = np.array(list(itertools.product((0, 1), repeat=3)))  # wandb.box3d's corner order
    corners = np.einsum("nij,kj->nki", grasps[:, :3, :3], lo + unit * (hi - lo)) + grasps[
        :, None, :3, 3]
    boxes = np.array([{"corners": c.tolist(), "color": colour.astype(int).tolist(),
                       "label": {True: "held", False: "lost", None: "grasp"}[o]}
                      for c, colour, o in zip(corners, rgb, outcome, strict=True)], dtype=object)
    return {"type": "lidar/beta", "points": points, "boxes": boxes}


def wandb_loggers(trainer) -> list:
    """The trainer's wandb loggers (none when lightning cannot import its wandb logger)."""
    try:
        from lightning.pytorch.loggers import WandbLogger
    except ImportError:
        return []
    return [logger for logger in trainer.loggers if isinstance(logger, WandbLogger)]


def log_objects3d(trainer, key: str, scenes: list[tuple]) -> None:
    """Send 3D scenes, each (cloud, grasps, success) for ``object3d_payload``, to every wandb
    logger; with no wandb logger nothing is built or sent (other loggers have no 3D type)."""
    loggers = wandb_loggers(trainer)
    if not loggers or not scenes:
        return
    import wandb

    objects = [wandb.Object3D(object3d_payload(*scene)) for scene in scenes]
    for logger in loggers:
        logger.log_metrics({key: objects}, step=trainer.global_step)
