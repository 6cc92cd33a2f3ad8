"""The paired success-rate difference between two `evaluate` reports on the same objects: for
each method and cloud setting both hold, the mean over objects of (SR in B - SR in A) and its
standard error over the objects (the sample standard deviation of the differences / sqrt(n)).

    python -m vsigd.evaluation.paired reports/acronym reports/pinch/test_gamma_pinch-50

Pairing by object removes what the objects differ by (a hard mug and an easy bottle), so two
settings run on the same samples (GrOpt's weights, say: "ours" is then the same grasps in both)
are told apart at a fraction of the standard error of either mean. Reads each report's
per_object.csv (vsigd.evaluation.report).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path


def per_object_sr(report: Path) -> dict[tuple[str, str], dict[str, float]]:
    """(method, cloud label) -> {object id: SR} from a report folder's per_object.csv."""
    path = report / "per_object.csv"
    if not path.is_file():
        raise SystemExit(f"{path}: not found; pass a folder written by `python -m vsigd evaluate`")
    rows: dict[tuple[str, str], dict[str, float]] = defaultdict(dict)
    with path.open() as f:
        for row in csv.DictReader(f):
            rows[(row["method"], row["label"])][row["object_id"]] = float(row["sr"])
    return rows


def paired_difference(a: dict[str, float], b: dict[str, float]):
    """(n, mean SR in a, mean SR in b, mean of b - a, its standard error) over the objects in
    both; the standard error is nan for a single object."""
    objects = sorted(set(a) & set(b))
    n = len(objects)
    if n == 0:
        raise ValueError("the two reports share no object")
    diffs = [b[o] - a[o] for o in objects]
    mean = sum(diffs) / n
    se = (math.sqrt(sum((d - mean) ** 2 for d in diffs) / (n - 1) / n) if n > 1
          else float("nan"))
    return n, sum(a[o] for o in objects) / n, sum(b[o] for o in objects) / n, mean, se


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", type=Path, help="the report compared against (its folder)")
    p.add_argument("b", type=Path, help="the report whose difference from A is printed")
    args = p.parse_args(argv)
    a, b = per_object_sr(args.a), per_object_sr(args.b)
    shared = sorted(set(a) & set(b))
    if not shared:
        raise SystemExit("the two reports share no method and cloud setting")
    for method, label in shared:
        n, mean_a, mean_b, diff, se = paired_difference(a[(method, label)], b[(method, label)])
        print(f"{method:14s} {label:22s} {n:3d} objects  {mean_a:.3f} -> {mean_b:.3f}  "
              f"paired {100 * diff:+.1f} points (s.e. {100 * se:.1f})")


if __name__ == "__main__":
    main()
