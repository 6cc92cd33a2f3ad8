#!/bin/bash
# Train one stage on a SLURM cluster: one task per GPU, DDP across nodes, and a requeue on
# SIGUSR1 that resumes from the run's own checkpoint.
#
#   sbatch jobs/train.sbatch configs/shape_vae.yaml [key=value ...]
#   sbatch --nodes=2 jobs/train.sbatch configs/grasp_ebm.yaml model.init_args.shape_ckpt=...
#
# Lightning's SLURM environment catches SIGUSR1 (sent 120 s before the time limit, below),
# saves a checkpoint and requeues the job; the requeued job runs the same command with the
# same run_dir and carries on from it. RUN_DIR defaults to runs/<config name>.
#
# Precision per stage, chosen from the config's task (PRECISION=... overrides it):
#   GraspEBM   32-true   its DSM loss trains a score that is itself an autograd gradient
#                        (a double backward through the energy network and the Lie maps) at
#                        noise levels down to 1.25 mm; the Lie maps keep float32 under autocast
#                        (vsigd.diffusion.lie), but the network's query points would still be
#                        rounded; a bf16-mixed run of make acronym's schedule on a CPU matched
#                        the float32 run's validation DSM loss within 0.2% throughout and ran
#                        1.3x faster, its validation SR paired -2.2 .. +0.7 points (docs/
#                        benchmarks.md, "Processes, threads and precision"): not adopted yet
#   ShapeVAE   16-mixed  one backward pass; fp16 rather than bf16 because the SIREN decoder's
#                        first layer multiplies its input by 30 (bf16 keeps 3 fewer mantissa
#                        bits); the grad scaler covers fp16's range
#   GripperSDF 32-true   a 64-wide SIREN gains nothing from half precision, and its Eikonal
#                        term is a double backward towards a sub-millimetre target
#   other tasks 32-true  (the grasp critic): full precision until a run says otherwise
#SBATCH --job-name=vsigd-train
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=4
#SBATCH --gres=gpu:4
#SBATCH --cpus-per-task=8
#SBATCH --mem=64G
#SBATCH --time=24:00:00
#SBATCH --signal=SIGUSR1@120
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=logs/%x-%j.out
set -euo pipefail
CONFIG=${1:?usage: sbatch jobs/train.sbatch CONFIG [key=value ...]}
shift
RUN_DIR=${RUN_DIR:-runs/$(basename "$CONFIG" .yaml)}
NODES=${SLURM_NNODES:-1}
GPUS=${SLURM_NTASKS_PER_NODE:-1}
PYTHON=${PYTHON:-python}
case "$(grep -o -m 1 'class_path: *vsigd\.tasks\.[a-z_]*' "$CONFIG" || true)" in
    *vsigd.tasks.shape_vae) STAGE_PRECISION=16-mixed ;;
    *) STAGE_PRECISION=32-true ;;  # GraspEBM, GripperSDF, and any other task
esac
mkdir -p logs
# DRY_RUN=1 prints the resolved config instead of training (used by the tests).
${SRUN-srun} "$PYTHON" -m vsigd fit --config "$CONFIG" "run_dir=$RUN_DIR" \
    "trainer.accelerator=${ACCELERATOR:-gpu}" "trainer.devices=$GPUS" \
    "trainer.num_nodes=$NODES" "trainer.strategy=${STRATEGY:-ddp}" \
    "trainer.precision=${PRECISION:-$STAGE_PRECISION}" "$@" ${DRY_RUN:+--print_config}
