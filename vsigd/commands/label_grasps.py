"""``python -m vsigd label-grasps``: simulator-labelled extra grasps for the grasp critic.

    python -m vsigd label-grasps --data data/demo --split train --per-object 64 \\
        [--generator runs/grasp_ebm/checkpoints/last.ckpt] --workers 2 \\
        --out data/demo/extra_labels.h5

For each object of the split, ``--per-object`` candidates: near misses of its successful grasps
(moved 5-25 mm and up to 10 deg, vsigd.data.critic_data.near_misses) and, with ``--generator``,
that GraspEBM's own candidates (``--generator-fraction`` of them), drawn as the critic will see
them: before any selection, a third each for the object's 1024 and 128 points and one rendered
view: the failures a critic must learn to rank below the model's good grasps. Each is labelled
by the grasp simulator (vsigd.sim.GraspSimulator, the evaluation's). The file is rewritten
atomically after every object, so a killed run loses at most the object in flight, and a rerun
with the same settings skips the objects already labelled. Train the critic with
``data.init_args.extra_labels=<file>`` (configs/grasp_critic.yaml).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from vsigd import command_line as cl

# The clouds the generator's candidates are drawn for, a share each: the evaluation's 1024 and
# 128 points and a single rendered view, so the critic learns the mistakes it will rank on each.
GENERATOR_POINTS = (1024, 128)
GENERATOR_CLOUDS = "/".join(map(str, GENERATOR_POINTS)) + "/view"


def generator_clouds(obj, index: int) -> list[np.ndarray]:
    """The object's clouds of GENERATOR_POINTS (the full cloud where a stored sparse subset is
    missing) and one of its views, chosen by ``index`` (where it has views)."""
    clouds = [obj.cloud(num_points=n) if n in obj.sparse else obj.full_points
              for n in GENERATOR_POINTS]
    if len(obj.partial_points):
        clouds.append(obj.cloud(view=index % len(obj.partial_points)))
    return clouds


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd label-grasps", __doc__)
    cl.add_dataset_options(p, split="train")
    p.add_argument("--per-object", type=int, default=64, help="candidates per object")
    p.add_argument("--generator", default=None,
                   help="a GraspEBM checkpoint whose samples are labelled too")
    p.add_argument("--generator-fraction", type=float, default=0.5,
                   help="share of the candidates sampled by --generator")
    p.add_argument("--out", required=True, help="the .h5 file to write (and resume)")
    cl.add_run_options(p)
    return p


def check_args(args):
    if args.per_object < 1:
        raise ValueError(f"--per-object must be at least 1, got {args.per_object}")
    if args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    if not 0 <= args.generator_fraction <= 1:
        raise ValueError(f"--generator-fraction must be in [0, 1], got "
                         f"{args.generator_fraction}")
    if args.generator and not Path(args.generator).is_file():
        raise FileNotFoundError(f"--generator {args.generator} does not exist")


def settings_of(args, manifest: dict) -> dict:
    """What a resumed run must share with the file it continues."""
    return {"data_fingerprint": manifest.get("fingerprint"), "per_object": args.per_object,
            "generator": str(Path(args.generator).resolve()) if args.generator else None,
            "generator_fraction": args.generator_fraction if args.generator else 0.0,
            "generator_candidates": f"raw, clouds {GENERATOR_CLOUDS}"
            if args.generator else None,
            "seed": args.seed}


def candidates(obj, index: int, args, generator) -> tuple[np.ndarray, np.ndarray]:
    """(grasps (N, 4, 4) T_obj_grasp, kind (N,) codes of EXTRA_KINDS) for one object."""
    from vsigd.data.critic_data import EXTRA_KINDS, near_misses

    rng = np.random.default_rng([args.seed, index])
    successes = obj.successful_grasps
    n_gen = round(args.per_object * args.generator_fraction) if generator else 0
    if not len(successes):  # nothing to miss nearly: the generator's samples, or nothing
        n_gen = args.per_object if generator else 0
    parts, kinds = [], []
    if args.per_object - n_gen and len(successes):
        parts.append(near_misses(successes, args.per_object - n_gen, rng))
        kinds.append(np.full(len(parts[-1]), EXTRA_KINDS.index("near_miss")))
    if n_gen:
        clouds = generator_clouds(obj, index)
        shares = np.diff(np.round(np.linspace(0, n_gen, len(clouds) + 1)).astype(int))
        for k, (cloud, count) in enumerate(zip(clouds, shares, strict=True)):
            if count:
                grasps, _ = generator.generate(cloud, int(count), seed=args.seed + index + k)
                parts.append(grasps)
        kinds.append(np.full(n_gen, EXTRA_KINDS.index("generator")))
    if not parts:
        return np.zeros((0, 4, 4)), np.zeros(0, np.uint8)
    return np.concatenate(parts), np.concatenate(kinds).astype(np.uint8)


def main(argv=None) -> int:
    from tqdm.auto import tqdm

    from vsigd.data.critic_data import EXTRA_KINDS, read_extra_labels, write_extra_labels
    from vsigd.data.objects import read_or_skip
    from vsigd.data.shards import (
        ShardReader,
        describe_skipped,
        load_manifest,
        readable_objects,
        split_objects,
    )

    parser = build_parser()
    try:
        args = parser.parse(argv)
        check_args(args)
        manifest = load_manifest(args.data)
        objects, skipped = readable_objects(args.data, manifest, args.split, args.limit)
        # each object's draws are seeded by its place in the split, damaged shards or not
        place = {oid: i for i, (oid, _) in enumerate(split_objects(manifest, args.split))}
        if not objects:
            raise ValueError(f"{args.data}: split {args.split!r} has no usable objects")
        settings = settings_of(args, manifest)
        labels = {}
        if Path(args.out).exists():
            labels, before = read_extra_labels(args.out)
            if before != settings:
                changed = ", ".join(f"{k}={before.get(k)!r}" for k in settings
                                    if before.get(k) != settings[k])
                raise ValueError(f"{args.out} was written with other settings ({changed}); "
                                 "rerun with those to resume, or write to another --out")
        generator = None
        if args.generator:
            from vsigd.grasping import GraspGenerator

            # the raw candidates, as the critic sees them: no selection by the cloud
            generator = GraspGenerator.from_checkpoint(args.generator,
                                                       overrides={"selection.oversample": 1})
        from vsigd.sim import GraspSimulator
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1

    simulator = GraspSimulator()
    cl.save_config(parser, args, Path(args.out).with_suffix(".config.yaml"))
    reader = ShardReader(args.data)
    todo = [(place[oid], oid, shard) for oid, shard in objects if oid not in labels]
    if len(todo) < len(objects):
        print(f"{args.out}: {len(objects) - len(todo)} of {len(objects)} objects already "
              "labelled, resuming")
    bar = tqdm(todo, desc=f"label-grasps {args.split}", unit="object",
               disable=not args.progress)
    for index, object_id, shard in bar:
        obj = read_or_skip(reader, shard, object_id, skipped)
        if obj is None:
            continue
        grasps, kind = candidates(obj, index, args, generator)
        success = np.zeros(len(grasps), bool)
        if len(grasps):
            success = np.asarray(simulator.evaluate(obj.mesh, grasps, mass=obj.mass,
                                                    friction=obj.friction,
                                                    workers=args.workers).success, dtype=bool)
        labels[object_id] = {"transforms": grasps, "success": success, "kind": kind}
        write_extra_labels(args.out, labels, settings)
        bar.set_postfix(success_rates(labels, [o for o, _ in objects]))
    reader.close()
    done = [o for o, _ in objects if o in labels]
    rates = success_rates(labels, done)
    print(f"wrote {args.out}: {sum(len(labels[o]['success']) for o in done)} grasps on "
          f"{len(done)} objects; simulated success rate "
          + ", ".join(f"{k} {rates.get(k, '-')}" for k in EXTRA_KINDS))
    if skipped:
        print(f"warning: {describe_skipped(args.data, skipped)}; rerun the same command once "
              "they are rebuilt to label them", file=sys.stderr)
    return 0


def success_rates(labels: dict, object_ids: list[str]) -> dict:
    """Success rate so far per kind of candidate, for the progress bar and the summary."""
    from vsigd.data.critic_data import EXTRA_KINDS

    entries = [labels[o] for o in object_ids if o in labels]
    out = {}
    for code, name in enumerate(EXTRA_KINDS):
        s = np.concatenate([e["success"][e["kind"] == code] for e in entries] or [np.zeros(0)])
        if len(s):
            out[name] = f"{s.mean():.2f}"
    return out
