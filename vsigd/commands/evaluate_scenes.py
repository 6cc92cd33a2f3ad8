"""``python -m vsigd evaluate-scenes``: grasping objects off a cluttered table, judged in
simulation.

    python -m vsigd evaluate-scenes --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt \\
        --gripper-sdf runs/acronym/gripper_sdf/checkpoints/last.ckpt --gropt \\
        --data data/acronym_subset --split test --scenes 20 --noise 1 --out reports/scenes

Each scene: 3-6 objects of the split (``--objects``, drawn per scene) dropped on a table in
pybullet and left to rest (seeded), one depth image from a camera above it (at depth noise
``--noise``, vsigd.data.depth_noise), and per method:

- ``grasp SR``: the first ``--judged`` of the plan's grasps (ranked across objects), each on the
  object it closes on, with the other objects there: held, or failed by the simulator, by the
  table (``table_collision``) or by a neighbour (``collision``: ``neighbour hits``);
- ``clearance``: rounds of pick, remove, replan (the best grasp executed, a held object leaves
  the table, the camera looks again), up to twice the objects: objects removed over objects,
  and attempts per object removed.

Methods: ``ours`` (segmentation by clustering, the scene check), ``ours+true-masks`` (the
renderer's instance mask instead of the clustering: what segmentation costs) and
``ours-no-check`` (no scene check: what the check buys). Writes per_attempt.csv (the clearance
attempts), per_scene.csv, summary.json and index.html with a 3D page per scene. See
vsigd.evaluation.scenes for the simulator.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from vsigd import command_line as cl

METHODS = ("ours", "ours+true-masks", "ours-no-check")


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd evaluate-scenes", __doc__)
    cl.add_generator_options(p, "the grasps refined by GrOpt (needs --gripper-sdf)")
    cl.add_dataset_options(p, split="test")
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--scenes", type=int, default=20, help="seeded scenes")
    p.add_argument("--objects", type=list[int] | str, default=[3, 6],
                   help="objects per scene: MIN,MAX (drawn per scene) or one number")
    p.add_argument("--num-grasps", type=int, default=20, help="grasps sampled per object")
    p.add_argument("--judged", type=int, default=10,
                   help="the plan's best grasps judged for the grasp SR of a scene")
    p.add_argument("--noise", type=float, default=1.0,
                   help="depth noise level of the images (vsigd.data.depth_noise: 1 = a "
                        "RealSense D435; 0: clean)")
    p.add_argument("--methods", type=list[str] | str, default=list(METHODS),
                   help=f"of {', '.join(METHODS)}")
    cl.add_run_options(p)
    cl.add_sampling_settings(p)
    cl.add_sim_settings(p)
    return p


def check_config(cfg):
    cfg.objects = cl.int_list(cfg.objects)
    if len(cfg.objects) == 1:
        cfg.objects = cfg.objects * 2
    if len(cfg.objects) != 2 or cfg.objects[0] > cfg.objects[1] or cfg.objects[0] < 1:
        raise ValueError(f"--objects: expected MIN,MAX with 1 <= MIN <= MAX, got {cfg.objects}")
    if isinstance(cfg.methods, str):
        cfg.methods = [m.strip() for m in cfg.methods.split(",") if m.strip()]
    unknown = sorted(set(cfg.methods) - set(METHODS))
    if unknown:
        raise ValueError(f"--methods: unknown {unknown}; the methods are {', '.join(METHODS)}")
    for name in ("scenes", "num_grasps", "judged"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got "
                             f"{getattr(cfg, name)}")
    if cl.gropt_enabled(cfg) and not cfg.gripper_sdf:
        raise ValueError("--gropt needs --gripper-sdf (a GripperSDF checkpoint)")


def load_objects(root, split: str, limit):
    """(meshes, names, masses, frictions) of the split's objects."""
    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, sound_objects

    objects = sound_objects(root, load_manifest(root), split, limit)
    if not objects:
        raise ValueError(f"{root}: split {split!r} has no usable objects")
    reader = ShardReader(root)
    records = [read_object(reader.group(shard, oid), oid) for oid, shard in objects]
    reader.close()
    return ([r.mesh for r in records], [r.object_id for r in records],
            [r.mass for r in records], [r.friction for r in records])


