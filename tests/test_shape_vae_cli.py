"""Stage 1 through the real CLI on the tiny shards: fit, resume, reconstruct, bad input."""

import numpy as np
import pytest
import torch
import yaml

from vsigd.cli import main
from vsigd.data.pointcloud_files import load_point_cloud, validate_point_cloud
from vsigd.utils.runs import metrics_files, read_metrics

TINY = "tests/configs/shape_vae_tiny.yaml"


def _fit(run_dir, data, *extra):
    return main(["fit", "--config", TINY, f"--data.init_args.root={data}",
                 f"--run_dir={run_dir}", *extra])


@pytest.fixture(scope="module")
def trained_run(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("shape_run")
    assert _fit(run, tiny_dataset) == 0
    return run


def test_fast_dev_run(tiny_dataset, tmp_path):
    assert _fit(tmp_path / "run", tiny_dataset, "--trainer.fast_dev_run=true") == 0


def test_fit_writes_config_checkpoints_and_metrics(trained_run):
    assert (trained_run / "config.yaml").is_file()
    assert (trained_run / "checkpoints" / "last.ckpt").is_file()
    rows = read_metrics(trained_run)
    for key in ("train/sdf_l1", "val/sdf_l1", "val/cd_mm", "val/extraction_failures"):
        assert any(key in row for row in rows), key
    assert list((trained_run / "previews").glob("*.png"))


def test_rerun_resumes_from_last_checkpoint(tiny_dataset, trained_run, capsys):
    step_before = torch.load(trained_run / "checkpoints" / "last.ckpt", weights_only=False)[
        "global_step"]
    assert _fit(trained_run, tiny_dataset, "--trainer.max_epochs=2") == 0
    assert "resuming from" in capsys.readouterr().out
    step_after = torch.load(trained_run / "checkpoints" / "last.ckpt", weights_only=False)[
        "global_step"]
    assert step_after == 2 * step_before  # one more epoch, not two from scratch
    assert len(metrics_files(trained_run)) == 2  # the first attempt's log is kept


def test_last_checkpoint_is_the_last_epoch_after_the_last_validation(tiny_dataset, tmp_path):
    """Lightning's save_last writes last.ckpt only beside a new best: validated at epoch 1 of
    3, a run kept epoch 1 as "last". Its own callback writes it at every epoch's end."""
    run = tmp_path / "run"
    assert _fit(run, tiny_dataset, "--trainer.max_epochs=3",
                "--trainer.check_val_every_n_epoch=2", "--trainer.callbacks=null") == 0
    last = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
    best = sorted((run / "checkpoints").glob("best-*.ckpt"))
    assert last["epoch"] == 2 and [p.name for p in best] == ["best-epoch=001.ckpt"]
    steps_per_epoch = torch.load(best[0], weights_only=False)["global_step"] // 2
    assert last["global_step"] == 3 * steps_per_epoch


def test_reconstruct_from_files(trained_run, tiny_dataset, tmp_path):
    import h5py

    from vsigd.data.shards import load_manifest

    manifest = load_manifest(tiny_dataset)
    oid, rec = next((k, v) for k, v in manifest["objects"].items() if v["status"] == "ok")
    with h5py.File(tiny_dataset / "shards" / rec["shard"]) as f:
        pts = f[f"objects/{oid}/pointcloud/full/points"][()]
    for name, save in [("c.npy", lambda p: np.save(p, pts)),
                       ("c.xyz", lambda p: np.savetxt(p, pts))]:
        save(tmp_path / name)
        np.testing.assert_allclose(load_point_cloud(tmp_path / name), pts, atol=1e-6)
    out = tmp_path / "mesh.obj"
    code = main(["reconstruct", "--ckpt", str(trained_run / "checkpoints" / "last.ckpt"),
                 "--pointcloud", str(tmp_path / "c.npy"), "--out", str(out),
                 "--resolution", "24"])
    # an untrained-for-long model may find no surface; either way the command must say so
    assert code in (0, 1)
    assert out.is_file() == (code == 0)


def test_pcd_reader_ascii_and_binary(tmp_path):
    pts = np.random.default_rng(0).normal(size=(20, 3)).astype(np.float32)
    header = ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 20\n"
              "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 20\n")
    (tmp_path / "a.pcd").write_text(header + "DATA ascii\n" + "\n".join(
        " ".join(f"{v:.7f}" for v in p) for p in pts) + "\n")
    (tmp_path / "b.pcd").write_bytes((header + "DATA binary\n").encode() + pts.tobytes())
    np.testing.assert_allclose(load_point_cloud(tmp_path / "a.pcd"), pts, atol=1e-6)
    np.testing.assert_allclose(load_point_cloud(tmp_path / "b.pcd"), pts)


