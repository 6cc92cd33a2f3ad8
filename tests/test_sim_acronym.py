"""Agreement with ACRONYM's FleX labels on the two real example objects, and the CLI."""

import json

import numpy as np
import pytest

from vsigd import cli
from vsigd.data.acronym import load_mesh, read_grasp_file
from vsigd.sim import GraspSimulator
from vsigd.sim.agreement import agreement
from vsigd.sim.inputs import read_grasps

# Balanced accuracy on all 2000 grasps per object (docs/simulator.md, "Agreement with ACRONYM's
# FleX labels"): mug 0.874, table 0.846.
# The default run checks a seeded subset of 150 grasps against a floor a little lower (a
# 150-grasp estimate of a balanced accuracy has a standard error of about 0.03).
SUBSET = 150
SUBSET_FLOOR = 0.75
FULL_FLOOR = 0.80


def load_object(acronym_root, path):
    """The mesh and grasps as the data pipeline reads them (vsigd.data.acronym)."""
    grasps = read_grasp_file(path)
    mesh = load_mesh(acronym_root / grasps.mesh_file, grasps.scale)
    return mesh, grasps


def evaluate(acronym_root, path, index, workers=1):
    mesh, grasps = load_object(acronym_root, path)
    res = GraspSimulator().evaluate(mesh, grasps.transforms[index], mass=grasps.mass,
                                    friction=grasps.friction, workers=workers)
    return res, agreement(res.success, grasps.labels[index])


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("VSIGD_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "sim-cache"))


def test_no_flex_grasp_starts_in_collision(acronym_grasp_files, acronym_root):
    from vsigd.sim.precheck import Precheck

    for path in acronym_grasp_files:
        mesh, grasps = load_object(acronym_root, path)
        check = Precheck(mesh, spacing=0.001, tolerance=0.0005)
        assert not check.run(grasps.transforms)[0].any()
        # pushed 2 cm along the approach axis, most grasps bury the palm or a finger
        pushed = grasps.transforms[::10].copy()
        pushed[:, :3, 3] += 0.02 * pushed[:, :3, 2]
        assert check.run(pushed)[0].mean() > 0.5


@pytest.mark.parametrize("name", ["Mug", "Table"])
def test_agreement_on_a_seeded_subset(acronym_grasp_files, acronym_root, name):
    path = next(p for p in acronym_grasp_files if p.name.startswith(name))
    index = np.sort(np.random.default_rng(0).choice(2000, SUBSET, replace=False))
    res, agree = evaluate(acronym_root, path, index)
    assert agree["balanced_accuracy"] >= SUBSET_FLOOR, agree
    assert res.counts()["blew_up"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["Mug", "Table"])
def test_agreement_on_all_grasps(acronym_grasp_files, acronym_root, name):
    path = next(p for p in acronym_grasp_files if p.name.startswith(name))
    res, agree = evaluate(acronym_root, path, np.arange(2000), workers=2)
    assert agree["balanced_accuracy"] >= FULL_FLOOR, agree


def test_cli_on_an_acronym_file(acronym_grasp_files, acronym_root, tmp_path, capsys):
    path = acronym_grasp_files[0]
    out = tmp_path / "sim.json"
    rc = cli.main(["simulate", "--grasps", str(path), "--mesh-root", str(acronym_root),
                   "--limit", "12", "--sample-seed", "1", "--no-progress",
                   "sim.shake_cycles=1", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "success rate" in printed and "balanced accuracy" in printed
    result = json.loads(out.read_text())
    assert len(result["success"]) == len(result["reason"]) == len(result["indices"]) == 12
    assert result["summary"]["grasps"] == 12
    assert result["config"]["shake_cycles"] == 1
    assert result["mass"] == pytest.approx(read_grasps(path).mass)
    c = result["agreement"]["confusion"]
    assert sum(c.values()) == 12
    assert result["agreement"]["accuracy"] == pytest.approx(
        (c["true_positive"] + c["true_negative"]) / 12)


def test_cli_reports_bad_input_without_a_traceback(tmp_path, capsys):
    rc = cli.main(["simulate", "--grasps", str(tmp_path / "none.npy"), "--mesh", "x.obj",
                   "--out", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "none.npy: no such file" in err and "Traceback" not in err
    np.save(tmp_path / "g.npy", np.zeros((2, 3, 3)))
    rc = cli.main(["simulate", "--grasps", str(tmp_path / "g.npy"), "--mesh",
                   str(tmp_path / "none.obj"), "--out", str(tmp_path / "o.json")])
    assert rc == 2 and "none.obj: no such file" in capsys.readouterr().err
    rc = cli.main(["simulate", "--grasps", str(tmp_path / "g.npy"), "--mesh", "x.obj",
                   "sim.finger_sped=3", "--out", str(tmp_path / "o.json")])
    assert rc == 2 and "did you mean 'sim.finger_speed'" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_cli_on_a_npy_file(tmp_path, capsys):
    import trimesh

    from vsigd.geometry import gripper

    box = trimesh.creation.box(extents=[0.04] * 3)
    box.export(tmp_path / "box.obj")
    T = np.eye(4)
    T[:3, 3] = -gripper.PINCH_CENTRE
    np.save(tmp_path / "g.npy", np.stack([T, T @ np.diag([1.0, 1.0, 1.0, 1.0])]))
    out = tmp_path / "o.json"
    rc = cli.main(["simulate", "--mesh", str(tmp_path / "box.obj"), "--grasps",
                   str(tmp_path / "g.npy"), "--no-progress", "--out", str(out)])
    assert rc == 0
    result = json.loads(out.read_text())
    assert result["success"] == [True, True] and "agreement" not in result
