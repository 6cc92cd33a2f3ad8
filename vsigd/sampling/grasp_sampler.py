"""The whole inference path from point clouds to ranked grasps, for any conditioned energy.

    normalise each cloud -> condition the energy on the objects -> prior q_L -> annealed
    Langevin (+ GrOpt in the noise-free steps) -> selection by the observed cloud (+ critic)
    -> grasps T_obj_grasp in each cloud's own frame, best first

One function, ``sample_grasps``, serves the Python API (vsigd.grasping.GraspGenerator), the
validation callback and ``evaluate`` (the network and the oracle alike), so a test of the
sampler tests the thing that runs. An energy model is anything with
``condition(clouds, norms, rng, device) -> energy_fn(T_ctr_grasp, sigma)``
(vsigd.nets.conditioned_energy.ConditionedEnergy, vsigd.sampling.oracle.OracleEnergy).
"""

from __future__ import annotations

import numpy as np
import torch

from vsigd.geometry.normalization import RADIUS_MARGIN, Normalization
from vsigd.sampling.gropt import GrOpt, GrOptConfig
from vsigd.sampling.langevin import LangevinConfig, langevin_sample, sample_prior
from vsigd.sampling.resting_side import sample_on_resting_side
from vsigd.sampling.selection import (
    clear_of_scene,
    far_side,
    feasible,
    ranked_order,
    ranking_key,
)
from vsigd.sampling.settings import GraspRequest

# each refill round's seed is the last one's plus this: its prior draw and Langevin noise are new
_REFILL_SEED_STEP = 7919


@torch.no_grad()
def sample_grasps(energy_model, request: GraspRequest, translation_scale: float,
                  gripper_sdf=None, critic=None, device="cpu") -> tuple[np.ndarray, np.ndarray]:
    """``request.num`` grasps for each of the request's B clouds ((P_b, 3) metres, any frame),
    drawn as ``request.settings`` say (vsigd.sampling.settings.GraspSettings).

    ``settings.gropt.enabled`` refines the noise-free steps with GrOpt (``gripper_sdf``, a
    GripperSDFNet, is then required); ``settings.selection`` samples ``oversample`` x more and
    keeps what the cloud does not rule out (an object short of feasible candidates draws more,
    up to ``max_oversample`` x, unless ``request.initial`` is given); ``critic``
    (vsigd.tasks.grasp_critic), with ``settings.use_critic``, ranks the candidates by its
    predicted success, and with ``settings.critic_guidance`` > 0 its -log P(success), times
    that weight, joins the cost the noise-free steps descend (beside GrOpt's).
    ``request.initial`` (B, M, 4, 4) T_obj_grasp starts the sampler from given grasps instead
    of the prior (with ``steps_per_level=0``: a refinement). ``request.collision_clouds`` (B
    clouds, each cloud's frame) are what the selection checks instead of the clouds: points
    seen beyond those the model is given (a scene cloud from more cameras, the object's other
    side), which veto the grasps that would start in them. ``request.viewpoints`` (B camera
    centres, each cloud's frame, None for a cloud that is not a single view) add the
    selection's mirror check of the side each view missed (vsigd.sampling.selection), and with
    GrOpt's ``far_side`` its costs see the mirrored points too; collision clouds, which see
    more, replace the guess. A view draws ``selection.view_oversample`` candidates per grasp
    (SelectionConfig.for_views). ``request.support_planes`` (B planes (normal, offset), each
    cloud's frame, or None): the table each object stands on, which the selection keeps the
    hand above and, with GrOpt, its table cost lifts candidates off. ``request.obstacle_clouds``
    (B clouds or None, each cloud's frame): the other objects of a scene, whose points no grasp
    the selection keeps may hold in the open hand or between the fingers.
    Returns (T_obj_grasp (B, num, 4, 4), scores (B, num)): scores are the final energies (plus
    GrOpt's cost with GrOpt), or minus the critic's log-probability with a critic; each
    object's grasps best first (feasible first with selection; with a critic, by the critic
    within the energy's best ``selection.critic_gate``).
    """
    settings = request.settings
    if settings.gropt.enabled and gripper_sdf is None:
        raise ValueError("gropt: GrOpt needs the gripper SDF: pass gripper_sdf=<GripperSDF "
                         "checkpoint> (python -m vsigd fit --config configs/gripper_sdf.yaml)")
    if (settings.resting_side_search and request.initial is None and request.support_planes
            and any(p is not None for p in request.support_planes)):
        return sample_on_resting_side(
            lambda turned: sample_grasps(energy_model, turned, translation_scale, gripper_sdf,
                                         critic, device), request)
    return _sample(energy_model, request.clouds, request.num, settings.sampler,
                   translation_scale, gripper_sdf if settings.gropt.enabled else None,
                   settings.gropt, settings.selection,
                   critic if settings.use_critic else None, request.seed, device,
                   request.progress, settings.critic_guidance if settings.use_critic else 0.0,
                   request.initial, request.collision_clouds, request.viewpoints,
                   request.support_planes, request.obstacle_clouds)


