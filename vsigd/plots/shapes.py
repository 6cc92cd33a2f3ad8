"""Pictures of reconstructions next to the true surface."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: no display on clusters or CI
import matplotlib.pyplot as plt  # noqa: E402

from vsigd.plots.figures import save_figure  # noqa: E402
from vsigd.plots.mesh_display import coarsened_faces  # noqa: E402


def _equal_axes(ax, points):
    centre = (points.max(0) + points.min(0)) / 2
    half = (points.max(0) - points.min(0)).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)


def plot_reconstructions(items, path, max_faces: int = 4000):
    """items: [{"title", "true_points" (P, 3), "mesh" (trimesh or None)}] -> a PNG at ``path``."""
    n = len(items)
    fig = plt.figure(figsize=(3.2 * n, 3.4))
    for i, item in enumerate(items):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        pts = item["true_points"]
        ax.scatter(*pts[:: max(1, len(pts) // 1500)].T, s=1, c="0.4", alpha=0.5)
        _mesh_panel(ax, item.get("mesh"), "tab:orange", max_faces)
        _equal_axes(ax, pts)
        ax.set_title(item["title"], fontsize=8)
        ax.set_axis_off()
    return save_figure(fig, path)


def _mesh_panel(ax, mesh, color, max_faces):
    if mesh is not None and len(mesh.faces):
        vertices, faces = coarsened_faces(mesh.vertices, mesh.faces, max_faces)
        ax.plot_trisurf(*vertices.T, triangles=faces, color=color, alpha=0.7, linewidth=0)
    else:
        ax.text2D(0.3, 0.5, "no surface", transform=ax.transAxes, color="tab:red")


def plot_category_reconstructions(by_category: dict, inputs: list[str], path, title: str = "",
                                  max_faces: int = 3000):
    """A row per category: its true mesh, then for each input kind the cloud and the mesh
    decoded from it.

    by_category: {category: {input kind: {"object_id", "cloud" (P, 3), "mesh" (trimesh or
    None), "true_mesh", "label"}}}; inputs: the input kinds in column order.
    """
    rows = sorted(by_category.items())
    cols = 1 + 2 * len(inputs)
    fig = plt.figure(figsize=(2.4 * cols, 2.5 * len(rows)))
    for r, (category, kinds) in enumerate(rows):
        first = next(iter(kinds.values()))
        extent = first["true_mesh"].vertices
        ax = fig.add_subplot(len(rows), cols, r * cols + 1, projection="3d")
        _mesh_panel(ax, first["true_mesh"], "0.6", max_faces)
        ax.set_title(f"{category or first['object_id'][:16]}: true mesh", fontsize=8)
        _equal_axes(ax, extent)
        ax.set_axis_off()
        for k, kind in enumerate(inputs):
            entry = kinds.get(kind)
            if entry is None:
                continue
            ax = fig.add_subplot(len(rows), cols, r * cols + 2 + 2 * k, projection="3d")
            ax.scatter(*entry["cloud"].T, s=1.0, c="tab:blue", depthshade=False)
            ax.set_title(kind, fontsize=8)
            _equal_axes(ax, extent)
            ax.set_axis_off()
            ax = fig.add_subplot(len(rows), cols, r * cols + 3 + 2 * k, projection="3d")
            _mesh_panel(ax, entry["mesh"], "tab:orange", max_faces)
            ax.set_title(entry["label"], fontsize=8)
            _equal_axes(ax, extent)
            ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, rect=(0, 0, 1, 0.98 if title else 1))
