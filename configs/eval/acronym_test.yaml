# make acronym's evaluation: the ACRONYM subset's test split at 1024 and 128 points and one
# single view per object, with and without GrOpt, the oracle beside the model (what the sampler
# and the simulator allow) and FleX's successes replayed. The checkpoints and --out come from
# the command line:
#   python -m vsigd evaluate --config configs/eval/acronym_test.yaml \
#       --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt \
#       --gripper-sdf runs/acronym/gripper_sdf/checkpoints/last.ckpt --out reports/acronym
data: data/acronym_subset
split: test
num_points: [128, 1024]
partial: true
partial_views: 1
gropt:
  enabled: true
oracle: true
num_grasps: 50
