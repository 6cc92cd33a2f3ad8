# Stage 2 as the paper builds it: ReLU energy, 32 random gripper query points, raw weights.
# configs/grasp_ebm.yaml departs from it where a change measured better (docs/journal,
# "ACRONYM subset");
# this config keeps the paper's method reproducible beside it.
#   python -m vsigd fit --config configs/grasp_ebm_paper.yaml \
#       [data.init_args.root=data/demo] [model.init_args.shape_ckpt=...]
# Needs a trained ShapeVAE (configs/shape_vae.yaml). Sized for ~18 CPU minutes on a few dozen
# objects; see docs/grasp_model.md for every choice and docs/benchmarks.md for the timings.
seed_everything: 0
run_dir: runs/grasp_ebm_paper
wandb: true
trainer:
  max_epochs: 100  # the demo's validation SR still rose from 40 to 80 epochs (docs/journal, "The
  # first demo run")
  accelerator: auto
  devices: auto
  precision: 32-true
  gradient_clip_val: 1.0  # a guard against rare large steps, not a tuned value
  log_every_n_steps: 10
  check_val_every_n_epoch: 5
  callbacks:
    # simulated SR and EMD of sampled grasps on held-out objects, with a picture (val/sr)
    - class_path: vsigd.callbacks.grasp_validation.GraspValidationCallback
      init_args:
        every_n_epochs: 10
        num_objects: 4
        num_grasps: 32  # x 4 objects: ~5 s of sampling and simulation on 2 cores
        num_points: 1024
        workers: 2
model:
  class_path: vsigd.tasks.grasp_ebm.GraspEBMTask
  init_args:
    shape_ckpt: runs/shape_vae/checkpoints/last.ckpt
    finetune_shape: false  # the paper's two stages: the shape model stays as stage 1 left it
    # noise levels (scaled units, vsigd.diffusion.schedule): SE(3)-DiF's top, 0.74; its bottom,
    # 0.0032 (0.4 mm), is below what plane features on a ~5 mm grid resolve and below the
    # sampler's last level (0.02), so 0.01
    sigma_min: 0.01
    sigma_max: 0.74
    num_levels: 50
    level_power: 0.5  # coarse levels drawn more often (vsigd.diffusion.schedule gives the reason)
    translation_scale: 8.0  # scaled units per metre, SE(3)-DiF's
    weighting: sigma
    lr: 1.0e-3  # chosen over 5e-4 for short CPU trainings (that comparison has no script here)
    warmup_steps: 100
    net:
      class_path: vsigd.nets.grasp_energy.GraspEnergyNet
      init_args:
        query_points: gripper  # hand surface + closing region; "box" is SE(3)-DiF's
        num_points: 32
        positions: true  # the queries' coordinates beside their features (plane features alone are bilinear on a ~5 mm grid)
        point_dim: 16
        hidden: 256
        layers: 10  # the paper's
        dropout: 0.1  # lighter than SE(3)-DiF's 0.2, for short CPU trainings
        noise_dim: 64
        fourier_scale: 4.0
        head_hidden: 256
        activation: relu  # the paper's
    # the sampler: LangevinConfig's defaults (vsigd.sampling.langevin); the selection and GrOpt
    # where they differ from their dataclasses' (vsigd.sampling.selection, vsigd.sampling.gropt)
    selection:  # sample 2x, keep what the cloud does not rule out
      oversample: 2  # doubles the sampling time, within the paper's budget (docs/benchmarks.md)
      max_oversample: null  # no refill
      mirror_tolerance: null  # no guess of a view's far side: the paper's selection sees the cloud only
      view_oversample: null  # a view draws as many candidates as a whole cloud, as in the paper
    gropt:
      far_side: false  # the paper's GrOpt sees the cloud only
data:
  class_path: vsigd.data.grasp_data.GraspDataModule
  init_args:
    root: data/demo
    batch_size: 8  # objects; x num_grasps = 256 grasps per step
    num_grasps: 32
    num_workers: 1
    num_points: [128, 2048]  # the paper's 128..2048
    cloud: mixed  # full clouds and single rendered views with their valid grasps, half each
    partial_prob: 0.5
    rotate: true
    repeats: 8
