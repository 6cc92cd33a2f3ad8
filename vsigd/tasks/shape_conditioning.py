"""The frozen shape model a stage-2 task reads: built from its recorded config, or loaded from a
ShapeVAE checkpoint. Shared by the grasp energy (vsigd.tasks.grasp_ebm) and the grasp critic
(vsigd.tasks.grasp_critic), whose checkpoints both carry the shape network they were trained on.
"""

from __future__ import annotations

import importlib

import torch
from torch import nn

from vsigd.tasks.base import BaseTask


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


def describe_shape_config(config: dict) -> str:
    """'TriplaneShapeVAE(channels=32, resolution=32, ...)' for error messages."""
    args = ", ".join(f"{k}={v}" for k, v in sorted((config.get("init_args") or {}).items()))
    return f"{str(config.get('class_path', '?')).rsplit('.', 1)[-1]}({args})"


def check_same_shape_model(recorded: dict | None, current: dict | None, task: str) -> None:
    """A ValueError naming both shape models when a checkpoint trained on one is loaded over
    another (say a ShapeVAE of another resolution or channel count): the weights could not
    load, and a tensor-shape traceback would not say why."""
    if recorded is None or current is None:
        return
    same_class = recorded.get("class_path") == current.get("class_path")
    if same_class and dict(recorded.get("init_args") or {}) == dict(current.get("init_args")
                                                                    or {}):
        return
    raise ValueError(
        f"{task}: the checkpoint was trained on the shape model "
        f"{describe_shape_config(recorded)}, but this run's shape model is "
        f"{describe_shape_config(current)}; resume with the ShapeVAE checkpoint it was trained "
        "on (model.init_args.shape_ckpt), or train this stage anew in another run_dir")


class ShapeConditionedTask(BaseTask):
    """A stage-2 task reading a shape model (``self.shape_net``, its ``self.shape_config``): its
    checkpoints carry that model's config beside its weights, so they load without the
    ShapeVAE checkpoint, and loading one over another shape model names both."""

    shape_config: dict | None

    def on_save_checkpoint(self, checkpoint):
        super().on_save_checkpoint(checkpoint)
        if self.shape_config is not None:  # the weights are in the state dict
            checkpoint["hyper_parameters"]["shape_config"] = self.shape_config

    def on_load_checkpoint(self, checkpoint):
        super().on_load_checkpoint(checkpoint)
        recorded = (checkpoint.get("hyper_parameters") or {}).get("shape_config")
        check_same_shape_model(recorded, self.shape_config, type(self).__name__)
