"""The grasp simulator on objects with known answers."""

import numpy as np
import pybullet
import pytest
import trimesh
from sim_helpers import cube, grasp_at

from vsigd.sim import GraspSimulator, SimConfig
from vsigd.sim.world import GraspWorld, finger_force


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSIGD_CACHE_DIR", str(tmp_path / "cache"))




def test_centred_grasp_on_a_cube_holds_and_far_or_inside_grasps_fail():
    grasps = np.stack([
        grasp_at([0, 0, 0]),  # centred between the pads
        grasp_at([0.1, 0, 0]),  # 10 cm away: nothing between the fingers
        grasp_at([0, 0, 0.09]),  # pushed 9 cm along the approach: the cube sits in the palm
    ])
    res = GraspSimulator().evaluate(cube(), grasps, mass=0.05, friction=1.0)
    assert res.reason.tolist() == ["success", "empty", "initial_collision"]
    assert res.success.tolist() == [True, False, False]
    assert res.success_rate == pytest.approx(1 / 3)
    summary = res.to_dict()
    assert summary["counts"] == {"success": 1, "initial_collision": 1, "empty": 1,
                                 "slipped": 0, "lost_shaking": 0, "blew_up": 0}
    assert summary["timings"]["simulated_grasps"] == 1
    # the held cube barely turned in the hand
    assert res.object_motion_shaking[0] < 0.05


def test_a_cube_wider_than_the_hand_or_around_it_is_a_collision():
    res = GraspSimulator().evaluate(cube(0.09), grasp_at([0, 0, 0])[None])
    assert res.reason.tolist() == ["initial_collision"]
    # the whole hand inside a 40 cm box: no surface crosses it, the containment test decides
    res = GraspSimulator().evaluate(cube(0.4), grasp_at([0, 0, 0])[None])
    assert res.reason.tolist() == ["initial_collision"]


def test_one_and_two_workers_agree():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    mesh = trimesh.creation.cylinder(radius=0.025, height=0.08, sections=48)
    grasps = []
    for _ in range(40):
        R = Rotation.random(random_state=rng).as_matrix()
        grasps.append(grasp_at(rng.uniform(-0.02, 0.02, 3), R))
    grasps = np.stack(grasps)
    sim = GraspSimulator({"shake_cycles": 1})
    one = sim.evaluate(mesh, grasps, workers=1)
    two = sim.evaluate(mesh, grasps, workers=2)
    assert one.reason.tolist() == two.reason.tolist()
    np.testing.assert_array_equal(one.object_motion_closing, two.object_motion_closing)
    assert len(set(one.reason)) > 1  # the batch mixes verdicts, so the check has teeth


def test_a_verdict_does_not_depend_on_the_grasps_simulated_before_it(acronym_subset_root):
    """Each grasp alone against all of them in one world (a real bottle's first FleX grasps:
    a world that carried Bullet's state from grasp to grasp held the second one, which is lost
    in a world of its own)."""
    from vsigd.data.acronym import load_mesh
    from vsigd.sim.inputs import read_grasps

    grasps = read_grasps(acronym_subset_root / "grasps" /
                         "Bottle_15787789482f045d8add95bf56d3d2fa_0.010392391422627425.h5")
    mesh = load_mesh(acronym_subset_root / grasps.mesh_file, grasps.scale)
    T = grasps.transforms[:4]
    sim = GraspSimulator()
    together = sim.evaluate(mesh, T, mass=grasps.mass, friction=grasps.friction)
    alone = [sim.evaluate(mesh, t[None], mass=grasps.mass, friction=grasps.friction) for t in T]
    assert together.reason.tolist() == [r.reason[0] for r in alone]
    assert len(set(together.reason)) > 1  # held and lost grasps: the check has teeth
    # not only the verdicts: the same motion to the last bit, so nothing of one grasp's
    # contacts or velocities survives the restored state into the next
    for name in ("object_motion_closing", "object_motion_shaking"):
        assert np.array_equal(getattr(together, name),
                              [getattr(r, name)[0] for r in alone], equal_nan=True)


