"""Ranking rules compared on the same candidates: for each object of a split, sample the model's
raw candidates (no selection), score them by the energy and a grasp critic, simulate every one,
and report the success rate of the grasps each rule would return.

    python benchmarks/rank_candidates.py \\
        --ckpt runs/acronym/grasp_ebm_offset/checkpoints/last.ckpt \\
        --critic runs/acronym/grasp_critic_raw/checkpoints/last.ckpt --data data/acronym_subset \\
        --split val --setting 1024 --out reports/rank_val_1024   # --setting view: rendered view 0

A rule orders an object's candidates with vsigd.sampling.selection.ranking_key (the one the
sampler uses), feasible ones first (selection.feasible against the cloud), and returns the first
``--num``: "energy" (no critic), "critic" (the critic orders them all, critic_gate 1) and
"gate F" (the critic orders the best F by energy). Candidate counts: all ``--candidates``
(8 per grasp at the defaults) and a seeded random half (4 per grasp); no refill. The candidates
are those the sampler would draw for that count (one batch, seed 0), so the all-candidates rows
equal `evaluate selection.oversample=8 selection.max_oversample=8 selection.view_oversample=null`
on the same objects. Each object's candidates and verdicts go to ``--out``/candidates.npz as
they finish (a rerun resumes); summary.json holds the table. ``--mirror-grid`` (views) redoes
the selection's mirror check of the far side (vsigd.sampling.selection) at a grid of its
settings on the same candidates.
"""

from __future__ import annotations

import argparse
import json
import sys
import zlib
from dataclasses import asdict
from pathlib import Path

import numpy as np

GATES = (0.25, 0.375, 0.5, 0.625, 0.75)
# --mirror-grid: the mirror plane's depth quantiles and the tolerances (fractions of the cloud's
# points; None: no mirror check) tried on a view's candidates
MIRROR_QUANTILES = (0.9, 0.93, 0.95, 0.97, 0.99, 1.0)
MIRROR_TOLERANCES = (0.0, 0.005, 0.01, 0.02, 0.04)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True, help="GraspEBM checkpoint")
    p.add_argument("--critic", required=True, help="GraspCritic checkpoint")
    p.add_argument("--data", required=True, help="dataset folder")
    p.add_argument("--split", default="val", choices=("train", "val", "test"))
    p.add_argument("--setting", default="1024",
                   help="the cloud: a stored sparse size (e.g. 1024, 128) or 'view' (view 0)")
    p.add_argument("--num", type=int, default=50, help="grasps returned per object")
    p.add_argument("--candidates", type=int, default=400, help="raw candidates per object")
    p.add_argument("--workers", type=int, default=2, help="simulator processes")
    p.add_argument("--out", required=True, help="folder for candidates.npz and summary.json")
    p.add_argument("--mirror-grid", action="store_true",
                   help="with --setting view: also the energy's and the gated critic's SR with "
                        "the selection's mirror check at each quantile and tolerance of a grid")
    return p


def sample_and_simulate(args) -> dict:
    from tqdm.auto import tqdm

    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, split_objects
    from vsigd.grasping import GraspGenerator
    from vsigd.sampling.selection import SelectionConfig, far_side, feasible
    from vsigd.sim import GraspSimulator
    from vsigd.utils.files import atomic_path

    cache = Path(args.out) / "candidates.npz"
    # what the cached verdicts depend on: a cache made otherwise is started afresh
    key = json.dumps({"ckpt": args.ckpt, "critic": args.critic, "data": args.data,
                      "split": args.split, "setting": args.setting,
                      "candidates": args.candidates, "selection": asdict(SelectionConfig())},
                     sort_keys=True)
    done = {}
    if cache.exists():
        stored = dict(np.load(cache, allow_pickle=True))
        if str(stored.get("key", "")) == key:
            done = stored["objects"].item()
        else:
            print(f"{cache}: made with other settings (or before they were recorded); "
                  "sampling afresh", file=sys.stderr)
    generator = GraspGenerator.from_checkpoint(args.ckpt, critic=args.critic,
                                               overrides={"selection.oversample": 1,
                                                          "use_critic": False})
    simulator = GraspSimulator()
    reader = ShardReader(args.data)
    objects = split_objects(load_manifest(args.data), args.split)
    for object_id, shard in tqdm(objects, desc=f"candidates {args.split}", unit="object"):
        if object_id in done:
            continue
        obj = read_object(reader.group(shard, object_id), object_id)
        cloud = obj.cloud(view=0) if args.setting == "view" else obj.cloud(int(args.setting))
        # a view's camera centre: the selection's mirror check of its far side, as in evaluate
        viewpoint = obj.camera_poses[0][:3, 3] if args.setting == "view" else None
        T, energy = generator.generate(cloud, args.candidates, seed=0)
        result = simulator.evaluate(obj.mesh, T, mass=obj.mass, friction=obj.friction,
                                    workers=args.workers)
        done[object_id] = {"energy": energy,
                           "critic_cost": -np.asarray(generator.critic.log_prob([cloud],
                                                                                T[None])[0]),
                           "feasible": feasible(cloud, T, SelectionConfig(),
                                                far_side(cloud, viewpoint, SelectionConfig())),
                           "success": np.asarray(result.success, bool),
                           # for --mirror-grid: the selection's check redone at other settings
                           "grasps": T, "cloud": cloud, "viewpoint": viewpoint}
        with atomic_path(cache, suffix=".npz") as tmp:  # a killed run keeps finished objects
            np.savez(tmp, objects=np.array(done, dtype=object), key=np.array(key))
    reader.close()
    return done


