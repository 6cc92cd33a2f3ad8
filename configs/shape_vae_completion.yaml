# The shape model that decodes surfaces, on top of configs/shape_vae.yaml: ConvONet's small ReLU
# decoder with the plane features at every block, 16 x 16 latent planes, DeepSDF's clamp of the
# error, rotations about the vertical. On the ACRONYM test split CD 12.9 -> 5.8 mm at 1024
# points, 12.6 -> 5.7 at 128, 13.8 -> 8.1 on a single view (docs/journal, "A shape model
# that completes"), measured with the training's best checkpoint by validation SDF error
# (checkpoints/best-*.ckpt, its fifth epoch): its last epoch decodes 3-4 mm worse ("`last.ckpt`
# was not the last epoch"). GraspEBMs trained on it held fewer grasps on validation than on the
# default's, reading its decoded SDF or not ("The energy's geometry input"): an option.
#   python -m vsigd fit --config configs/shape_vae.yaml --config configs/shape_vae_completion.yaml \
#       run_dir=runs/shape_vae_completion data.init_args.root=data/acronym_subset
run_dir: runs/shape_vae_completion
model:
  init_args:
    # DeepSDF's clamp (normalised units, ~10% of the object's radius): the error counts in full
    # near the surface and only by side beyond it (vsigd.tasks.shape_vae.clamped_l1)
    sdf_clamp: 0.1
    net:
      init_args:
        # 16 x 16 latent planes: at 8 x 8 (vae_downsample 2) the decoded surfaces were blobs a
        # centimetre off
        vae_downsample: 1
        # the features at every block: on the ACRONYM validation split it decoded closer and
        # closed surfaces than the SIREN decoder at the same budget
        decoder: relu
        decoder_hidden: 64
        decoder_layers: 5
data:
  init_args:
    # about the vertical: clouds come z-up at inference, as the grasp model's training clouds
    # do (configs/grasp_ebm.yaml); the planes need not learn orientations no input has
    rotate: z
