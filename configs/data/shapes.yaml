# Extra training shapes for the shape model (no grasps: grasp training refuses this folder):
# procedural objects of every family and 200 of pybullet_data's random objects, all in the
# training split, joined to a grasp dataset's training split by the shape stage's
#   data.init_args.extra_train_roots=[data/shapes]
#   python -m data_prep build --config configs/data/shapes.yaml --out data/shapes --workers 2
# Nothing any dataset evaluates on is here: seed 1 draws other procedural shapes than the demo's
# and synthetic.yaml's (seed 0, whose val and test splits hold some), the random objects start
# after the 200 synthetic.yaml takes (the demo's 12 among them), and the real scans (the demo's
# test objects) stay out. Build time: docs/benchmarks.md, "A shapes-only build".
seed: 1
source:
  kind: synthetic
  objects_per_family: 12
  mesh_dirs:
    - {path: "${pybullet_data:}/random_urdfs", pattern: "*/[0-9][0-9][0-9].obj",
       category: random_blob, scale: 0.015, skip: 200, limit: 200}
grasps:
  num_candidates: 0  # shapes only: no grasps sampled or simulated
splits:
  val: 0.0
  test: 0.0
shards:
  objects_per_shard: 16
