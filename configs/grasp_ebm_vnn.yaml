# The paper's "w/VNN" baseline in the same framework: SE(3)-DiF-style conditioning, i.e. the
# VNN shape model's latent read through its SDF decoder's last hidden layer at 30 fixed query
# points in a box around the hand, trained and sampled by the same code as configs/grasp_ebm.yaml.
#   python -m vsigd fit --config configs/shape_vae.yaml --config configs/shape_vae_vnn.yaml
#   python -m vsigd fit --config configs/grasp_ebm.yaml --config configs/grasp_ebm_vnn.yaml
run_dir: runs/grasp_ebm_vnn
model:
  init_args:
    shape_ckpt: runs/shape_vae_vnn/checkpoints/last.ckpt
    net:
      init_args:
        query_points: box  # SE(3)-DiF's: uniform in a box around the hand
        num_points: 30  # SE(3)-DiF's
        cloud_distance: false  # SE(3)-DiF reads the shape model's features only
        cloud_offset: false
