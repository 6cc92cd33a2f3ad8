# The paper's shape model, for comparison with the default (configs/shape_vae.yaml): a SIREN
# decoder that reads the plane features as phases of its first layer, 8 x 8 latent planes, the
# L1 error on the whole SDF range, any rotation.
#   python -m vsigd fit --config configs/shape_vae.yaml --config configs/shape_vae_paper.yaml \
#       run_dir=runs/shape_vae_paper
run_dir: runs/shape_vae_paper
model:
  init_args:
    sdf_clamp: null
    net:
      init_args:
        vae_downsample: 2
        decoder: siren
        decoder_hidden: 128
        decoder_layers: 4
data:
  init_args:
    rotate: true
