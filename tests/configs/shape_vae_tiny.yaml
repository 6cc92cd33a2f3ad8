# A few seconds of training on the tiny test shards (tests pass data.init_args.root).
seed_everything: 0
run_dir: runs/test_shape_vae
wandb: false
trainer:
  max_epochs: 1
  accelerator: cpu
  devices: 1
  log_every_n_steps: 1
  enable_progress_bar: false
  callbacks:
    - class_path: vsigd.callbacks.reconstruction.ReconstructionCallback
      init_args: {every_n_epochs: 1, num_objects: 1, num_points: 256, resolution: 16, samples: 500}
model:
  class_path: vsigd.tasks.shape_vae.ShapeVAETask
  init_args:
    net:
      class_path: vsigd.nets.shape_vae.TriplaneShapeVAE
      init_args: {channels: 8, resolution: 8, pointnet_hidden: 16, pointnet_blocks: 2,
                  vae_hidden: 16, latent_channels: 4, decoder_hidden: 32, decoder_layers: 2}
data:
  class_path: vsigd.data.shape_data.ShapeDataModule
  init_args:
    root: MISSING
    batch_size: 2
    num_points: [64, 128]
    num_queries: 256
    cloud: mixed
