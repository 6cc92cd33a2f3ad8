"""The frozen shape model a stage-2 task reads: built from its recorded config, or loaded from a
ShapeVAE checkpoint. Shared by the grasp energy (vsigd.tasks.grasp_ebm) and the grasp critic
(vsigd.tasks.grasp_critic), whose checkpoints both carry the shape network they were trained on.
"""

from __future__ import annotations

import importlib

import torch
from torch import nn


def build_module(config: dict) -> nn.Module:
    """An nn.Module from {class_path, init_args} (the form LightningCLI records networks in)."""
    try:
        module, name = config["class_path"].rsplit(".", 1)
        cls = getattr(importlib.import_module(module), name)
    except (KeyError, ValueError, ImportError, AttributeError) as e:
        raise ValueError(f"shape_config {config!r} does not name an importable class "
                         f"({e})") from e
    return cls(**config.get("init_args", {}))


def load_shape_model(path) -> tuple[nn.Module, dict | None]:
    """The network of a ShapeVAE checkpoint and its {class_path, init_args} when recorded."""
    from vsigd.tasks.checkpoints import load_task

    net = load_task(path, "shape_vae").net
    hparams = torch.load(path, map_location="cpu", weights_only=False,
                         mmap=True).get("hyper_parameters", {})
    config = hparams.get("net")
    return net, dict(config) if isinstance(config, dict) else None


def resolve_shape_model(shape_config: dict | None, shape_ckpt, task: str) -> tuple[nn.Module,
                                                                                dict | None]:
    """A stage-2 task's shape network: from its recorded config (its checkpoint's weights load
    after), else from a ShapeVAE checkpoint, else a ValueError that says how to get one."""
    if shape_config is not None:
        return build_module(shape_config), shape_config
    if shape_ckpt:
        return load_shape_model(shape_ckpt)
    raise ValueError(f"{task} needs a trained shape model: set model.init_args.shape_ckpt to a "
                     "ShapeVAE checkpoint (python -m vsigd fit --config configs/shape_vae.yaml)")
