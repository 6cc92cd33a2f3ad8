"""One way to configure: every command takes --config plus key=value overrides, prints the
resolved config, refuses an earlier release's syntax by naming the new form, and hands the
settings it was given to the sampler unchanged; and the packages' import directions."""

import ast
from pathlib import Path

import numpy as np
import pytest
import yaml

from vsigd import cli
from vsigd.commands import demo, evaluate, grasp, label_grasps, simulate

REPO = Path(__file__).resolve().parents[1]

# each command, the options it needs, and two overrides: one of its own, one of a group
COMMANDS = {
    "evaluate": (evaluate, ["--ckpt", "a.ckpt", "--data", "d", "--out", "r"],
                 ["num_grasps=7", "gropt.gamma_pinch=50"]),
    "grasp": (grasp, ["--ckpt", "a.ckpt", "--pointcloud", "c.npy", "--out", "g.npz"],
              ["num_grasps=7", "sampler.prune_sigma=0.16"]),
    "simulate": (simulate, ["--grasps", "g.npy", "--out", "s.json"],
                 ["limit=7", "sim.shake_cycles=1"]),
    "demo": (demo, ["--preset", "acronym"], ["num_grasps=7", "workers=3"]),
    "label-grasps": (label_grasps, ["--data", "d", "--out", "l.h5"],
                     ["per_object=7", "seed=3"]),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_config_and_overrides_round_trip_through_print_config(name, tmp_path, capsys):
    module, required, overrides = COMMANDS[name]
    with pytest.raises(SystemExit) as done:
        module.main([*required, *overrides, "--print_config"])
    assert done.value.code == 0
    printed = capsys.readouterr().out
    resolved = yaml.safe_load(printed)
    own, group = (o.split("=", 1) for o in overrides)
    assert resolved[own[0]] == yaml.safe_load(own[1])
    section, key = group[0].split(".") if "." in group[0] else (None, group[0])
    assert (resolved[section][key] if section else resolved[key]) == yaml.safe_load(group[1])
    # the printed config is a config file: read back, it resolves to the same settings
    config = tmp_path / "config.yaml"
    config.write_text(printed)
    with pytest.raises(SystemExit):
        module.main(["--config", str(config), "--print_config"])
    assert yaml.safe_load(capsys.readouterr().out) == resolved
    # an option after --config overrides the file
    with pytest.raises(SystemExit):
        module.main(["--config", str(config), f"{own[0]}=9", "--print_config"])
    assert yaml.safe_load(capsys.readouterr().out)[own[0]] == 9


def test_a_config_typo_is_named_with_the_nearest_setting(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text("ckpt: a.ckpt\ndata: d\nout: r\nnum_grasp: 5\n")
    assert cli.main(["evaluate", "--config", str(config)]) == 1
    assert "num_grasp" in capsys.readouterr().err
    assert cli.main(["evaluate", "--ckpt", "a", "--data", "d", "--out", "r",
                     "gropt.gama_pinch=5"]) == 1
    assert "did you mean 'gropt.gamma_pinch'" in capsys.readouterr().err


def test_the_named_evaluations_resolve(capsys):
    """Each of configs/eval/ is a config evaluate takes; fast.yaml layers on acronym_test.yaml."""
    names = sorted(p.name for p in (REPO / "configs/eval").glob("*.yaml"))
    assert {"acronym_test.yaml", "demo_test.yaml", "fast.yaml", "lift.yaml", "sparsity.yaml",
            "views.yaml"} <= set(names)
    for path in sorted((REPO / "configs/eval").glob("*.yaml")):
        with pytest.raises(SystemExit):
            evaluate.main(["--config", str(REPO / "configs/eval/acronym_test.yaml"),
                           "--config", str(path), "--ckpt", "a.ckpt", "--out", "r",
                           "--print_config"])
        assert yaml.safe_load(capsys.readouterr().out)["ckpt"] == "a.ckpt"
    with pytest.raises(SystemExit):
        evaluate.main(["--config", str(REPO / "configs/eval/acronym_test.yaml"),
                       "--config", str(REPO / "configs/eval/fast.yaml"), "--ckpt", "a.ckpt",
                       "--out", "r", "--print_config"])
    fast = yaml.safe_load(capsys.readouterr().out)
    assert fast["selection"] == {"oversample": 3, "view_oversample": None}
    assert fast["oracle"] and fast["num_points"] == [128, 1024]


class _Captured(Exception):
    pass


def _capture_requests(monkeypatch):
    import vsigd.grasping

    seen = []

    def fake(energy_model, request, *args, **kwargs):
        seen.append(request)
        raise _Captured

    monkeypatch.setattr(vsigd.grasping, "sample_grasps", fake)
    return seen


def test_the_settings_reach_the_sampler_unchanged_through_the_api(tiny_grasp_ebm_ckpt,
                                                                 monkeypatch):
    from vsigd.grasping import GraspGenerator

    changes = {"sampler.prune_sigma": 0.16, "selection.oversample": 3,
               "selection.view_oversample": None, "gropt.gamma_pinch": 50.0,
               "critic_guidance": 2.0}
    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt, overrides=changes)
    expected = generator.task.settings.override(changes)
    seen = _capture_requests(monkeypatch)
    cloud = np.random.default_rng(0).uniform(-0.03, 0.03, (256, 3))
    with pytest.raises(_Captured):
        generator.generate(cloud, num=5, seed=4, viewpoint=[0.5, 0.0, 0.0])
    (request,) = seen
    assert request.settings == expected
    assert request.num == 5 and request.seed == 4
    np.testing.assert_array_equal(request.viewpoints[0], [0.5, 0.0, 0.0])


def test_the_settings_reach_the_sampler_unchanged_through_the_cli(tiny_grasp_ebm_ckpt,
                                                                 tiny_gripper_sdf_ckpt,
                                                                 tmp_path, monkeypatch):
    from vsigd.tasks.checkpoints import load_task

    cloud = tmp_path / "cloud.npy"
    np.save(cloud, np.random.default_rng(0).uniform(-0.03, 0.03, (256, 3)))
    seen = _capture_requests(monkeypatch)
    with pytest.raises(_Captured):
        cli.main(["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--pointcloud", str(cloud),
                  "--gropt", "--gripper-sdf", str(tiny_gripper_sdf_ckpt), "--num-grasps", "5",
                  "--out", str(tmp_path / "g.npz"), "sampler.prune_sigma=0.16",
                  "selection.oversample=3", "gropt.gamma_pinch=50", "critic_guidance=2"])
    (request,) = seen
    expected = load_task(tiny_grasp_ebm_ckpt, "grasp_ebm").settings.override(
        {"sampler.prune_sigma": 0.16, "selection.oversample": 3, "gropt.gamma_pinch": 50.0,
         "gropt.enabled": True, "critic_guidance": 2.0})
    assert request.settings == expected and request.num == 5


# --- the packages' import directions -------------------------------------------------------------

def _imports(path: Path) -> set[str]:
    """The modules a file imports (absolute names), anywhere in it."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_vsigd_never_imports_data_prep():
    """data_prep (the writer) imports vsigd (the dataset contract in vsigd.data, geometry);
    the reverse would make the two packages a cycle."""
    offenders = {str(p.relative_to(REPO)): sorted(n for n in _imports(p)
                                                  if n.split(".")[0] == "data_prep")
                 for p in (REPO / "vsigd").rglob("*.py")}
    assert not {k: v for k, v in offenders.items() if v}


def test_no_command_module_imports_another():
    commands = {p.stem for p in (REPO / "vsigd/commands").glob("*.py") if p.stem != "__init__"}
    for path in (REPO / "vsigd/commands").glob("*.py"):
        others = {n.split(".")[2] for n in _imports(path)
                  if n.startswith("vsigd.commands.") and len(n.split(".")) > 2}
        assert not (others & commands) - {path.stem}, (path.name, others & commands)


STAGE_CONFIGS = [["shape_vae.yaml"], ["shape_vae.yaml", "shape_vae_completion.yaml"],
                 ["shape_vae.yaml", "shape_vae_completion.yaml", "shape_vae_vnn.yaml"],
                 ["grasp_ebm.yaml"], ["grasp_ebm_paper.yaml"], ["gripper_sdf.yaml"],
                 ["grasp_critic.yaml"]]


@pytest.mark.parametrize("configs", STAGE_CONFIGS)
def test_the_stage_configs_resolve(configs, capsys):
    """Every training config (and the ones meant to be layered) parses: a typo in one fails here,
    not an hour into a make acronym."""
    argv = ["fit"] + [a for c in configs for a in ("--config", str(REPO / "configs" / c))]
    with pytest.raises(SystemExit) as done:
        cli.main([*argv, "--print_config"])
    assert done.value.code in (0, None)
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert resolved["model"]["class_path"].startswith("vsigd.tasks.")
    if "shape_vae_completion.yaml" in configs:
        assert resolved["model"]["init_args"]["beta_kl"] == pytest.approx(1e-7)
        assert resolved["data"]["init_args"]["extra_train_roots"] == ["data/shapes"]
