# GraspEBM for objects on a table as well as in the air: half the training items show the object
# resting on a table in one of its stable poses with only its grasps that clear the table
# (table_prob), and the energy reads each gripper point's height above the table (table_height;
# an object in the air reads a table far below), which the sampler hands it wherever a support
# plane is known (a depth image's table, a scene). Chosen on the ACRONYM validation split over
# table_prob alone: the same SR on a table, 3-6 points more in free space (docs/results.md,
# "Objects on a table").
#   python -m vsigd fit --config configs/grasp_ebm.yaml --config configs/grasp_ebm_table.yaml
run_dir: runs/grasp_ebm_table
model:
  init_args:
    net:
      init_args:
        table_height: true
data:
  init_args:
    table_prob: 0.5
