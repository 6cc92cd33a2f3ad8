"""LightningCLI wiring for `python -m vsigd fit|validate|test|predict --config <stage>.yaml`.

What it adds to LightningCLI:
- ``run_dir`` (top-level key): one stable folder per run holding ``config.yaml`` (the resolved
  config), ``checkpoints/last.ckpt`` and the best checkpoint by the task's monitored metric,
  ``logs/version_<n>/metrics.csv`` (one per attempt, so a resumed run keeps the earlier ones;
  ``vsigd.utils.runs.read_metrics`` joins them) and offline wandb files. A rerun (or a SLURM
  requeue) of ``fit`` with the same ``run_dir`` resumes from whichever of ``last.ckpt`` and the
  mid-epoch ``hpc_ckpt_<n>.ckpt`` SLURM's SIGUSR1 makes Lightning write is further on, instead
  of starting over (a checkpoint of another stage or network is refused, naming both);
  ``run_dir/COMPLETED`` marks a run whose ``fit`` finished.
- DDP (``trainer.strategy=ddp``): each rank its own seed once the ranks exist
  (``DistinctRankSeeds``) and its own objects (vsigd.data.distributed); docs/cluster.md.
- Loggers: CSV always (plain files, read by the evaluator and tests) plus wandb when
  ``wandb: true`` (the default): offline unless ``WANDB_MODE=online``, so no account is needed.
- OmegaConf interpolation in configs (``parser_mode="omegaconf"``); unknown keys are errors
  that name the key (jsonargparse's checking).
"""

from __future__ import annotations

import hashlib
import logging
import os
import random
import warnings
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch import Trainer
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningCLI, SaveConfigCallback
from lightning.pytorch.loggers import CSVLogger

from vsigd.tasks.checkpoints import check_resumable, checkpoint_step
from vsigd.utils.files import write_json_atomic, write_text_atomic

# Resuming writes into the run's own checkpoint folder by design.
warnings.filterwarnings("ignore", message=r"Checkpoint directory .* exists and is not empty")
# Training items are fresh random draws (vsigd.data.items.ObjectItems) in an order drawn from
# torch's stream (a RandomSampler's, or vsigd.data.distributed's under DDP), so an epoch resumed
# from a mid-epoch checkpoint (SLURM's SIGUSR1) draws its remaining steps afresh: no data loader
# state is needed to carry on.
warnings.filterwarnings("ignore", message=r"You're resuming from a checkpoint that ended before")
# vsigd.cli hands LightningCLI its arguments (key=value rewritten as options) on purpose.
warnings.filterwarnings("ignore", message=r"LightningCLI's args parameter is intended")


def run_checkpoints(run_dir: Path, model) -> list[ModelCheckpoint]:
    """``last.ckpt`` at the end of every epoch, plus the best checkpoint by the task's
    ``monitor``, in ``run_dir/checkpoints``.

    ``last.ckpt`` has a callback of its own: Lightning's ``save_last`` (2.6) writes it only when
    the best checkpoint is written, so a run whose monitored metric stopped improving kept an
    early epoch under the name "last" (a shape model stopped at epoch 4 of 30) and a killed run
    resumed from there. The monitored metric and its mode come from the LightningModule
    (``monitor``, ``monitor_mode`` attributes), so each stage's YAML need not repeat them.
    """
    folder = str(run_dir / "checkpoints")
    last = ModelCheckpoint(dirpath=folder, filename="last", monitor=None, save_top_k=1,
                           save_on_train_epoch_end=True, enable_version_counter=False)
    monitor = getattr(model, "monitor", None)
    if not monitor:
        return [last]
    return [last, ModelCheckpoint(dirpath=folder, monitor=monitor, save_top_k=1,
                                  mode=getattr(model, "monitor_mode", "min"),
                                  filename="best-{epoch:03d}")]


COMPLETED = "COMPLETED"


class MarkCompleted(L.Callback):
    """Writes ``run_dir/COMPLETED`` when ``fit`` ends normally (not interrupted): the demo
    and job scripts skip a stage whose run folder has it, and resume one that has not."""

    def __init__(self, run_dir: Path):
        self.path = Path(run_dir) / COMPLETED

    def on_fit_end(self, trainer, pl_module):
        if trainer.is_global_zero and not trainer.interrupted and not trainer.fast_dev_run:
            write_json_atomic(self.path, {"epoch": trainer.current_epoch,
                                          "global_step": trainer.global_step})