def planner(generator, method: str, cfg):
    """plan(depth, instances, T_world_camera, round) -> grasps T_world_grasp, best first."""
    from vsigd.data.camera import pinhole_intrinsics
    from vsigd.data.depth_noise import DepthNoise, apply_depth_noise
    from vsigd.data.seeding import rng_for
    from vsigd.evaluation.tabletop import FOV_DEG, IMAGE_SIZE

    K = pinhole_intrinsics(*IMAGE_SIZE, FOV_DEG)

    def plan(depth, instances, camera, round_number, scene_index=0):
        if cfg.noise > 0:
            depth = apply_depth_noise(depth, DepthNoise(),
                                      rng_for(cfg.seed, "scene noise", scene_index, round_number),
                                      cfg.noise)
        try:
            result = generator.generate_for_scene(
                depth, K, instances=instances if method == "ours+true-masks" else None,
                camera_pose=camera, num=cfg.num_grasps, seed=cfg.seed,
                scene_check=method != "ours-no-check")
        except ValueError:  # nothing segmented: nothing to try
            return np.zeros((0, 4, 4)), None
        return result.grasps_world, result

    return plan


def run_scene(scene_index, scene, judge, plans, cfg):
    """(the scene's rows per method, its clearance attempts, its first plans by method, its
    camera's T_world_camera)."""
    from vsigd.evaluation.scenes import clear_table, render_scene, scene_camera, target_of

    camera = scene_camera(scene, cfg.seed)
    depth, instances = render_scene(scene, camera)
    rows, attempts, first = [], [], {}
    for method, plan in plans.items():
        start = time.perf_counter()
        grasps, result = plan(depth, instances, camera, 0, scene_index)
        seconds = time.perf_counter() - start
        first[method] = (grasps, result)
        judged = grasps[:cfg.judged]
        held, hits, table = 0, 0, 0
        targets = target_of(judged, scene, range(len(scene.meshes))) if len(judged) else []
        for target in np.unique(targets):  # each object's grasps in one simulator call
            verdict = judge.judge(int(target), judged[targets == target], workers=cfg.workers)
            held += int(verdict.success.sum())
            hits += int((verdict.reason == "collision").sum())
            table += int((verdict.reason == "table_collision").sum())
        # the clearance's first round sees the image just planned for (the same render, the
        # same noise draw), so it takes that plan instead of sampling it again
        clearance = clear_table(scene, judge, lambda d, i, c, r, plan=plan, first=grasps: (
            first if r == 0 else plan(d, i, c, r, scene_index)[0]), cfg.seed,
            workers=cfg.workers)
        for a in clearance.attempts:
            attempts.append({"scene": scene_index, "method": method, **a})
        rows.append({"scene": scene_index, "method": method, "objects": len(scene.meshes),
                     "judged": len(judged), "held": held, "neighbour_hits": hits,
                     "table_collisions": table,
                     "sr": held / len(judged) if len(judged) else 0.0,
                     "removed": clearance.removed, "attempts": len(clearance.attempts),
                     "clearance": clearance.rate, "plan_seconds": seconds})
    return rows, attempts, first, camera


def summarize(rows: list[dict]) -> dict:
    """Per method: grasp SR, neighbour hits and table collisions per judged grasp, clearance,
    attempts per removed object, planning seconds (means over scenes; SR pooled over grasps)."""
    out = {}
    for method in sorted({r["method"] for r in rows}):
        mine = [r for r in rows if r["method"] == method]
        judged = sum(r["judged"] for r in mine)
        removed = sum(r["removed"] for r in mine)
        out[method] = {
            "scenes": len(mine), "objects": sum(r["objects"] for r in mine),
            "grasp_sr": sum(r["held"] for r in mine) / judged if judged else 0.0,
            "neighbour_hits": sum(r["neighbour_hits"] for r in mine) / judged if judged else 0.0,
            "table_collisions": sum(r["table_collisions"] for r in mine) / judged
            if judged else 0.0,
            "clearance": removed / sum(r["objects"] for r in mine),
            "attempts_per_object": sum(r["attempts"] for r in mine) / removed
            if removed else float("inf"),
            "plan_seconds_mean": float(np.mean([r["plan_seconds"] for r in mine]))}
    return out


def write_pages(out: Path, index: int, T_world_camera, first: dict) -> list[str]:
    """A 3D page per method of the scene's first plan (objects and grasps by object)."""
    from vsigd.geometry.transforms import transform_points
    from vsigd.plots.grasp_page import write_grasp_page
    from vsigd.plots.grasp_scene import GraspScene

    pages = []
    for method, (grasps, result) in first.items():
        if result is None or not len(grasps):
            continue
        points = transform_points(T_world_camera, np.concatenate(result.objects.clouds))
        ids = np.concatenate([np.full(len(c), i) for i, c in
                              zip(result.objects.ids, result.objects.clouds, strict=True)])
        name = f"scene_{index:03d}_{method}.html"
        write_grasp_page(out / name, GraspScene(points, grasps, scores=result.energies,
                                                title=f"scene {index} ({method})",
                                                object_ids=result.object_ids,
                                                point_ids=ids).top(30), shared_script=True)
        pages.append(name)
    return pages


