"""``python -m vsigd evaluate``: simulated SR and EMD of grasp generators on a dataset split.

    python -m vsigd evaluate --ckpt runs/grasp_ebm/checkpoints/last.ckpt --data data/demo \\
        --split test --num-points 128,256,512,1024,2048 --partial \\
        --gropt --gripper-sdf runs/gripper_sdf/checkpoints/last.ckpt --out reports/demo
    # a named evaluation (configs/eval/), its settings overridden by key=value:
    python -m vsigd evaluate --config configs/eval/acronym_test.yaml \\
        --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt --out reports/x gropt.gamma_pinch=50

Everyday options come first in ``--help``; the expert ones (the sampler's, the selection's,
GrOpt's and the simulator's settings, ...) are keys of a ``--config`` file or ``key=value``
overrides, and ``--print_config`` prints them all. The resolved config is written to
``<out>/config.yaml``; ``--config <out>/config.yaml`` runs the same evaluation again.

Methods in one report: ours, ours+gropt (with --gropt), ours+critic and ours+gropt+critic (with
--critic: the same samples ranked by the grasp critic, which picks the best of the oversampled
candidates), the baseline (with baseline_ckpt=...),
ours+full-check (with full_check=true: ours, its selection checking the object's full cloud
instead of the one the model sees; on single views, what the unseen side costs),
the oracle (with --oracle: the exact smoothed energy of the object's successful reference grasps
through the same sampler, selection and GrOpt: what the sampler and simulator allow) and the
object's labelled successes replayed, "label-replay" (with ACRONYM's FleX labels the ceiling
of this evaluator, the SR its simulator gives grasps FleX holds; with labels this simulator made,
as the demo's, only a consistency check; --no-reference drops it). A method left out is named
in the report with the reason. See vsigd.evaluation.report for the files.

Each object's rows are kept in ``<out>/finished/`` as it ends: an evaluation killed halfway,
rerun with the same command, evaluates only the objects left (vsigd.evaluation.finished). The
objects of a damaged shard are left out, named with the shard in the log, ``summary.json`` and
``index.html``, and the others evaluated.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from vsigd import command_line as cl


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd evaluate", __doc__)
    cl.add_generator_options(p, "also ours + GrOpt (and oracle + GrOpt; needs --gripper-sdf)")
    cl.add_dataset_options(p, split="test")
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--num-points", type=list[int] | str, default=[1024],
                   help="cloud sizes (stored fixed subsets), e.g. 128,256,512,1024,2048; "
                        "none with --partial: the single views alone")
    cl.flag(p, "partial", False, "also single-view partial clouds")
    p.add_argument("--partial-views", type=int, default=2,
                   help="views per object with --partial")
    cl.flag(p, "table", False,
            "also each object resting on a table in a stable pose, seen by a depth camera above "
            "it and grasped through the depth pipeline (segmentation, the table as support "
            "plane); every object counts, one without a grasp at SR 0 "
            "(vsigd.evaluation.tabletop)")
    p.add_argument("--table-views", type=int, default=1,
                   help="camera views (and stable poses) per object with --table")
    cl.flag(p, "oracle", False, "also the oracle energy (and oracle + GrOpt with --gropt)")
    p.add_argument("--num-grasps", type=int, default=100, help="grasps per object and setting")
    cl.add_run_options(p)
    cl.flag(p, "dry-run", False, "check the inputs and print the plan, evaluate nothing")
    expert = p.add_argument_group("more methods and inputs")
    expert.add_argument("--noise", type=float, default=0.0,
                        help="with --partial: the views as a depth sensor at this level sees "
                             "them (vsigd.data.depth_noise: 1 = a RealSense D435, 2 twice as "
                             "noisy; seeded by --seed, object and view; 0: the clean views)")
    expert.add_argument("--baseline-ckpt", default=None,
                        help="GraspEBM checkpoint of the VNN / SE(3)-DiF baseline")
    cl.flag(expert, "full-check", False,
            "also ours with the selection checking the object's full cloud (a diagnostic for "
            "single views: what the side the camera did not see costs)")
    cl.flag(expert, "mirror", True,
            "views: guess the far side by mirroring (off: the methods get no camera centre, so "
            "the selection and GrOpt see the view's points alone)")
    cl.flag(expert, "reference", True, "also the label replay (the object's own successes)")
    expert.add_argument("--render-objects", type=int, default=8,
                        help="objects drawn with their grasps per method")
    cl.add_sampling_settings(p)
    cl.add_sim_settings(p)
    return p


def build_methods(cfg):
    from vsigd.evaluation.methods import MethodSet, ModelMethod, OracleMethod, ReferenceMethod
    from vsigd.grasping import GraspGenerator

    out = MethodSet()
    overrides = cl.sampling_overrides(cfg)
    overrides.pop("gropt.enabled", None)  # each method says whether it refines
    ours = GraspGenerator.from_checkpoint(cfg.ckpt, gripper_sdf=cfg.gripper_sdf,
                                          critic=cfg.critic, device=cfg.device,
                                          overrides=overrides)
    plain = ours.settings.override({"use_critic": False, "gropt.enabled": False})
    refined = plain.override({"gropt.enabled": True})
    out.methods.append(ModelMethod("ours", ours, plain, seed=cfg.seed))
    out.sampling = ours.settings.to_dict()  # the settings in effect, the checkpoint's included
    if cl.gropt_enabled(cfg):
        out.methods.append(ModelMethod("ours+gropt", ours, refined, seed=cfg.seed))
    else:
        out.missing["ours+gropt"] = "run without --gropt"
    if cfg.critic:
        # the same network and settings as ours, its candidates ranked by the critic
        ranked = plain.override({"use_critic": True})
        out.methods.append(ModelMethod("ours+critic", ours, ranked, seed=cfg.seed))
        if cl.gropt_enabled(cfg):
            out.methods.append(ModelMethod("ours+gropt+critic", ours,
                                           ranked.override({"gropt.enabled": True}),
                                           seed=cfg.seed))
        else:
            out.missing["ours+gropt+critic"] = "run without --gropt"
    else:
        out.missing["ours+critic"] = "no --critic given"
    if cfg.full_check:
        out.methods.append(ModelMethod("ours+full-check", ours, plain, seed=cfg.seed,
                                       full_check=True))
    else:
        out.missing["ours+full-check"] = "run without full_check=true"
    if cfg.baseline_ckpt:
        selection = {k: v for k, v in overrides.items() if k.startswith("selection.")}
        baseline = GraspGenerator.from_checkpoint(cfg.baseline_ckpt, device=cfg.device,
                                                  overrides=selection)
        out.methods.append(ModelMethod("baseline", baseline, seed=cfg.seed))
    else:
        out.missing["baseline"] = "no baseline_ckpt given"
    if cfg.oracle:
        out.methods.append(OracleMethod(ours, plain, seed=cfg.seed))
        if cl.gropt_enabled(cfg):
            out.methods.append(OracleMethod(ours, refined, seed=cfg.seed, name="oracle+gropt"))
    else:
        out.missing["oracle"] = "run without --oracle"
    if cfg.reference:
        out.methods.append(ReferenceMethod(seed=cfg.seed))
    else:
        out.missing["label-replay"] = "run with --no-reference"
    return out


def check_config(cfg):
    cfg.num_points = cl.int_list(cfg.num_points)
    if cfg.num_grasps <= 0:
        raise ValueError(f"--num-grasps must be positive, got {cfg.num_grasps}")
    if cl.gropt_enabled(cfg) and not cfg.gripper_sdf:
        raise ValueError("--gropt needs --gripper-sdf (a GripperSDF checkpoint)")
    if not 0 <= cfg.noise < float("inf"):
        raise ValueError(f"--noise must be a level >= 0 (0: clean views, 1: a depth sensor), "
                         f"got {cfg.noise}")
    if cfg.noise > 0 and not (cfg.partial or cfg.table):
        raise ValueError("--noise applies to single views and tables: add --partial or --table")
    if cfg.table and cfg.table_views < 1:
        raise ValueError(f"--table-views must be at least 1, got {cfg.table_views}")
    if not cfg.num_points and not cfg.partial and not cfg.table:
        raise ValueError("--num-points none leaves nothing to evaluate: add --partial (the "
                         "single views), --table, or give cloud sizes")
    for key in ("ckpt", "gripper_sdf", "baseline_ckpt", "critic"):
        path = cfg.get(key)
        if path and not Path(path).is_file():
            raise FileNotFoundError(f"--{key.replace('_', '-')} {path} does not exist")


# options that change how an evaluation runs, not what an object's rows hold
NOT_RESULTS = ("out", "workers", "limit", "progress", "dry_run", "render_objects", "config")
CHECKPOINTS = ("ckpt", "gripper_sdf", "critic", "baseline_ckpt")


def resume_settings(cfg, manifest: dict) -> dict:
    """What an evaluation's finished objects depend on: its settings, the checkpoints' and the
    dataset's contents (not their paths: a job may copy them to local scratch; a model
    retrained or a dataset rebuilt under the same path gives other rows) and vsigd's version."""
    import vsigd
    from vsigd.data.schema import sha256

    settings = {k: v for k, v in cfg.clone().as_dict().items()
                if k not in NOT_RESULTS + CHECKPOINTS + ("data",)}
    for key in CHECKPOINTS:
        settings[f"{key}_sha256"] = sha256(cfg[key]) if cfg.get(key) else None
    settings["dataset_fingerprint"] = manifest.get("fingerprint")
    settings["vsigd_version"] = vsigd.__version__
    return settings


