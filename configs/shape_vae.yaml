# Stage 1: ShapeVAE (PointNet -> triplanes -> VAE -> SIREN SDF), sized to train on a CPU.
#   python -m vsigd fit --config configs/shape_vae.yaml [data.init_args.root=data/demo]
# Diffusion-SDF's sizes (GPU): resolution 64, 256 channels; see docs/results.md for the budget.
# The shape model that decodes surfaces (about half the Chamfer distance on the ACRONYM test
# split, docs/results.md) is configs/shape_vae_completion.yaml, added on top of this one; it is
# not the default because the GraspEBMs trained on it held fewer grasps on validation
# (docs/journal, "Grasps on the completing shape model at its KL weight").
seed_everything: 0
run_dir: runs/shape_vae
wandb: true
trainer:
  max_epochs: 60
  accelerator: auto
  devices: auto
  precision: 32-true  # 16-mixed on a GPU (jobs/train.sbatch gives each stage its precision)
  log_every_n_steps: 10
  check_val_every_n_epoch: 5
  callbacks:
    - class_path: vsigd.callbacks.reconstruction.ReconstructionCallback
      init_args:
        every_n_epochs: 20
        num_objects: 4
model:
  class_path: vsigd.tasks.shape_vae.ShapeVAETask
  init_args:
    beta_kl: 1.0e-5  # the paper's value
    # Diffusion-SDF's 1e-4 converges too slowly for a CPU budget: compare val/loss against the
    # same run with model.init_args.lr=1.0e-4
    lr: 5.0e-4
    warmup_steps: 100
    # an autoencoder for 300 steps, then the VAE with the KL's weight ramped over 300 more: from
    # the first step the posterior collapsed onto the prior on the ACRONYM subset (docs/journal,
    # "Shape inference on these objects"); the paper's VAE from the first step: 0 here and
    # net.init_args.init_logvar 0
    kl_warmup_steps: 300
    net:
      class_path: vsigd.nets.shape_vae.TriplaneShapeVAE
      init_args:
        channels: 32
        resolution: 32
        pointnet_hidden: 64
        pointnet_blocks: 3
        vae_hidden: 64
        latent_channels: 8
        vae_downsample: 2
        decoder: siren  # the paper's; "relu": configs/shape_vae_completion.yaml
        decoder_hidden: 128
        decoder_layers: 4
        init_logvar: -6.0  # the encoder's first sigma 0.05, below the latent's small initial means
data:
  class_path: vsigd.data.shape_data.ShapeDataModule
  init_args:
    root: data/demo
    batch_size: 8
    num_workers: 1
    num_points: [128, 2048]  # one model for every cloud size evaluated (the paper: 128..2048)
    num_queries: 4096
    cloud: mixed  # full-cloud subsets and rendered partial views, half each
    partial_prob: 0.5
    rotate: true
    repeats: 4
