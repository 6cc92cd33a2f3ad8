"""How repeatable ACRONYM's FleX labels are: the labels of near-identical grasps of one object.

    python -m vsigd.sim.flex_repeatability --data data/acronym_subset \\
        --out reports/flex_repeatability [--splits train,val,test] [--mm 2 --deg 5]

A simulator that is deterministic in the grasp pose gives two near-identical grasps the same
verdict. FleX's labels need not: each is one run of a physics engine. Per grasp file of a
``data_prep`` build (all its labelled grasps, 2000 per ACRONYM file), every pair of grasps
whose pinch centres lie within ``--mm`` of each other and whose orientations differ by at most
``--deg`` (the hand turned 180 degrees about its approach axis is the same parallel-jaw grasp)
is a pair of *twins*. Over the twins it reports

- ``disagreement``: the fraction of twin pairs whose two FleX labels differ;
- ``twin TPR``: P(twin succeeds | grasp succeeds), ``twin TNR``: P(twin fails | grasp fails),
  and their mean, the balanced accuracy of predicting a grasp's FleX label by its twin's.

The twin figures are those of the simulator's agreement study (vsigd.sim.flex_agreement) for
a "simulator" that is FleX itself run once more on a grasp a millimetre or two away. Where FleX's
failures are mostly not repeated by their twins (a low twin TNR), no pose-deterministic
simulator can recover them: the balanced accuracy it can reach is bounded by what the pose
determines. (If a grasp and its twin had the same odds of holding in FleX, half the twins'
disagreement would be a lower bound on the error of any predictor of the labels from the pose.)

Writes ``summary.json`` (pooled, per category, per mass class and per file; the settings and the
command line) into ``--out``.
"""

from __future__ import annotations

import argparse
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from vsigd.geometry import gripper
from vsigd.metrics.grasp_distance import twins
from vsigd.utils.files import write_json_atomic

MASS_CLASSES = (("< 10 g", 0.0, 0.01), ("10-100 g", 0.01, 0.1), (">= 100 g", 0.1, np.inf))
SPLITS = ("train", "val", "test")


def twin_pairs(T: np.ndarray, mm: float, deg: float) -> np.ndarray:
    """(K, 2) index pairs of grasps (N, 4, 4) within ``mm`` (pinch centres) and ``deg``."""
    from scipy.spatial import cKDTree

    pinch = T[:, :3, :3] @ gripper.PINCH_CENTRE + T[:, :3, 3]
    pairs = cKDTree(pinch).query_pairs(mm / 1000.0, output_type="ndarray")
    if not len(pairs):
        return pairs.reshape(0, 2)
    R_a, b = T[pairs[:, 0], :3, :3], T[pairs[:, 1]]
    trace = np.maximum(np.einsum("nij,nij->n", R_a, b[:, :3, :3]),  # tr(R_a^T R_b), and with
                       np.einsum("nij,nij->n", R_a, twins(b)[:, :3, :3]))  # b turned round
    angle = np.arccos(np.clip((trace - 1) / 2, -1.0, 1.0))
    return pairs[angle <= np.radians(deg)]


def twin_counts(labels: np.ndarray, pairs: np.ndarray) -> dict:
    """Twin pairs by their labels: both succeed, both fail, the two differ."""
    a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
    return {"pairs": int(len(pairs)), "both_succeed": int((a & b).sum()),
            "both_fail": int((~a & ~b).sum()), "differ": int((a != b).sum())}


def twin_rates(counts: dict) -> dict:
    """Disagreement, twin TPR / TNR and their mean from summed ``twin_counts``."""
    n, pp, nn, d = (counts[k] for k in ("pairs", "both_succeed", "both_fail", "differ"))
    # each pair counts from both of its grasps: a success sees its twin succeed 2 pp times
    # out of 2 pp + d
    tpr = 2 * pp / (2 * pp + d) if 2 * pp + d else float("nan")
    tnr = 2 * nn / (2 * nn + d) if 2 * nn + d else float("nan")
    return {**counts, "disagreement": d / n if n else float("nan"), "twin_tpr": tpr,
            "twin_tnr": tnr, "twin_balanced_accuracy": (tpr + tnr) / 2}


