"""Where the simulator and FleX disagree: the geometry of each grasp of a flex_agreement run.

    python -m vsigd.sim.flex_agreement --data data/acronym_subset --splits train \\
        --grasps-per-file 60 --workers 2 --out reports/sim_an/train_rigid
    python -m vsigd.sim.flex_disagreement reports/sim_an/train_rigid

For every grasp in the run's journal (``per_object.jsonl``: the drawn indices and the
simulator's verdicts) it measures, on the exact mesh seen from the grasp frame, what lies in the
region the pads sweep when they close:

- ``width``: the object's extent between the pads along the closing axis, i.e. the opening the
  fingers stop at;
- ``offset``: how far the middle of that extent is from the hand's centre plane (a finger
  touches first and pushes by about this much);
- ``across``: how far from the pads' centre line, across their 21 mm width, the touched
  surface lies (the mean of the surface within 2 mm of each pad, the two pads averaged);
- ``depth``: how far toward the fingertips the touched surface lies (m from the pinch centre,
  positive toward the tips);
- ``tilt``: how far the touched surface turns away from facing the pad (degrees between its
  normals and the closing axis, the median over the touched surface that faces the pad, the
  larger of the two pads): a tilted surface is squeezed out of the pinch unless friction
  holds it.

It prints, per mass class, FleX's success rate beside the simulator's, TPR and TNR in bins of
each measure, and how well each measure separates FleX's verdicts among the grasps the simulator
holds and among those it drops (AUC; 0.5: it does not): a measure far from 0.5 there is
something FleX responds to and the simulator does not. Writes ``per_grasp.csv`` and
``disagreement_vs_width.png`` into the run's folder.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from vsigd.geometry import gripper
from vsigd.utils.files import atomic_path

SPACING = 0.001  # m between surface samples: finer than a knife blade's thickness
TOUCH = 0.002  # m: the surface this close to a pad's extreme counts as touched by it
FACING = 0.1  # cosine: the touched surface turned less than ~84 degrees from the pad faces it
MASS_CLASSES = (("< 10 g", 0.0, 0.01), ("10-100 g", 0.01, 0.1), (">= 100 g", 0.1, np.inf))
BINS = {  # m (tilt: degrees); wide enough bins to hold a few dozen grasps of a 100-file run each
    "width": (0.0, 0.01, 0.02, 0.03, 0.045, 0.06, 0.09),
    "offset": (0.0, 0.001, 0.002, 0.004, 0.008, 0.04),
    "across": (0.0, 0.001, 0.002, 0.004, 0.006, 0.011),
    "depth": (-0.03, -0.006, -0.003, 0.0, 0.003, 0.009),
    "tilt": (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 90.0),  # degrees
}
MEASURES = tuple(BINS)
UNITS = {"tilt": ("deg", 1.0)}  # how a measure's bins are printed; the lengths in mm


def _tilt(toward_pad: np.ndarray) -> float:
    """Degrees from facing the pad of the touched surface, from its normals' components
    toward the pad: the median over the surface that faces the pad at all (the sides of a
    box, square to the pad, are left out); 90 where none does."""
    facing = toward_pad[toward_pad > FACING]
    return float(np.degrees(np.arccos(min(1.0, np.median(facing))))) if len(facing) else 90.0


def grasp_geometry(mesh, grasps: np.ndarray) -> np.ndarray:
    """(N, 5) width, offset, across, depth (m) and tilt (degrees) of each grasp (N, 4, 4);
    NaN where nothing of the object lies between the pads."""
    from vsigd.sim.precheck import surface_samples

    points, normals = surface_samples(mesh, SPACING)
    lo, hi = gripper.closing_region_bounds()
    out = np.full((len(grasps), len(MEASURES)), np.nan)
    for i, T in enumerate(grasps):
        p = gripper.points_in_gripper_frame(points, T[None])[0]
        inside = gripper.in_box(p, lo, hi)
        p = p[inside]
        if not len(p):
            continue
        n = normals[inside] @ T[:3, :3]  # the grasp frame's components of the normals
        x_max, x_min = p[:, 0].max(), p[:, 0].min()
        touched = [p[:, 0] > x_max - TOUCH, p[:, 0] < x_min + TOUCH]
        across = abs(np.mean([p[t, 1].mean() for t in touched]))
        depth = np.mean([p[t, 2].mean() for t in touched]) - gripper.PINCH_CENTRE[2]
        tilt = max(_tilt(n[t, 0] * side) for t, side in zip(touched, (1, -1), strict=True))
        out[i] = (x_max - x_min, abs(x_max + x_min) / 2, across, depth, tilt)
    return out


def read_run(run: Path) -> tuple[Path, list[dict]]:
    settings = json.loads((run / "settings.json").read_text())
    records = [json.loads(line) for line in (run / "per_object.jsonl").read_text().splitlines()
               if line.strip()]
    return Path(settings["data"]), [r for r in records if not r["error"]]


def per_grasp_rows(data: Path, records: list[dict]) -> list[dict]:
    from tqdm.auto import tqdm

    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest

    manifest = load_manifest(data)
    reader = ShardReader(data)
    rows = []
    try:
        for r in tqdm(records, unit="file", desc="geometry", dynamic_ncols=True):
            oid = r["object_id"]
            obj = read_object(reader.group(manifest["objects"][oid]["shard"], oid), oid)
            index = np.asarray(r["indices"])
            geometry = grasp_geometry(obj.mesh, obj.grasps[index])
            for k, i in enumerate(index):
                rows.append({"object_id": oid, "category": r["category"], "mass": r["mass"],
                             "grasp": int(i), "flex": bool(obj.success[i]),
                             "reason": r["reasons"][k], "sim": r["reasons"][k] == "success",
                             **dict(zip(MEASURES, geometry[k].tolist(), strict=True))})
    finally:
        reader.close()
    return rows


def auc(score: np.ndarray, positive: np.ndarray) -> float:
    """P(score of a positive > score of a negative), ties counted half; NaN without both."""
    from scipy.stats import rankdata

    keep = np.isfinite(score)
    score, positive = score[keep], positive[keep]
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if not n_pos or not n_neg:
        return float("nan")
    ranks = rankdata(score)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def rate(values: np.ndarray) -> str:
    return f"{values.mean():.2f}" if len(values) else "-"


def print_tables(columns: dict) -> None:
    mass, flex, sim = columns["mass"], columns["flex"], columns["sim"]
    for label, lo, hi in MASS_CLASSES:
        in_class = (mass >= lo) & (mass < hi) & np.isfinite(columns["width"])
        if not in_class.any():
            continue
        print(f"\n== objects {label}: {int(in_class.sum())} grasps, FleX {rate(flex[in_class])}, "
              f"simulator {rate(sim[in_class])}")
        print(f"{'bin':>16} {'grasps':>6} {'FleX':>5} {'sim':>5} {'TPR':>5} {'TNR':>5}")
        for name in MEASURES:
            edges = BINS[name]
            unit, scale = UNITS.get(name, ("mm", 1e3))
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                m = in_class & (columns[name] >= a) & (columns[name] < b)
                if m.sum():
                    edges_text = f"{a * scale:3.0f}-{b * scale:<3.0f}{unit:>3}"
                    print(f"{name:>6} {edges_text} {int(m.sum()):6d} {rate(flex[m]):>5} "
                          f"{rate(sim[m]):>5} {rate(sim[m & flex]):>5} {rate(~sim[m & ~flex]):>5}")
        for held, name in ((True, "held by the simulator"), (False, "dropped by it")):
            m = in_class & (sim == held)
            aucs = "  ".join(f"{k} {auc(columns[k][m], flex[m]):.2f}" for k in MEASURES)
            print(f"AUC of each measure for FleX's verdict, grasps {name} ({int(m.sum())}): "
                  f"{aucs}")


def plot(path: Path, columns: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    edges = np.array(BINS["width"])
    middle = (edges[:-1] + edges[1:]) / 2 * 1e3
    fig, axes = plt.subplots(1, len(MASS_CLASSES), figsize=(12, 3.6), sharey=True)
    for ax, (label, lo, hi) in zip(axes, MASS_CLASSES, strict=True):
        in_class = (columns["mass"] >= lo) & (columns["mass"] < hi)
        for key, style in (("flex", "o-"), ("sim", "s--")):
            values = []
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                m = in_class & (columns["width"] >= a) & (columns["width"] < b)
                values.append(columns[key][m].mean() if m.sum() >= 10 else np.nan)
            ax.plot(middle, values, style, label="FleX" if key == "flex" else "simulator")
        ax.set_title(f"objects {label}")
        ax.set_xlabel("object width between the pads (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate of the drawn grasps")
    axes[0].legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", help="an --out folder of vsigd.sim.flex_agreement")
    args = p.parse_args(argv)
    run = Path(args.run)
    if not (run / "per_object.jsonl").exists() or not (run / "settings.json").exists():
        raise SystemExit(f"{run}: no per_object.jsonl and settings.json; run "
                         f"vsigd.sim.flex_agreement --out {run} first")
    data, records = read_run(run)
    rows = per_grasp_rows(data, records)
    if not rows:
        raise SystemExit(f"{run}: the journal holds no finished file")
    with atomic_path(run / "per_grasp.csv") as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    columns = {k: np.array([r[k] for r in rows]) for k in ("mass", "flex", "sim", *MEASURES)}
    print_tables(columns)
    plot(run / "disagreement_vs_width.png", columns)
    print(f"\nwrote {run}/per_grasp.csv, disagreement_vs_width.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
