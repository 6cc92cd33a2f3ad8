"""A 3D page of a GraspScene, drawn by plotly: the object's mesh shaded, the cloud, one Panda hand
per grasp in its colour, in WebGL; drag to orbit, scroll to zoom, hover a hand for its number,
score and outcome, click a legend entry to hide a group, the camera button saves a PNG.

It opens from disk with no network: the page embeds plotly.js (about 4.7 MB), or with
``shared_script`` it loads the ``plotly.min.js`` written once beside it, which the pages of an
evaluation report share. Until Dec 24 the page was a hand-written canvas viewer (its own
perspective projection, flat-filled triangles sorted on every redraw, ~100 kB a page);
plotly's shading, WebGL and the orbit controls robotics users know from other viewers won over
the size (docs/camera.md, "Looking at grasps").
"""

from __future__ import annotations

import numpy as np
from matplotlib import colors as mcolors

from vsigd.plots.grasp_scene import GraspScene
from vsigd.plots.grasps import MARKER_SEGMENTS, gripper_segments
from vsigd.plots.mesh_display import coarsened_faces
from vsigd.utils.files import atomic_path

MAX_POINTS = 3000  # cloud points on the page: a shape reads fine and the page stays small
MAX_FACES = 20000  # mesh triangles: WebGL draws this many without a stutter
MESH_COLOUR = "#b8c2cc"
CLOUD_COLOUR = "#3b6ea5"
# the page's controls: no plotly logo, the PNG button at a print-friendly size
PAGE_CONFIG = {"displaylogo": False, "responsive": True,
               "toImageButtonOptions": {"format": "png", "scale": 2}}


def _hover(scene: GraspScene, i: int) -> str:
    parts = [f"grasp #{int(scene.indices[i])}"]
    if scene.scores is not None and np.isfinite(scene.scores[i]):
        parts.append(f"{scene.score_name} {float(scene.scores[i]):.3g}")
    if scene.success is not None:
        outcome = "held" if scene.success[i] else "lost"
        if scene.reason is not None and not scene.success[i]:
            outcome += f" ({scene.reason[i]})"
        parts.append(outcome)
    return "<br>".join(parts)


def _hand_group(scene: GraspScene, i: int) -> str:
    """The legend group of grasp ``i``: its outcome, or all grasps in one."""
    if scene.colour_by == "object":
        return "object"
    if scene.success is None:
        return "grasps"
    return "held" if scene.success[i] else "lost"


def scene_figure(scene: GraspScene, max_points: int = MAX_POINTS, max_faces: int = MAX_FACES):
    """The plotly Figure of ``scene``: a Mesh3d of the object (when it has one), a Scatter3d of
    the cloud, and a Scatter3d of line segments per hand (``name`` its number, ``meta`` its
    index, hover text its score and outcome), one legend entry per group of hands."""
    import plotly.graph_objects as go

    traces = []
    if scene.mesh is not None and len(scene.mesh.faces):
        vertices, faces = coarsened_faces(scene.mesh.vertices, scene.mesh.faces, max_faces)
        v, f = np.asarray(vertices), np.asarray(faces)
        traces.append(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1],
                                k=f[:, 2], color=MESH_COLOUR, opacity=0.6, name="mesh",
                                hoverinfo="skip", showlegend=True, flatshading=False,
                                lighting={"ambient": 0.5, "diffuse": 0.8, "specular": 0.2}))
    shown = scene.sample_indices(max_points)
    points, by_object = scene.points[shown], scene.point_colours(shown)
    if len(points):
        colour = CLOUD_COLOUR if by_object is None else [mcolors.to_hex(c) for c in by_object]
        traces.append(go.Scatter3d(x=points[:, 0], y=points[:, 1], z=points[:, 2],
                                   mode="markers", name=f"cloud ({len(scene.points)} points)",
                                   marker={"size": 1.6, "color": colour}, hoverinfo="skip"))
    n = len(scene.grasps)
    segments = gripper_segments(scene.grasps).reshape(n, len(MARKER_SEGMENTS), 2, 3)
    colours = scene.colours()
    # each group's legend label: "held (12)", "lost (3)"; else "grasps (N)"
    legend = {e["label"].split(" ")[0]: e["label"] for e in scene.legend().get("entries", [])}
    if scene.colour_by == "object":  # one legend entry for all objects' hands
        legend = {"object": f"grasps of {len(set(scene.object_ids.tolist()))} objects ({n})"}
    shown = set()
    for i in range(n):
        xyz = np.full((len(MARKER_SEGMENTS) * 3, 3), np.nan)  # NaN rows break the line
        xyz[0::3], xyz[1::3] = segments[i, :, 0], segments[i, :, 1]
        group = _hand_group(scene, i)
        traces.append(go.Scatter3d(
            x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], mode="lines",
            name=legend.get(group, f"grasps ({n})"),
            meta=int(scene.indices[i]), legendgroup=group, showlegend=group not in shown,
            line={"color": mcolors.to_hex(colours[i]), "width": 5 if i == 0 else 3},
            hovertext=_hover(scene, i), hoverinfo="text"))
        shown.add(group)
    layout = {"title": {"text": f"{scene.title}: {n} grasps" + _scale_note(scene)},
              "scene": {"aspectmode": "data", "xaxis": {"visible": False},
                        "yaxis": {"visible": False}, "zaxis": {"visible": False}},
              "margin": {"l": 0, "r": 0, "t": 40, "b": 0}, "legend": {"itemsizing": "constant"}}
    return go.Figure(traces, layout)


def _scale_note(scene: GraspScene) -> str:
    legend = scene.legend()
    if legend["kind"] != "scale":
        return ""
    return f" (coloured from {legend['low']} to {legend['high']}; the best drawn thicker)"


def write_grasp_page(path, scene: GraspScene, shared_script: bool = False,
                     max_points: int = MAX_POINTS, max_faces: int = MAX_FACES):
    """Write the page of ``scene`` to ``path`` (atomically); with ``shared_script`` the page
    loads ``plotly.min.js`` from its folder (written there once) instead of embedding it.
    Returns the path."""
    figure = scene_figure(scene, max_points, max_faces)
    with atomic_path(path) as tmp:
        figure.write_html(tmp, include_plotlyjs="directory" if shared_script else True,
                          full_html=True, config=PAGE_CONFIG)
    return path
