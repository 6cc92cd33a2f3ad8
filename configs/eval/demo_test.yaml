# make demo's evaluation: the demo's held-out objects, as acronym_test.yaml does the ACRONYM
# subset's (the demo's labels come from this project's simulator: the label replay is only a
# consistency check there):
#   python -m vsigd evaluate --config configs/eval/demo_test.yaml \
#       --ckpt runs/demo/grasp_ebm/checkpoints/last.ckpt \
#       --gripper-sdf runs/demo/gripper_sdf/checkpoints/last.ckpt --out reports/demo
data: data/demo
split: test
num_points: [128, 1024]
partial: true
partial_views: 1
gropt:
  enabled: true
oracle: true
num_grasps: 50
