"""Selection: keep the best of more sampled grasps, judged by the cloud the robot sees.

The sampler draws ``oversample`` x the grasps asked for; each candidate is checked against the
observed point cloud (metres, the cloud's frame):

- feasible: at most ``max_points_in_hand`` cloud points inside the open hand (palm or fingers:
  the hand would start in collision with what is seen), at least ``min_points_between`` in
  the closing region (there is something to close on), where the object stands on a known
  support plane (a table), no part of the hand more than ``table_margin`` below it, and where
  other objects stand beside it (a scene), none of their points in the open hand or between
  the fingers (``clear_of``: the hand would hit a neighbour, or close on two things);
- ranked: the feasible candidates by energy (lowest first), then the infeasible ones by energy,
  so exactly the number asked for always comes back; with a grasp critic, the critic orders
  the best ``critic_gate`` fraction of the candidates by energy and the rest follow in energy
  order (``ranking_key``): over all of them the critic falls behind the energy's own order as
  the candidates grow (it rates some of a few objects' poorest candidates highly);
- refilled: with ``max_oversample`` above ``oversample``, an object with fewer feasible
  candidates than grasps asked for draws as many candidates again (doubling them), until it
  has enough or ``max_oversample`` x the grasps asked for (vsigd.sampling.grasp_sampler). The
  model's typical objects pass the first round and cost nothing more; one whose grasps mostly
  start in collision with what is seen gets more draws instead of its infeasible ones.

A single view sees only the near side: points the camera missed cannot veto a grasp. Given the
camera's position (``viewpoint``), the check also guesses the far side by mirroring the seen
points (vsigd.geometry.mirror_completion) and rejects the grasps whose open hand holds more than
``mirror_tolerance`` of those guessed points: a tolerance, not a veto, since the guess is only
as good as the object's symmetry. Without a viewpoint the check is a filter of what is
observed, not a collision test of the whole object. The geometry
is the hand's voxel occupancy (vsigd.geometry.hand_occupancy) and the closing-region box of
vsigd.geometry.gripper, the same rules the data pipeline labels with.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from vsigd.geometry import gripper
from vsigd.geometry.hand_occupancy import points_inside_hand
from vsigd.geometry.mirror_completion import mirror_far_side

FAR_SIDES = ("mirror", "decoded")

# A hand point may lie this far below a support plane before its grasp is infeasible: the
# tabletop judge's contact tolerance (vsigd.evaluation.tabletop.TABLE_CONTACT_M), a grasp of an
# object's base must be free to reach down to the table. A fitted table is known that well (a
# plane through thousands of points): on the ACRONYM validation split's table tops 1 mm held
# 2.9 points more than 5 mm on clean images and 1.8 more at depth noise 1, no grasp then
# failing by the table (docs/journal, "The table margin")
TABLE_MARGIN_M = 0.001


@dataclass(frozen=True)
class SelectionConfig:
    # candidates sampled per grasp returned (1: no selection). 4 rather than 2, chosen on the
    # ACRONYM validation split: more hold, for twice the sampling time of 2 (docs/journal,
    # "Oversampling"; docs/benchmarks.md, "Grasp sampling")
    oversample: int = 4
    max_points_in_hand: int = 0  # cloud points tolerated inside the open hand
    min_points_between: int = 1  # cloud points needed between the fingers
    # refill: an object with fewer feasible candidates than grasps asked for samples more, up
    # to this many per grasp (None: no refill); twice the time, on such objects only
    max_oversample: int | None = 8
    # with a critic: the fraction of the candidates, best by energy, that it orders (1: all).
    # The better half, chosen on the ACRONYM validation split (docs/journal, "The critic
    # within the energy's better half")
    critic_gate: float = 0.5
    # with a viewpoint (a single view): the fraction of the mirrored far side tolerated inside
    # the open hand (None: no mirror check), and the depth quantile of the mirror plane. Chosen
    # on the ACRONYM validation split's views, where a fifth of the grasps started in the
    # unseen side: 1% (about 10 of a view's 1024 points) at the 0.95 quantile, in the middle
    # of a plateau (0.93-0.97, 0.5-2%; benchmarks/rank_candidates.py --mirror-grid,
    # docs/journal "The far side of a single view")
    mirror_tolerance: float | None = 0.01
    mirror_quantile: float = 0.95
    # what a single view's far side is taken to be: "mirror" (the seen points mirrored,
    # vsigd.geometry.mirror_completion) or "decoded" (the shape model's decoded surface away
    # from the seen points, vsigd.shape.completion; a model with a shape network only)
    far_side: str = "mirror"
    # candidates per grasp for a single view (a cloud given with its viewpoint; None: as
    # ``oversample``): the mirror check rejects more of a view's candidates than the cloud
    # check does of a whole cloud's, so a view draws more. 8, chosen on the ACRONYM
    # validation split's views: more hold, for twice the time (docs/journal, "More candidates
    # for a single view")
    view_oversample: int | None = 8
    # with a support plane (a table): metres a hand point may reach below it (TABLE_MARGIN_M)
    table_margin: float = TABLE_MARGIN_M

    def __post_init__(self):
        if isinstance(self.oversample, bool) or self.oversample < 1:
            raise ValueError(f"selection: oversample must be a positive integer, got "
                             f"{self.oversample!r}")
        if self.max_oversample is not None and (isinstance(self.max_oversample, bool) or
                                                self.max_oversample < self.oversample):
            raise ValueError(f"selection: max_oversample must be an integer of at least "
                             f"oversample ({self.oversample}), got {self.max_oversample!r}")
        if self.far_side not in FAR_SIDES:
            raise ValueError(f"selection: far_side must be one of {', '.join(FAR_SIDES)}, got "
                             f"{self.far_side!r}")
        for name in ("max_points_in_hand", "min_points_between", "table_margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"selection: {name} must be >= 0, got {getattr(self, name)}")
        if not 0 < self.critic_gate <= 1:
            raise ValueError(f"selection: critic_gate must be in (0, 1] (the fraction of the "
                             f"candidates the critic orders), got {self.critic_gate!r}")
        if self.mirror_tolerance is not None and not 0 <= self.mirror_tolerance <= 1:
            raise ValueError(f"selection: mirror_tolerance must be in [0, 1] (the fraction of "
                             f"the mirrored far side tolerated in the hand) or null (no mirror "
                             f"check), got {self.mirror_tolerance!r}")
        if self.view_oversample is not None and (isinstance(self.view_oversample, bool) or
                                                 self.view_oversample < 1):
            raise ValueError(f"selection: view_oversample must be a positive integer or null "
                             f"(as oversample), got {self.view_oversample!r}")
        if not 0 <= self.mirror_quantile <= 1:
            raise ValueError(f"selection: mirror_quantile must be in [0, 1], got "
                             f"{self.mirror_quantile!r}")

    @property
    def refill_limit(self) -> int:
        """Candidates per grasp asked for, refills included, at most."""
        return self.oversample if self.max_oversample is None else self.max_oversample

    def for_views(self) -> SelectionConfig:
        """The selection of single views: ``view_oversample`` candidates per grasp, the refill
        up to at least as many."""
        if self.view_oversample is None or self.oversample == 1:  # 1: no selection at all
            return self
        return replace(self, oversample=self.view_oversample,
                       max_oversample=max(self.refill_limit, self.view_oversample))


def far_side(cloud: np.ndarray, viewpoint: np.ndarray | None, config: SelectionConfig,
             shape_net=None, device="cpu") -> np.ndarray | None:
    """The far side of a single-view ``cloud`` seen from ``viewpoint`` (the camera centre (3,)
    in its frame; None for a cloud that is not a view: None): mirrored, or with
    ``config.far_side`` "decoded" the surface ``shape_net`` decodes away from the seen points."""
    if viewpoint is None:
        return None
    if config.far_side == "decoded":
        if shape_net is None:
            raise ValueError("selection: far_side 'decoded' needs a model with a shape network "
                             "(the oracle has none); use far_side 'mirror'")
        from vsigd.shape.completion import decoded_far_side

        return decoded_far_side(shape_net, cloud, device=device)
    return mirror_far_side(cloud, viewpoint, config.mirror_quantile)


def feasible(cloud: np.ndarray, T_obj_grasp: np.ndarray, config: SelectionConfig,
             far: np.ndarray | None = None, plane=None,
             obstacles: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: the grasps (N, 4, 4) that pass the cloud checks of ``config``; with ``far``
    (``far_side`` of a single-view cloud) also the mirror check of the far side; with ``plane``
    (normal (3,), offset: the support plane ``x @ normal + offset = 0`` in the cloud's frame,
    the object on its positive side) also the hand's clearance of it; with ``obstacles`` (M, 3)
    (other objects' points, the cloud's frame) also ``clear_of`` them."""
    cloud = np.asarray(cloud, dtype=np.float64)
    between = gripper.closing_region_counts(cloud, T_obj_grasp)
    ok = between >= config.min_points_between
    if (plane is not None or obstacles is not None) and ok.any():
        ok[ok] = clear_of_scene(T_obj_grasp[ok], plane, obstacles, config.table_margin)
    if ok.any():
        ok[ok] = points_inside_hand(cloud, T_obj_grasp[ok]) <= config.max_points_in_hand
    if far is not None and config.mirror_tolerance is not None and ok.any():
        ok[ok] = points_inside_hand(far, T_obj_grasp[ok]) <= config.mirror_tolerance * len(far)
    return ok


