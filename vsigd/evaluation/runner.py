"""Run methods over a dataset split: generate grasps per cloud setting, simulate, score.

For each object, every method's grasps for every cloud setting go to the simulator in one
batch (one convex decomposition per object, all workers busy), then each set is scored by SR
and by EMD against the object's successful reference grasps (with EMD self as the floor), both
SE(3)-DiF's plain EMD and the one that knows the hand's symmetry (``emd_sym``), and its failed
grasps by their distance to the nearest successful reference (median mm and degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from vsigd.data.depth_noise import DepthNoise, dataset_view_camera, noisy_view
from vsigd.data.objects import read_or_skip
from vsigd.data.seeding import rng_for
from vsigd.data.shards import (
    ShardReader,
    describe_skipped,
    load_manifest,
    readable_objects,
)
from vsigd.evaluation.finished import FinishedObjects
from vsigd.metrics.emd import emd_episodes
from vsigd.metrics.grasp_distance import nearest_errors


@dataclass(frozen=True)
class CloudSetting:
    """What the generator sees: ``kind`` "points" (the stored fixed sparse subset of ``value``
    points), "partial" (rendered single view number ``value``, as a depth sensor at level
    ``noise`` sees it, vsigd.data.depth_noise), "table" (the object resting on a table, depth
    image number ``value`` of a camera above it, vsigd.evaluation.tabletop; every object
    counts, one without a grasp as a failure) or "reference" (nothing: the object's own grasps
    are replayed)."""

    kind: str
    value: int
    noise: float = 0.0

    @property
    def label(self) -> str:
        if self.kind == "reference":
            return "labelled successes"
        if self.kind == "points":
            return f"{self.value} points"
        if self.kind == "table":
            return f"on a table, view {self.value}" + (f", noise {self.noise:g}"
                                                       if self.noise else "")
        return f"partial view {self.value}" + (f", noise {self.noise:g}" if self.noise else "")

    def cloud(self, obj, camera=None, seed: int = 0) -> np.ndarray:
        """The cloud of ``obj``; a noisy view needs ``camera``, (K, (H, W)) of the dataset's
        views, and draws its noise from (seed, object, view): reruns see the same clouds."""
        if self.kind == "points":
            return obj.cloud(num_points=self.value)
        if not self.noise:
            return obj.cloud(view=self.value)
        if camera is None:
            raise ValueError(f"{self.label}: a noisy view needs the camera of the views")
        K, shape = camera
        rng = rng_for(seed, obj.object_id, "view_noise", self.value)
        return noisy_view(obj.cloud(view=self.value), obj.camera_poses[self.value], K, shape,
                          DepthNoise(), rng, self.noise)

    def viewpoint(self, obj) -> np.ndarray | None:
        """The camera centre of a view, in the object's frame (None for the other clouds, and
        for shards without camera poses): the selection mirrors the view's far side from it."""
        if self.kind != "partial" or obj.camera_poses is None:
            return None
        return obj.camera_poses[self.value][:3, 3]


REFERENCE_SETTING = CloudSetting("reference", 0)


def plan_settings(num_points: list[int], partial_views: int, noise: float = 0.0,
                  table_views: int = 0) -> list[CloudSetting]:
    return ([CloudSetting("points", n) for n in num_points]
            + [CloudSetting("partial", v, noise) for v in range(partial_views)]
            + [CloudSetting("table", v, noise) for v in range(table_views)])


@dataclass
class Evaluation:
    """What ``evaluate_objects`` returns: ``rows``, one per (object, method, setting); for the
    first objects drawn, {method: [grasp panels]}; the objects ``skipped`` (damaged shards:
    [{object_id, shard, problem}]) and how many were ``resumed`` from an earlier attempt."""

    rows: list[dict]
    panels: dict
    skipped: list[dict]
    resumed: int = 0


