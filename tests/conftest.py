"""Shared fixtures: paths to the real ACRONYM examples (skipped when ../shared is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ACRONYM_ROOT = REPO.parent / "shared" / "data" / "acronym"
ACRONYM_SUBSET_ROOT = REPO.parent / "shared" / "data" / "acronym_subset"


@pytest.fixture(scope="session")
def acronym_root() -> Path:
    if not (ACRONYM_ROOT / "grasps").is_dir():
        pytest.skip(f"ACRONYM examples not found at {ACRONYM_ROOT}")
    return ACRONYM_ROOT


@pytest.fixture(scope="session")
def acronym_subset_root() -> Path:
    """The 97-object ACRONYM subset (../shared/data/acronym_subset)."""
    if not (ACRONYM_SUBSET_ROOT / "grasps").is_dir():
        pytest.skip(f"the ACRONYM subset is not at {ACRONYM_SUBSET_ROOT}")
    return ACRONYM_SUBSET_ROOT


@pytest.fixture(scope="session")
def acronym_grasp_files(acronym_root) -> list[Path]:
    return sorted((acronym_root / "grasps").glob("*.h5"))


@pytest.fixture
def one_torch_thread():
    """Small tensors: one thread is as fast, and never fights another process for the cores."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY_DATA_CONFIG = REPO / "configs" / "data" / "tiny.yaml"


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    """A dataset folder built once per session from configs/data/tiny.yaml by data_prep itself
    (10 objects: one per synthetic family and the bunny scan)."""
    from data_prep.cli import main

    out = tmp_path_factory.mktemp("tiny_dataset") / "tiny"
    rc = main(["build", "--config", str(TINY_DATA_CONFIG), "--out", str(out), "--no-progress"])
    assert rc == 0, f"building {TINY_DATA_CONFIG} failed (exit {rc})"
    return out


# --- trained tiny models for stage 2 (each fitted once per session through the real CLI) -------

STAGE_CONFIGS = REPO / "tests" / "configs"


def _fit_tiny(config: str, run_dir: Path, *overrides: str) -> Path:
    """Fit tests/configs/<config> with one torch thread (tiny tensors gain nothing from more,
    and a second thread fights any other process for the cores); returns last.ckpt."""
    import torch

    from vsigd.cli import main

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        rc = main(["fit", "--config", str(STAGE_CONFIGS / config), f"--run_dir={run_dir}",
                   *overrides])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0, f"fitting {config} failed"
    return run_dir / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="session")
def tiny_shape_vae_ckpt(tiny_dataset, tmp_path_factory) -> Path:
    """A ShapeVAE checkpoint (tests/configs/shape_vae_tiny.yaml) fitted on tiny_dataset."""
    return _fit_tiny("shape_vae_tiny.yaml", tmp_path_factory.mktemp("shape_vae") / "run",
                     f"--data.init_args.root={tiny_dataset}", "--trainer.callbacks=null")


@pytest.fixture(scope="session")
def tiny_grasp_ebm_ckpt(tiny_dataset, tiny_shape_vae_ckpt, tmp_path_factory) -> Path:
    """A GraspEBM checkpoint (tests/configs/grasp_ebm_tiny.yaml) on the tiny ShapeVAE."""
    return _fit_tiny("grasp_ebm_tiny.yaml", tmp_path_factory.mktemp("grasp_ebm") / "run",
                     f"--data.init_args.root={tiny_dataset}",
                     f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}")


@pytest.fixture(scope="session")
def tiny_gripper_sdf_ckpt(tmp_path_factory) -> Path:
    """A GripperSDF checkpoint (tests/configs/gripper_sdf_tiny.yaml): ~300 steps."""
    return _fit_tiny("gripper_sdf_tiny.yaml", tmp_path_factory.mktemp("gripper_sdf") / "run")


@pytest.fixture(scope="session")
def tiny_grasp_critic_ckpt(tiny_dataset, tiny_shape_vae_ckpt, tmp_path_factory) -> Path:
    """A GraspCritic checkpoint (tests/configs/grasp_critic_tiny.yaml) on the tiny ShapeVAE."""
    return _fit_tiny("grasp_critic_tiny.yaml", tmp_path_factory.mktemp("grasp_critic") / "run",
                     f"--data.init_args.root={tiny_dataset}",
                     f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}")
