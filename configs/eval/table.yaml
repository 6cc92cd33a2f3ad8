# Objects on a table: each object resting in a stable pose on a table, one 640 x 480 depth
# camera 0.55-0.7 m away and 35-55 deg above it, grasps through the depth pipeline a robot runs
# (segmentation, the table as support plane), hands into the table failing; beside them the
# same objects' single views in free space, the comparison the tabletop target is set against
# (vsigd/evaluation/tabletop.py, docs/camera.md "Objects on a table"):
#   python -m vsigd evaluate --config configs/eval/table.yaml --ckpt ... --gripper-sdf ... \
#       --out reports/table [split=val]
data: data/acronym_subset
split: test
num_points: none
partial: true
partial_views: 1
table: true
table_views: 1
gropt:
  enabled: true
reference: false
num_grasps: 50
