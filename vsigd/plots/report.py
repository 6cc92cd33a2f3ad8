"""The evaluation report's figures (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vsigd.plots.figures import save_figure  # noqa: E402


def _note_missing(fig, missing: dict):
    if missing:
        text = "; ".join(f"{k}: {v}" for k, v in missing.items())
        fig.text(0.01, 0.01, f"not evaluated - {text}", fontsize=7, color="0.3")


def _save(fig, path) -> Path:
    return save_figure(fig, path, rect=(0, 0.04, 1, 1))  # room for the missing-methods note


def primary_setting(rows) -> tuple[str, int] | None:
    """The densest point-count setting evaluated (the paper's main table uses full clouds)."""
    points = sorted({r["setting_value"] for r in rows if r["setting"] == "points"})
    return ("points", points[-1]) if points else None


def plot_boxplots(rows, missing, path):
    """SR and EMD per method over objects at the primary setting (reference replay beside)."""
    primary = primary_setting(rows)
    keep = [r for r in rows if r["setting"] == "reference"
            or (primary and (r["setting"], r["setting_value"]) == primary)]
    methods = sorted({r["method"] for r in keep}, key=lambda m: (m == "label-replay", m))
    fig, axes = plt.subplots(1, 2, figsize=(4 + 1.2 * len(methods), 3.6))
    for ax, key, title in ((axes[0], "sr", "success rate"), (axes[1], "emd", "EMD")):
        data = [[r[key] for r in keep if r["method"] == m and np.isfinite(r[key])]
                for m in methods]
        if any(len(d) for d in data):
            ax.boxplot([d if d else [np.nan] for d in data], tick_labels=methods)
        ax.set_title(title + (f" ({primary[1]} points)" if primary else ""), fontsize=9)
        ax.tick_params(axis="x", labelrotation=20, labelsize=8)
    axes[0].set_ylim(-0.02, 1.02)
    _note_missing(fig, missing)
    return _save(fig, path)


def plot_sparsity(groups, missing, path):
    """SR and EMD against the number of points, one line per method; its single views (all
    views pooled), where evaluated, as a dashed level of the same colour (the paper's figure)."""
    series, views = {}, {}
    for g in groups:
        if g["setting"] == "points":
            series.setdefault(g["method"], []).append(g)
        elif g["setting"] == "partial" and g["setting_value"] == -1 and "noise" not in g["label"]:
            views[g["method"]] = g
    if not series:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    for method, gs in sorted(series.items()):
        gs = sorted(gs, key=lambda g: g["setting_value"])
        x = [g["setting_value"] for g in gs]
        line = axes[0].errorbar(x, [g["sr_mean"] for g in gs], yerr=[g["sr_std"] for g in gs],
                                marker="o", capsize=3, label=method)
        axes[1].plot(x, [g["emd_mean"] for g in gs], marker="o", label=method)
        if method in views:
            colour = line.lines[0].get_color()
            for ax, key in ((axes[0], "sr_mean"), (axes[1], "emd_mean")):
                ax.axhline(views[method][key], color=colour, linestyle="--", linewidth=1,
                           label=f"{method}, single view" if ax is axes[0] else None)
    for ax, title in ((axes[0], "success rate"), (axes[1], "EMD")):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("points in the cloud")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1.02)
    axes[0].legend(fontsize=7, loc="lower right")  # the rates sit high: below them is free
    _note_missing(fig, missing)
    return _save(fig, path)


def plot_partial(groups, missing, path):
    """SR per method on the densest full cloud against single-view partial clouds."""
    partial = {g["method"]: g for g in groups if g["setting"] == "partial"
               and g["setting_value"] == -1}
    if not partial:
        return None
    full = {}
    for g in groups:
        if g["setting"] == "points" and g["setting_value"] >= full.get(g["method"], {}).get(
                "setting_value", -1):
            full[g["method"]] = g
    methods = sorted(partial)
    x = np.arange(len(methods))
    fig, ax = plt.subplots(figsize=(3 + 1.3 * len(methods), 3.4))
    ax.bar(x - 0.2, [full.get(m, {}).get("sr_mean", np.nan) for m in methods], 0.4,
           label="full cloud")
    ax.bar(x + 0.2, [partial[m]["sr_mean"] for m in methods], 0.4, label="single view")
    ax.set_xticks(x, methods, fontsize=8)
    ax.set_ylim(0, 1.02)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=8)
    _note_missing(fig, missing)
    return _save(fig, path)
