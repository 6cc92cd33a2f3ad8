"""The evaluation report: per-object CSV, summary JSON and the paper's figures.

    REPORT/
      per_object.csv     one row per object x method x cloud setting
      summary.json       means per method and setting (and per object category), missing
                         methods and why, the run's config
      sr_emd_boxplot.png SR and EMD per method over objects (the paper's main figure)
      sparsity.png       SR and EMD against point-cloud size
      partial.png        full against single-view partial clouds
      grasps_<method>.png  grasps on objects, green held, red lost
      index.html         all of the above on one page, opened from disk
      objects/<object>_<method>_<setting>.html  a 3D page of each drawn object's grasps
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path

import numpy as np

from vsigd.utils.files import write_json_atomic, write_text_atomic

BASE_COLUMNS = ["object_id", "category", "method", "setting", "setting_value", "label",
                "num_grasps", "sr", "emd", "emd_self", "emd_sym", "emd_sym_self",
                "fail_mm_median", "fail_deg_median", "seconds"]


def _mean(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def _median(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(values)) if values else float("nan")


def _std(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.std(values)) if values else float("nan")


def summarize(rows: list[dict]) -> list[dict]:
    """Means over objects per (method, setting); partial views also pooled into one group."""
    groups = defaultdict(list)
    for row in rows:
        groups[(row["method"], row["setting"], row["setting_value"], row["label"])].append(row)
        if row["setting"] == "partial":
            noise = row["label"].partition(",")[2]  # e.g. " noise 1" on noisy views
            label = "partial (all views)" + (f",{noise}" if noise else "")
            groups[(row["method"], "partial", -1, label)].append(row)
    out = []
    for (method, setting, value, label), members in sorted(groups.items(), key=lambda kv: (
            kv[0][0], kv[0][1], kv[0][2])):
        out.append({
            "method": method, "setting": setting, "setting_value": value, "label": label,
            "objects": len({m["object_id"] for m in members}),
            # on a table: the objects that got no grasp (counted at SR 0)
            "objects_without_grasps": len({m["object_id"] for m in members
                                           if m.get("no_grasp")}),
            "sr_mean": _mean([m["sr"] for m in members]),
            "sr_std": _std([m["sr"] for m in members]),
            "emd_mean": _mean([m["emd"] for m in members]),
            "emd_self_mean": _mean([m["emd_self"] for m in members]),
            "emd_sym_mean": _mean([m.get("emd_sym") for m in members]),
            "emd_sym_self_mean": _mean([m.get("emd_sym_self") for m in members]),
            "fail_mm_median": _median([m.get("fail_mm_median") for m in members]),
            "fail_deg_median": _median([m.get("fail_deg_median") for m in members]),
            "failures": {k[2:]: int(sum(m.get(k, 0) for m in members))
                         for k in sorted({k for m in members for k in m if k.startswith("n_")})},
            "seconds_mean": _mean([m["seconds"] for m in members]),
            "seconds_median": float(np.median([m["seconds"] for m in members])),
        })
    return out


def summarize_categories(rows: list[dict]) -> list[dict]:
    """SR per (method, cloud setting, object category): mean and count over objects."""
    groups = defaultdict(list)
    for row in rows:
        groups[(row["method"], row["label"], row.get("category") or "unknown")].append(row["sr"])
    return [{"method": m, "label": label, "category": c, "objects": len(v), "sr_mean": _mean(v)}
            for (m, label, c), v in sorted(groups.items())]


def rows_to_csv(rows: list[dict], columns: list[str] | None = None) -> str:
    """CSV text of ``rows``: ``columns`` (default: the grasp report's) first, then any others."""
    columns = BASE_COLUMNS if columns is None else columns
    extra = sorted({k for r in rows for k in r} - set(columns))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns + extra, restval=0)
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_report(out_dir, rows: list[dict], missing: dict, config: dict, panels=None,
                 skipped: list[dict] | None = None) -> dict:
    """Write the report folder; returns the summary. ``panels``: {method: [grasp panels]};
    ``skipped``: objects left out (damaged shards), [{object_id, shard, problem}]."""
    from vsigd.evaluation.index_page import write_index
    from vsigd.plots.grasps import plot_grasp_panels
    from vsigd.plots.report import plot_boxplots, plot_partial, plot_sparsity

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups = summarize(rows)
    summary = {"groups": groups, "methods": sorted({r["method"] for r in rows}),
               "methods_missing": missing, "objects": len({r["object_id"] for r in rows}),
               "per_category": summarize_categories(rows), "config": config,
               "skipped_objects": skipped or []}
    write_text_atomic(out / "per_object.csv", rows_to_csv(rows))
    write_json_atomic(out / "summary.json", summary)
    figures = {"boxplot": plot_boxplots(rows, missing, out / "sr_emd_boxplot.png"),
               "sparsity": plot_sparsity(groups, missing, out / "sparsity.png"),
               "partial": plot_partial(groups, missing, out / "partial.png")}
    for method, items in (panels or {}).items():
        figures[f"grasps_{method}"] = plot_grasp_panels(items, out / f"grasps_{method}.png")
    summary["figures"] = {k: str(v) for k, v in figures.items() if v is not None}
    summary["index"] = str(write_index(out, summary, panels))
    write_json_atomic(out / "summary.json", summary)
    return summary


def format_category_table(per_category: list[dict]) -> str:
    """SR per category: one line per (method, cloud), one column per category."""
    categories = sorted({g["category"] for g in per_category})
    cells = {(g["method"], g["label"], g["category"]): g for g in per_category}
    w = max([22] + [len(g["label"]) for g in per_category])
    lines = [f"{'method':<18} {'cloud':<{w}} " + " ".join(f"{c[:9]:>9}" for c in categories)]
    for method, label in dict.fromkeys((g["method"], g["label"]) for g in per_category):
        row = [cells.get((method, label, c)) for c in categories]
        lines.append(f"{method:<18} {label:<{w}} " + " ".join(
            f"{g['sr_mean']:9.3f}" if g else f"{'-':>9}" for g in row))
    return "\n".join(lines)


def format_table(groups: list[dict], missing: dict) -> str:
    """A plain-text table of the summary for the terminal and the docs."""
    w = max([22] + [len(g["label"]) for g in groups])  # noisy views have long labels
    lines = [f"{'method':<18} {'cloud':<{w}} {'objects':>7} {'SR':>6} {'EMD':>6} "
             f"{'EMD self':>8} {'EMD sym':>7} {'fail mm':>7} {'fail deg':>8} {'s/set':>6}"]
    for g in groups:
        lines.append(f"{g['method']:<18} {g['label']:<{w}} {g['objects']:>7} {g['sr_mean']:6.3f} "
                     f"{g['emd_mean']:6.3f} {g['emd_self_mean']:8.3f} "
                     f"{g.get('emd_sym_mean', float('nan')):7.3f} "
                     f"{g.get('fail_mm_median', float('nan')):7.1f} "
                     f"{g.get('fail_deg_median', float('nan')):8.1f} {g['seconds_median']:6.2f}")
    for name, why in missing.items():
        lines.append(f"{name:<18} not evaluated: {why}")
    return "\n".join(lines)
