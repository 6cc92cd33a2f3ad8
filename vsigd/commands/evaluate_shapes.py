"""``python -m vsigd evaluate-shapes``: the shape table of one or more ShapeVAE checkpoints on a
dataset split, per input kind.

    python -m vsigd evaluate-shapes --ckpt pointvae=runs/shape_vae/checkpoints/last.ckpt \\
        --ckpt vnn=runs/shape_vae_vnn/checkpoints/last.ckpt --data data/demo --split test \\
        --num-points 1024,512,256,128 --view 0 --out reports/shapes

Per object, model and input (each stored fixed ``--num-points`` subset of the object's cloud,
and with ``--view V`` its rendered single view V): the cloud is encoded, the SDF meshed by
marching cubes and compared with the true mesh (vsigd.metrics.surface): L1 and L2 Chamfer in
millimetres and in the true object's normalised units, unidirectional Hausdorff from the true
surface, normal consistency, F-score at 2 and 5 mm, the decoded surface's connected components
and whether they are closed. A failed extraction counts in every mean that it can (F-score 0,
no closed surface) and in ``failures``. Writes shapes.csv (a row per object, model and input),
summary.json (``models[name][input]``: the means), summary.md (the table), and per model
reconstructions_<name>.png: one object per category, its input cloud, the decoded mesh and the
true mesh.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from vsigd import command_line as cl

COLUMNS = ["model", "input", "object_id", "category", "cd_mm", "cd_l2_mm2", "cd_norm",
           "cd_l2_norm", "uhd_mm", "normal_consistency", "fscore_2mm", "fscore_5mm",
           "components", "closed", "failed", "seconds"]


def _named_checkpoint(text: str) -> tuple[str, str]:
    name, sep, path = text.partition("=")
    if not sep:
        name, path = Path(text).parent.parent.name or "model", text
    return name, path


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd evaluate-shapes", __doc__)
    p.add_argument("--ckpt", action="append", type=str, required=True,
                   help="NAME=PATH of a ShapeVAE checkpoint; repeat to compare models")
    cl.add_dataset_options(p, split="test")
    p.add_argument("--num-points", type=list[int] | str, default=[1024],
                   help="the stored fixed subsets the model sees, e.g. 1024,512,256,128")
    p.add_argument("--view", type=int, default=None,
                   help="also encode each object's rendered single view V")
    p.add_argument("--resolution", type=int, default=64, help="marching-cubes grid per axis")
    p.add_argument("--out", required=True, help="report folder")
    return p


def summarise(rows: list[dict]) -> dict:
    """Means over one model's rows for one input: distances over the extracted surfaces,
    F-scores and the closed share over every object (a failure scores 0)."""
    ok = [r for r in rows if not r["failed"]]

    def mean(key, among):
        return float(np.mean([r[key] for r in among])) if among else float("nan")

    return {"objects": len(rows), "failures": len(rows) - len(ok),
            "cd_mm_mean": mean("cd_mm", ok),
            "cd_mm_median": float(np.median([r["cd_mm"] for r in ok])) if ok else float("nan"),
            "cd_l2_mm2_mean": mean("cd_l2_mm2", ok), "cd_norm_mean": mean("cd_norm", ok),
            "cd_l2_norm_mean": mean("cd_l2_norm", ok), "uhd_mm_mean": mean("uhd_mm", ok),
            "normal_consistency_mean": mean("normal_consistency", ok),
            "fscore_2mm": mean("fscore_2mm", rows), "fscore_5mm": mean("fscore_5mm", rows),
            "components_median": float(np.median([r["components"] for r in ok]))
            if ok else float("nan"),
            "one_closed_surface": float(np.mean([r["components"] == 1 and bool(r["closed"])
                                                 for r in rows]))}


def table(summary: dict) -> str:
    head = ("| model | input | objects | CD-L1 mm (median) | CD-L1 norm. | CD-L2 norm. x1e3 | "
            "UHD mm | NC | F@2mm | F@5mm | one closed surface | failures |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for name, inputs in summary["models"].items():
        for kind, s in inputs.items():
            lines.append(
                f"| {name} | {kind} | {s['objects']} | {s['cd_mm_mean']:.1f} "
                f"({s['cd_mm_median']:.1f}) | {s['cd_norm_mean']:.4f} | "
                f"{1e3 * s['cd_l2_norm_mean']:.2f} | {s['uhd_mm_mean']:.1f} | "
                f"{s['normal_consistency_mean']:.3f} | {s['fscore_2mm']:.3f} | "
                f"{s['fscore_5mm']:.3f} | {s['one_closed_surface']:.2f} | {s['failures']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from tqdm.auto import tqdm

    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, sound_objects
    from vsigd.evaluation.report import rows_to_csv
    from vsigd.plots.shapes import plot_category_reconstructions
    from vsigd.shape.evaluate import evaluate_reconstruction
    from vsigd.tasks.checkpoints import load_task
    from vsigd.utils.files import write_json_atomic, write_text_atomic

    parser = build_parser()
    try:
        args = parser.parse(argv)
        resolved = args.clone()  # as given, for the report's config.yaml
        args.num_points = cl.int_list(args.num_points)
        if not args.num_points and args.view is None:
            raise ValueError("--num-points none and no --view: nothing to evaluate")
        args.ckpt = [_named_checkpoint(c) for c in args.ckpt]
        models = {name: load_task(path, "shape_vae").net.eval() for name, path in args.ckpt}
        objects = sound_objects(args.data, load_manifest(args.data), args.split, args.limit)
        if not objects:
            raise ValueError(f"{args.data}: split {args.split!r} has no usable objects")
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    inputs = [(f"{n} points", {"num_points": n}) for n in args.num_points]
    if args.view is not None:
        inputs.append(("single view", {"view": args.view}))
    reader = ShardReader(args.data)
    rows, panels = [], {name: {} for name in models}
    for object_id, shard in tqdm(objects, desc=f"shapes {args.split}", unit="object"):
        obj = read_object(reader.group(shard, object_id), object_id)
        for kind, which in inputs:
            cloud = obj.cloud(**which)
            for name, net in models.items():
                start = time.perf_counter()
                r = evaluate_reconstruction(net, cloud, obj.mesh, args.resolution)
                rows.append({"model": name, "input": kind, "object_id": object_id,
                             "category": obj.category, "cd_mm": 1e3 * r["cd"],
                             "cd_l2_mm2": 1e6 * r["cd_l2"], "cd_norm": r["cd_norm"],
                             "cd_l2_norm": r["cd_l2_norm"], "uhd_mm": 1e3 * r["uhd"],
                             "normal_consistency": r["normal_consistency"],
                             "fscore_2mm": r["fscore_2mm"], "fscore_5mm": r["fscore_5mm"],
                             "components": r["components"], "closed": int(r["closed"]),
                             "failed": int(r["failed"]),
                             "seconds": time.perf_counter() - start})
                by_category = panels[name].setdefault(obj.category, {})
                if kind not in by_category:  # the first object of each category
                    by_category[kind] = {"object_id": object_id, "cloud": cloud,
                                         "mesh": r["mesh"], "true_mesh": obj.mesh,
                                         "label": "failed" if r["failed"] else
                                         f"CD {1e3 * r['cd']:.1f} mm, F@5 {r['fscore_5mm']:.2f}"}
    summary = {"split": args.split, "objects": len(objects), "resolution": args.resolution,
               "checkpoints": dict(args.ckpt), "inputs": [kind for kind, _ in inputs],
               "models": {name: {kind: summarise([r for r in rows if r["model"] == name
                                                  and r["input"] == kind])
                                 for kind, _ in inputs} for name in models}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cl.save_config(parser, resolved, out / cl.CONFIG_NAME)
    write_text_atomic(out / "shapes.csv", rows_to_csv(rows, COLUMNS))
    write_json_atomic(out / "summary.json", summary)
    text = table(summary)
    write_text_atomic(out / "summary.md", text)
    for name, by_category in panels.items():
        if by_category:
            plot_category_reconstructions(by_category, [kind for kind, _ in inputs],
                                          out / f"reconstructions_{name}.png", title=name)
    print(text, end="")
    print(f"report written to {out}")
    return 0
