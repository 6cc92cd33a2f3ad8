# The demo's training set: built in under 20 minutes on 2 cores (--workers 2), then used to
# train the shape VAE, the gripper SDF and the grasp EBM on a CPU.
#   python -m data_prep build --config configs/data/demo.yaml --out data/demo --workers 2
# 9 families x 6 objects, 12 of pybullet_data's random objects, and four real scans held out
# (test split). Fewer grasps and SDF samples per object than synthetic.yaml so that more
# objects fit the time.
seed: 0
source:
  kind: synthetic
  objects_per_family: 6
  mesh_dirs:
    - {path: "${pybullet_data:}/random_urdfs", pattern: "*/[0-9][0-9][0-9].obj",
       category: random_blob, scale: 0.015, limit: 12}
    - {path: "${pybullet_data:}", pattern: bunny.obj, size: 0.12, split: test}
    - {path: "${pybullet_data:}", pattern: duck_vhacd.obj, category: duck, size: 0.10,
       split: test}
    - {path: "${pybullet_data:}", pattern: teddy2_VHACD_CHs.obj, category: teddy, size: 0.15,
       split: test}
    - {path: "${pybullet_data:}", pattern: soccerball.obj, category: ball, size: 0.065,
       split: test}
sdf:
  near_coarse: 16000
  near_fine: 16000
  uniform: 8000
pointcloud:
  full_points: 4096
grasps:
  # the simulation takes ~0.035 s a grasp (measured: 5.4 s for 150): ~15 s an object, so the
  # 70 objects take ~9 min on 2 workers (docs/benchmarks.md) and give the grasp model ~350
  # successful grasps per object to learn from
  num_candidates: 400
splits:
  val: 0.1
  test: 0.1
shards:
  objects_per_shard: 8