def main(argv=None) -> int:
    from vsigd.data.shards import describe_skipped, load_manifest, readable_objects
    from vsigd.evaluation.finished import FinishedObjects
    from vsigd.evaluation.report import format_category_table, format_table, write_report
    from vsigd.evaluation.runner import evaluate_objects, plan_settings

    parser = build_parser()
    try:
        cfg = parser.parse(argv)
        check_config(cfg)
        simulator_config = cl.sim_config(cfg)
        manifest = load_manifest(cfg.data)
        objects, skipped = readable_objects(cfg.data, manifest, cfg.split, cfg.limit)
        if skipped:
            print(f"warning: {describe_skipped(cfg.data, skipped)}", file=sys.stderr)
        if not objects:
            raise ValueError(f"{cfg.data}: split {cfg.split!r} has no usable objects")
        settings = plan_settings(cfg.num_points, cfg.partial_views if cfg.partial else 0,
                                 cfg.noise, cfg.table_views if cfg.table else 0)
        if cfg.noise and cfg.partial:
            from vsigd.data.depth_noise import dataset_view_camera

            dataset_view_camera(cfg.data)  # an error now if the views' cameras are unknown
        if cfg.dry_run:
            print(f"would evaluate {len(objects)} {cfg.split} objects of {cfg.data} at "
                  f"{', '.join(s.label for s in settings)}, {cfg.num_grasps} grasps each, "
                  f"into {cfg.out}")
            return 0
        methods = build_methods(cfg)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    from vsigd.sim import GraspSimulator

    try:
        finished = FinishedObjects(cfg.out, resume_settings(cfg, manifest))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    cl.save_config(parser, cfg, Path(cfg.out) / cl.CONFIG_NAME)
    start = time.perf_counter()
    result = evaluate_objects(cfg.data, cfg.split, methods.methods, settings, cfg.num_grasps,
                              GraspSimulator(simulator_config), cfg.workers, cfg.limit,
                              progress=cfg.progress, render_objects=cfg.render_objects,
                              seed=cfg.seed, far_side=cfg.mirror, finished=finished)
    if result.resumed:
        print(f"{result.resumed} object(s) finished by an earlier attempt read from "
              f"{finished.folder}")
    if len(result.skipped) > len(skipped):  # damaged inside, found as they were read
        print(f"warning: {describe_skipped(cfg.data, result.skipped[len(skipped):])}",
              file=sys.stderr)
    if not result.rows:
        print(f"error: none of the {len(objects)} objects could be read: "
              f"{describe_skipped(cfg.data, result.skipped)}", file=sys.stderr)
        return 1
    config = cfg.clone().as_dict()
    config.pop("config", None)
    config["seconds"] = time.perf_counter() - start  # this attempt's
    config["objects_resumed"] = result.resumed  # read back from an earlier attempt
    config["simulator"] = simulator_config.to_dict()
    config["sampling"] = methods.sampling  # the settings in effect, the checkpoint's included
    summary = write_report(cfg.out, result.rows, methods.missing, config, result.panels,
                           skipped=result.skipped)
    print(format_table(summary["groups"], methods.missing))
    if len({g["category"] for g in summary["per_category"]}) > 1:
        print("\nSR per object category\n" + format_category_table(summary["per_category"]))
    print(f"report written to {cfg.out} ({config['seconds']:.0f} s); open {summary['index']} "
          "in a browser for the table, figures and 3D grasp pages")
    return 0