def test_a_grasp_that_blows_up_is_recorded_not_raised(monkeypatch):
    real_run = GraspWorld.run
    calls = []

    def flaky_run(self, T, *args):
        calls.append(1)
        if len(calls) == 2:
            raise pybullet.error("simulated engine failure")
        return real_run(self, T, *args)

    monkeypatch.setattr(GraspWorld, "run", flaky_run)
    grasps = np.stack([grasp_at([0, 0, 0]), grasp_at([0, 0, 0.002]), grasp_at([0, 0, -0.002])])
    res = GraspSimulator().evaluate(cube(), grasps, mass=0.05)
    assert res.reason.tolist() == ["success", "blew_up", "success"]


def test_an_exploding_state_is_a_blow_up():
    # any object speed above 1 mm/s counts as an explosion here: the squeeze trips it
    res = GraspSimulator({"blow_up_speed": 0.001}).evaluate(cube(), grasp_at([0.01, 0, 0])[None])
    assert res.reason.tolist() == ["blew_up"]


def test_config_overrides_and_typos():
    sim = GraspSimulator({"finger_force_per_kg": 500, "shake_cycles": 3.0})
    assert sim.config.finger_force_per_kg == 500.0
    assert isinstance(sim.config.finger_force_per_kg, float)
    assert sim.config.shake_cycles == 3 and isinstance(sim.config.shake_cycles, int)
    assert GraspSimulator(SimConfig(finger_speed=0.1)).config.finger_speed == 0.1
    with pytest.raises(ValueError, match="did you mean 'finger_speed'"):
        GraspSimulator({"finger_sped": 5})
    with pytest.raises(ValueError, match="rotation_axis"):
        SimConfig(rotation_axis="w")
    with pytest.raises(ValueError, match="time_step"):
        SimConfig(time_step=0.0)
    # a number given as text (an unparsed command-line value) is named, not passed to pybullet
    with pytest.raises(ValueError, match="finger_edge_radius: expected a number, got '0.002'"):
        SimConfig.from_any({"finger_edge_radius": "0.002"})


def test_the_force_rule_is_linear_at_exponent_one_and_pivots_on_the_reference_mass():
    linear, steep = SimConfig(), SimConfig(finger_force_exponent=1.5)
    assert finger_force(linear, 0.013) == pytest.approx(300.0 * 0.013)  # 3.9 N on the 13 g mug
    ref = linear.force_reference_mass
    assert finger_force(steep, ref) == pytest.approx(finger_force(linear, ref))
    # steeper: lighter objects gripped more gently, heavier ones harder, by (m / ref) ** 0.5
    light, heavy = 0.4 * ref, 4 * ref
    assert finger_force(steep, light) == pytest.approx(finger_force(linear, light) * 0.4**0.5)
    assert finger_force(steep, heavy) == pytest.approx(finger_force(linear, heavy) * 2.0)


def test_a_heavy_bar_is_held_like_a_light_one():
    # Without gravity and with a grip in proportion to the mass, rigid dynamics do not depend on
    # the mass. A 16 cm bar across the hand, held at its middle and 3 and 5 cm off it, holds at
    # 50 g and at 0.4 kg; a hand as light as the Panda's (0.81 kg), which the contacts push
    # within each step, lets some of the heavier ones go at 1/120 s (hence SimConfig.hand_mass;
    # at the heavy objects' finer step it holds them too)
    bar = trimesh.creation.box(extents=[0.03, 0.16, 0.03])
    grasps = np.stack([grasp_at([0, offset, 0]) for offset in (0.0, 0.03, 0.05)])
    masses = (0.05, 0.2, 0.4)
    held = [GraspSimulator().evaluate(bar, grasps, mass=m).reason.tolist() for m in masses]
    assert held == [["success"] * 3] * 3
    light_hand = GraspSimulator({"hand_mass": 0.81, "heavy_mass": float("inf")})
    assert any(r != "success" for m in masses
               for r in light_hand.evaluate(bar, grasps, mass=m).reason)


