"""The build config: YAML files, overrides, and the errors a typo or a bad value gets."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from data_prep.cli import main
from data_prep.config import ConfigError, fingerprint, load_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "data"


@pytest.mark.parametrize("name", ["synthetic", "demo", "tiny", "acronym", "acronym_subset"])
def test_every_shipped_config_loads(name):
    overrides = ["source.root=/data/acronym"] if name == "acronym" else []
    cfg = load_config(CONFIGS / f"{name}.yaml", overrides)
    assert cfg.pointcloud.full_points >= 4096 and cfg.views.count >= 8
    if name == "acronym_subset":  # the real benchmark: read from ../shared, about 70/15/15
        assert cfg.source.root == "../shared/data/acronym_subset"
        assert cfg.splits.val == cfg.splits.test == 0.15
    elif name != "acronym":
        assert cfg.source.kind == "synthetic" and len(cfg.source.families) >= 8


def test_the_acronym_preset_names_the_subset_config():
    from vsigd.commands.demo import PRESETS

    preset = PRESETS["acronym"]
    assert (CONFIGS.parent.parent / preset.data_config).is_file()
    assert preset.data == "data/acronym_subset"


def test_both_presets_evaluate_the_oracle():
    # each benchmark's report shows the network's gap to what the sampler and simulator allow:
    # the preset's named evaluation, resolved as evaluate resolves it, runs the oracle and GrOpt
    from vsigd.command_line import gropt_enabled
    from vsigd.commands.demo import PRESETS, build_parser, evaluate_command
    from vsigd.commands.evaluate import build_parser as evaluate_parser

    assert sorted(PRESETS) == ["acronym", "demo"]
    for name, preset in PRESETS.items():
        args = build_parser().parse_args(["--preset", name])
        args.data, args.out = preset.data, preset.out
        argv = evaluate_command(args, preset, Path(preset.runs))
        assert argv[:2] == ["vsigd", "evaluate"]
        cfg = evaluate_parser().parse([a.replace("configs/", str(CONFIGS.parent) + "/", 1)
                                       if a.endswith(".yaml") else a for a in argv[2:]])
        assert cfg.oracle and gropt_enabled(cfg) and cfg.split == "test"
        assert cfg.data == preset.data
        # the grasp count is the named evaluation's unless the demo is given one
        assert "--num-grasps" not in argv
        assert cfg.num_grasps == yaml.safe_load((CONFIGS.parent.parent / preset.eval_config)
                                                .read_text())["num_grasps"]
        args.num_grasps = 7
        assert evaluate_command(args, preset, Path(preset.runs))[-2:] == ["--num-grasps", "7"]


def test_overrides_apply_and_change_the_fingerprint():
    base = load_config(CONFIGS / "tiny.yaml")
    cfg = load_config(CONFIGS / "tiny.yaml", ["sdf.uniform=7", "source.families=[box,mug]"])
    assert cfg.sdf.uniform == 7 and list(cfg.source.families) == ["box", "mug"]
    assert fingerprint(cfg) != fingerprint(base)
    assert fingerprint(load_config(CONFIGS / "tiny.yaml")) == fingerprint(base)


def test_pybullet_data_paths_resolve():
    cfg = load_config(CONFIGS / "tiny.yaml")
    assert all(Path(d.path).is_dir() for d in cfg.source.mesh_dirs)
    assert "${" not in str(cfg.source.mesh_dirs[0].path)


@pytest.mark.parametrize("overrides, names", [
    (["sdf.near_coars=3"], ["sdf.near_coars", "near_coarse", "overrides"]),
    (["sdf.near_coarse=abc"], ["sdf.near_coarse", "Integer"]),
    (["source.kind=shapenet"], ["source.kind", "shapenet"]),
    (["source.families=[box,teapot]"], ["source.families", "teapot"]),
    (["grasps.max_width=0.2"], ["grasps.max_width", "0.08"]),
    (["views.count=4"], ["views.count", ">= 8"]),
    (["splits.val=0.6", "splits.test=0.6"], ["splits"]),
    (["sdf.uniform"], ["key=value"]),
])
def test_bad_overrides_name_the_key(overrides, names):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIGS / "tiny.yaml", overrides)
    for name in names:
        assert name in str(err.value)


def test_a_typo_in_a_yaml_file_names_the_file_and_key(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("views:\n  cout: 8\n")
    with pytest.raises(ConfigError, match=r"views\.cout.*typo\.yaml.*spelling"):
        load_config(path)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "absent.yaml")


def test_acronym_needs_a_root_and_mesh_dirs_need_one_scale():
    with pytest.raises(ConfigError, match="source.root"):
        load_config(CONFIGS / "acronym.yaml")
    with pytest.raises(ConfigError, match="exactly one of scale"):
        load_config(CONFIGS / "tiny.yaml", ["source.mesh_dirs=[{path: /tmp}]"])


def test_cli_prints_the_resolved_config_and_rejects_typos(tmp_path, capsys):
    assert main(["build", "--config", str(CONFIGS / "tiny.yaml"), "--out", str(tmp_path),
                 "--print-config", "seed=3"]) == 0
    assert "seed: 3" in capsys.readouterr().out
    assert main(["build", "--config", str(CONFIGS / "tiny.yaml"), "--out", str(tmp_path),
                 "grasps.num_candidate=5"]) == 2
    assert "grasps.num_candidate" in capsys.readouterr().err
    assert not (tmp_path / "manifest.json").exists()
