#!/usr/bin/env bash
# One shard of a Monte Carlo campaign, as a task of a Slurm job array:
# task K of an array of N runs `aar-hil montecarlo --shard K/N` and writes
# $CAMPAIGN_DIR/shard-K.jsonl. Submitted by slurm/campaign.sh, which sets
# the variables below in the job's environment.
#SBATCH --job-name=aar-mc-shard
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
: "${AAR_HIL:?path of the aar-hil binary}"
: "${CAMPAIGN_DIR:?folder for the shard files}"
: "${MC_RUNS:?runs of the whole campaign}"
: "${MC_TURBULENCE:?light, moderate or severe}"
: "${MC_SEED:?campaign seed}"
: "${MC_CONFIG:?config file}"
k="${SLURM_ARRAY_TASK_ID:?not a task of a job array}"
n="${SLURM_ARRAY_TASK_COUNT:?not a task of a job array}"
# One core per task: rayon would otherwise start a thread per core of the node.
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
exec "$AAR_HIL" montecarlo --config "$MC_CONFIG" --runs "$MC_RUNS" \
    --turbulence "$MC_TURBULENCE" --seed "$MC_SEED" --shard "$k/$n" \
    --vision "${MC_VISION:-model}" --scene "${MC_SCENE:-clean}" \
    --jsonl "$CAMPAIGN_DIR/shard-$k.jsonl" --csv "$CAMPAIGN_DIR/shard-$k.csv"