class DistinctRankSeeds(L.Callback):
    """Under DDP every process starts from the same seed (``seed_everything``); this moves each
    rank's random streams apart (seed + rank) once the ranks exist, so they draw their own
    cloud subsets, rotations and DSM noise instead of the same ones. The networks' initial
    weights are unaffected: DDP copies rank 0's to the others. One process keeps its seed."""

    def setup(self, trainer, pl_module, stage):
        if trainer.world_size > 1:
            seed = torch.initial_seed() + trainer.global_rank
            torch.manual_seed(seed)
            np.random.seed(seed % 2**32)
            random.seed(seed)


def resume_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint a rerun of ``fit`` in ``run_dir`` resumes from: the one further on of
    ``checkpoints/last.ckpt`` (written at every epoch's end) and Lightning's
    ``hpc_ckpt_<n>.ckpt`` (written mid-epoch when SLURM sends SIGUSR1 before a time limit or a
    preemption, jobs/train.sbatch) by their step, or None for a new run."""
    found = [p for p in [run_dir / "checkpoints" / "last.ckpt", *run_dir.glob("hpc_ckpt_*.ckpt")]
             if p.is_file()]
    # the one further on (a copy of the folder can reorder the files' times)
    return max(found, key=checkpoint_step, default=None)


def is_completed(run_dir) -> bool:
    return (Path(run_dir) / COMPLETED).is_file()


def default_loggers(run_dir: Path, use_wandb: bool):
    loggers = [CSVLogger(save_dir=str(run_dir), name="logs")]
    if use_wandb:
        try:
            from lightning.pytorch.loggers import WandbLogger
        except ImportError:  # wandb missing: CSV alone still records everything
            return loggers
        online = os.environ.get("WANDB_MODE", "offline") == "online"
        # a stable id per run folder: a resumed run appends to the same wandb run
        run_id = hashlib.sha1(str(run_dir.resolve()).encode()).hexdigest()[:12]
        loggers.append(WandbLogger(project=os.environ.get("WANDB_PROJECT", "vsigd"),
                                   name=run_dir.name, save_dir=str(run_dir), offline=not online,
                                   id=run_id, resume="allow"))
    return loggers


class SaveConfigToRunDir(SaveConfigCallback):
    """The resolved config as ``run_dir/config.yaml`` (rewritten by each attempt)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, save_to_log_dir=False, **kwargs)

    def save_config(self, trainer, pl_module, stage) -> None:
        if trainer.is_global_zero:
            path = Path(trainer.default_root_dir) / self.config_filename
            write_text_atomic(path, self.parser.dump(self.config, skip_unset=False))


class VSIGDCLI(LightningCLI):
    def add_arguments_to_parser(self, parser):
        parser.add_argument("--run_dir", type=str, default="runs/default",
                            help="folder for this run's config, checkpoints and logs")
        parser.add_argument("--wandb", type=bool, default=True,
                            help="also log to wandb (offline unless WANDB_MODE=online)")

    def _run_dir(self) -> Path:
        return Path(self.config[self.subcommand]["run_dir"])

    def instantiate_trainer(self, **kwargs) -> Trainer:
        run_dir = self._run_dir()
        trainer_cfg = self._get(self.config_init, "trainer", default={})
        kwargs.setdefault("default_root_dir", str(run_dir))
        if trainer_cfg.get("logger") in (None, True):
            kwargs["logger"] = default_loggers(run_dir, self.config[self.subcommand]["wandb"])
        callbacks = list(trainer_cfg.get("callbacks") or [])
        if not any(isinstance(c, ModelCheckpoint) for c in callbacks):
            callbacks.extend(run_checkpoints(run_dir, self.model))
        callbacks += [MarkCompleted(run_dir), DistinctRankSeeds()]
        kwargs["callbacks"] = callbacks
        return super().instantiate_trainer(**kwargs)

    def before_fit(self):
        cfg = self.config_init["fit"]
        resume = resume_checkpoint(self._run_dir())
        if cfg.get("ckpt_path") is None and resume and not self.trainer.fast_dev_run:
            check_resumable(resume, self.model)  # before anything in the run folder changes
            print(f"resuming from {resume}")
            cfg["ckpt_path"] = str(resume)
        (self._run_dir() / COMPLETED).unlink(missing_ok=True)  # set again when this fit ends


class _DropAdvert(logging.Filter):
    """Lightning prints a hosted-logger advert at every start; it tells our users nothing."""

    def filter(self, record):
        return "litlogger" not in record.getMessage()


def lightning_main(args=None, run: bool = True) -> VSIGDCLI:
    logging.getLogger("lightning.pytorch.utilities.rank_zero").addFilter(_DropAdvert())
    return VSIGDCLI(
        parser_kwargs={"parser_mode": "omegaconf"},
        save_config_callback=SaveConfigToRunDir,
        seed_everything_default=0,
        subclass_mode_model=True,
        subclass_mode_data=True,
        args=args,
        run=run,
    )
