# Stage 2: the grasp energy model, trained by denoising score matching on SE(3).
#   python -m vsigd fit --config configs/grasp_ebm.yaml \
#       [data.init_args.root=data/demo] [model.init_args.shape_ckpt=...]
# Needs a trained ShapeVAE (configs/shape_vae.yaml). Sized for ~18 CPU minutes on a few dozen
# objects; see docs/grasp_model.md for every choice and docs/benchmarks.md for the timings.
seed_everything: 0
run_dir: runs/grasp_ebm
wandb: true
trainer:
  max_epochs: 100  # the demo's validation SR still rose from 40 to 80 epochs (docs/journal, "The
  # first demo run"); make acronym trains 70 (vsigd.commands.demo)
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
    ema_decay: 0.999  # sample with averaged weights: a ~1000-step window, a few epochs
    net:
      class_path: vsigd.nets.grasp_energy.GraspEnergyNet
      init_args:
        query_points: pads  # hand surface + a fixed grid on the pads; "gripper": random ones
        num_points: 16  # on the hand's surface, besides the 30 grid points
        positions: true  # the queries' coordinates beside their features (plane features alone are bilinear on a ~5 mm grid)
        # each query's distance to the nearest cloud point: the plane features alone do not
        # place the pads at the surface; with it more than twice as many grasps held at the
        # same budget (docs/journal, "Geometry at the pads")
        cloud_distance: true
        # and the vector to that point in the gripper's frame (which side of a pad the surface
        # is on): more held than with the distance alone (docs/journal, "`make acronym` end to
        # end, and the cloud offsets")
        cloud_offset: true
        # the shape model's decoded SDF at each query as well: no gain beside the cloud features
        # for nearly twice the sampling time, and fewer grasps held instead of them (docs/journal,
        # "The energy's geometry input")
        sdf_values: false
        point_dim: 16
        hidden: 256
        layers: 10  # the paper's
        dropout: 0.1  # lighter than SE(3)-DiF's 0.2, for short CPU trainings
        noise_dim: 64
        fourier_scale: 4.0
        head_hidden: 256
        activation: silu  # smooth: a ReLU energy's score is piecewise constant in the pose
        # the full FiLM map (most of the network's multiply-adds). 128, a bottleneck: sampling
        # faster, but fewer grasps held on the ACRONYM validation and test splits (docs/journal,
        # "A cheaper sampler step"), so an option, not the default
        film_rank: null
    # sampler, selection, gropt: the sampling settings of this model, each default (and the
    # reason for it) in its dataclass: vsigd.sampling.langevin.LangevinConfig,
    # vsigd.sampling.selection.SelectionConfig, vsigd.sampling.gropt.GrOptConfig. Set one here
    # to train a model that samples otherwise, or override it at sampling time (selection.*=...
    # on grasp and evaluate); --print_config shows them all.
data:
  class_path: vsigd.data.grasp_data.GraspDataModule
  init_args:
    root: data/demo
    batch_size: 8  # objects; x num_grasps = 256 grasps per step
    num_grasps: 32
    num_workers: 1
    num_points: [128, 2048]  # every cloud size evaluated (the paper's 128..2048)
    cloud: mixed  # full clouds and single rendered views with their valid grasps, half each
    partial_prob: 0.5
    # about the vertical only: clouds are expected in a z-up (gravity-aligned) frame, as
    # ACRONYM's objects and a robot's world frame are; `true` (any rotation, the paper config's)
    # held half as many grasps on validation at the same budget (docs/journal, "The levers one
    # by one")
    rotate: z
    repeats: 8
    # partial views as a depth sensor at this level sees them (vsigd.data.depth_noise: 1 = a
    # RealSense D435: mm-scale axial noise growing with depth squared, lost edge pixels, a few mm
    # of registration error), drawn afresh per item; for a model meant for real camera clouds.
    # Off (0) by default: the clean rendered views.
    # view_noise: 1.0
    # clouds per object and epoch: 0, a fresh cloud for every item; 1, one cloud an epoch (drawn
    # afresh each epoch) that the frozen shape model encodes once instead of once an item
    # (vsigd.data.grasp_data): 1.29-1.36x the steps per second at the same DSM loss, SR +0.3
    # points on validation but -1.7 on test (docs/benchmarks.md, "Stage 2 training"): an option
    cloud_variants: 0