def rules(num: int) -> dict:
    from vsigd.sampling.selection import ranking_key

    out = {"energy": lambda e, c: ranking_key(e, None, 1.0, num),
           "critic": lambda e, c: ranking_key(e, c, 1.0, num)}
    for gate in GATES:
        out[f"gate {gate}"] = lambda e, c, g=gate: ranking_key(e, c, g, num)
    return out


def table(done: dict, num: int, candidates: int) -> dict:
    """{rule: {pool label: mean SR over objects}}."""
    from vsigd.sampling.selection import ranked_order

    pools = {f"{candidates // num} per grasp": candidates,
             f"{candidates // (2 * num)} per grasp": candidates // 2}
    sr = {name: {label: [] for label in pools} for name in rules(num)}
    for object_id, o in done.items():
        perm = np.random.default_rng(zlib.crc32(object_id.encode())).permutation(candidates)
        for label, size in pools.items():
            idx = np.sort(perm[:size])
            for name, rule in rules(num).items():
                key = rule(o["energy"][idx], o["critic_cost"][idx])
                order = ranked_order(key, o["feasible"][idx], num)
                sr[name][label].append(float(o["success"][idx][order].mean()))
    return {name: {label: float(np.mean(v)) for label, v in cols.items()}
            for name, cols in sr.items()}


def mirror_grid(done: dict, num: int, candidates: int) -> dict:
    """{"no mirror" | "q Q, tolerance T": {rule: {pool label: SR}}} for the energy and the
    critic over the best half, the candidates' feasibility redone at each setting."""
    from vsigd.sampling.selection import SelectionConfig, far_side, feasible

    settings = {"no mirror": SelectionConfig(mirror_tolerance=None)}
    for q in MIRROR_QUANTILES:
        for tolerance in MIRROR_TOLERANCES:
            settings[f"q {q}, tolerance {tolerance}"] = SelectionConfig(
                mirror_quantile=q, mirror_tolerance=tolerance)
    out = {}
    for name, config in settings.items():
        redone = {k: {**o, "feasible": feasible(o["cloud"], o["grasps"], config,
                                                far_side(o["cloud"], o["viewpoint"], config))}
                  for k, o in done.items()}
        result = table(redone, num, candidates)
        out[name] = {rule: result[rule] for rule in ("energy", "gate 0.5")}
    return out


def print_table(result: dict, width: int = 12):
    labels = list(next(iter(result.values())))
    print("rule".ljust(width) + "".join(label.rjust(14) for label in labels))
    for name, cols in result.items():
        print(name.ljust(width) + "".join(f"{cols[label]:14.3f}" for label in labels))


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.candidates < 2 * args.num:
        print(f"error: --candidates must be at least twice --num ({2 * args.num})",
              file=sys.stderr)
        return 1
    if args.mirror_grid and args.setting != "view":
        print("error: --mirror-grid needs --setting view (a full cloud has no far side)",
              file=sys.stderr)
        return 1
    Path(args.out).mkdir(parents=True, exist_ok=True)
    done = sample_and_simulate(args)
    result = table(done, args.num, args.candidates)
    print(f"{args.split}, {args.setting}, {len(done)} objects, {args.num} grasps: SR")
    print_table(result)
    summary = {"table": result, "objects": len(done), "command": " ".join(sys.argv)}
    if args.mirror_grid:
        grid = mirror_grid(done, args.num, args.candidates)
        for rule in ("energy", "gate 0.5"):
            print(f"\n{rule}, by the mirror check's setting")
            print_table({name: cols[rule] for name, cols in grid.items()}, width=28)
        summary["mirror_grid"] = grid
    from vsigd.utils.files import write_text_atomic

    write_text_atomic(Path(args.out) / "summary.json", json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
