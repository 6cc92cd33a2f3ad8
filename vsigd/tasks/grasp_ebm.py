"""Stage 2: the grasp energy model E_theta(H, sigma | object), trained by denoising score
matching on SE(3) and sampled by annealed Langevin dynamics (+ GrOpt).

    python -m vsigd fit --config configs/grasp_ebm.yaml \\
        --model.init_args.shape_ckpt runs/shape_vae/checkpoints/last.ckpt

The object enters through a trained ShapeVAE (``shape_ckpt``): its decoded planes pi_hat for the
object's cloud, computed once per object, are queried at the energy network's gripper-attached
points moved by the grasp into the normalised shape frame. Grasps stay metric (``T_ctr_grasp``,
vsigd.diffusion.lie); only the queries are normalised, so the model is size-invariant in what it
reads and metric in what it outputs. ``finetune_shape`` trains the shape model along.
Batches of cloud variants (vsigd.data.grasp_data, ``cloud_variants``) have each variant's code
computed once an epoch and kept (``shape_codes``): the frozen shape model's output is the same
for the same cloud, so the steps that show a variant again skip its encoding.

The checkpoint carries the shape model itself, so inference needs only this one file.
"""

from __future__ import annotations

import torch
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from vsigd.diffusion.dsm import WEIGHTINGS, dsm_loss
from vsigd.diffusion.lie import TRANSLATION_SCALE
from vsigd.diffusion.schedule import SIGMA_MAX, SIGMA_MIN, NoiseSchedule
from vsigd.nets.conditioned_energy import ConditionedEnergy
from vsigd.nets.grasp_energy import GraspEnergyNet
from vsigd.sampling.gropt import GrOptConfig
from vsigd.sampling.langevin import LangevinConfig
from vsigd.sampling.selection import SelectionConfig
from vsigd.sampling.settings import GraspSettings
from vsigd.tasks.shape_conditioning import ShapeConditionedTask, resolve_shape_model