def clear_of(obstacles: np.ndarray, T_obj_grasp: np.ndarray) -> np.ndarray:
    """(N,) bool: the grasps (N, 4, 4) with none of the ``obstacles`` points (M, 3) inside the
    open hand or between its fingers."""
    obstacles = np.asarray(obstacles, dtype=np.float64)
    ok = gripper.closing_region_counts(obstacles, T_obj_grasp) == 0
    if ok.any():
        ok[ok] = points_inside_hand(obstacles, T_obj_grasp[ok]) == 0
    return ok


def clear_of_scene(T_obj_grasp: np.ndarray, plane=None, obstacles: np.ndarray | None = None,
                   table_margin: float = TABLE_MARGIN_M) -> np.ndarray:
    """(N,) bool: the grasps (N, 4, 4) clear of the support ``plane`` (within ``table_margin``)
    and of the ``obstacles`` points (``clear_of``), where given: the scene check."""
    ok = np.ones(len(T_obj_grasp), dtype=bool)
    if plane is not None:
        ok &= gripper.lowest_heights(T_obj_grasp, *plane) >= -table_margin
    if obstacles is not None and len(obstacles) and ok.any():
        ok[ok] = clear_of(obstacles, T_obj_grasp[ok])
    return ok


def ranked_order(key: np.ndarray, ok: np.ndarray, num: int) -> np.ndarray:
    """Indices of the ``num`` best of M candidates by ``key`` (M,), lowest first, with the
    feasible ones (``ok``, (M,)) before the others."""
    return np.lexsort((key, ~ok))[:num]


def ranking_key(energy: np.ndarray, critic_cost: np.ndarray | None, critic_gate: float,
                num: int) -> np.ndarray:
    """What one object's M candidates are ranked by (lowest first): the energy (M,) alone, or
    with a critic's -log P(success) (M,) a rank: the best ``critic_gate`` x M by energy (at
    least ``num``) in the critic's order, then the others in the energy's."""
    if critic_cost is None:
        return energy
    by_energy = np.argsort(energy, kind="stable")
    gated = by_energy[:max(num, int(round(critic_gate * len(energy))))]
    rest = by_energy[len(gated):]
    key = np.empty(len(energy))
    key[gated[np.argsort(critic_cost[gated], kind="stable")]] = np.arange(len(gated))
    key[rest] = len(gated) + np.arange(len(rest))
    return key
