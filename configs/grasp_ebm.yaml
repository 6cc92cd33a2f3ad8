# Stage 2: the grasp energy model, trained by denoising score matching on SE(3).
#   python -m vsigd fit --config configs/grasp_ebm.yaml \
#       [data.init_args.root=data/demo] [model.init_args.shape_ckpt=...]
# Needs a trained ShapeVAE (configs/shape_vae.yaml). Sized for ~18 CPU minutes on a few dozen
# objects; see docs/grasp_model.md for every choice and docs/benchmarks.md for the timings.
seed_everything: 0
run_dir: runs/grasp_ebm
wandb: true
trainer:
  max_epochs: 100  # measured on the demo data: val SR 0.30 at 40 epochs, 0.39 at 80 (docs/results.md)
  accelerator: auto
  devices: auto
  precision: 32-true
  gradient_clip_val: 1.0  # a guard against rare large steps, not a tuned value
  log_every_n_steps: 10
  check_val_every_n_epoch: 5
  callbacks:
    # simulated SR and EMD of sampled grasps on held-out objects, with a picture (val/sr)
    - class_path: vsigd.callbacks.grasp_validation.GraspValidationCallback
      init_args:
        every_n_epochs: 10
        num_objects: 4
        num_grasps: 32  # x 4 objects: ~5 s of sampling and simulation on 2 cores
        num_points: 1024
        workers: 2
