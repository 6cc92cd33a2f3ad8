# Stage 1': Omega_G, a SIREN fitted to the open Panda hand's signed distance (L1 + Eikonal).
#   python -m vsigd fit --config configs/gripper_sdf.yaml
# Needs no dataset: exact distances are computed in memory. Its time and error within 5 cm of
# the hand: docs/benchmarks.md, "Stage 2 training".
seed_everything: 0
run_dir: runs/gripper_sdf
wandb: true
trainer:
  # 8 x 250 steps: the validation error stops falling after ~2000 (docs/benchmarks.md, "Stage 2
  # training": trainer.max_epochs=4, 8, 12, each its val/mae_5cm_mm in run_dir/logs/)
  max_epochs: 8
  accelerator: auto
  devices: auto
  log_every_n_steps: 50
  check_val_every_n_epoch: 4
model:
  class_path: vsigd.tasks.gripper_sdf.GripperSDFTask
  init_args:
    eikonal_weight: 0.1  # IGR's weight
    lr: 1.0e-4  # 5e-4 ends at a larger error (docs/benchmarks.md, "Stage 2 training")
    warmup_steps: 100
    net:
      class_path: vsigd.nets.gripper_sdf.GripperSDFNet
      init_args:
        hidden: 64  # enough for the error above; small: GrOpt queries it at every step
        layers: 3
        margin: 0.05  # m of box around the hand the SIREN covers
data:
  class_path: vsigd.data.gripper_sdf_data.GripperSDFDataModule
  init_args:
    num_near: 120000
    num_uniform: 30000
    num_val: 20000
    batch_size: 4096
    steps_per_epoch: 250
