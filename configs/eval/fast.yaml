# The fast setting: candidates pruned to the better half from sigma 0.16 and 3 per grasp on
# every cloud, views included. 100 grasps of a whole cloud with the critic in 2.1-2.4 s on 2
# cores instead of 3.6-4.0, a few points of SR fewer (docs/benchmarks.md, docs/results.md):
#   python -m vsigd evaluate --config configs/eval/acronym_test.yaml \
#       --config configs/eval/fast.yaml --ckpt ... --gripper-sdf ... --critic ... --out ...
sampler:
  prune_sigma: 0.16
selection:
  oversample: 3
  view_oversample: null