model:
  class_path: vsigd.tasks.grasp_ebm.GraspEBMTask
  init_args:
    shape_ckpt: runs/shape_vae/checkpoints/last.ckpt
    finetune_shape: false  # the paper's two stages: the shape model stays as stage 1 left it
    # noise levels (scaled units, vsigd.diffusion.schedule): SE(3)-DiF's top, 0.74; its bottom,
    # 0.0032 (0.4 mm), is below what plane features on a ~5 mm grid resolve and below the
    # sampler's last level (0.02), so 0.01
    sigma_min: 0.01
    sigma_max: 0.74
    num_levels: 50
    level_power: 0.5  # coarse levels drawn more often (vsigd.diffusion.schedule gives the reason)
    translation_scale: 8.0  # scaled units per metre, SE(3)-DiF's
    weighting: sigma
    lr: 1.0e-3  # chosen over 5e-4 for short CPU trainings (that comparison has no script here)
    warmup_steps: 100
    ema_decay: 0.999  # sample with averaged weights: a ~1000-step window, a few epochs
    net:
      class_path: vsigd.nets.grasp_energy.GraspEnergyNet
      init_args:
        query_points: pads  # hand surface + a fixed grid on the pads; "gripper": random ones
        num_points: 16  # on the hand's surface, besides the 30 grid points
        positions: true  # the queries' coordinates beside their features (plane features alone are bilinear on a ~5 mm grid)
        # each query's distance to the nearest cloud point: measured on the ACRONYM test split at
        # the same 40-epoch budget, SR 0.560 against 0.225 without (0.590 against 0.338 with
        # GrOpt; docs/journal, "Geometry at the pads")
        cloud_distance: true
        # and the vector to that point in the gripper's frame (which side of a pad the surface
        # is on): measured on the ACRONYM test split at 70 epochs, SR 0.703 against 0.657 with
        # the distance alone (docs/results.md)
        cloud_offset: true
        # the shape model's decoded SDF at each query as well: on the completing shape model no
        # gain beside the cloud features (+0.9 / -0.4 / +1.6 points at 1024 / 128 / view, each
        # within one s.e.) at 1.6-1.8x the sampling time, and 8.5-19 points lower instead of them
        # (docs/journal, "The energy's geometry input")
        sdf_values: false
        point_dim: 16
        hidden: 256
        layers: 10  # the paper's
        dropout: 0.1  # lighter than SE(3)-DiF's 0.2, for short CPU trainings
        noise_dim: 64
        fourier_scale: 4.0
        head_hidden: 256
        activation: silu  # smooth: a ReLU energy's score is piecewise constant in the pose
        # the full FiLM map (~70% of the network's multiply-adds). 128, a bottleneck: sampling
        # ~25% faster, but SR 0.8 points lower on the ACRONYM validation split and 1.5 on the
        # test split (docs/journal, "A cheaper sampler step"), so an option, not the default
        film_rank: null
    sampler:
      sigma_max: 0.74
      sigma_min: 0.02
      num_levels: 20
      steps_per_level: 2
      step_scale: 0.5
      noise_scale: 0.5  # SE(3)-DiF's: half the Langevin noise keeps samples in the trained range
      final_steps: 10
      final_step_scale: 2.0  # one step lands on a Gaussian's mean; GrOpt's costs move 4x as far as at 0.5
      max_step: 0.5
      # pruning, an option for speed (vsigd.sampling.langevin): from the first step at
      # sigma <= prune_sigma only the better prune_keep of the candidates (feasible first)
      # go on. prune_sigma=0.16 samples 22-42% faster but cost 1 point on the ACRONYM
      # validation split at 1024 points, 2-3 on single views and 0.8 on average on the test
      # split (docs/journal, "Pruning the candidates"), so off by default; with
      # --oversample 3 as well, 100 grasps with the critic in 2.1-2.4 s on 2 cores, 1.5-4
      # points lower on the test split (docs/journal, "A setting within 2.4 s")
      prune_sigma: null
      prune_keep: 0.5
    selection:  # vsigd.sampling.selection: sample 4x, keep what the cloud does not rule out
      # 4 candidates per grasp returned rather than 2, chosen on the ACRONYM validation split:
      # SR 0.744 -> 0.777 at 1024 points, 0.582 -> 0.623 on single views, ranked by the critic
      # 0.770 -> 0.812 (docs/journal, "Oversampling"); twice the sampling time of 2
      # (docs/benchmarks.md, "Grasp sampling"); --oversample 2 on grasp/evaluate for speed
      oversample: 4
      max_points_in_hand: 0
      min_points_between: 1
      # refill: an object with fewer feasible candidates than grasps asked for samples more,
      # up to 8x (twice the time, on such objects only; the others cost nothing more)
      max_oversample: 8
      # with a critic: it orders the better half of the candidates by energy, the rest follow
      # by energy (over all of them it falls behind the energy's order at 8 candidates per
      # grasp; docs/journal, "The critic within the energy's better half")
      critic_gate: 0.5
      # a single view (a viewpoint given): its far side guessed by mirroring the seen points;
      # grasps holding more than 1% of the guess in the open hand are dropped (null: no
      # check). Chosen on the ACRONYM validation split's views (docs/journal, "The far
      # side of a single view")
      mirror_tolerance: 0.01
      mirror_quantile: 0.95
      # a single view draws 8 candidates per grasp: the mirror check rejects more of them.
      # Chosen on the ACRONYM validation split's views: SR +2.3 to +4.3 points, twice the
      # sampling time (docs/journal, "More candidates for a single view")
      view_oversample: 8
    gropt:
      beta: 10.0  # the paper's
      gamma_collision: 200.0  # the paper's
      gamma_pinch: 200.0  # the paper's
      num_points: 512
      nearest: 64
      near_margin: 0.01
      far_side: true  # a single view's costs also see its mirrored far side (selection above)
data:
  class_path: vsigd.data.grasp_data.GraspDataModule
  init_args:
    root: data/demo
    batch_size: 8  # objects; x num_grasps = 256 grasps per step
    num_grasps: 32
    num_workers: 1
    num_points: [128, 2048]  # every cloud size evaluated (the paper's 128..2048)
    cloud: mixed  # full clouds and single rendered views with their valid grasps, half each
    partial_prob: 0.5
    # about the vertical only: clouds are expected in a z-up (gravity-aligned) frame, as
    # ACRONYM's objects and a robot's world frame are; `true` (any rotation, the paper config's)
    # halved the validation SR in the same budget (docs/results.md)
    rotate: z
    repeats: 8
    # partial views as a depth sensor at this level sees them (vsigd.data.depth_noise: 1 = a
    # RealSense D435: mm-scale axial noise growing with depth squared, lost edge pixels, a few mm
    # of registration error), drawn afresh per item; for a model meant for real camera clouds.
    # Off (0) by default: the clean rendered views.
    # view_noise: 1.0
