"""A shard cut to half its size, as a new user would meet it (a copy interrupted, a disk that
filled up): evaluate, label-grasps and fit leave its objects out, name them and the shard with
`data_prep inspect`, and go on; an evaluation killed halfway resumes from its finished objects."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vsigd import cli
from vsigd.data.shards import load_manifest, readable_objects

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def damaged(tiny_dataset, tmp_path) -> tuple[Path, str, set[str]]:
    """A copy of the tiny dataset whose first shard is cut to half its size: (the dataset, the
    shard, its training objects)."""
    root = tmp_path / "damaged"
    shutil.copytree(tiny_dataset, root)
    manifest = load_manifest(root)
    shard = sorted(manifest["shards"])[0]
    path = root / "shards" / shard
    os.truncate(path, path.stat().st_size // 2)
    lost = {oid for oid in manifest["shards"][shard]["objects"]
            if manifest["objects"][oid]["split"] == "train"}
    assert lost
    return root, shard, lost


def test_the_quick_check_finds_the_cut_shard(damaged):
    root, shard, lost = damaged
    objects, skipped = readable_objects(root, load_manifest(root), "train")
    assert {s["object_id"] for s in skipped} == lost and {s["shard"] for s in skipped} == {shard}
    assert "the manifest records" in skipped[0]["problem"]
    assert not {oid for oid, _ in objects} & lost and objects


def evaluate(ckpt, data, out, *extra) -> list[str]:
    return ["evaluate", "--ckpt", str(ckpt), "--data", str(data), "--split", "train",
            "--num-points", "128", "--num-grasps", "4", "--no-reference", "--no-progress",
            "--out", str(out), *extra]


def rows_of(out: Path) -> list[dict]:
    with open(out / "per_object.csv") as f:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]


def test_evaluate_skips_the_damaged_shards_objects_and_lists_them(
        damaged, tiny_grasp_ebm_ckpt, tmp_path, capsys):
    root, shard, lost = damaged
    out = tmp_path / "report"
    assert cli.main(evaluate(tiny_grasp_ebm_ckpt, root, out)) == 0
    err = capsys.readouterr().err
    assert shard in err and f"python -m data_prep inspect {root}" in err
    summary = json.loads((out / "summary.json").read_text())
    assert {s["object_id"] for s in summary["skipped_objects"]} == lost
    evaluated = {r["object_id"] for r in rows_of(out)}
    assert evaluated and not evaluated & lost
    assert summary["objects"] == len(evaluated)
    assert all(f"object {oid} skipped" in (out / "index.html").read_text() for oid in lost)


def test_a_killed_evaluation_resumes_from_its_finished_objects(tiny_dataset,
                                                              tiny_grasp_ebm_ckpt, tmp_path):
    """Killed (SIGKILL) once two objects are finished, the rerun reads them back (but the one
    it draws, --render-objects 1), evaluates the rest, and its rows equal those of a run never
    interrupted."""
    out = tmp_path / "killed"
    options = ("--limit", "4", "--render-objects", "1")
    args = [sys.executable, "-m", "vsigd", *evaluate(tiny_grasp_ebm_ckpt, tiny_dataset, out,
                                                    *options)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(args, cwd=REPO, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    finished = out / "finished"
    deadline = time.monotonic() + 180
    while (len(list(finished.glob("*-*.json"))) < 2 and process.poll() is None
           and time.monotonic() < deadline):
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.communicate()
    done = len(list(finished.glob("*-*.json")))
    assert 2 <= done < 4 and not (out / "summary.json").exists()

    rerun = subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    assert f"{done - 1} object(s) finished by an earlier attempt" in rerun.stdout
    fresh = tmp_path / "fresh"
    assert cli.main(evaluate(tiny_grasp_ebm_ckpt, tiny_dataset, fresh, *options)) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["objects_resumed"] == done - 1  # the drawn one is drawn again
    assert summary["figures"]["grasps_ours"] and (out / "grasps_ours.png").is_file()
    resumed, uninterrupted = rows_of(out), rows_of(fresh)
    assert len(resumed) == len(uninterrupted) == 4
    for a, b in zip(resumed, uninterrupted, strict=True):
        assert a.keys() == b.keys()
        for key in a:  # the same draws; sums in another thread count differ in the 9th digit
            assert a[key] == b[key] or float(a[key]) == pytest.approx(float(b[key]), rel=1e-6)


def test_a_rerun_with_other_settings_is_refused_not_mixed(tiny_dataset, tiny_grasp_ebm_ckpt,
                                                          tmp_path, capsys):
    out = tmp_path / "report"
    assert cli.main(evaluate(tiny_grasp_ebm_ckpt, tiny_dataset, out, "--limit", "1")) == 0
    assert cli.main(evaluate(tiny_grasp_ebm_ckpt, tiny_dataset, out, "--limit", "1",
                             "--seed", "3")) == 1
    assert "seed: 0 then, 3 now" in capsys.readouterr().err


def test_label_grasps_skips_the_damaged_shard_and_names_it(damaged, tmp_path, capsys):
    root, shard, lost = damaged
    out = tmp_path / "labels.h5"
    assert cli.main(["label-grasps", "--data", str(root), "--split", "train", "--limit", "5",
                     "--per-object", "4", "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert shard in err and "data_prep inspect" in err
    from vsigd.data.critic_data import read_extra_labels

    labels, _ = read_extra_labels(out)
    assert labels and not set(labels) & lost


def test_fit_trains_without_the_damaged_shards_objects(damaged, tmp_path):
    root, shard, lost = damaged
    run = tmp_path / "run"
    with pytest.warns(UserWarning, match=rf"left out .*{shard}.*data_prep inspect"):
        assert cli.main(["fit", "--config", "tests/configs/shape_vae_tiny.yaml",
                         f"--data.init_args.root={root}", f"--run_dir={run}",
                         "--trainer.callbacks=null"]) == 0
    assert (run / "checkpoints" / "last.ckpt").is_file()
