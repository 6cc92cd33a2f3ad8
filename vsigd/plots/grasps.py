"""Pictures of grasps on objects, each gripper drawn as a wire marker coloured by outcome."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402

from vsigd.geometry.gripper import FINGERTIP_Z, MAX_OPENING, PALM_TOP_Z  # noqa: E402
from vsigd.plots.figures import save_figure  # noqa: E402
from vsigd.plots.mesh_display import coarsened_faces  # noqa: E402

_HALF = MAX_OPENING / 2
# ACRONYM's gripper marker in the gripper frame: stem, palm bar, two fingers.
MARKER_SEGMENTS = np.array([
    [[0, 0, 0], [0, 0, PALM_TOP_Z]],
    [[-_HALF, 0, PALM_TOP_Z], [_HALF, 0, PALM_TOP_Z]],
    [[-_HALF, 0, PALM_TOP_Z], [-_HALF, 0, FINGERTIP_Z]],
    [[_HALF, 0, PALM_TOP_Z], [_HALF, 0, FINGERTIP_Z]],
])
OUTCOME_COLOURS = {True: "tab:green", False: "tab:red", None: "tab:blue"}


def gripper_segments(grasps: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T_obj_grasp -> (N * 4, 2, 3) marker line segments in the object frame."""
    seg = np.einsum("nij,skj->nski", grasps[:, :3, :3], MARKER_SEGMENTS) + grasps[:, None, None,
                                                                                   :3, 3]
    return seg.reshape(-1, 2, 3)


def draw_grasps(ax, mesh, grasps, success=None, max_grasps: int = 30, max_faces: int = 3000,
                points=None, colours=None, point_colours=None):
    """Draw ``mesh`` (or None), the cloud ``points`` (or None; in grey, or each in its colour of
    ``point_colours``) and up to ``max_grasps`` grasps on a 3D axis, each grasp in its colour
    of ``colours`` or else by outcome (green held, red lost).
    """
    extent = [np.zeros((0, 3))]
    if mesh is not None:
        vertices, faces = coarsened_faces(mesh.vertices, mesh.faces, max_faces)
        ax.plot_trisurf(*vertices.T, triangles=faces, color="0.75", alpha=0.5, linewidth=0)
        extent.append(mesh.vertices)
    if points is not None and len(points):
        ax.scatter(*np.asarray(points).T, s=1.5, linewidths=0, depthshade=False,
                   c="0.4" if point_colours is None else point_colours)
        extent.append(points)
    grasps = np.asarray(grasps)[:max_grasps]
    if colours is None:
        outcome = ([None] * len(grasps) if success is None
                   else [bool(s) for s in success[:max_grasps]])
        colours = [OUTCOME_COLOURS[o] for o in outcome]
    if len(grasps):
        segments = gripper_segments(grasps)
        ax.add_collection3d(Line3DCollection(
            segments, colors=[c for c in colours[:len(grasps)] for _ in MARKER_SEGMENTS],
            linewidths=0.8))
        extent.append(segments.reshape(-1, 3))
    pts = np.concatenate(extent)
    if len(pts):
        centre = (pts.max(0) + pts.min(0)) / 2
        half = (pts.max(0) - pts.min(0)).max() / 2 + 0.02
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_axis_off()


def plot_grasp_panels(panels, path, columns: int = 4):
    """panels: [{"title", "mesh", "grasps", "success"}] -> a grid of 3D views saved to ``path``."""
    n = max(1, len(panels))
    cols = min(columns, n)
    rows = int(np.ceil(n / cols))
    fig = plt.figure(figsize=(3.2 * cols, 3.2 * rows))
    for i, panel in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        draw_grasps(ax, panel["mesh"], panel["grasps"], panel.get("success"))
        ax.set_title(panel["title"], fontsize=8)
    return save_figure(fig, path)
