"""Which side an object on a table rests on, for a model that knows objects upright.

The grasp model learns objects turned about the vertical only (``rotate: z``): ACRONYM's
objects come upright, and so do a robot's clouds in a z-up world. On a table an object rests
in any of its stable poses: a mug or a bottle on its side, a bowl upside down. Such a cloud is
one the model never saw, and its grasps fail (a lying mug: 0.06 of them hold, the same mug
upright 1.0; docs/journal, "The side an object rests on").

So a cloud on a known support plane is tried tipped onto each side: upright as seen, upside
down, and with each end of its two horizontal principal axes turned up (the long axis of a
lying bottle, the axis of a lying mug), each rotation about the cloud's centre. A short pilot
draw (``PILOT_GRASPS`` candidates of each, no selection, GrOpt or critic) scores every side by
the energy of its best candidates, and the full draw runs on the lowest side where it beats
the side as seen by ``GraspSettings.resting_side_margin`` (the true side of most lying
bottles and mugs scores 1-13 lower, but upside down steals an upright object by up to 4); its
grasps are turned back into the cloud's frame. The support plane, the viewpoint and the
other clouds of the request turn with it, so the table stays under the object and the
selection's checks are those of the cloud as seen.

An option, off by default (``GraspSettings.resting_side_search``): on the ACRONYM table tops
it held 1.8 points more on validation and 0.2 on test, for half again the sampling time.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from trimesh.transformations import rotation_matrix

from vsigd.geometry.transforms import invert, plane_in_frame, transform_points

# candidates drawn per side in the pilot, and how many of the lowest energies score it: six
# sides of 32 are half the candidates of a single view's draw of 50 grasps (8 each); the
# lowest quarter, the candidates a selection would keep
PILOT_GRASPS = 32
PILOT_SCORED = 8


def side_rotations(cloud: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(6, 4, 4) rigid turns about the centre of ``cloud`` (P, 3): none, upside down (half a
    turn about the longest horizontal axis) and the four that tip an end of one of the two
    horizontal principal axes (perpendicular to ``up``, the support plane's normal) up."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    centre = cloud.mean(axis=0)
    flat = cloud - centre
    flat = flat - np.outer(flat @ up, up)
    _, vectors = np.linalg.eigh(flat.T @ flat)
    major, minor = vectors[:, 2], vectors[:, 1]  # the two largest: both lie in the plane
    turns = [np.eye(3), rotation_matrix(np.pi, major)[:3, :3]]
    for axis in (major, -major, minor, -minor):  # a quarter turn taking ``axis`` to ``up``
        turns.append(rotation_matrix(np.pi / 2, np.cross(axis, up))[:3, :3])
    out = np.tile(np.eye(4), (len(turns), 1, 1))
    for k, R in enumerate(turns):
        out[k, :3, :3] = R
        out[k, :3, 3] = centre - R @ centre
    return out


def turned_request(request, index: int, A: np.ndarray, **changes):
    """Cloud ``index`` of ``request`` (a GraspRequest) as a request of its own, everything in it
    moved by the turn ``A``."""
    def moved(items):
        if items is None or items[index] is None:
            return None if items is None else [None]
        return [transform_points(A, np.asarray(items[index], dtype=np.float64))]

    planes = request.support_planes
    return dataclasses.replace(
        request, clouds=moved(request.clouds), collision_clouds=moved(request.collision_clouds),
        viewpoints=None if request.viewpoints is None else
        [None if request.viewpoints[index] is None else
         transform_points(A, np.asarray(request.viewpoints[index])[None])[0]],
        support_planes=None if planes is None else
        [None if planes[index] is None else plane_in_frame(planes[index], A)],
        obstacle_clouds=moved(request.obstacle_clouds), **changes)


def merged(requests):
    """One request of the one-cloud ``requests`` (turned_request's), their clouds in order."""
    def joined(name):
        items = [getattr(r, name) for r in requests]
        return None if all(i is None for i in items) else [
            None if i is None else i[0] for i in items]

    first = requests[0]
    return dataclasses.replace(first, clouds=[r.clouds[0] for r in requests],
                               **{name: joined(name) for name in
                                  ("collision_clouds", "viewpoints", "support_planes",
                                   "obstacle_clouds")})


def side_score(scores: np.ndarray) -> float:
    """A side's pilot score: the mean of the lowest ``PILOT_SCORED`` of its candidates' energies,
    of the finite ones (a draw that diverged says nothing of the side); inf where none is."""
    finite = np.sort(scores[np.isfinite(scores)])
    return float(finite[:PILOT_SCORED].mean()) if len(finite) else np.inf


def chosen_side(scores: list[float], margin: float) -> int:
    """The side to draw on, of the pilot ``scores`` (the first: as seen): the lowest, where it
    is lower than the side as seen by more than ``margin``, else the side as seen."""
    best = int(np.argmin(scores))
    return best if scores[best] < scores[0] - margin else 0


def sample_on_resting_side(sample, request):
    """``sample(request) -> (grasps (B, N, 4, 4), scores (B, N))`` with each cloud that stands
    on a support plane drawn on the side ``chosen_side`` finds (the module's docstring); the
    others as they are. The calls ``sample`` gets have no side search of their own."""
    margin = request.settings.resting_side_margin
    settings = dataclasses.replace(request.settings, resting_side_search=False)
    planes = request.support_planes or [None] * len(request.clouds)
    turns = [np.eye(4)[None] if plane is None else
             side_rotations(np.asarray(cloud, dtype=np.float64), plane[0])
             for cloud, plane in zip(request.clouds, planes, strict=True)]
    searched = [b for b, t in enumerate(turns) if len(t) > 1]
    chosen = [t[0] for t in turns]
    if searched:
        # the energy of raw candidates alone: no selection, GrOpt or critic
        pilot_settings = settings.override({
            "gropt.enabled": False, "use_critic": False, "selection.oversample": 1,
            "selection.max_oversample": None, "selection.view_oversample": None})
        pilots = [turned_request(request, b, A, settings=pilot_settings, num=PILOT_GRASPS)
                  for b in searched for A in turns[b]]
        _, scores = sample(merged(pilots))
        start = 0
        for b in searched:
            sides = len(turns[b])
            side = chosen_side([side_score(s) for s in scores[start:start + sides]], margin)
            chosen[b] = turns[b][side]
            start += sides
    full = merged([turned_request(request, b, A, settings=settings)
                   for b, A in enumerate(chosen)])
    grasps, scores = sample(full)
    for b, A in enumerate(chosen):
        grasps[b] = invert(A) @ grasps[b]
    return grasps, scores