def _sample(energy_model, clouds, num, sampler, translation_scale, gripper_sdf, gropt,
            selection, critic, seed, device, progress, critic_guidance, initial,
            collision_clouds, viewpoints, planes=None, obstacles=None):
    """sample_grasps with the request and settings unpacked (a GrOpt ``gripper_sdf`` only where
    it refines, a ``critic`` only where it ranks)."""
    clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
    if collision_clouds is None:
        checked = clouds
    elif len(collision_clouds) != len(clouds):
        raise ValueError(f"collision_clouds: expected one cloud per object ({len(clouds)}), "
                         f"got {len(collision_clouds)}")
    else:
        checked = [np.asarray(c, dtype=np.float64) for c in collision_clouds]
    if viewpoints is None or collision_clouds is not None:
        viewpoints = [None] * len(clouds)
    elif len(viewpoints) != len(clouds):
        raise ValueError(f"viewpoints: expected one per cloud ({len(clouds)}), got "
                         f"{len(viewpoints)}")
    planes = support_planes(planes, len(clouds))
    if obstacles is None:
        obstacles = [None] * len(clouds)
    elif len(obstacles) != len(clouds):
        raise ValueError(f"obstacle_clouds: expected one per cloud ({len(clouds)}) or None, got "
                         f"{len(obstacles)}")
    if initial is not None:
        initial = np.array(initial, dtype=np.float64)
        if initial.ndim != 4 or initial.shape[0] != len(clouds) or initial.shape[1] < num:
            raise ValueError(f"initial: expected (B={len(clouds)}, M >= {num}, 4, 4) grasps, "
                             f"got {initial.shape}")
    views = [v is not None for v in viewpoints]
    if initial is None and any(views) and selection.for_views() != selection:
        if not all(views):  # the views draw more candidates than the other clouds: apart
            args = (sampler, translation_scale, gripper_sdf, gropt, selection, critic, seed,
                    device, progress, critic_guidance)
            return _views_apart(energy_model, clouds, num, viewpoints, planes, obstacles,
                                args)
        selection = selection.for_views()

    # each view's far side, once: the selection checks it, GrOpt's costs may see it
    shape_net = getattr(energy_model, "shape_net", None)
    fars = [far_side(c, v, selection, shape_net, device)
            for c, v in zip(clouds, viewpoints, strict=True)]
    gropt_clouds = clouds
    if gripper_sdf is not None and gropt.far_side:
        gropt_clouds = [c if f is None else np.concatenate([c, f])
                        for c, f in zip(clouds, fars, strict=True)]

    def draw(indices, count, round_seed, start=None):
        # with selection, the sampler's pruning keeps feasible candidates first, as the end does
        checks = None if selection.oversample == 1 or sampler.prune_sigma is None else [
            lambda T_obj, i=i: feasible(checked[i], T_obj, selection, fars[i], planes[i],
                                        obstacles[i])
            for i in indices]
        return _candidates(energy_model, [clouds[i] for i in indices], count, sampler,
                           translation_scale, gripper_sdf, gropt, critic, round_seed, device,
                           progress, critic_guidance, start,
                           [gropt_clouds[i] for i in indices], sampler.kept(count, num), checks,
                           [planes[i] for i in indices])

    first = num * selection.oversample if initial is None else initial.shape[1]
    T, energy, cost = draw(range(len(clouds)), first, seed, initial)
    candidates = [[t] for t in T]
    energies = [[e] for e in energy]
    costs = [[c] for c in cost] if cost is not None else None
    if selection.oversample == 1:  # no selection: all feasible, but for the table and neighbours
        ok = [clear_of_scene(t, pl, ob, selection.table_margin)
              for t, pl, ob in zip(T, planes, obstacles, strict=True)]
    else:
        ok = [feasible(c, t, selection, f, pl, ob)
              for c, t, f, pl, ob in zip(checked, T, fars, planes, obstacles, strict=True)]
    # refill: the clouds short of ``num`` feasible candidates draw as many again (doubling
    # what they have) until they have enough or reach ``max_oversample`` x ``num`` (counted
    # as drawn from the prior: with the sampler's pruning, fewer come back)
    drawn, limit, round_seed = first, num * selection.refill_limit, seed
    while initial is None and drawn < limit:
        short = [b for b, o in enumerate(ok) if o.sum() < num]
        if not short:
            break
        count = min(drawn, limit - drawn)
        round_seed += _REFILL_SEED_STEP
        T_more, energy_more, cost_more = draw(short, count, round_seed)
        for k, b in enumerate(short):
            candidates[b].append(T_more[k])
            energies[b].append(energy_more[k])
            if costs is not None:
                costs[b].append(cost_more[k])
            ok[b] = np.concatenate([ok[b], feasible(checked[b], T_more[k], selection,
                                                    fars[b], planes[b], obstacles[b])])
        drawn += count
    grasps, scores = [], []
    for b in range(len(clouds)):
        e = np.concatenate(energies[b])
        c = np.concatenate(costs[b]) if costs is not None else None
        order = ranked_order(ranking_key(e, c, selection.critic_gate, num), ok[b], num)
        grasps.append(np.concatenate(candidates[b])[order])
        scores.append((e if c is None else c)[order])
    return np.stack(grasps), np.stack(scores)


