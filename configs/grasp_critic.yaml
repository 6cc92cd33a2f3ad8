# A learned grasp critic P(success | grasp, object) (beyond the paper): ranks the grasp model's
# oversampled candidates by predicted success (vsigd/tasks/grasp_critic.py, docs/grasp_model.md).
#   python -m vsigd fit --config configs/grasp_critic.yaml \
#       [data.init_args.root=data/demo] [model.init_args.shape_ckpt=...] \
#       [data.init_args.extra_labels=data/demo/extra_labels.h5]   # python -m vsigd label-grasps
# Needs the trained ShapeVAE the grasp energy reads (configs/shape_vae.yaml). Sized for ~100
# objects on 2 CPU cores: the network is small and the shape model is frozen.
seed_everything: 0
run_dir: runs/grasp_critic
wandb: true
trainer:
  # ~100 train objects x 8 repeats / 8 a batch: ~100 steps an epoch; its time on the ACRONYM
  # subset is in docs/journal ("A critic for make acronym's GraspEBM", with the command)
  max_epochs: 40
  accelerator: auto
  devices: auto
  precision: 32-true
  gradient_clip_val: 1.0  # a guard only
  log_every_n_steps: 10
  check_val_every_n_epoch: 2  # validation is cheap (no sampling, no simulation)
model:
  class_path: vsigd.tasks.grasp_critic.GraspCriticTask
  init_args:
    shape_ckpt: runs/shape_vae/checkpoints/last.ckpt  # the one the grasp energy reads
    pos_weight: 1.0  # items are drawn half successes, half failures: balanced already
    lr: 1.0e-3
    weight_decay: 1.0e-4  # a little: a few hundred objects' labels are easy to memorise
    warmup_steps: 100
    net:
      class_path: vsigd.nets.grasp_critic.GraspCriticNet
      init_args:
        num_points: 64  # twice the energy's: one forward pass per candidate, no gradient steps
        closing_fraction: 0.75  # success is decided between the pads, mm by mm
        positions: true  # the query points' coordinates beside their features, as the energy
        # each query's distance and offset to the nearest cloud point, as the energy's: with
        # the plane features alone the critic ranked no better than the energy (docs/journal,
        # "`make acronym` end to end, and the cloud offsets")
        cloud_distance: true
        cloud_offset: true
        point_dim: 16
        hidden: 256
        layers: 3
        dropout: 0.1  # the labels are noisy (FleX's and our simulator's disagree on some)
data:
  class_path: vsigd.data.critic_data.GraspCriticDataModule
  init_args:
    root: data/demo
    batch_size: 8  # objects; x num_grasps = 512 labelled grasps per step
    num_grasps: 64  # half successes, half failures
    num_workers: 1
    num_points: [128, 2048]  # the range the ShapeVAE and the grasp energy train on
    cloud: mixed  # full clouds and single rendered views, half each, as the grasp energy
    partial_prob: 0.5
    rotate: z  # about the vertical: ACRONYM objects and a robot world frame are z-up
    repeats: 8
    extra_labels: null  # a file of `python -m vsigd label-grasps`: near misses, generator samples
    extra_fraction: 0.5  # of each class, from the extra labels where an object has some
    # view_noise: 1.0  # noisy partial views, as configs/grasp_ebm.yaml's (off by default)