def main(argv=None) -> int:
    from vsigd.evaluation.scenes import SceneJudge, drop_scene
    from vsigd.grasping import GraspGenerator
    from vsigd.sim import GraspSimulator

    parser = build_parser()
    try:
        cfg = parser.parse(argv)
        check_config(cfg)
        simulator = GraspSimulator(cl.sim_config(cfg))
        meshes, names, masses, frictions = load_objects(cfg.data, cfg.split, cfg.limit)
        refine = cl.gropt_enabled(cfg)
        generator = GraspGenerator.from_checkpoint(
            cfg.ckpt, cfg.gripper_sdf if refine else None, critic=cfg.critic, device=cfg.device,
            overrides={**cl.sampling_overrides(cfg), "gropt.enabled": refine})
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    from tqdm.auto import tqdm

    from vsigd.data.seeding import rng_for

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    cl.save_config(parser, cfg, out / cl.CONFIG_NAME)
    plans = {m: planner(generator, m, cfg) for m in cfg.methods}
    rows, attempts, pages = [], [], []
    start = time.perf_counter()
    for s in tqdm(range(cfg.scenes), desc="evaluate scenes", unit="scene",
                  disable=not cfg.progress):
        rng = rng_for(cfg.seed, "scene", s)
        count = int(rng.integers(cfg.objects[0], cfg.objects[1] + 1))
        pick = rng.choice(len(meshes), min(count, len(meshes)), replace=False)
        scene = drop_scene([meshes[i] for i in pick], [names[i] for i in pick],
                           [masses[i] for i in pick], [frictions[i] for i in pick],
                           seed=int(rng.integers(2**31)))
        scene_rows, scene_attempts, first, camera = run_scene(
            s, scene, SceneJudge(scene, simulator), plans, cfg)
        rows += scene_rows
        attempts += scene_attempts
        pages += write_pages(out, s, camera, first)
        # the report so far after every scene: a killed run keeps its finished scenes
        summary = write_report(out, rows, attempts, pages, cfg, time.perf_counter() - start)
    for method, m in summary["methods"].items():
        print(f"{method:18s} grasp SR {m['grasp_sr']:.3f}  neighbour hits "
              f"{m['neighbour_hits']:.3f}  table {m['table_collisions']:.3f}  clearance "
              f"{m['clearance']:.3f} in {m['attempts_per_object']:.2f} attempts per object  "
              f"plan {m['plan_seconds_mean']:.1f} s")
    print(f"report written to {out} ({summary['seconds']:.0f} s)")
    return 0


def write_report(out: Path, rows, attempts, pages, cfg, seconds: float) -> dict:
    """per_scene.csv, per_attempt.csv, summary.json and index.html of the scenes so far."""
    from vsigd.evaluation.report import rows_to_csv
    from vsigd.utils.files import write_json_atomic, write_text_atomic

    summary = {"methods": summarize(rows), "seconds": seconds, "scenes_done": len(
        {r["scene"] for r in rows}), "config": {k: v for k, v in cfg.clone().as_dict().items()
                                                 if k != "config"}, "pages": pages}
    write_text_atomic(out / "per_scene.csv", rows_to_csv(rows, list(rows[0])))
    write_text_atomic(out / "per_attempt.csv", rows_to_csv(
        attempts, ["scene", "method", "round", "object", "success", "reason", "neighbour"]))
    write_json_atomic(out / "summary.json", summary)
    write_text_atomic(out / "index.html", index_page(summary))
    return summary


def index_page(summary: dict) -> str:
    """The report's page: the table of the methods and a link per scene page."""
    head = ("<tr><th>method</th><th>grasp SR</th><th>neighbour hits</th><th>table</th>"
            "<th>clearance</th><th>attempts / object</th><th>plan s</th></tr>")
    body = "".join(
        f"<tr><td>{name}</td><td>{m['grasp_sr']:.3f}</td><td>{m['neighbour_hits']:.3f}</td>"
        f"<td>{m['table_collisions']:.3f}</td><td>{m['clearance']:.3f}</td>"
        f"<td>{m['attempts_per_object']:.2f}</td><td>{m['plan_seconds_mean']:.1f}</td></tr>"
        for name, m in summary["methods"].items())
    links = "".join(f'<li><a href="{p}">{p}</a></li>' for p in summary["pages"])
    return (f"<!doctype html><meta charset='utf-8'><title>scenes</title><h1>Scenes</h1>"
            f"<table border='1' cellpadding='4'>{head}{body}</table><ul>{links}</ul>")