def evaluate_objects(root, split: str, methods, settings: list[CloudSetting], num_grasps: int,
                     simulator, workers: int = 1, limit: int | None = None,
                     emd_episodes_count: int = 10, progress: bool = True,
                     render_objects: int = 0, seed: int = 0, far_side: bool = True,
                     finished: FinishedObjects | None = None) -> Evaluation:
    """Rows, one per (object, method, setting): SR, EMD, EMD self, seconds, failure reasons;
    and, for the first ``render_objects`` objects evaluated, {method: [grasp panels]} at the
    first setting (for vsigd.plots.grasps; each also holds the cloud the method saw, None for
    the label replay, and the simulator's reasons). ``far_side``: the views' camera centres go
    to the methods, whose selection and GrOpt then mirror each view's far side.

    Objects of a damaged shard are skipped and listed, not fatal. With ``finished``, each
    object's rows are stored as it ends, and the objects stored by an earlier attempt (one
    killed halfway) are taken from there instead of being evaluated again, but for the first
    ``render_objects``: their pictures are drawn again."""
    from vsigd.evaluation.tabletop import table_view

    manifest = load_manifest(root)
    objects, skipped = readable_objects(root, manifest, split, limit)
    if not objects:
        problem = f" ({describe_skipped(root, skipped)})" if skipped else ""
        raise ValueError(f"{root}: split {split!r} has no usable objects to evaluate{problem}")
    # the views' cameras, for noisy views (their noise drawn from ``seed``, object and view)
    camera = (dataset_view_camera(root, manifest)
              if any(s.noise and s.kind == "partial" for s in settings) else None)
    reader = ShardReader(root)
    rows, panels, resumed = [], {}, 0
    bar = tqdm(objects, desc=f"evaluate {split}", unit="object", disable=not progress)
    for position, (object_id, shard) in enumerate(bar):
        # the first render_objects objects are drawn, so evaluated again (the same draws)
        earlier = finished.rows(object_id) if finished and position >= render_objects else None
        if earlier is not None:
            rows += earlier
            resumed += 1
            continue
        obj = read_or_skip(reader, shard, object_id, skipped)
        if obj is None:
            continue
        first_row = len(rows)
        jobs, clouds, views = [], [], {}
        for method in methods:
            for setting in method_settings(method, settings):
                if setting.kind == "table":  # the depth image, the same for every method
                    if setting not in views:
                        views[setting] = table_view(obj.mesh, seed, object_id, setting.value,
                                                    setting.noise)
                    clouds.append(None)
                    jobs.append((method, setting,
                                 method.grasps_on_table(obj, views[setting], num_grasps)))
                    continue
                cloud = setting.cloud(obj, camera, seed) if method.uses_cloud else None
                clouds.append(cloud)
                viewpoint = setting.viewpoint(obj) if far_side else None
                jobs.append((method, setting, method.grasps_for(obj, cloud, num_grasps,
                                                              viewpoint)))
        counts = [len(gen.grasps) for _, _, gen in jobs]
        if sum(counts):
            result = simulator.evaluate(obj.mesh, np.concatenate([g.grasps for *_, g in jobs
                                                                  if len(g.grasps)]),
                                        mass=obj.mass, friction=obj.friction, workers=workers)
            success, reason = np.asarray(result.success), np.asarray(result.reason)
        else:
            success, reason = np.zeros(0, bool), np.zeros(0, str)
        start = 0
        for (method, setting, gen), cloud, n in zip(jobs, clouds, counts, strict=True):
            s, r = success[start:start + n].copy(), reason[start:start + n].astype(object)
            start += n
            if gen.prejudged is not None and n:  # verdicts the simulator is not asked about
                judged = gen.prejudged != ""
                s[judged], r[judged] = False, gen.prejudged[judged]
            r = r.astype(str)
            shown = panels.setdefault(method.name, [])
            if len(shown) < render_objects and setting in (settings[0], REFERENCE_SETTING):
                shown.append({"title": f"{object_id} ({setting.label})\nSR {s.mean():.2f}"
                              if n else object_id, "mesh": obj.mesh, "grasps": gen.grasps,
                              "success": s, "reason": r, "cloud": cloud,
                              "object_id": object_id, "setting": setting.label})
            scores = emd_episodes(gen.grasps, obj.successful_grasps,
                                  episodes=emd_episodes_count)
            sym = emd_episodes(gen.grasps, obj.successful_grasps, episodes=emd_episodes_count,
                               symmetric=True)
            failed = gen.grasps[~s.astype(bool)] if n else gen.grasps[:0]
            mm, deg = nearest_errors(failed, obj.successful_grasps)
            rows.append({
                "object_id": object_id, "category": obj.category, "method": method.name,
                "setting": setting.kind, "setting_value": setting.value,
                "label": setting.label, "num_grasps": n,
                # on a table every object counts: one without a grasp is a failure
                "sr": float(s.mean()) if n else 0.0 if setting.kind == "table" else float("nan"),
                "no_grasp": gen.problem or "",
                "emd": scores["emd"], "emd_self": scores["emd_self"],
                "emd_sym": sym["emd"], "emd_sym_self": sym["emd_self"],
                "fail_mm_median": float(np.median(mm)) if len(mm) else float("nan"),
                "fail_deg_median": float(np.median(deg)) if len(deg) else float("nan"),
                "seconds": gen.seconds,
                **{f"n_{k}": int((r == k).sum()) for k in np.unique(r)},
            })
        if finished:
            finished.store(object_id, rows[first_row:])
        bar.set_postfix(running_sr(rows, methods))
    reader.close()
    return Evaluation(rows, panels, skipped, resumed)


def method_settings(method, settings: list[CloudSetting]) -> list[CloudSetting]:
    """The settings ``method`` runs at: all for a method that takes a cloud; the label replay
    and, on a table, its replay there for the others."""
    if method.uses_cloud:
        return settings
    return [REFERENCE_SETTING, *(s for s in settings if s.kind == "table")]


def running_sr(rows, methods) -> dict:
    """Mean SR so far per method, for the progress bar."""
    out = {}
    for m in methods:
        values = [x["sr"] for x in rows if x["method"] == m.name and np.isfinite(x["sr"])]
        out[m.name] = f"{np.mean(values):.2f}" if values else "-"
    return out
