"""`python -m vsigd evaluate` and the stage-2 validation callback on the tiny checkpoints."""

import csv
import json
import re

import matplotlib.image
import numpy as np
import pytest

from vsigd import cli


@pytest.fixture(scope="module")
def report(tiny_grasp_ebm_ckpt, tiny_gripper_sdf_ckpt, tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "tiny"
    rc = cli.main(["evaluate", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data", str(tiny_dataset),
                   "--split", "train", "--limit", "2", "--num-grasps", "6",
                   "--num-points", "128,1024", "--partial", "--partial-views", "1",
                   "--gropt", "--gripper-sdf", str(tiny_gripper_sdf_ckpt),
                   "--oracle", "--full-check", "--render-objects", "1", "--out", str(out)])
    assert rc == 0
    return out


def test_report_has_a_row_per_object_method_and_cloud(report):
    with open(report / "per_object.csv") as f:
        rows = list(csv.DictReader(f))
    # 2 objects x (3 model and 2 oracle methods x 3 settings + the label replay)
    assert len(rows) == 2 * (5 * 3 + 1)
    assert {r["method"] for r in rows} == {"ours", "ours+gropt", "ours+full-check", "oracle",
                                           "oracle+gropt", "label-replay"}
    for r in rows:
        assert 0.0 <= float(r["sr"]) <= 1.0
        assert float(r["seconds"]) >= 0.0
    ours = [r for r in rows if r["method"] == "ours"]
    assert {r["label"] for r in ours} == {"128 points", "1024 points", "partial view 0"}


def test_summary_names_the_missing_baseline_instead_of_failing(report):
    summary = json.loads((report / "summary.json").read_text())
    assert "baseline" in summary["methods_missing"]
    assert "baseline_ckpt" in summary["methods_missing"]["baseline"]
    assert summary["objects"] == 2
    means = {(g["method"], g["label"]): g["sr_mean"] for g in summary["groups"]}
    assert ("ours", "partial (all views)") in means
    assert summary["config"]["num_grasps"] == 6
    assert summary["config"]["simulator"]["protocol"] == "shake"  # the settings it ran with
    selection = summary["config"]["sampling"]["selection"]  # and the checkpoint's sampling
    assert selection["oversample"] >= 1 and "view_oversample" in selection
    # per category: the mean over that category's objects of the same rows
    with open(report / "per_object.csv") as f:
        rows = list(csv.DictReader(f))
    for g in summary["per_category"]:
        srs = [float(r["sr"]) for r in rows if (r["method"], r["label"], r["category"])
               == (g["method"], g["label"], g["category"])]
        assert g["objects"] == len(srs) > 0 and g["sr_mean"] == pytest.approx(np.mean(srs))


def test_figures_are_written_and_readable(report):
    summary = json.loads((report / "summary.json").read_text())
    for name in ("boxplot", "sparsity", "partial", "grasps_ours"):
        image = matplotlib.image.imread(summary["figures"][name])
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert image[..., :3].std() > 0.01  # not a blank canvas


def test_index_page_links_the_figures_and_a_3d_page_per_drawn_object(report):
    index = (report / "index.html").read_text()
    assert "http" not in index and "<table>" in index
    links = set(re.findall(r'(?:href|src)="([^"]+)"', index))
    assert {"sr_emd_boxplot.png", "grasps_ours.png", "per_object.csv"} <= links
    assert all((report / link).is_file() for link in links), links
    pages = sorted(link for link in links if link.startswith("objects/"))
    # --render-objects 1: one object per method, at the first cloud setting
    assert len(pages) == 6, pages
    # the pages share one plotly.js beside them, and each draws the mesh and the outcomes
    assert (report / "objects" / "plotly.min.js").stat().st_size > 1_000_000
    for page in pages:
        text = (report / page).read_text()
        assert 'src="plotly.min.js"' in text and not re.search(r'src="https?:', text)
        assert '"type":"mesh3d"' in text and ("held (" in text or "lost (" in text)
        grasps = int(re.search(r": (\d+) grasps", text).group(1))
        assert 0 < grasps <= 6
        if "label-replay" not in page:  # the replay sees no cloud
            assert "cloud (" in text


def test_the_oracle_beats_an_untrained_model_and_failures_are_split(report):
    """The oracle's energy knows the object's good grasps: on the tiny checkpoint (barely
    trained) it holds more of its grasps than the model does; failures say empty or slipped."""
    with open(report / "per_object.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["label"] == "1024 points"]
    sr = {m: np.mean([float(r["sr"]) for r in rows if r["method"] == m])
          for m in ("ours", "oracle")}
    assert sr["oracle"] > sr["ours"], sr
    summary = json.loads((report / "summary.json").read_text())
    failures = {k for g in summary["groups"] for k in g["failures"]}
    assert "lost_closing" not in failures and failures <= {
        "success", "initial_collision", "empty", "slipped", "lost_shaking", "blew_up"}


def test_the_reference_replay_is_the_simulators_ceiling(report):
    """Replayed successful reference grasps succeed far more often than not (the labels and
    the evaluation use the same simulator; the few that fail show its run-to-run spread)."""
    with open(report / "per_object.csv") as f:
        ref = [float(r["sr"]) for r in csv.DictReader(f) if r["method"] == "label-replay"]
    assert np.mean(ref) >= 0.8


def test_bad_arguments_are_named(tiny_grasp_ebm_ckpt, tiny_dataset, tmp_path, capsys):
    base = ["evaluate", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data", str(tiny_dataset),
            "--out", str(tmp_path / "r")]
    assert cli.main(base + ["--gropt"]) == 1
    assert "--gropt needs --gripper-sdf" in capsys.readouterr().err
    assert cli.main(base + ["--num-grasps", "0"]) == 1
    assert "--num-grasps" in capsys.readouterr().err
    assert cli.main(base + ["--data", str(tmp_path / "nowhere")]) == 1
    assert "nowhere" in capsys.readouterr().err
    assert cli.main(base + ["sampler.sigma_mim=0.01"]) == 1  # a typo is named
    assert "sigma_mim" in capsys.readouterr().err
    assert cli.main(base + ["sim.time_stp=0.004"]) == 1  # so is a simulator typo
    assert "time_stp" in capsys.readouterr().err
    assert cli.main(base + ["gropt.far_sid=false"]) == 1  # a GrOpt typo too
    assert "far_sid" in capsys.readouterr().err
    assert cli.main(base + ["selection.mirror_tolerence=0.02"]) == 1  # selection
    assert "mirror_tolerence" in capsys.readouterr().err
    assert cli.main(base + ["selection.oversample=two"]) == 1  # a value of the wrong type
    assert "selection.oversample" in capsys.readouterr().err
    # the syntaxes of an earlier release name the form that replaced them
    for old, new in ((["--sampler", "sigma_min=0.01,final_steps=20"],
                      "write sampler.sigma_min=0.01 sampler.final_steps=20"),
                     (["--sim-set", "time_step=0.004"], "write sim.NAME=VALUE"),
                     (["--gropt-settings", "far_side=false"], "write gropt.NAME=VALUE"),
                     (["--protocol", "lift"], "write sim.protocol=lift")):
        assert cli.main(base + old) == 1
        assert new in capsys.readouterr().err
    assert cli.main(base + ["--num-points", "none"]) == 1  # no views either: nothing to do
    assert "leaves nothing to evaluate" in capsys.readouterr().err
    assert cli.main(base + ["--num-points", "none", "--partial", "--dry-run"]) == 0
    assert "at partial view 0, partial view 1," in capsys.readouterr().out  # the views alone
    assert not (tmp_path / "r").exists()


def test_validation_callback_logs_sr_and_emd_and_a_picture(tiny_grasp_ebm_ckpt, tiny_dataset,
                                                          tmp_path):
    import lightning as L

    from vsigd.callbacks.grasp_validation import GraspValidationCallback
    from vsigd.data.grasp_data import GraspDataModule
    from vsigd.tasks.checkpoints import load_task

    task = load_task(tiny_grasp_ebm_ckpt, "grasp_ebm")
    data = GraspDataModule(root=str(tiny_dataset), batch_size=2, num_grasps=4,
                           num_points=[64, 128], num_workers=0)
    callback = GraspValidationCallback(every_n_epochs=1, num_objects=1, num_grasps=6,
                                       num_points=128, render=1)
    trainer = L.Trainer(max_epochs=1, limit_train_batches=1, limit_val_batches=1,
                        num_sanity_val_steps=0, callbacks=[callback], logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        default_root_dir=tmp_path, accelerator="cpu")
    trainer.fit(task, datamodule=data)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    assert 0.0 <= metrics["val/sr"] <= 1.0
    assert np.isfinite(metrics["val/emd"]) and metrics["val/emd"] > 0
    assert np.isfinite(metrics["val/emd_self"]) and metrics["val/emd_self"] >= 0
    previews = list((tmp_path / "previews").glob("grasps_epoch*.png"))
    assert len(previews) == 1 and matplotlib.image.imread(previews[0]).ndim == 3


def test_view_rows_give_the_selection_their_camera_centre():
    from types import SimpleNamespace

    from vsigd.evaluation.runner import CloudSetting

    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[1, :3, 3] = [0.5, -0.2, 0.3]
    obj = SimpleNamespace(camera_poses=poses)
    np.testing.assert_array_equal(CloudSetting("partial", 1).viewpoint(obj), [0.5, -0.2, 0.3])
    assert CloudSetting("points", 1024).viewpoint(obj) is None  # a full cloud has no far side
    assert CloudSetting("partial", 1).viewpoint(SimpleNamespace(camera_poses=None)) is None


def test_selection_settings_reach_the_network_beside_the_oversample(tiny_grasp_ebm_ckpt,
                                                                     tiny_dataset):
    from vsigd.commands.evaluate import build_methods, build_parser

    args = build_parser().parse([
        "--ckpt", str(tiny_grasp_ebm_ckpt), "--data", str(tiny_dataset), "--out", "unused",
        "selection.mirror_tolerance=0.02", "selection.critic_gate=0.75",
        "selection.far_side=decoded", "selection.oversample=2", "selection.view_oversample=null"])
    selection = build_methods(args).sampling["selection"]
    assert selection["mirror_tolerance"] == 0.02 and selection["critic_gate"] == 0.75
    assert selection["far_side"] == "decoded"  # a name, checked by SelectionConfig
    assert selection["oversample"] == 2 and selection["view_oversample"] is None


def test_the_sparsity_figure_draws_single_views_as_a_level_per_method(tmp_path, monkeypatch):
    from vsigd.plots import report as plots

    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)

    def group(method, setting, value, label, sr):
        return {"method": method, "setting": setting, "setting_value": value, "label": label,
                "sr_mean": sr, "sr_std": 0.05, "emd_mean": 1 - sr}

    groups = [group(m, "points", n, f"{n} points", sr + n / 1e4) for m, sr in
              (("ours", 0.7), ("oracle", 0.8)) for n in (128, 1024)]
    groups += [group("ours", "partial", -1, "partial (all views)", 0.62),
               group("ours", "partial", 0, "partial view 0", 0.6)]
    plots.plot_sparsity(groups, {}, tmp_path / "sparsity.png")
    sr_axis = figures[0].axes[0]
    levels = [line for line in sr_axis.get_lines() if line.get_linestyle() == "--"]
    assert len(levels) == 1 and levels[0].get_ydata()[0] == pytest.approx(0.62)
    assert "ours, single view" in [t.get_text() for t in sr_axis.get_legend().get_texts()]
