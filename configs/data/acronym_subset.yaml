# The project's real benchmark: 97 ACRONYM objects of six categories (Bottle, Bowl, Hat, Knife,
# Mug, Scissors; 153 grasp files, 306,000 FleX-labelled grasps) in ../shared/data/acronym_subset.
#   python -m data_prep build --config configs/data/acronym_subset.yaml --out data/acronym_subset \
#       --workers 2   [source.root=/another/copy]
# FleX's labels are the grasp labels: successes train the model, failures stay in the shards,
# labelled. Splits are by object (both scales of one ShapeNetSem shape share one), stratified by
# category, about 70/15/15.
seed: 0
source:
  kind: acronym
  root: ../shared/data/acronym_subset
  categories: [Bottle, Bowl, Hat, Knife, Mug, Scissors]
  limit: null
splits:
  val: 0.15
  test: 0.15
  holdout_categories: []
shards:
  objects_per_shard: 8
