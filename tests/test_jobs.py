"""The SLURM scripts in jobs/: their #SBATCH headers parse, and the commands they call run (in
their DRY_RUN mode, which checks inputs and configs and does no work) from a plain shell."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
JOBS = sorted((REPO / "jobs").glob("*.sbatch"))


def sbatch_options(path: Path) -> dict:
    """{option: value} of a script's ``#SBATCH --option[=value]`` lines."""
    options = {}
    for line in path.read_text().splitlines():
        m = re.match(r"#SBATCH\s+--([\w-]+)(?:[=\s]+(\S+))?\s*$", line)
        if m:
            options[m.group(1)] = m.group(2)
    return options


def run_job(name: str, *args: str, **env: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "DRY_RUN": "1", "PYTHON": sys.executable, "SRUN": "",
                   "SLURM_SUBMIT_DIR": str(REPO), **env}
    return subprocess.run(["bash", str(REPO / "jobs" / name), *args], cwd=REPO,
                          env=environment, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("path", JOBS, ids=lambda p: p.name)
def test_scripts_parse_and_declare_their_resources(path):
    assert subprocess.run(["bash", "-n", str(path)], capture_output=True).returncode == 0
    options = sbatch_options(path)
    assert {"job-name", "time", "output"} <= set(options), options
    assert re.fullmatch(r"(\d+-)?\d{1,2}:\d{2}:\d{2}", options["time"])
    assert path.read_text().startswith("#!/bin/bash\n")


def test_training_job_requeues_and_resumes_through_lightning():
    options = sbatch_options(REPO / "jobs" / "train.sbatch")
    assert options["signal"] == "SIGUSR1@120" and "requeue" in options
    # one task per GPU: Lightning's SLURM environment needs ntasks-per-node == devices
    assert options["ntasks-per-node"] == options["gres"].split(":")[-1]


def test_training_job_resolves_a_ddp_config(tmp_path):
    out = run_job("train.sbatch", "configs/shape_vae.yaml", RUN_DIR=str(tmp_path / "run"),
                  SLURM_NNODES="2", SLURM_NTASKS_PER_NODE="4")
    assert out.returncode == 0, out.stderr
    config = out.stdout
    for expected in ("strategy: ddp", "num_nodes: 2", "precision: 16-mixed",
                     f"run_dir: {tmp_path / 'run'}"):
        assert expected in config, expected
    assert re.search(r"devices: '?4'?\n", config)  # Lightning reads "4" as 4 devices
    assert not (tmp_path / "run").exists()  # a dry run trains nothing


@pytest.mark.parametrize(("config", "precision"), [
    ("configs/grasp_ebm.yaml", "32-true"),  # a double backward through the Lie maps
    ("configs/shape_vae.yaml", "16-mixed"),
    ("configs/gripper_sdf.yaml", "32-true"),
])
def test_training_job_picks_each_stages_precision(config, precision, tmp_path):
    """The precision each stage is right in (jobs/train.sbatch's header gives the reasons)."""
    out = run_job("train.sbatch", config, RUN_DIR=str(tmp_path / "run"))
    assert out.returncode == 0, out.stderr
    assert f"precision: {precision}\n" in out.stdout  # PRECISION=... would override it


def test_training_job_names_a_config_typo(tmp_path):
    # not a dry run (--print_config skips the checks): the typo stops it before any training
    out = run_job("train.sbatch", "configs/shape_vae.yaml", "trainer.max_epohcs=3",
                  RUN_DIR=str(tmp_path / "run"), DRY_RUN="", ACCELERATOR="cpu",
                  PRECISION="32-true", STRATEGY="auto")
    assert out.returncode != 0 and "max_epohcs" in out.stderr


def test_data_job_resolves_its_slice(acronym_root, tmp_path):
    out = run_job("build_data.sbatch", OUT=str(tmp_path / "acronym"), ROOT=str(acronym_root),
                  SLURM_ARRAY_TASK_ID="1", SLURM_ARRAY_TASK_COUNT="4")
    assert out.returncode == 0, out.stderr
    assert f"root: {acronym_root}" in out.stdout
    assert not (tmp_path / "acronym").exists()
    missing = run_job("build_data.sbatch", OUT=str(tmp_path / "x"), ROOT=str(acronym_root))
    assert missing.returncode != 0 and "--array" in missing.stderr


def test_evaluation_job_checks_its_inputs(tiny_grasp_ebm_ckpt, tiny_dataset, tmp_path):
    out = run_job("evaluate.sbatch", str(tiny_grasp_ebm_ckpt), str(tiny_dataset),
                  str(tmp_path / "report"), "--num-points", "128,1024", DEVICE="cpu")
    assert out.returncode == 0, out.stderr
    assert "would evaluate" in out.stdout and "128 points" in out.stdout
    bad = run_job("evaluate.sbatch", str(tmp_path / "none.ckpt"), str(tiny_dataset),
                  str(tmp_path / "report"), DEVICE="cpu")
    assert bad.returncode != 0 and "none.ckpt" in bad.stderr
