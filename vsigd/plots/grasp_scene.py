"""A point cloud with grasps on it, coloured for display: by simulated outcome when known
(green held, red lost), else for a scene of several objects by object (its points and its
grasps in one colour), else by score (lower is better, the generator's energy). The 3D page
(vsigd.plots.grasp_page), the PNG render below and the evaluation report all draw one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import colors as mcolors  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from vsigd.plots.figures import save_figure  # noqa: E402
from vsigd.plots.grasps import OUTCOME_COLOURS, draw_grasps  # noqa: E402

SCORE_COLORMAP = "plasma"  # perceptually even, and readable for red-green colour blindness
SCORE_SPAN = 0.85  # the part of the colormap used: its last stretch is pale yellow, faint on white
RENDER_VIEWS = ((25, -60), (25, 30), (80, -90))  # (elevation, azimuth) deg: two sides and above
VIEW_SIZE = (3.6, 3.8)  # inches per view (width, height); 0.4 in below for the legend
RENDER_ZOOM = 1.6  # mplot3d leaves a wide margin round a cube of axes; no axes are drawn here
RENDER_POINTS = 3000  # cloud points in the PNG: a shape reads fine, the file stays small
OBJECT_COLORMAP = "tab10"  # a scene's objects: ten distinct colours, then they repeat


@dataclass
class GraspScene:
    """``points`` (P, 3) the cloud (P may be 0), ``grasps`` (N, 4, 4) T_obj_grasp best first;
    optional per-grasp ``scores`` (lower is better), ``success`` (bool) and ``reason`` (the
    simulator's verdict); ``mesh`` a trimesh.Trimesh or None; ``indices`` each grasp's number
    in its source (kept by ``top``); for a scene, ``object_ids`` (N,) the object each grasp is
    for and ``point_ids`` (P,) the object each point belongs to."""

    points: np.ndarray
    grasps: np.ndarray
    scores: np.ndarray | None = None
    success: np.ndarray | None = None
    reason: np.ndarray | None = None
    mesh: object = None
    title: str = "grasps"
    score_name: str = "energy"
    indices: np.ndarray | None = None
    object_ids: np.ndarray | None = None
    point_ids: np.ndarray | None = None

    def __post_init__(self):
        points = np.asarray(self.points, dtype=np.float64)
        self.points = points.reshape(0, 3) if points.size == 0 else points
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"{self.title}: points must be (P, 3), got {self.points.shape}")
        self.grasps = np.asarray(self.grasps, dtype=np.float64)
        if self.grasps.size == 0:
            self.grasps = self.grasps.reshape(0, 4, 4)
        if self.grasps.ndim != 3 or self.grasps.shape[1:] != (4, 4):
            raise ValueError(f"{self.title}: grasps must be (N, 4, 4) poses, got "
                             f"{self.grasps.shape}")
        n = len(self.grasps)
        if self.indices is None:
            self.indices = np.arange(n)
        if self.point_ids is not None:
            self.point_ids = np.asarray(self.point_ids).reshape(-1)
            if len(self.point_ids) != len(self.points):
                raise ValueError(f"{self.title}: point_ids has {len(self.point_ids)} entries for "
                                 f"{len(self.points)} points")
        for name in ("scores", "success", "reason", "indices", "object_ids"):
            value = getattr(self, name)
            if value is None:
                continue
            value = np.asarray(value).reshape(-1)
            if len(value) != n:
                raise ValueError(f"{self.title}: {name} has {len(value)} entries for {n} grasps; "
                                 "pass one per grasp, in the grasps' order")
            setattr(self, name, value)
        if self.success is not None:
            self.success = self.success.astype(bool)

    def top(self, k: int | None) -> GraspScene:
        """The first ``k`` grasps (the best, in the source's ranking); all for None."""
        if k is None:
            return self
        if k < 1:
            raise ValueError(f"top: expected a positive number of grasps, got {k}")
        cut = {n: None if v is None else v[:k] for n, v in (
            ("grasps", self.grasps), ("scores", self.scores), ("success", self.success),
            ("reason", self.reason), ("indices", self.indices),
            ("object_ids", self.object_ids))}
        return replace(self, **cut)

    @property
    def colour_by(self) -> str:
        if self.success is not None:
            return "outcome"
        if self.object_ids is not None:
            return "object"
        return "score" if self.scores is not None else "none"

    def object_colour(self, object_id) -> tuple:
        """The RGB of a scene's object (its points and its grasps)."""
        return plt.get_cmap(OBJECT_COLORMAP)(int(object_id) % 10)[:3]

    def _score_fraction(self) -> np.ndarray:
        """Each grasp's place between the best (0) and worst (1) score; NaN scores at 1."""
        s = np.asarray(self.scores, dtype=np.float64)
        finite = np.isfinite(s)
        if not finite.any():
            return np.ones(len(s))
        lo, hi = s[finite].min(), s[finite].max()
        t = (s - lo) / (hi - lo) if hi > lo else np.full(len(s), 0.5)
        return np.where(finite, t, 1.0)

    def colours(self) -> np.ndarray:
        """(N, 3) RGB in [0, 1], one per grasp."""
        if self.colour_by == "outcome":
            return np.array([mcolors.to_rgb(OUTCOME_COLOURS[bool(s)]) for s in self.success]
                            ).reshape(-1, 3)
        if self.colour_by == "object":
            return np.array([self.object_colour(i) for i in self.object_ids]).reshape(-1, 3)
        if self.colour_by == "score":
            cmap = plt.get_cmap(SCORE_COLORMAP)
            return np.asarray(cmap(SCORE_SPAN * self._score_fraction()))[:, :3].reshape(-1, 3)
        return np.tile(mcolors.to_rgb(OUTCOME_COLOURS[None]), (len(self.grasps), 1))

    def legend(self) -> dict:
        """What the colours mean: ``{"kind": "outcome", "entries": [{"label", "colour"}]}`` or
        ``{"kind": "scale", "stops": [hex], "low": label, "high": label}``."""
        if self.colour_by == "outcome":
            held = int(self.success.sum())
            return {"kind": "outcome", "entries": [
                {"label": f"held ({held})", "colour": mcolors.to_hex(OUTCOME_COLOURS[True])},
                {"label": f"lost ({len(self.success) - held})",
                 "colour": mcolors.to_hex(OUTCOME_COLOURS[False])}]}
        if self.colour_by == "object":
            ids = self.object_ids.tolist()
            return {"kind": "outcome", "entries": [
                {"label": f"object {i} ({ids.count(i)})",
                 "colour": mcolors.to_hex(self.object_colour(i))} for i in sorted(set(ids))]}
        if self.colour_by == "score":
            s = np.asarray(self.scores, dtype=np.float64)
            s = s[np.isfinite(s)]
            cmap = plt.get_cmap(SCORE_COLORMAP)
            stops = [mcolors.to_hex(cmap(SCORE_SPAN * t)) for t in np.linspace(0, 1, 6)]
            low, high = (f"{s.min():.3g}", f"{s.max():.3g}") if len(s) else ("-", "-")
            return {"kind": "scale", "stops": stops, "low": f"best: {self.score_name} {low}",
                    "high": f"worst: {self.score_name} {high}"}
        return {"kind": "outcome", "entries": [
            {"label": f"grasp ({len(self.grasps)})",
             "colour": mcolors.to_hex(OUTCOME_COLOURS[None])}]}

    def sample_points(self, max_points: int, seed: int = 0) -> np.ndarray:
        """At most ``max_points`` of the cloud, drawn without replacement (seeded)."""
        return self.points[self.sample_indices(max_points, seed)]

    def sample_indices(self, max_points: int, seed: int = 0) -> np.ndarray:
        """The indices of ``sample_points``."""
        if len(self.points) <= max_points:
            return np.arange(len(self.points))
        keep = np.random.default_rng(seed).choice(len(self.points), max_points, replace=False)
        return np.sort(keep)

    def point_colours(self, indices: np.ndarray) -> np.ndarray | None:
        """(len(indices), 3) RGB of those points by object, for a scene; else None."""
        if self.point_ids is None:
            return None
        return np.array([self.object_colour(i) for i in self.point_ids[indices]]).reshape(-1, 3)


def render_scene(scene: GraspScene, path, views=RENDER_VIEWS, max_points: int = RENDER_POINTS):
    """A PNG of ``scene`` from each (elevation, azimuth) of ``views``, side by side, with a
    legend; returns the path."""
    fig = plt.figure(figsize=(VIEW_SIZE[0] * len(views), VIEW_SIZE[1]))
    shown = scene.sample_indices(max_points)
    points, colours = scene.points[shown], scene.colours()
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        draw_grasps(ax, scene.mesh, scene.grasps, max_grasps=len(scene.grasps), points=points,
                    colours=colours, point_colours=scene.point_colours(shown))
        ax.view_init(elev=elev, azim=azim)
        ax.set_box_aspect(None, zoom=RENDER_ZOOM)
    legend = scene.legend()
    if legend["kind"] == "scale":
        handles = [Line2D([], [], color=legend["stops"][0], label=legend["low"]),
                   Line2D([], [], color=legend["stops"][-1], label=legend["high"])]
    else:
        handles = [Line2D([], [], color=e["colour"], label=e["label"])
                   for e in legend["entries"]]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{scene.title}: {len(scene.grasps)} grasps", fontsize=9)
    return save_figure(fig, path, rect=(0, 0.06, 1, 1))
