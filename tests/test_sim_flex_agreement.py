"""Agreement with FleX on ACRONYM-subset objects never used for tuning, and the study module
vsigd.sim.flex_agreement (skipped when ../shared/data/acronym_subset is absent)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from vsigd.data.acronym import load_mesh, read_grasp_file
from vsigd.sim import (
    GraspSimulator,
    SimConfig,
    flex_agreement,
    flex_disagreement,
    flex_repeatability,
)
from vsigd.sim.agreement import agreement
from vsigd.sim.simulator import SimResult

REPO = Path(__file__).resolve().parents[1]
SUBSET_ROOT = REPO.parent / "shared" / "data" / "acronym_subset"


# Three grasp files of the subset, none used for tuning the simulator (the Mug and Table of
# ../shared/data/acronym and the subset's training files): one of each of three categories, of
# three masses, from its validation and test splits.
HELD_OUT = ["Bottle_10d3d5961e00b2133ff038bc77759685_0.015613054513295678",  # 43 g, val
            "Knife_ba31cc5e739da65b8295dee32711a98b_0.010294041870804847",  # 2.5 g, test
            "Bowl_c7c85d488c446f4ef3e6849120d48a9a_0.00025445471089617666"]  # 77 g, test
GRASPS = 40  # per file, 20 FleX successes and 20 failures: the benchmark's seeded draw
# Measured by this test (Thu Dec 17 2026, defaults, shake protocol, 15 s on 2 busy cores):
# balanced accuracy Bottle 0.775, Knife 0.875, Bowl 0.700; pooled over the 120 grasps 0.783:
#   pytest -s tests/test_sim_flex_agreement.py -k held_out
# The study script draws the same 40 grasps per file but reads the built shards (float32
# meshes); it measured Bottle 0.800 (TPR 0.85, TNR 0.75), Knife 0.875 (1.00, 0.75), Bowl 0.700
# (0.40, 1.00), pooled 0.792 (before the heavy hand and the pre-closed fingers of Dec 17:
# 0.750, 0.875, 0.650, pooled 0.758) with
#   python -m vsigd.sim.flex_agreement --data data/acronym_subset --objects-file ids.txt \
#       --grasps-per-file 40 --workers 1 --out reports/flex_held_out
# (ids.txt: the three ids above, one a line). One grasp is 0.025 of a file's balanced accuracy
# here (a 40-grasp estimate has a standard error of about 0.07): the floors sit 3 grasps below
# the lowest file and 10 below the pooled value, so they catch a simulator change that breaks
# these objects, not a shift of a grasp or two.
OBJECT_FLOOR = 0.625
POOLED_FLOOR = 0.70


@pytest.fixture(scope="module")
def subset_root() -> Path:
    if not (SUBSET_ROOT / "grasps").is_dir():
        pytest.skip(f"ACRONYM subset not found at {SUBSET_ROOT}")
    return SUBSET_ROOT


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("VSIGD_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "sim-cache"))


def test_balanced_draw_is_seeded_and_balanced():
    labels = np.zeros(100, dtype=bool)
    labels[:10] = True
    draw = flex_agreement.balanced_indices
    a = draw(labels, 40, flex_agreement.object_rng(0, "x"))
    assert np.array_equal(a, draw(labels, 40, flex_agreement.object_rng(0, "x")))
    assert not np.array_equal(a, draw(labels, 40, flex_agreement.object_rng(0, "y")))
    assert len(a) == 40 and len(set(a)) == 40 and np.all(np.diff(a) > 0)
    assert labels[a].sum() == 10  # too few successes: all of them, failures fill up
    assert labels[draw(~labels, 16, flex_agreement.object_rng(0, "x"))].sum() == 8
    assert len(draw(labels, 500, flex_agreement.object_rng(0, "x"))) == 100


def test_disagreement_geometry_of_a_box_between_the_pads():
    """A 30 x 8 x 10 mm box (x, y, z of the grasp frame) seen by grasps that centre it, move it
    5 mm toward a pad, 4 mm across the pads and 3 mm toward the fingertips, and one that
    closes on nothing."""
    import trimesh

    from vsigd.geometry import gripper

    box = trimesh.creation.box((0.03, 0.008, 0.01))
    moves = [(0, 0, 0), (0.005, 0, 0), (0, 0.004, 0), (0, 0, 0.003), (0, 0, 0.5)]
    grasps = np.repeat(np.eye(4)[None], len(moves), axis=0)
    for T, move in zip(grasps, moves, strict=True):  # the box at the pinch centre, moved
        T[:3, 3] = -(gripper.PINCH_CENTRE + move)
    width, offset, across, depth, tilt = flex_disagreement.grasp_geometry(box, grasps).T
    np.testing.assert_allclose(width[:4], 0.03, atol=0.0015)
    np.testing.assert_allclose(offset[:4], [0, 0.005, 0, 0], atol=0.0005)
    np.testing.assert_allclose(across[:4], [0, 0, 0.004, 0], atol=0.0005)
    np.testing.assert_allclose(depth[:4], [0, 0, 0, 0.003], atol=0.0005)
    np.testing.assert_allclose(tilt[:4], 0.0, atol=0.5)  # the box's sides face the pads
    assert np.isnan([width[4], offset[4], across[4], depth[4], tilt[4]]).all()
    # the same box turned 20 degrees about the axis across the pads: its sides face them at 20
    turned = np.eye(4)
    turned[:3, :3] = trimesh.transformations.rotation_matrix(np.radians(20), [0, 1, 0])[:3, :3]
    turned[:3, 3] = gripper.PINCH_CENTRE
    grasp = np.linalg.inv(turned)[None]  # the grasp frame seen from the box
    assert abs(flex_disagreement.grasp_geometry(box, grasp)[0, 4] - 20.0) < 1.0
    flex = np.array([True, True, False, False])
    assert flex_disagreement.auc(np.array([0.04, 0.03, 0.02, 0.01]), flex) == 1.0
    assert flex_disagreement.auc(np.array([0.01, 0.01, 0.01, 0.01]), flex) == 0.5


def test_twins_are_near_grasps_either_way_round_and_their_rates():
    from scipy.spatial.transform import Rotation

    def grasp(rotvec=(0, 0, 0), move=(0, 0, 0)):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
        T[:3, 3] = move
        return T

    T = np.stack([grasp(),
                  grasp(move=(0.001, 0, 0)),  # 1 mm away: a twin of the first
                  grasp((0, 0, np.pi), (0, 0.0005, 0)),  # the same jaws turned round: a twin
                  grasp((np.radians(10), 0, 0)),  # 10 degrees off: not one
                  grasp(move=(0.005, 0, 0))])  # 5 mm off: not one
    pairs = flex_repeatability.twin_pairs(T, mm=2.0, deg=5.0)
    assert sorted(map(tuple, pairs.tolist())) == [(0, 1), (0, 2), (1, 2)]
    counts = flex_repeatability.twin_counts(np.array([True, True, False, True, False]), pairs)
    assert counts == {"pairs": 3, "both_succeed": 1, "both_fail": 0, "differ": 2}
    rates = flex_repeatability.twin_rates(counts)
    # the successes see a successful twin 2 times of 4, the failure never sees a failed one
    assert rates["twin_tpr"] == 0.5 and rates["twin_tnr"] == 0.0
    assert rates["disagreement"] == 2 / 3 and rates["twin_balanced_accuracy"] == 0.25


def test_agreement_on_held_out_objects(subset_root):
    pooled_pred, pooled_labels, measured = [], [], {}
    for oid in HELD_OUT:
        grasps = read_grasp_file(subset_root / "grasps" / f"{oid}.h5")
        mesh = load_mesh(subset_root / grasps.mesh_file, grasps.scale)
        index = flex_agreement.balanced_indices(grasps.labels, GRASPS,
                                                flex_agreement.object_rng(0, oid))
        res = GraspSimulator().evaluate(mesh, grasps.transforms[index], mass=grasps.mass,
                                        friction=grasps.friction, workers=2)
        agree = agreement(res.success, grasps.labels[index])
        measured[oid.split("_")[0]] = round(agree["balanced_accuracy"], 3)
        assert res.counts()["blew_up"] == 0, (oid, res.counts())
        assert grasps.labels[index].sum() == GRASPS // 2
        pooled_pred.append(res.success)
        pooled_labels.append(grasps.labels[index])
    pooled = agreement(np.concatenate(pooled_pred), np.concatenate(pooled_labels))
    print(f"balanced accuracy {measured}, pooled {pooled['balanced_accuracy']:.3f}")
    assert min(measured.values()) >= OBJECT_FLOOR, measured
    assert pooled["balanced_accuracy"] >= POOLED_FLOOR, (pooled, measured)


class _FakeSimulator:
    """Stands in for GraspSimulator in the script test: no physics; every other grasp holds,
    and an object whose id is in ``fail`` raises."""

    fail: set = set()
    calls: list = []

    def __init__(self, config=None):
        self.config = SimConfig.from_any(config)

    def evaluate(self, mesh, grasps, mass=None, friction=None, workers=1, progress=False):
        _FakeSimulator.calls.append(len(grasps))
        if any(round(mass, 9) == m for m in _FakeSimulator.fail):
            raise RuntimeError("simulated failure")
        n = len(grasps)
        success = np.arange(n) % 2 == 0
        reason = np.where(success, "success", "slipped")
        return SimResult(success=success, reason=reason,
                         object_motion_closing=np.zeros(n), object_motion_shaking=np.zeros(n),
                         timings={"total_s": 0.01, "decomposition_s": 0.0,
                                  "decomposition_cached": True, "collision_pieces": 1,
                                  "simulated_grasps": n},
                         config=self.config.to_dict())


def test_script_outputs_errors_and_resume(subset_root, tmp_path, monkeypatch):
    """Two Knife files (one shape at two scales) built by data_prep, the simulator faked: the
    outputs, a file that raises, and a resumed run that retries only that file."""
    from data_prep.cli import main as data_prep

    data = tmp_path / "knives"
    small = ["sdf.near_coarse=2000", "sdf.near_fine=2000", "sdf.uniform=1000",
             "sdf.surface_samples=50000", "pointcloud.full_points=4096", "views.points=256",
             "views.width=80", "views.height=60"]
    assert data_prep(["build", "--config", str(REPO / "configs/data/acronym_subset.yaml"),
                      "--out", str(data), "--no-progress", f"source.root={subset_root}",
                      "source.categories=[Knife]", "source.limit=2", *small]) == 0
    manifest = json.loads((data / "manifest.json").read_text())
    ids = sorted(manifest["objects"])
    assert len(ids) == 2
    masses = {oid: float(read_grasp_file(subset_root / "grasps" / f"{oid}.h5").mass)
              for oid in ids}
    monkeypatch.setattr(flex_agreement, "GraspSimulator", _FakeSimulator)
    _FakeSimulator.fail = {round(masses[ids[1]], 9)}
    _FakeSimulator.calls = []
    objects_file = tmp_path / "ids.txt"
    objects_file.write_text(f"# the shape, both scales\n{ids[0].split('_')[1]}\n")
    out = tmp_path / "report"
    args = ["--data", str(data), "--objects-file", str(objects_file), "--grasps-per-file", "10",
            "--no-progress", "sim.shake_cycles=1", "--out", str(out)]
    assert flex_agreement.main(args) == 0
    assert _FakeSimulator.calls == [10, 10]

    rows = list(csv.DictReader((out / "per_object.csv").open()))
    assert [r["object_id"] for r in rows] == ids
    good, bad = rows
    assert good["category"] == "Knife" and good["error"] == ""
    assert good["label_positives"] == good["label_negatives"] == "5"
    assert float(good["mass_kg"]) == pytest.approx(masses[ids[0]], rel=1e-5)
    assert int(good["n_success"]) == 5 and int(good["n_slipped"]) == 5
    assert float(good["balanced_accuracy"]) == pytest.approx(
        (float(good["tpr"]) + float(good["tnr"])) / 2)
    assert "RuntimeError: simulated failure" in bad["error"] and bad["balanced_accuracy"] == ""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pooled"]["grasps"] == 10 and summary["objects"]["objects"] == 1
    assert set(summary["per_category"]) == {"Knife"}
    assert summary["errors"][0]["object_id"] == ids[1]
    assert summary["settings"]["sim_config"]["shake_cycles"] == 1
    assert "--grasps-per-file 10" in summary["settings"]["command_line"]
    assert "fraction_at_least_0.80" in summary["objects"]
    assert (out / "agreement_vs_mass.png").stat().st_size > 0

    # resumed: the finished file is reused, the one that raised is retried
    _FakeSimulator.fail, _FakeSimulator.calls = set(), []
    assert flex_agreement.main(args) == 0
    assert _FakeSimulator.calls == [10]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objects"]["objects"] == 2 and not summary["errors"]
    assert summary["settings"]["reused"] == 1
    # other settings may not reuse the journal
    assert flex_agreement.main([*args[:-2], "--seed", "1", "--out", str(out)]) == 2