def _views_apart(energy_model, clouds, num, viewpoints, planes, obstacles, args):
    """_sample for a batch of single views and other clouds: each group in one call, the
    results in the clouds' order."""
    grasps = np.empty((len(clouds), num, 4, 4))
    scores = np.empty((len(clouds), num))
    for is_view in (False, True):
        group = [b for b, v in enumerate(viewpoints) if (v is not None) == is_view]
        grasps[group], scores[group] = _sample(
            energy_model, [clouds[b] for b in group], num, *args, None, None,
            [viewpoints[b] for b in group], [planes[b] for b in group],
            [obstacles[b] for b in group])
    return grasps, scores


def support_planes(planes, count: int) -> list:
    """``count`` support planes, each (unit normal (3,), offset) or None, checked, from
    ``planes`` (a list of them, or None: none)."""
    if planes is None:
        return [None] * count
    if len(planes) != count:
        raise ValueError(f"support_planes: expected one per cloud ({count}), got {len(planes)}")
    out = []
    for i, plane in enumerate(planes):
        if plane is None:
            out.append(None)
            continue
        normal, offset = np.asarray(plane[0], dtype=np.float64), float(plane[1])
        length = np.linalg.norm(normal) if normal.shape == (3,) else 0.0
        if not (np.isfinite(length) and length > 0 and np.isfinite(offset)):
            raise ValueError(f"support plane {i}: expected (normal (3,), offset), finite, the "
                             f"normal non-zero, got {plane!r}")
        out.append((normal / length, offset / length))
    return out