def test_bad_point_clouds_are_named(tmp_path, trained_run, capsys):
    with pytest.raises(ValueError, match="NaN"):
        validate_point_cloud(np.array([[0, 0, 0], [np.nan, 0, 0.1]]), "scan.npy")
    with pytest.raises(ValueError, match="fewer than"):
        validate_point_cloud(np.random.rand(10, 3) * 0.1, "scan.npy", min_points=32)
    with pytest.raises(ValueError, match="metres"):
        validate_point_cloud(np.random.rand(100, 3) * 100, "scan.npy")
    ckpt = str(trained_run / "checkpoints" / "last.ckpt")
    assert main(["reconstruct", "--ckpt", ckpt, "--pointcloud", str(tmp_path / "missing.npy"),
                 "--out", str(tmp_path / "m.obj")]) == 1
    assert "missing.npy does not exist" in capsys.readouterr().err
    bad = tmp_path / "nan.npy"
    np.save(bad, np.full((100, 3), np.nan))
    assert main(["reconstruct", "--ckpt", ckpt, "--pointcloud", str(bad), "--out",
                 str(tmp_path / "m.obj")]) == 1
    assert "NaN" in capsys.readouterr().err


def test_checkpoint_of_another_stage_is_refused(trained_run):
    from vsigd.tasks.checkpoints import load_task

    with pytest.raises(ValueError, match="'shape_vae' checkpoint, but a 'grasp_ebm'"):
        load_task(trained_run / "checkpoints" / "last.ckpt", "grasp_ebm")


def test_config_typo_is_named(tiny_dataset, tmp_path, capsys):
    with pytest.raises(SystemExit):
        _fit(tmp_path / "run", tiny_dataset, "--model.init_args.beta_kll=0.1")
    assert "beta_kll" in capsys.readouterr().err


def test_schema_version_is_checked(tmp_path):
    from vsigd.data.shards import load_manifest

    (tmp_path / "manifest.json").write_text('{"schema_version": 99, "objects": {}}')
    with pytest.raises(ValueError, match="schema_version 99"):
        load_manifest(tmp_path)


def test_evaluate_shapes_compares_models_on_a_split(tiny_shape_vae_ckpt, tiny_dataset, tmp_path,
                                                     capsys):
    import csv
    import json

    from vsigd import cli

    out = tmp_path / "shapes"
    rc = cli.main(["evaluate-shapes", "--ckpt", f"a={tiny_shape_vae_ckpt}", "--ckpt",
                   f"b={tiny_shape_vae_ckpt}", "--data", str(tiny_dataset), "--split", "train",
                   "--limit", "2", "--resolution", "24", "--num-points", "512,128",
                   "--view", "0", "--out", str(out)])
    assert rc == 0
    with open(out / "shapes.csv") as f:
        rows = list(csv.DictReader(f))
    # 2 objects x 3 inputs x 2 models
    assert len(rows) == 12 and {r["model"] for r in rows} == {"a", "b"}
    assert {r["input"] for r in rows} == {"512 points", "128 points", "single view"}
    summary = json.loads((out / "summary.json").read_text())
    for kind in ("512 points", "128 points", "single view"):
        a, b = summary["models"]["a"][kind], summary["models"]["b"][kind]
        assert a["objects"] == 2 and a["failures"] == b["failures"]  # same weights, same answers
        assert a["fscore_5mm"] == b["fscore_5mm"] and 0 <= a["fscore_5mm"] <= 1
        assert a["fscore_2mm"] <= a["fscore_5mm"]  # a looser threshold never scores lower
    for r in rows:  # a tiny model's surface, where it has one, is centimetres from the truth
        if r["failed"] == "0":
            assert 0 < float(r["cd_mm"]) < 200 and float(r["uhd_mm"]) >= 0
            assert int(r["components"]) >= 1 and 0 <= float(r["normal_consistency"]) <= 1
        else:  # a failed extraction still counts, with nothing found
            assert float(r["fscore_5mm"]) == 0 and r["closed"] == "0"
    assert "CD-L1 mm" in capsys.readouterr().out
    assert (out / "summary.md").read_text().count("| a |") == 3
    assert (out / "reconstructions_a.png").stat().st_size > 0
    # the resolved command line beside the report, both checkpoints kept by name
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["ckpt"] == [f"a={tiny_shape_vae_ckpt}", f"b={tiny_shape_vae_ckpt}"]
    assert resolved["num_points"] == "512,128" and resolved["view"] == 0
    missing = cli.main(["evaluate-shapes", "--ckpt", str(tmp_path / "none.ckpt"), "--data",
                        str(tiny_dataset), "--out", str(out)])
    assert missing == 1 and "none.ckpt" in capsys.readouterr().err
