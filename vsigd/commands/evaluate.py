"""``python -m vsigd evaluate``: simulated SR and EMD of grasp generators on a dataset split.

    python -m vsigd evaluate --ckpt runs/grasp_ebm/checkpoints/last.ckpt --data data/demo \\
        --split test --num-points 128,256,512,1024,2048 --partial \\
        --gropt --gripper-sdf runs/gripper_sdf/checkpoints/last.ckpt \\
        --baseline-ckpt runs/grasp_ebm_vnn/checkpoints/last.ckpt --out reports/demo

Methods in one report: ours, ours+gropt (with --gropt), ours+critic and ours+gropt+critic (with
--critic: the same samples ranked by the grasp critic, which picks the best of the oversampled
candidates), the baseline (with --baseline-ckpt),
ours+full-check (with --full-check: ours, its selection checking the object's full cloud
instead of the one the model sees; on single views, what the unseen side costs),
the oracle (with --oracle: the exact smoothed energy of the object's successful reference grasps
through the same sampler, selection and GrOpt: what the sampler and simulator allow) and the
object's labelled successes replayed, "label-replay" (with ACRONYM's FleX labels the ceiling
of this evaluator, the SR its simulator gives grasps FleX holds; with labels this simulator made,
as the demo's, only a consistency check; --no-reference drops it). A method left out is named
in the report with the reason. See vsigd.evaluation.report for the files.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from vsigd.commands.settings import key_value_settings


def _int_list(text: str) -> list[int]:
    if text.strip().lower() == "none":  # --num-points none: the views alone
        return []
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        msg = f"expected comma-separated integers, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not values or min(values) <= 0:
        raise argparse.ArgumentTypeError(f"expected positive integers, got {text!r}")
    return values


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vsigd evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True, help="GraspEBM checkpoint (ours)")
    p.add_argument("--data", required=True, help="dataset folder from `python -m data_prep build`")
    p.add_argument("--split", default="test", choices=("train", "val", "test"))
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--num-points", type=_int_list, default=[1024],
                   help="cloud sizes (stored fixed subsets), e.g. 128,256,512,1024,2048; "
                        "none with --partial: the single views alone")
    p.add_argument("--partial", action="store_true", help="also single-view partial clouds")
    p.add_argument("--partial-views", type=int, default=2,
                   help="views per object with --partial (default 2)")
    p.add_argument("--noise", type=float, default=0.0, metavar="LEVEL",
                   help="with --partial: the views as a depth sensor at this level sees them "
                        "(vsigd.data.depth_noise: 1 = a RealSense D435, 2 twice as noisy; "
                        "seeded by --seed, object and view; default 0: the clean views)")
    p.add_argument("--gropt", action="store_true", help="also ours + GrOpt (needs --gripper-sdf)")
    p.add_argument("--gripper-sdf", help="GripperSDF checkpoint for GrOpt")
    p.add_argument("--critic", help="GraspCritic checkpoint: also ours (+gropt) ranked by it")
    p.add_argument("--critic-gate", type=float, default=None, metavar="F",
                   help="with --critic: it orders the best F of the candidates by energy, "
                        "the rest follow by energy (default: the selection's, 0.5; 1: the "
                        "critic orders them all)")
    p.add_argument("--critic-guidance", type=float, default=None, metavar="W",
                   help="with --critic: its -log P(success) x W also joins the noise-free steps' "
                        "cost in the critic rows (default: the generator's, "
                        "vsigd.grasping.CRITIC_GUIDANCE; 0: ranking only)")
    p.add_argument("--baseline-ckpt", help="GraspEBM checkpoint of the VNN / SE(3)-DiF baseline")
    p.add_argument("--oracle", action="store_true",
                   help="also the oracle energy (and oracle+gropt with --gropt)")
    p.add_argument("--full-check", action="store_true",
                   help="also ours with the selection checking the object's full cloud (a "
                        "diagnostic for single views: what the side the camera did not see costs)")
    p.add_argument("--no-mirror", dest="mirror", action="store_false",
                   help="views: guess no far side (the methods get no camera centre, so the "
                        "selection and GrOpt see the view's points alone)")
    p.add_argument("--no-reference", action="store_true", help="skip the label replay")
    p.add_argument("--num-grasps", type=int, default=100, help="grasps per object and setting")
    p.add_argument("--limit", type=int, default=None, help="evaluate only the first N objects")
    p.add_argument("--workers", type=int, default=1, help="simulator worker processes")
    p.add_argument("--protocol", choices=("shake", "lift"), default="shake",
                   help="simulated test after closing: shake (ACRONYM's FleX test) or lift "
                   "(SE(3)-DiF's Isaac Gym test); see docs/simulator.md")
    p.add_argument("--sim-set", action="append", default=[], metavar="KEY=VALUE",
                   help="a simulator setting over the defaults (repeatable), e.g. "
                        "--sim-set time_step=0.0041666667 (vsigd.sim.config.SimConfig)")
    p.add_argument("--render-objects", type=int, default=8,
                   help="objects drawn with their grasps per method (default 8)")
    p.add_argument("--sampler", type=key_value_settings, default=None, metavar="KEY=VALUE,...",
                   help="sampler settings over the checkpoint's, e.g. "
                        "sigma_min=0.01,final_steps=20 "
                        "(vsigd.sampling.langevin.LangevinConfig)")
    p.add_argument("--gropt-settings", type=key_value_settings, default=None,
                   metavar="KEY=VALUE,...",
                   help="GrOpt settings over the checkpoint's, e.g. gamma_pinch=0 or "
                        "far_side=false (vsigd.sampling.gropt.GrOptConfig)")
    p.add_argument("--selection-settings", type=key_value_settings, default=None,
                   metavar="KEY=VALUE,...",
                   help="selection settings over the checkpoint's, e.g. mirror_tolerance=0.02 "
                        "(vsigd.sampling.selection.SelectionConfig)")
    p.add_argument("--oversample", type=int, default=None,
                   help="sample this many candidates per grasp and keep the ones the cloud does "
                        "not rule out, single views too (vsigd.sampling.selection; default: the "
                        "checkpoint's, and its view_oversample for a single view)")
    p.add_argument("--max-oversample", type=int, default=None,
                   help="refill: an object with fewer feasible candidates than grasps asked for "
                        "samples more, up to this many per grasp (vsigd.sampling.selection; "
                        "default: the checkpoint's)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dry-run", action="store_true",
                   help="check the inputs and print the plan, evaluate nothing")
    return p


def build_methods(args):
    from vsigd.commands.grasp import selection_override
    from vsigd.evaluation.methods import MethodSet, ModelMethod, OracleMethod, ReferenceMethod
    from vsigd.grasping import CRITIC_GUIDANCE, GraspGenerator

    out = MethodSet()
    selection = {**(args.selection_settings or {}),
                 **(selection_override(args.oversample, args.max_oversample,
                                       args.critic_gate) or {})} or None
    ours = GraspGenerator.from_checkpoint(args.ckpt, gripper_sdf=args.gripper_sdf,
                                          device=args.device, selection=selection,
                                          sampler=args.sampler, gropt=args.gropt_settings)
    out.methods.append(ModelMethod("ours", ours, seed=args.seed))
    out.sampling = {name: dataclasses.asdict(getattr(ours, name))
                    for name in ("sampler", "selection", "gropt")}
    if args.gropt:
        out.methods.append(ModelMethod("ours+gropt", ours, gropt=True, seed=args.seed))
    else:
        out.missing["ours+gropt"] = "run without --gropt"
    if args.critic:
        from vsigd.tasks.checkpoints import load_task

        critic = load_task(args.critic, "grasp_critic", map_location=args.device).to(args.device)
        # the same network and settings as ours, its candidates ranked by the critic
        ranked = GraspGenerator(ours.task, ours.gripper_sdf, ours.sampler, ours.gropt,
                                ours.selection, critic=critic)
        if args.critic_guidance is None:  # recorded in the report's settings as used
            args.critic_guidance = CRITIC_GUIDANCE
        w = args.critic_guidance
        out.methods.append(ModelMethod("ours+critic", ranked, seed=args.seed,
                                       critic_guidance=w))
        if args.gropt:
            out.methods.append(ModelMethod("ours+gropt+critic", ranked, gropt=True,
                                           seed=args.seed, critic_guidance=w))
        else:
            out.missing["ours+gropt+critic"] = "run without --gropt"
    else:
        out.missing["ours+critic"] = "no --critic given"
    if args.full_check:
        out.methods.append(ModelMethod("ours+full-check", ours, seed=args.seed, full_check=True))
    else:
        out.missing["ours+full-check"] = "run without --full-check"
    if args.baseline_ckpt:
        baseline = GraspGenerator.from_checkpoint(args.baseline_ckpt, device=args.device,
                                                  selection=selection)
        out.methods.append(ModelMethod("baseline", baseline, seed=args.seed))
    else:
        out.missing["baseline"] = "no --baseline-ckpt given"
    if args.oracle:
        out.methods.append(OracleMethod(ours, seed=args.seed))
        if args.gropt:
            out.methods.append(OracleMethod(ours, gropt=True, seed=args.seed,
                                            name="oracle+gropt"))
    else:
        out.missing["oracle"] = "run without --oracle"
    if not args.no_reference:
        out.methods.append(ReferenceMethod(seed=args.seed))
    else:
        out.missing["label-replay"] = "run with --no-reference"
    return out


def check_args(args):
    if args.num_grasps <= 0:
        raise ValueError(f"--num-grasps must be positive, got {args.num_grasps}")
    if args.gropt and not args.gripper_sdf:
        raise ValueError("--gropt needs --gripper-sdf (a GripperSDF checkpoint)")
    if not 0 <= args.noise < float("inf"):
        raise ValueError(f"--noise must be a level >= 0 (0: clean views, 1: a depth sensor), "
                         f"got {args.noise}")
    if args.noise > 0 and not args.partial:
        raise ValueError("--noise applies to single views: add --partial")
    if not args.num_points and not args.partial:
        raise ValueError("--num-points none leaves nothing to evaluate: add --partial (the "
                         "single views) or give cloud sizes")
    for flag in ("ckpt", "gripper_sdf", "baseline_ckpt", "critic"):
        path = getattr(args, flag)
        if path and not Path(path).is_file():
            raise FileNotFoundError(f"--{flag.replace('_', '-')} {path} does not exist")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from vsigd.commands.simulate import sim_config
    from vsigd.data.shards import load_manifest, split_objects
    from vsigd.evaluation.report import format_category_table, format_table, write_report
    from vsigd.evaluation.runner import evaluate_objects, plan_settings

    try:
        check_args(args)
        simulator_config = sim_config(args.sim_set, args.protocol)
        objects = split_objects(load_manifest(args.data), args.split)[: args.limit]
        if not objects:
            raise ValueError(f"{args.data}: split {args.split!r} has no usable objects")
        settings = plan_settings(args.num_points, args.partial_views if args.partial else 0,
                                 args.noise)
        if args.noise:
            from vsigd.data.depth_noise import dataset_view_camera

            dataset_view_camera(args.data)  # an error now if the views' cameras are unknown
        if args.dry_run:
            print(f"would evaluate {len(objects)} {args.split} objects of {args.data} at "
                  f"{', '.join(s.label for s in settings)}, {args.num_grasps} grasps each, "
                  f"into {args.out}")
            return 0
        methods = build_methods(args)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    from vsigd.sim import GraspSimulator

    start = time.perf_counter()
    rows, panels = evaluate_objects(args.data, args.split, methods.methods, settings,
                                    args.num_grasps, GraspSimulator(simulator_config),
                                    args.workers, args.limit,
                                    render_objects=args.render_objects, seed=args.seed,
                                    far_side=args.mirror)
    config = {k: v for k, v in vars(args).items()}
    config["seconds"] = time.perf_counter() - start
    config["simulator"] = simulator_config.to_dict()
    config["sampling"] = methods.sampling  # the settings in effect, the checkpoint's included
    summary = write_report(args.out, rows, methods.missing, config, panels)
    print(format_table(summary["groups"], methods.missing))
    if len({g["category"] for g in summary["per_category"]}) > 1:
        print("\nSR per object category\n" + format_category_table(summary["per_category"]))
    print(f"report written to {args.out} ({config['seconds']:.0f} s); open {summary['index']} "
          "in a browser for the table, figures and 3D grasp pages")
    return 0