class GraspEBMTask(ShapeConditionedTask):
    stage = "grasp_ebm"
    monitor = "val/dsm_loss"

    def __init__(self, net: GraspEnergyNet, shape_ckpt: str | None = None,
                 shape_config: dict | None = None, finetune_shape: bool = False,
                 sigma_min: float = SIGMA_MIN, sigma_max: float = SIGMA_MAX,
                 num_levels: int = 50, level_power: float = 0.5,
                 translation_scale: float = TRANSLATION_SCALE,
                 weighting: str = "sigma", sampler: LangevinConfig | None = None,
                 gropt: GrOptConfig | None = None, selection: SelectionConfig | None = None,
                 ema_decay: float = 0.0, lr: float = 1e-3, weight_decay: float = 0.0,
                 lr_schedule: str = "cosine", warmup_steps: int = 100):
        """
        Args:
            net: the energy network (vsigd.nets.grasp_energy.GraspEnergyNet).
            shape_ckpt: a ShapeVAE checkpoint (stage shape_vae) whose network conditions E.
            shape_config: the shape network's {class_path, init_args}; this task's checkpoints
                store it (and the weights), so they load without ``shape_ckpt``. Takes
                precedence over ``shape_ckpt``.
            finetune_shape: train the shape network with the energy (default: frozen).
            sigma_min, sigma_max, num_levels, level_power: the training noise levels (scaled
                units) and how often each is drawn (vsigd.diffusion.schedule gives the reasons).
            translation_scale: scaled units per metre of the Lie algebra (SE(3)-DiF's 8).
            weighting: "sigma" or "none" (vsigd.diffusion.dsm).
            sampler, gropt, selection: the defaults for sampling with this model.
            ema_decay: keep an exponential moving average of the energy network's weights
                (``torch.optim.swa_utils``), updated every step, for validation and sampling;
                0 samples with the raw weights.
        """
        super().__init__(lr, weight_decay, lr_schedule, warmup_steps)
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
        self.save_hyperparameters()
        shape_net, shape_config = resolve_shape_model(shape_config, shape_ckpt, "GraspEBMTask")
        self.shape_config = shape_config
        self.shape_net = shape_net
        self.finetune_shape = finetune_shape
        self.shape_net.requires_grad_(finetune_shape)
        self.net = net
        self.schedule = NoiseSchedule(sigma_min, sigma_max, num_levels, level_power)
        with torch.no_grad():  # fixes the lazy per-point map's input width to the shape model's
            width = self.conditioned_energy().input_width
            self.net(torch.zeros(1, net.num_points, width), torch.zeros(1))
        if not 0 <= ema_decay < 1:
            raise ValueError(f"ema_decay must be in [0, 1), got {ema_decay}")
        self.ema = (AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(ema_decay),
                                  use_buffers=True) if ema_decay > 0 else None)
        if self.ema is not None:
            self.ema.requires_grad_(False)  # averaged, never optimised
        self.translation_scale = translation_scale
        self.weighting = weighting
        # a setting the training config leaves out is its dataclass's default (LightningCLI
        # stores the config as given, so a checkpoint follows the defaults of the code that
        # loads it; those defaults are documented in docs/grasp_model.md)
        self.sampler = sampler or LangevinConfig()
        self.gropt = gropt or GrOptConfig()
        self.selection = selection or SelectionConfig()
        self._codes = {}  # variant key -> its shape code, this epoch's (shape_codes)

    def train(self, mode: bool = True):
        super().train(mode)
        if not self.finetune_shape:
            self.shape_net.eval()
        return self

    # --- the conditioned energy (vsigd.nets.conditioned_energy) -------------------------------

    def conditioned_energy(self, averaged: bool = False) -> ConditionedEnergy:
        """E(T, sigma | object) over this task's networks; ``averaged``: with the EMA weights
        (when the task keeps them)."""
        net = self.ema.module if averaged and self.ema is not None else self.net
        return ConditionedEnergy(self.shape_net, net, self.schedule, self.finetune_shape)

    def shape_codes(self, energy: ConditionedEnergy, batch) -> torch.Tensor:
        """The shape codes of a batch: encoded afresh, or for a batch of cloud variants, each
        variant's code from the first step of the epoch that showed it (its own
        ``num_points`` points, not the batch's padding)."""
        if "variant" not in batch:
            return energy.encode(batch["points"])
        if self.finetune_shape:
            raise ValueError("cloud_variants keeps the frozen shape model's codes; with "
                             "finetune_shape: true the model changes every step: set "
                             "data.init_args.cloud_variants=0")
        for b, key in enumerate(batch["variant"]):
            if key not in self._codes:
                n = int(batch["num_points"][b])
                self._codes[key] = energy.encode(batch["points"][b:b + 1, :n])
        return torch.cat([self._codes[key] for key in batch["variant"]])

    def on_train_epoch_start(self):
        self._codes.clear()  # the variants are drawn afresh every epoch

    def on_train_batch_end(self, outputs, batch, batch_idx):
        if self.ema is not None:
            self.ema.update_parameters(self.net)

    # --- training --------------------------------------------------------------------------------

    def _loss(self, batch, generator=None, averaged: bool = False, sigma=None, code=None):
        """The batch's DSM loss; ``code``: its shape codes where the caller has them already
        (benchmarks/profile_training.py times the encoding apart)."""
        energy = self.conditioned_energy(averaged)
        code = self.shape_codes(energy, batch) if code is None else code
        return dsm_loss(lambda T, s: energy(code, T, batch["scale"], s, batch["points"]),
                        batch["T_ctr_grasp"], self.schedule, self.translation_scale,
                        self.weighting, generator=generator, sigma=sigma)

    def dsm_by_level(self, batch, sigmas, seed: int = 0) -> list[dict]:
        """The DSM loss of one batch at each fixed level, against a zero score's: where the
        model learned the score and where it did not (benchmarks/dsm_by_level.py)."""
        out = []
        with torch.inference_mode(False), torch.enable_grad():
            batch = {k: v.clone() if torch.is_tensor(v) else v for k, v in batch.items()}
            for sigma in sigmas:
                r = self._loss(batch, torch.Generator().manual_seed(seed), averaged=True,
                               sigma=float(sigma))
                out.append({"sigma": float(sigma), "loss": float(r["loss"]),
                            "zero_score_loss": float(r["zero_score_loss"])})
        return out

    def training_step(self, batch, batch_idx):
        out = self._loss(batch)
        n = batch["T_ctr_grasp"].shape[:2].numel()
        self.log_dict({"train/dsm_loss": out["loss"], "train/score_l1": out["score_l1"]},
                      batch_size=n)
        self.log("loss", out["loss"], prog_bar=True, logger=False)
        return out["loss"]

    def _evaluate(self, batch, batch_idx, prefix):
        # the score needs autograd, which Lightning's evaluation loop turns off
        with torch.inference_mode(False), torch.enable_grad():
            batch = {k: v.clone() if torch.is_tensor(v) else v for k, v in batch.items()}
            generator = torch.Generator().manual_seed(batch_idx)
            out = self._loss(batch, generator, averaged=True)
        n = batch["T_ctr_grasp"].shape[:2].numel()
        self.log_dict({f"{prefix}/dsm_loss": out["loss"].detach(),
                       f"{prefix}/score_l1": out["score_l1"]}, batch_size=n, sync_dist=True,
                      prog_bar=prefix == "val")

    def validation_step(self, batch, batch_idx):
        self._evaluate(batch, batch_idx, "val")

    def test_step(self, batch, batch_idx):
        self._evaluate(batch, batch_idx, "test")

    # --- sampling: vsigd.grasping.GraspGenerator draws grasps with this model ------------------

    @property
    def settings(self) -> GraspSettings:
        """How grasps are drawn with this model by default: the sampler, selection and GrOpt
        settings of its training config (vsigd.grasping.GraspGenerator samples with them)."""
        return GraspSettings(sampler=self.sampler, selection=self.selection, gropt=self.gropt)
