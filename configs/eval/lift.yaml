# SE(3)-DiF's Isaac Gym test instead of ACRONYM's shake: after closing, a slow lift against
# gravity alone (docs/simulator.md, "The lift protocol"):
#   python -m vsigd evaluate --config configs/eval/lift.yaml --ckpt ... --gripper-sdf ... \
#       --out reports/lift
data: data/acronym_subset
split: test
num_points: [1024]
gropt:
  enabled: true
num_grasps: 50
sim:
  protocol: lift
