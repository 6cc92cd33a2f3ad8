# Single views only: one rendered view per object, its far side guessed by mirroring for the
# selection and GrOpt (mirror: false turns the guess off):
#   python -m vsigd evaluate --config configs/eval/views.yaml --ckpt ... --gripper-sdf ... \
#       --out reports/views [split=val]
data: data/acronym_subset
split: test
num_points: none
partial: true
partial_views: 1
gropt:
  enabled: true
reference: false
num_grasps: 50
