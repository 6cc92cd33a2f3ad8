"""A learned grasp critic P(success | grasp, object), beyond the paper: it ranks the sampler's
candidates (vsigd.sampling.grasp_sampler) by predicted success instead of by energy.

    python -m vsigd fit --config configs/grasp_critic.yaml \\
        --model.init_args.shape_ckpt runs/shape_vae/checkpoints/last.ckpt

It reads the same shape features as the grasp energy: the frozen ShapeVAE's decoded planes for
the object's normalised cloud, queried at gripper-attached points (vsigd.nets.grasp_critic)
moved by the grasp, and is trained with binary cross-entropy on labelled grasps: the dataset's
successes and failures, and optionally simulator-labelled near misses and generator samples
(vsigd.data.critic_data, ``python -m vsigd label-grasps``). The checkpoint carries the shape
model, like GraspEBMTask's, so inference needs only this one file.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torchmetrics.classification import BinaryAccuracy, BinaryAUROC, MulticlassAccuracy

from vsigd.geometry.normalization import Normalization
from vsigd.nets.conditioned_energy import conditioning_inputs, hand_features, input_width
from vsigd.nets.grasp_critic import GraspCriticNet
from vsigd.tasks.shape_conditioning import ShapeConditionedTask, resolve_shape_model

SPLITS = ("train", "val", "test")


class GraspCriticTask(ShapeConditionedTask):
    stage = "grasp_critic"
    monitor = "val/bce"

    def __init__(self, net: GraspCriticNet, shape_ckpt: str | None = None,
                 shape_config: dict | None = None, pos_weight: float = 1.0, lr: float = 1e-3,
                 weight_decay: float = 1e-4, lr_schedule: str = "cosine",
                 warmup_steps: int = 100):
        """
        Args:
            net: the critic network (vsigd.nets.grasp_critic.GraspCriticNet).
            shape_ckpt: a ShapeVAE checkpoint (stage shape_vae) whose frozen network the critic
                reads (the one the grasp energy was trained on).
            shape_config: the shape network's {class_path, init_args}; this task's checkpoints
                store it (and the weights), so they load without ``shape_ckpt``. Takes
                precedence over ``shape_ckpt``.
            pos_weight: weight of a success's loss against a failure's (BCE's ``pos_weight``);
                1 because the data draws each item's grasps half successes, half failures.
        """
        super().__init__(lr, weight_decay, lr_schedule, warmup_steps)
        if pos_weight <= 0:
            raise ValueError(f"pos_weight must be positive, got {pos_weight}")
        self.save_hyperparameters()
        shape_net, shape_config = resolve_shape_model(shape_config, shape_ckpt, "GraspCriticTask")
        self.shape_config = shape_config
        self.shape_net = shape_net.requires_grad_(False)  # frozen: the energy's features
        self.net = net
        self.pos_weight = pos_weight
        with torch.no_grad():  # fixes the lazy per-point map's input width to the shape model's
            width = input_width(shape_net, net.positions, cloud_distance=net.cloud_distance,
                                cloud_offset=net.cloud_offset)
            self.net(torch.zeros(1, net.num_points, width))
        for split in SPLITS:  # torchmetrics keeps each split's running state apart
            setattr(self, f"{split}_accuracy", BinaryAccuracy())
            setattr(self, f"{split}_balanced_accuracy", MulticlassAccuracy(2, average="macro"))
            setattr(self, f"{split}_auroc", BinaryAUROC())

    def train(self, mode: bool = True):
        super().train(mode)
        self.shape_net.eval()  # frozen, never trained
        return self

    # --- the critic: shape code -> features at the hand -> logit ----------------------------

    @torch.no_grad()
    def encode(self, points_norm: torch.Tensor) -> torch.Tensor:
        """(B, P, 3) normalised clouds -> the shape code (the decoded planes) the critic reads."""
        return self.shape_net.decode(self.shape_net.encode(points_norm).mu)

    def logits(self, code, T_ctr_grasp: torch.Tensor, scale: torch.Tensor,
               cloud: torch.Tensor | None = None) -> torch.Tensor:
        """Success logits (B, N) of (B, N, 4, 4) grasps ``T_ctr_grasp`` (metres, the object
        frame moved to its normalisation centre) on B objects (code, scale (B,)); ``cloud``:
        their normalised clouds (B, M, 3), needed by a critic that reads distances to them."""
        if self.net.cloud_distance and cloud is None:
            raise ValueError("this critic reads distances to the cloud: pass cloud=")
        return self.net(hand_features(self.shape_net, code, T_ctr_grasp, scale,
                                      self.net.points_gripper, self.net.positions,
                                      cloud=cloud if self.net.cloud_distance else None,
                                      cloud_offset=self.net.cloud_offset))

    # --- training ---------------------------------------------------------------------------------

    def loss(self, batch) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean BCE, logits (B, K)) of a batch of vsigd.data.critic_data items."""
        logits = self.logits(self.encode(batch["points"]), batch["T_ctr_grasp"], batch["scale"],
                             batch["points"])
        weight = torch.tensor(self.pos_weight, dtype=logits.dtype, device=logits.device)
        return F.binary_cross_entropy_with_logits(logits, batch["success"],
                                                  pos_weight=weight), logits

    def _step(self, batch, split: str):
        loss, logits = self.loss(batch)
        logits, target = logits.detach().flatten(), batch["success"].flatten().long()
        metrics = {"accuracy": (logits > 0).long(), "balanced_accuracy": (logits > 0).long(),
                   "auroc": torch.sigmoid(logits)}
        for name, preds in metrics.items():
            metric = getattr(self, f"{split}_{name}")
            metric.update(preds, target)
            self.log(f"{split}/{name}", metric, on_step=False, on_epoch=True,
                     prog_bar=split == "val" and name == "auroc")
        self.log(f"{split}/bce", loss, batch_size=target.numel(), prog_bar=split == "val",
                 sync_dist=split != "train")
        return loss

    def training_step(self, batch, batch_idx):
        loss = self._step(batch, "train")
        self.log("loss", loss, prog_bar=True, logger=False)
        return loss

    def validation_step(self, batch, batch_idx):
        self._step(batch, "val")

    def test_step(self, batch, batch_idx):
        self._step(batch, "test")

    # --- inference (vsigd.sampling.grasp_sampler ranks candidates by it) --------------------------

    def cost_fn(self, clouds: list[np.ndarray], norms, seed: int = 0):
        """-log P(success) as a differentiable cost of poses T_ctr_grasp (B, N, 4, 4) in each
        cloud's centred frame (``norms``, as the sampler fits them): the critic's guidance in
        the sampler's noise-free steps (vsigd.sampling.grasp_sampler)."""
        self.eval()
        with torch.no_grad():  # the gradient is the pose's; the shape code is a constant here
            code, scale, cloud = conditioning_inputs(
                self.encode, clouds, norms, np.random.default_rng(seed), self.device)
        return lambda T: -F.logsigmoid(self.logits(code, T, scale, cloud))

    @torch.no_grad()
    def log_prob(self, clouds: list[np.ndarray], T_obj_grasp: np.ndarray,
                 seed: int = 0) -> np.ndarray:
        """log P(success) (B, M) of grasps (B, M, 4, 4) T_obj_grasp on B objects' clouds
        ((P_b, 3) metres, each grasp in its cloud's frame).

        Each cloud's normalisation is fitted to the whole cloud, and a cloud above
        MAX_ENCODER_POINTS is subsampled (``seed``) before encoding, exactly as the sampler
        conditions the energy (vsigd.nets.conditioned_energy).
        """
        T_obj_grasp = np.asarray(T_obj_grasp, dtype=np.float64)
        if T_obj_grasp.ndim != 4 or T_obj_grasp.shape[0] != len(clouds) or \
                T_obj_grasp.shape[2:] != (4, 4):
            raise ValueError(f"log_prob: expected grasps (B={len(clouds)}, M, 4, 4) for "
                             f"{len(clouds)} clouds, got {T_obj_grasp.shape}")
        was_training = self.training
        self.eval()
        try:
            clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
            norms = [Normalization.fit(c) for c in clouds]
            code, scale, cloud = conditioning_inputs(
                self.encode, clouds, norms, np.random.default_rng(seed), self.device)
            T_ctr = T_obj_grasp.copy()
            T_ctr[..., :3, 3] -= np.stack([n.center for n in norms])[:, None]
            T_ctr = torch.as_tensor(T_ctr, dtype=torch.float32, device=self.device)
            out = F.logsigmoid(self.logits(code, T_ctr, scale, cloud)).double().cpu().numpy()
            return out
        finally:
            self.train(was_training)
