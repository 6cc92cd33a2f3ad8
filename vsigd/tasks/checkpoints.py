"""Loading a stage's checkpoint for inference, with errors that say what is wrong."""

from __future__ import annotations

import importlib
from pathlib import Path

import torch

from vsigd.tasks.base import CHECKPOINT_FORMAT

STAGE_TASKS = {
    "shape_vae": "vsigd.tasks.shape_vae:ShapeVAETask",
    "gripper_sdf": "vsigd.tasks.gripper_sdf:GripperSDFTask",
    "grasp_ebm": "vsigd.tasks.grasp_ebm:GraspEBMTask",
    "grasp_critic": "vsigd.tasks.grasp_critic:GraspCriticTask",
}


def _read(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False, mmap=True)
    except Exception as e:  # any unpickling failure means the same to the user
        raise ValueError(f"checkpoint {path} could not be read ({e}); "
                         "is it a torch checkpoint?") from e
    return ckpt if isinstance(ckpt, dict) else {}


def _metadata(ckpt: dict, path) -> dict:
    meta = ckpt.get("vsigd")
    if not meta:
        raise ValueError(f"checkpoint {path} was not written by vsigd (no 'vsigd' metadata)")
    return meta


def read_checkpoint_stage(path) -> dict:
    """The ``vsigd`` metadata of a checkpoint file, or a ValueError naming the file."""
    return _metadata(_read(path), path)


def training_rotation(path) -> str | None:
    """The ``rotate`` of the data a checkpoint was trained on, as one of
    vsigd.data.items.ROTATIONS ("z": clouds must come in a z-up frame), or None when the
    checkpoint does not record its datamodule's settings."""
    from vsigd.data.items import rotation_kind

    data = _read(path).get("datamodule_hyper_parameters") or {}
    if "rotate" not in data:
        return None
    return rotation_kind(data["rotate"])


def load_task(path, stage: str, map_location="cpu"):
    """Load a trained task of ``stage`` (e.g. "shape_vae") from ``path``, in eval mode."""
    if stage not in STAGE_TASKS:
        raise ValueError(f"unknown stage {stage!r}; stages: {', '.join(STAGE_TASKS)}")
    ckpt = _read(path)
    meta = _metadata(ckpt, path)
    if meta.get("stage") != stage:
        raise ValueError(f"checkpoint {path} is a {meta.get('stage')!r} checkpoint, but a "
                         f"{stage!r} checkpoint is needed here")
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {path} has format {meta.get('format')} (vsigd "
                         f"{meta.get('version')}); this vsigd reads format {CHECKPOINT_FORMAT}: "
                         "retrain, or use the vsigd version that wrote it")
    module, name = STAGE_TASKS[stage].split(":")
    task_cls = getattr(importlib.import_module(module), name)
    task = task_cls.load_from_checkpoint(str(path), map_location=map_location)
    return task.eval()


def _describe_net(config) -> str:
    if not isinstance(config, dict):
        return repr(config)
    from vsigd.tasks.shape_conditioning import describe_shape_config

    return describe_shape_config(config)


def check_resumable(path, task) -> None:
    """A ValueError naming both when the checkpoint a fit would resume from (``path``) is of
    another stage than ``task``, or holds another network than this config builds: its weights
    could not load, and Lightning's size-mismatch traceback would not say why."""
    ckpt = _read(path)
    stage = _metadata(ckpt, path).get("stage")
    fix = f"give this run its own run_dir (run_dir=runs/<name>), or remove {path} to train anew"
    if stage != task.stage:
        raise ValueError(f"checkpoint {path} is a {stage!r} checkpoint, but this config trains "
                         f"{task.stage!r}: {fix}")
    recorded = (ckpt.get("hyper_parameters") or {}).get("net")
    current = task.hparams.get("net")
    if isinstance(recorded, dict) and isinstance(current, dict) and dict(recorded) != dict(
            current):
        raise ValueError(f"checkpoint {path} holds the network {_describe_net(recorded)}, but "
                         f"this config builds {_describe_net(current)}: resume with the config "
                         f"it was trained with (its run_dir's config.yaml), or {fix}")


def checkpoint_step(path) -> int:
    """The global step a Lightning checkpoint was saved at (-1 when it records none)."""
    return int(_read(path).get("global_step", -1))
