# A few seconds of grasp-critic training for tests (tests set data.init_args.root and shape_ckpt).
seed_everything: 0
run_dir: runs/test_grasp_critic
wandb: false
trainer:
  max_epochs: 1
  accelerator: cpu
  devices: 1
  log_every_n_steps: 1
  enable_progress_bar: false
model:
  class_path: vsigd.tasks.grasp_critic.GraspCriticTask
  init_args:
    shape_ckpt: MISSING
    warmup_steps: 2
    net:
      class_path: vsigd.nets.grasp_critic.GraspCriticNet
      init_args: {num_points: 16, point_dim: 4, hidden: 32, layers: 2}
data:
  class_path: vsigd.data.critic_data.GraspCriticDataModule
  init_args:
    root: MISSING
    batch_size: 2
    num_grasps: 8
    num_points: [64, 128]
    cloud: mixed
