"""The "lift" protocol (SE(3)-DiF's Isaac Gym test) beside the default "shake"."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from sim_helpers import cube, grasp_at

from vsigd.commands import simulate
from vsigd.geometry import gripper
from vsigd.sim import GraspSimulator, SimConfig


def corner_grasp(depth=0.008, size=0.04):
    """The cube's body diagonal along the approach axis, one corner pointing at the palm and
    ``depth`` between the pads from their tips: only the corner is between the pad edges."""
    R_grasp_obj = Rotation.align_vectors([[0, 0, -1]], [[1, 1, 1]])[0].as_matrix()
    T_grasp_obj = np.eye(4)
    T_grasp_obj[:3, :3] = R_grasp_obj
    T_grasp_obj[:3, 3] = [0, 0, gripper.FINGERTIP_Z - depth + size / 2 * np.sqrt(3)]
    return np.linalg.inv(T_grasp_obj)


def euler(*degrees):
    return Rotation.from_euler("xyz", degrees, degrees=True).as_matrix()


# gravity is along the object frame's -z: with the grasp at the identity the palm is below the
# cube, turned 180 degrees about x it is above it, turned 90 degrees about y gravity pulls along
# the closing axis (the weight presses on one pad)
GRASPS = np.stack([
    grasp_at([0, 0, 0]),
    grasp_at([0, 0, 0], euler(180, 0, 0)),
    grasp_at([0, 0, 0], euler(0, 90, 0)),
    grasp_at([0.1, 0, 0]),  # 10 cm away: nothing between the fingers
    corner_grasp(),
])
HELD = slice(0, 3)
EMPTY, CORNER = 3, 4


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VSIGD_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        return {
            "default": GraspSimulator().evaluate(cube(), GRASPS, mass=0.05, friction=1.0),
            "lift": GraspSimulator({"protocol": "lift"}).evaluate(cube(), GRASPS, mass=0.05,
                                                                 friction=1.0),
        }


def test_centred_grasps_hold_the_cube_under_gravity(results):
    res = results["lift"]
    assert res.reason[HELD].tolist() == ["success"] * 3
    assert res.config["protocol"] == "lift"
    assert np.all(res.object_motion_shaking[HELD] < 0.05)  # barely turned in the hand


def test_a_grasp_on_nothing_is_empty(results):
    assert results["lift"].reason[EMPTY] == "empty"


def test_a_grasp_across_a_corner_fails(results):
    assert results["lift"].reason[CORNER] in ("slipped", "dropped")
    assert not results["lift"].success[CORNER]


def test_the_default_protocol_is_the_shake(results):
    assert SimConfig().protocol == "shake"
    res = results["default"]
    assert res.config["protocol"] == "shake"
    assert res.reason.tolist() == ["success"] * 3 + ["empty", "lost_shaking"]
    assert "lost_shaking" in res.counts() and "dropped" not in res.counts()
    counts = results["lift"].counts()
    assert "dropped" in counts and "lost_shaking" not in counts
    assert sum(counts.values()) == len(GRASPS)


def test_both_protocols_close_alike(results):
    np.testing.assert_array_equal(results["default"].object_motion_closing,
                                  results["lift"].object_motion_closing)


def test_an_unknown_protocol_is_named():
    with pytest.raises(ValueError, match=r"protocol: 'drop' is not one of \('shake', 'lift'\)"):
        SimConfig(protocol="drop")
    with pytest.raises(ValueError, match="protocol"):
        GraspSimulator({"protocol": "Lift"})
    with pytest.raises(ValueError, match="lift_speed"):
        SimConfig(protocol="lift", lift_speed=0.0)


def test_simulate_takes_the_protocol(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VSIGD_CACHE_DIR", str(tmp_path / "cache"))
    mesh = tmp_path / "cube.obj"
    cube().export(mesh)
    np.save(tmp_path / "grasps.npy", GRASPS[[0, EMPTY]])
    base = ["--mesh", str(mesh), "--grasps", str(tmp_path / "grasps.npy"), "--mass", "0.05",
            "--no-progress"]
    out = tmp_path / "lift.json"
    assert simulate.main(base + ["sim.protocol=lift", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["config"]["protocol"] == "lift"
    assert saved["reason"] == ["success", "empty"]
    assert "dropped" in saved["summary"]["counts"]
    # the resolved command line is saved beside it and runs again as a --config
    resolved = out.with_suffix(".config.yaml")
    assert "protocol: lift" in resolved.read_text()
    again = tmp_path / "again.json"
    assert simulate.main(["--config", str(resolved), "--out", str(again)]) == 0
    assert json.loads(again.read_text())["reason"] == saved["reason"]
    # the earlier --protocol names its replacement; an unknown protocol is named
    assert simulate.main(base + ["--protocol", "lift", "--out", str(out)]) == 2
    assert "write sim.protocol=lift" in capsys.readouterr().err
    assert simulate.main(base + ["sim.protocol=hover", "--out", str(out)]) == 2
    assert "hover" in capsys.readouterr().err