def summed(records: list[dict]) -> dict:
    keys = ("pairs", "both_succeed", "both_fail", "differ")
    return twin_rates({k: sum(r[k] for r in records) for k in keys})


def fmt(v: float) -> str:
    return f"{v:.3f}" if np.isfinite(v) else "-"


def print_table(groups: dict) -> None:
    print(f"{'':12} {'files':>5} {'pairs':>6} {'with a failure':>14} {'differ':>6} "
          f"{'twin TPR':>8} {'twin TNR':>8} {'twin bal.acc':>12}")
    for name, (files, r) in groups.items():
        print(f"{name:12} {files:5d} {r['pairs']:6d} {r['both_fail'] + r['differ']:14d} "
              f"{fmt(r['disagreement']):>6} "
              f"{fmt(r['twin_tpr']):>8} {fmt(r['twin_tnr']):>8} "
              f"{fmt(r['twin_balanced_accuracy']):>12}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="a data_prep build of ACRONYM files")
    p.add_argument("--out", required=True)
    p.add_argument("--splits", default="train,val,test")
    p.add_argument("--mm", type=float, default=2.0,
                   help="twins' pinch centres at most this far apart (default 2 mm)")
    p.add_argument("--deg", type=float, default=5.0,
                   help="twins' orientations at most this far apart (default 5 degrees)")
    args = p.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    from tqdm.auto import tqdm

    from vsigd.data.shards import ShardReader, load_manifest

    if args.mm <= 0 or args.deg <= 0:
        raise SystemExit(f"--mm and --deg must be positive, got {args.mm}, {args.deg}")
    splits = [s.strip() for s in args.splits.split(",") if s.strip()]
    if not splits or any(s not in SPLITS for s in splits):
        raise SystemExit(f"--splits: {args.splits!r}; splits are {', '.join(SPLITS)}")
    data = Path(args.data)
    manifest = load_manifest(data)
    objects = sorted((oid, o) for oid, o in manifest["objects"].items()
                     if o.get("split") in splits)
    if not objects:
        raise SystemExit(f"{data}: no usable object in the splits {', '.join(splits)}")
    reader = ShardReader(data)
    records = []
    try:
        for oid, o in tqdm(objects, unit="file", desc="twins", dynamic_ncols=True):
            group = reader.group(o["shard"], oid)
            T = group["grasps/transforms"][()].astype(np.float64)
            labels = group["grasps/success"][()].astype(bool)
            records.append({"object_id": oid, "category": str(group.attrs.get("category", "")),
                            "split": o["split"], "mass": float(group["physics/mass"][()]),
                            **twin_rates(twin_counts(labels, twin_pairs(T, args.mm, args.deg)))})
    finally:
        reader.close()

    groups = {}
    for category in sorted({r["category"] for r in records}):
        inside = [r for r in records if r["category"] == category]
        groups[category] = (len(inside), summed(inside))
    for label, lo, hi in MASS_CLASSES:
        inside = [r for r in records if lo <= r["mass"] < hi]
        if inside:
            groups[label] = (len(inside), summed(inside))
    groups["pooled"] = (len(records), summed(records))
    print(f"{data}: {len(records)} grasp files ({', '.join(splits)}); twins within "
          f"{args.mm:g} mm and {args.deg:g} degrees")
    print_table(groups)
    out = Path(args.out)
    write_json_atomic(out / "summary.json", {
        "groups": {k: {"files": n, **r} for k, (n, r) in groups.items()},
        "per_file": records,
        "settings": {"data": str(data), "splits": splits, "mm": args.mm, "deg": args.deg,
                     "command_line": shlex.join(["python", "-m", "vsigd.sim.flex_repeatability",
                                                 *argv]),
                     "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
                     "python": platform.python_version()}})
    print(f"\nwrote {out}/summary.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
