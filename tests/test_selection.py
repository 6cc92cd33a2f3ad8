"""Selection of sampled grasps by the observed cloud (vsigd.sampling.selection)."""

import dataclasses

import numpy as np
import pytest
import trimesh
from sampling_helpers import sample_with

from vsigd.geometry import gripper
from vsigd.geometry.mirror_completion import mirror_far_side
from vsigd.grasping import GraspGenerator
from vsigd.sampling.selection import SelectionConfig, far_side, feasible, ranked_order, ranking_key


def pose(offset):
    """The hand with its pinch centre at ``offset`` (object frame), approaching along +z."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(offset) - gripper.PINCH_CENTRE
    return T


@pytest.fixture(scope="module")
def cube_cloud():
    cube = trimesh.creation.box(extents=[0.04] * 3)
    points, _ = trimesh.sample.sample_surface(cube, 4000, seed=0)
    return points


def test_feasible_keeps_a_centred_grasp_and_rules_out_collisions_and_misses(cube_cloud):
    grasps = np.stack([
        pose([0, 0, 0]),  # the cube between the pads
        pose([0, 0, -0.06]),  # pushed 6 cm along the approach: the palm inside the cube
        pose([0.3, 0, 0]),  # 30 cm away: nothing between the fingers
        pose([0.03, 0, 0]),  # shifted along the closing axis: a finger inside the cube
    ])
    assert feasible(cube_cloud, grasps, SelectionConfig()).tolist() == [True, False, False, False]


def seen_from(mesh, camera, n=4000):
    """Surface points of a convex ``mesh`` that face ``camera``: what one view of it sees."""
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=0)
    return points[np.einsum("ij,ij->i", mesh.face_normals[faces], camera - points) > 0]


def test_the_mirror_of_a_sphere_seen_from_above_is_its_lower_half():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    camera = np.array([0.0, 0.0, 2.0])
    seen = seen_from(sphere, camera)
    assert seen[:, 2].min() > -0.001  # the upper half only
    far = mirror_far_side(seen, camera, depth_quantile=1.0)
    np.testing.assert_allclose(np.linalg.norm(far, axis=1), 0.03, atol=5e-4)  # on the sphere
    assert far[:, 2].max() < 0.001  # and below its middle
    with pytest.raises(ValueError, match="camera centre"):
        mirror_far_side(seen, seen.mean(axis=0))


def test_a_viewpoint_drops_a_grasp_whose_finger_would_start_in_the_unseen_side():
    cube = trimesh.creation.box(extents=[0.04] * 3)
    camera = np.array([0.6, 0.3, 0.4])  # sees the +x, +y and +z faces
    seen = seen_from(cube, camera)
    # centred; shifted 3 cm along the closing axis: its -x finger inside the unseen half
    grasps = np.stack([pose([0, 0, 0]), pose([0.03, 0, 0])])
    assert feasible(seen, grasps, SelectionConfig()).tolist() == [True, True]
    far = far_side(seen, camera, SelectionConfig())
    assert feasible(seen, grasps, SelectionConfig(), far).tolist() == [True, False]
    off = SelectionConfig(mirror_tolerance=None)
    assert feasible(seen, grasps, off, far).tolist() == [True, True]


def test_rank_puts_feasible_grasps_first_then_orders_by_energy(cube_cloud):
    grasps = np.stack([pose([0.3, 0, 0]), pose([0, 0, 0]), pose([0, 0.005, 0]),
                       pose([0, 0, -0.06])])
    energy = np.array([-5.0, 2.0, 1.0, -9.0])  # the infeasible ones have the lowest energies
    ok = feasible(cube_cloud, grasps, SelectionConfig())
    order = ranked_order(energy, ok, 3)
    assert energy[order].tolist() == [1.0, 2.0, -9.0]
    assert ok[order].tolist() == [True, True, False]
    assert order[0] == 2


def test_the_critic_orders_the_better_half_by_energy():
    energy = np.array([5.0, 0.0, 1.0, 4.0, 2.0, 3.0])
    cost = np.array([0.0, 0.9, 0.1, 0.2, 0.5, 0.3])  # the critic's favourite, 0, is energy's worst
    order = np.argsort(ranking_key(energy, cost, 0.5, 2))
    assert order.tolist() == [2, 4, 1, 5, 3, 0]  # 1, 2, 4 by the critic; then by energy
    assert np.argsort(ranking_key(energy, cost, 1.0, 2))[0] == 0  # the critic orders all
    assert np.argsort(ranking_key(energy, cost, 0.2, 4)).tolist()[:4] == [2, 5, 4, 1]  # >= num
    np.testing.assert_array_equal(ranking_key(energy, None, 0.5, 2), energy)  # no critic


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="oversample"):
        SelectionConfig(oversample=0)
    with pytest.raises(ValueError, match="min_points_between"):
        SelectionConfig(min_points_between=-1)
    with pytest.raises(ValueError, match="critic_gate"):
        SelectionConfig(critic_gate=0.0)
    with pytest.raises(ValueError, match="mirror_tolerance"):
        SelectionConfig(mirror_tolerance=2.0)
    with pytest.raises(ValueError, match="mirror_quantile"):
        SelectionConfig(mirror_quantile=-0.1)
    with pytest.raises(ValueError, match="far_side must be one of mirror, decoded"):
        SelectionConfig(far_side="decode")
    with pytest.raises(ValueError, match="needs a model with a shape network"):
        far_side(np.zeros((10, 3)), np.ones(3), SelectionConfig(far_side="decoded"))


class _CountingFlat:
    """A zero energy: the sampler returns its prior's draws (uniform rotations about the
    object); counts the clouds each draw conditions on."""

    def __init__(self):
        self.draws = []

    def condition(self, clouds, norms, rng, device):
        self.draws.append(len(clouds))
        return lambda T, sigma: 0 * T[..., 0, 0]  # zero, with a score for a sampler step


def test_refill_draws_more_for_the_objects_short_of_feasible_grasps_only(cube_cloud):
    from vsigd.sampling.langevin import LangevinConfig

    prior_only = LangevinConfig(steps_per_level=0, final_steps=0)
    # no refill: the cube must be between the fingers, none inside
    strict = SelectionConfig(oversample=2, max_oversample=None)
    loose = SelectionConfig(oversample=2, max_oversample=None, min_points_between=0,
                            max_points_in_hand=10**6)

    def run(selection, clouds):
        model = _CountingFlat()
        grasps, _ = sample_with(model, clouds, 8, prior_only, 8.0, selection=selection)
        ok = [feasible(c, g, selection) for c, g in zip(clouds, grasps, strict=True)]
        return grasps, np.array([o.sum() for o in ok]), model.draws

    # prior draws: few random poses hold a 4 cm cube between the pads without touching it
    _, plain, draws = run(strict, [cube_cloud])
    assert draws == [1] and plain[0] < 8
    _, refilled, draws = run(dataclasses.replace(strict, max_oversample=64), [cube_cloud])
    assert refilled[0] == 8 and len(draws) > 1  # enough feasible ones, from more draws
    # an object whose first draw is all feasible is drawn once: the same grasps as without
    first, _, _ = run(loose, [cube_cloud, cube_cloud + 1.0])
    again, _, draws = run(dataclasses.replace(loose, max_oversample=64),
                          [cube_cloud, cube_cloud + 1.0])
    assert draws == [2]
    np.testing.assert_array_equal(first, again)


def test_refill_limit_below_oversample_is_named():
    with pytest.raises(ValueError, match="max_oversample must be an integer of at least"):
        SelectionConfig(oversample=4, max_oversample=2)


def test_collision_clouds_veto_grasps_into_the_side_the_model_does_not_see(cube_cloud):
    from vsigd.sampling.langevin import LangevinConfig

    prior_only = LangevinConfig(steps_per_level=0, final_steps=0)
    selection = SelectionConfig(oversample=64, max_oversample=None)
    seen = cube_cloud[cube_cloud[:, 0] > 0.0199]  # one face, as a camera on +x sees it
    plain, _ = sample_with(_CountingFlat(), [seen], 8, prior_only, 8.0, selection=selection)
    checked, _ = sample_with(_CountingFlat(), [seen], 8, prior_only, 8.0,
                               selection=selection, collision_clouds=[cube_cloud])
    # the same draws: on the face alone, grasps start inside the unseen cube; checked, none
    assert feasible(cube_cloud, plain[0], SelectionConfig()).sum() < 8
    assert feasible(cube_cloud, checked[0], SelectionConfig()).all()
    with pytest.raises(ValueError, match="collision_clouds: expected one cloud per object"):
        sample_with(_CountingFlat(), [seen], 8, prior_only, 8.0, selection=selection,
                      collision_clouds=[cube_cloud, cube_cloud])


def test_a_pruning_sampler_refills_by_the_candidates_drawn_from_the_prior(cube_cloud):
    """Pruning returns fewer candidates than were drawn; the refill doubles what was drawn,
    so an object short of feasible grasps still stops at max_oversample x the grasps asked."""
    from vsigd.sampling.langevin import LangevinConfig

    pruning = LangevinConfig(num_levels=1, steps_per_level=1, final_steps=0,
                             prune_sigma=LangevinConfig().sigma_max, prune_keep=0.5)
    model = _CountingFlat()
    grasps, _ = sample_with(model, [cube_cloud], 8, pruning, 8.0,
                              selection=SelectionConfig(oversample=2, max_oversample=8))
    assert grasps.shape == (1, 8, 4, 4)
    assert model.draws == [1, 1, 1]  # 16 drawn, then 16 and 32 more: 64 = 8 x 8


class _FarthestFirst:
    """An energy lowest for the hands farthest from the object (which hold nothing)."""

    def condition(self, clouds, norms, rng, device):
        return lambda T, sigma: -T[..., :3, 3].norm(dim=-1)


def test_pruning_under_selection_keeps_the_feasible_candidates_first(cube_cloud):
    """An energy that prefers empty hands would prune away the few prior draws that hold the
    cube; kept feasible first, the pruned sampler returns as many feasible grasps as the
    unpruned one (steps too short to move the poses: only the pruning differs)."""
    from vsigd.sampling.langevin import LangevinConfig

    still = dict(num_levels=1, steps_per_level=1, final_steps=0, noise_scale=0.0, max_step=1e-9)
    selection = SelectionConfig(oversample=8)
    counts = []
    for prune in (None, LangevinConfig().sigma_max):
        sampler = LangevinConfig(**still, prune_sigma=prune, prune_keep=0.5)
        grasps, _ = sample_with(_FarthestFirst(), [cube_cloud], 8, sampler, 8.0,
                                  selection=selection)
        counts.append(int(feasible(cube_cloud, grasps[0], selection).sum()))
    assert counts[0] > 0 and counts[1] == counts[0], counts


def test_a_single_view_draws_its_own_candidates_per_grasp(cube_cloud, monkeypatch):
    """A cloud given with its viewpoint draws view_oversample candidates per grasp, the other
    clouds of the batch oversample (each group in one draw), and each cloud gets its own."""
    from vsigd.sampling import grasp_sampler
    from vsigd.sampling.langevin import LangevinConfig

    drawn = []
    original = grasp_sampler._candidates

    def counting(energy_model, clouds, count, *args, **kwargs):
        drawn.append((len(clouds), count))
        return original(energy_model, clouds, count, *args, **kwargs)

    monkeypatch.setattr(grasp_sampler, "_candidates", counting)
    prior_only = LangevinConfig(steps_per_level=0, final_steps=0)
    loose = SelectionConfig(oversample=2, view_oversample=8, min_points_between=0,
                            max_points_in_hand=10**6, mirror_tolerance=None)
    far = cube_cloud + 1.0  # the view: the same cube a metre away, a camera beside it

    def run(selection, viewpoints):
        drawn.clear()
        grasps, _ = sample_with(_CountingFlat(), [cube_cloud, far], 4,
                                                prior_only, 8.0, selection=selection,
                                                viewpoints=viewpoints)
        return grasps, list(drawn)

    grasps, draws = run(loose, [None, np.array([1.5, 1.0, 1.0])])
    assert draws == [(1, 8), (1, 32)]  # 2 x 4 for the whole cloud, 8 x 4 for the view
    hands = grasps[..., :3, 3]  # prior draws lie within a hand's length of their own cloud
    assert np.linalg.norm(hands[0], axis=-1).max() < 0.5
    assert np.linalg.norm(hands[1] - 1.0, axis=-1).max() < 0.5
    assert run(loose, None)[1] == [(2, 8)]  # no view: one draw for both
    assert run(dataclasses.replace(loose, view_oversample=None),
               [None, np.array([1.5, 1.0, 1.0])])[1] == [(2, 8)]
    assert loose.for_views().oversample == 8 and loose.for_views().refill_limit == 8
    with pytest.raises(ValueError, match="view_oversample must be a positive integer"):
        SelectionConfig(view_oversample=0)


def test_a_view_checked_against_its_decoded_far_side(tiny_grasp_ebm_ckpt, tiny_dataset,
                                                     monkeypatch):
    """far_side "decoded": the selection checks a view's grasps against the points the shape
    model decodes away from the seen ones (vsigd.shape.completion), computed once per view."""
    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, split_objects
    from vsigd.sampling import selection as selection_module
    from vsigd.tasks.checkpoints import load_task

    task = load_task(tiny_grasp_ebm_ckpt, "grasp_ebm")
    object_id, shard = split_objects(load_manifest(tiny_dataset), "train")[0]
    obj = read_object(ShardReader(tiny_dataset).group(shard, object_id), object_id)
    seen = []
    real = selection_module.far_side

    def recording(cloud, viewpoint, config, shape_net=None, device="cpu"):
        out = real(cloud, viewpoint, config, shape_net, device)
        seen.append((config.far_side, shape_net, out))
        return out

    monkeypatch.setattr("vsigd.sampling.grasp_sampler.far_side", recording)
    config = SelectionConfig(oversample=2, max_oversample=None, far_side="decoded",
                             view_oversample=None)
    generator = GraspGenerator(task, settings=task.settings.override({"selection": config}))
    grasps, scores = generator.generate([obj.cloud(view=0)], 4,
                                        viewpoint=[obj.camera_poses[0, :3, 3]])
    assert grasps.shape == (1, 4, 4, 4) and np.isfinite(scores).all()
    assert len(seen) == 1 and seen[0][0] == "decoded" and seen[0][1] is task.shape_net
    assert seen[0][2].ndim == 2 and seen[0][2].shape[1] == 3


def test_a_support_plane_keeps_the_hand_above_the_table(cube_cloud):
    from vsigd.sampling.langevin import LangevinConfig
    from vsigd.sampling.selection import TABLE_MARGIN_M

    # the cube stands on a table at z = -0.02; a grasp from the side (approach +x, closing
    # along y) at the cube's mid-height puts the palm's lower edge below the table; raised so
    # that it sinks half the margin (within it) or not at all, it clears the table
    side = np.eye(4)
    side[:3, :3] = [[0, 0, 1.0], [1, 0, 0], [0, 1, 0]]
    side[:3, 3] = -side[:3, :3] @ gripper.PINCH_CENTRE
    table = (np.array([0, 0, 1.0]), 0.02)
    mid = gripper.lowest_heights(side[None], *table)[0]
    assert mid < -0.01
    grasps = np.stack([side, side, side])
    grasps[1, 2, 3] -= mid + TABLE_MARGIN_M / 2
    grasps[2, 2, 3] -= mid
    assert feasible(cube_cloud, grasps, SelectionConfig()).tolist() == [True] * 3
    assert feasible(cube_cloud, grasps, SelectionConfig(), plane=table).tolist() == [
        False, True, True]
    # through the sampler: of the same draws, none of those kept reach below the table
    prior_only = LangevinConfig(steps_per_level=0, final_steps=0)
    selection = SelectionConfig(oversample=64, max_oversample=None)
    plain, _ = sample_with(_CountingFlat(), [cube_cloud], 4, prior_only, 8.0,
                           selection=selection)
    on_table, _ = sample_with(_CountingFlat(), [cube_cloud], 4, prior_only, 8.0,
                              selection=selection, support_planes=[table])
    assert (gripper.lowest_heights(plain[0], *table) < -TABLE_MARGIN_M).any()
    assert (gripper.lowest_heights(on_table[0], *table) >= -TABLE_MARGIN_M).all()
    with pytest.raises(ValueError, match=r"support plane 0: expected \(normal \(3,\), offset\)"):
        sample_with(_CountingFlat(), [cube_cloud], 4, prior_only, 8.0,
                    support_planes=[(np.zeros(3), 0.0)])