def test_the_fingers_start_next_to_the_object():
    # the exact-mesh precheck says how far the object reaches toward the pads: half the 4 cm
    # cube's width when centred, 5 mm more when the cube sits 5 mm off the centre plane
    from vsigd.sim.precheck import Precheck

    grasps = np.stack([grasp_at([0, 0, 0]), grasp_at([0.005, 0, 0]), grasp_at([0.1, 0, 0])])
    _, between, reach = Precheck(cube(), spacing=0.0015, tolerance=0.0005).run(grasps)
    assert reach[:2] == pytest.approx([0.02, 0.025], abs=1e-3)
    assert between[2] == 0 and np.isnan(reach[2])
    # starting 5 mm from the cube or fully open, the verdicts are the same
    for clearance in (0.005, 0.04):
        res = GraspSimulator({"preclose_clearance": clearance}).evaluate(cube(), grasps, mass=0.05)
        assert res.reason.tolist() == ["success", "success", "empty"]


def test_compliant_contacts_let_the_pads_sink_in_by_about_the_set_depth():
    # a 4 cm cube held centred: rigid, the pads stop at its faces (each finger closed 2 cm from
    # fully open); compliant, the closing force presses them in, the deeper the softer, and the
    # grasp still holds
    from vsigd.sim.collision_shapes import collision_pieces
    from vsigd.sim.objects import object_model

    def pressed_in(config):
        model = object_model(cube(), 0.05, 1.0, config.density, config.friction)
        world = GraspWorld(model, collision_pieces(model.mesh, config).pieces, config)
        try:
            outcome = world.run(grasp_at([0, 0, 0]), reach=0.02)
            joints = world.bullet.getJointStates(world.hand, [0, 1])
        finally:
            world.close()
        return outcome.reason, (joints[0][0] + joints[1][0]) / 2 - 0.02  # m past each face

    rigid, soft, softer = (pressed_in(SimConfig(contact_depth=d)) for d in (0.0, 0.002, 0.008))
    assert [r for r, _ in (rigid, soft, softer)] == ["success"] * 3
    assert abs(rigid[1]) < 0.001  # Bullet's margins keep the rigid pads a fraction of a mm off
    for (_, depth), nominal in ((soft, 0.002), (softer, 0.008)):
        assert 0.5 * nominal < depth - rigid[1] < 1.5 * nominal


def test_heavier_objects_are_simulated_at_the_finer_step():
    # the same centred grasp of the 4 cm cube at 10 g and at 50 g (heavy_mass: 20 g): the
    # heavy one runs at 1/240 s, so its shake and swing (the same seconds) take twice the steps
    from vsigd.sim.collision_shapes import collision_pieces
    from vsigd.sim.objects import object_model

    config = SimConfig()
    assert config.for_mass(0.01) is config
    heavy = config.for_mass(0.05)
    assert heavy.time_step == config.heavy_time_step == pytest.approx(1 / 240)
    assert heavy.solver_iterations == config.solver_iterations // 2  # the same work a second
    motion_steps = []
    for mass in (0.01, 0.05):
        model = object_model(cube(), mass, 1.0, config.density, config.friction)
        world = GraspWorld(model, collision_pieces(model.mesh, config).pieces, config)
        try:
            assert world.run(grasp_at([0, 0, 0]), reach=0.02).reason == "success"
            motion_steps.append(len(world.motion))
        finally:
            world.close()
    assert motion_steps == [80, 160]  # 2 shakes at 12 Hz and a 0.5 s swing
    res = GraspSimulator({"heavy_mass": float("inf")}).evaluate(cube(), grasp_at([0, 0, 0])[None],
                                                                mass=0.05)
    assert res.reason.tolist() == ["success"]