def _candidates(energy_model, clouds: list[np.ndarray], count: int, sampler: LangevinConfig,
                translation_scale: float, gripper_sdf, gropt: GrOptConfig, critic,
                seed: int, device, progress: bool, critic_guidance: float,
                initial: np.ndarray | None = None, gropt_clouds: list[np.ndarray] | None = None,
                keep: int | None = None, checks=None, planes: list | None = None):
    """``count`` sampled grasps per cloud, unranked: (T_obj_grasp (B, K, 4, 4), final
    energies (B, K) (+ GrOpt's cost), the critic's -log P(success) (B, K) or None without a
    critic), K = ``keep`` where the sampler prunes (vsigd.sampling.langevin), else ``count``;
    ``initial`` (B, M, 4, 4) starts the sampler there instead (M grasps each);
    ``gropt_clouds``: the points GrOpt's costs see (default: the clouds); ``checks``: per
    cloud, the selection's feasibility of grasps (M, 4, 4) T_obj_grasp, by which the pruning
    keeps feasible candidates first (None: by energy alone); ``planes``: per cloud, its support
    plane (normal, offset) in its frame or None, for GrOpt's table cost."""
    rng = np.random.default_rng(seed)
    gropt_clouds = clouds if gropt_clouds is None else gropt_clouds
    generator = torch.Generator().manual_seed(seed)
    norms = [Normalization.fit(c) for c in clouds]
    energy_fn = energy_model.condition(clouds, norms, rng, device)
    if initial is None:
        radius = torch.tensor([n.scale for n in norms], dtype=torch.float32) / RADIUS_MARGIN
        T0 = sample_prior(len(clouds), count, radius, generator).to(device)
    else:
        T0 = initial.copy()
        T0[..., :3, 3] -= np.stack([n.center for n in norms])[:, None]
        T0 = torch.as_tensor(T0, dtype=torch.float32, device=device)
    costs = []
    if critic is not None and critic_guidance > 0:
        critic_cost = critic.cost_fn(clouds, norms, seed)
        costs.append(lambda T: critic_guidance * critic_cost(T))
    if gripper_sdf is not None:
        points_ctr = np.stack([c[rng.choice(len(c), gropt.num_points, replace=len(c) <
                                            gropt.num_points)] - n.center
                               for c, n in zip(gropt_clouds, norms, strict=True)])
        points_ctr = torch.as_tensor(points_ctr, dtype=torch.float32, device=device)
        gropt_cost = GrOpt(gripper_sdf, gropt, translation_scale).to(device)
        planes_ctr = _centred_planes(planes, norms, device)
        costs.append(lambda T: gropt_cost(T, points_ctr, planes_ctr))
    final_cost = (lambda T: sum(c(T) for c in costs)) if costs else None

    prune_key = None
    if checks is not None:
        def prune_key(T, energy):  # each candidate's place in the selection's order
            T_obj, e = _object_frame(T, norms), energy.double().cpu().numpy()
            key = np.empty_like(e)
            for b, check in enumerate(checks):
                key[b, ranked_order(e[b], check(T_obj[b]), e.shape[1])] = np.arange(e.shape[1])
            return torch.as_tensor(key, device=energy.device)

    T, score = langevin_sample(energy_fn, T0, sampler, translation_scale, final_cost,
                               generator, progress, keep, prune_key)
    T = _object_frame(T, norms)
    score = score.double().cpu().numpy()
    cost = -critic.log_prob(clouds, T) if critic is not None else None
    return T, score, cost


def _centred_planes(planes, norms, device) -> torch.Tensor | None:
    """(B, 4) the support planes in each cloud's centred frame (GrOpt's), None without any;
    a cloud without one gets a plane far below it (a zero normal, a positive offset)."""
    if planes is None or all(p is None for p in planes):
        return None
    rows = [[0.0, 0.0, 0.0, 1.0] if p is None else [*p[0], p[1] + float(p[0] @ n.center)]
            for p, n in zip(planes, norms, strict=True)]
    return torch.tensor(rows, dtype=torch.float32, device=device)


def _object_frame(T_ctr_grasp: torch.Tensor, norms) -> np.ndarray:
    """Poses (B, N, 4, 4) in each cloud's centred frame -> T_obj_grasp in its own frame."""
    T = T_ctr_grasp.double().cpu().numpy()
    for b, n in enumerate(norms):
        T[b, :, :3, 3] += n.center
    return T
