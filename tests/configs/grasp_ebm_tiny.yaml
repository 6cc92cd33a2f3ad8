# A few seconds of GraspEBM training for tests (tests set data.init_args.root and shape_ckpt).
seed_everything: 0
run_dir: runs/test_grasp_ebm
wandb: false
trainer:
  max_epochs: 1
  accelerator: cpu
  devices: 1
  log_every_n_steps: 1
  enable_progress_bar: false
model:
  class_path: vsigd.tasks.grasp_ebm.GraspEBMTask
  init_args:
    shape_ckpt: MISSING
    num_levels: 10
    net:
      class_path: vsigd.nets.grasp_energy.GraspEnergyNet
      init_args: {num_points: 8, point_dim: 4, hidden: 32, layers: 4, noise_dim: 8,
                  head_hidden: 32}
    sampler: {num_levels: 3, steps_per_level: 1, final_steps: 2}
    selection: {oversample: 1, max_oversample: null}  # no selection: tests ask for it
data:
  class_path: vsigd.data.grasp_data.GraspDataModule
  init_args:
    root: MISSING
    batch_size: 2
    num_grasps: 4
    num_points: [64, 128]
    cloud: mixed
