# The shape model that decodes surfaces, on top of configs/shape_vae.yaml: ConvONet's small ReLU
# decoder with the plane features at every block, 16 x 16 latent planes, DeepSDF's clamp of the
# error, rotations about the vertical, and a KL weight a hundredth of the paper's. About half
# the default's Chamfer distance on the ACRONYM splits, from whole clouds, 128 points and
# single views (docs/results.md, "Shape inference"; how it was chosen: docs/journal, "A shape
# model that completes" and "The completing shape model's KL weight").
# It also learns from the shapes-only build (configs/data/shapes.yaml: procedural and
# pybullet_data objects no split evaluates on, no grasp labels), stretched per axis:
#   python -m data_prep build --config configs/data/shapes.yaml --out data/shapes --workers 2
#   python -m vsigd fit --config configs/shape_vae.yaml --config configs/shape_vae_completion.yaml \
#       run_dir=runs/shape_vae_completion data.init_args.root=data/acronym_subset
# (without data/shapes: "data.init_args.extra_train_roots=[]")
run_dir: runs/shape_vae_completion
trainer:
  # make acronym's ShapeVAE budget (30 epochs of the ACRONYM subset's 106 training files), in
  # steps: the extra shapes make epochs longer, not the training
  max_steps: 1590
model:
  init_args:
    # a hundredth of the paper's 1e-5: at 1e-5 the decoded surfaces got worse once the KL
    # warm-up ended; at 1e-7 they sharpen to the end of the budget (docs/journal, "The
    # completing shape model's KL weight")
    beta_kl: 1.0e-7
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
    # 297 more training shapes at the same steps: closer and more closed surfaces on the
    # ACRONYM validation split (docs/journal, "More shapes for the completing model")
    extra_train_roots: [data/shapes]
    # each training item stretched along each axis by up to 15%, its SDF bounded accordingly
    # (vsigd.data.shape_data.stretched): proportions the objects do not have
    stretch: 0.15
    # about the vertical: clouds come z-up at inference, as the grasp model's training clouds
    # do (configs/grasp_ebm.yaml); the planes need not learn orientations no input has
    rotate: z
