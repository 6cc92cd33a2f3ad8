# The paper's sparsity figure: SR against the cloud's size (128 to 2048 points) and on single
# views, with and without GrOpt, the oracle beside the model; the report's sparsity.png draws it
# (docs/results.md, the ACRONYM subset's test split):
#   python -m vsigd evaluate --config configs/eval/sparsity.yaml \
#       --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt \
#       --gripper-sdf runs/acronym/gripper_sdf/checkpoints/last.ckpt --out reports/sparsity_test
data: data/acronym_subset
split: test
num_points: [128, 256, 512, 1024, 2048]
partial: true
partial_views: 1
gropt:
  enabled: true
oracle: true
reference: false
num_grasps: 50
