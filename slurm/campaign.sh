#!/usr/bin/env bash
# A Monte Carlo campaign on Slurm: an array job of N shards and a merge job
# that depends on it. Prints the two job ids; with --wait returns when the
# merge has ended, with its exit status, and prints the summary.
#
#   slurm/campaign.sh --shards 8 --runs 10000 --turbulence moderate --seed 0 \
#       --out /shared/campaigns/mod-0 [--config config/sim.toml] [--aar-hil PATH] [--wait] \
#       [--vision model|pipeline] [--scene clean|distractors]
#
# --vision pipeline puts the synthetic camera and the vision pipeline in the
# loop (each run then costs seconds instead of milliseconds: the campaigns
# that need more than one machine).
#
# The output folder must be visible from every node (shared storage): the
# shards write shard-K.jsonl and shard-K.csv into it, the merge summary.json,
# and Slurm the logs slurm-shard-K.out and slurm-merge.out.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
shards="" runs="" turbulence="" seed=0 out="" config="$here/../config/sim.toml" wait=""
vision=model scene=clean
aar_hil="$(command -v aar-hil || true)"
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --turbulence) turbulence="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --aar-hil) aar_hil="$2"; shift 2 ;;
    --wait) wait=1; shift ;;
    --vision) vision="$2"; shift 2 ;;
    --scene) scene="$2"; shift 2 ;;
    *) echo "error: unknown argument $1 (see the head of $0)" >&2; exit 2 ;;
  esac
done
for v in shards runs turbulence out; do
  if [ -z "${!v}" ]; then echo "error: --$v is required" >&2; exit 2; fi
done
if ! [[ "$shards" =~ ^[1-9][0-9]*$ ]]; then echo "error: --shards $shards: must be a whole number >= 1" >&2; exit 2; fi
if [ -z "$aar_hil" ] || [ ! -x "$aar_hil" ]; then
  echo "error: no aar-hil binary (install it, or give --aar-hil PATH)" >&2; exit 2
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
export AAR_HIL="$(cd "$(dirname "$aar_hil")" && pwd)/$(basename "$aar_hil")"
export CAMPAIGN_DIR="$out" MC_RUNS="$runs" MC_TURBULENCE="$turbulence" MC_SEED="$seed"
export MC_VISION="$vision" MC_SCENE="$scene"
export MC_CONFIG="$(cd "$(dirname "$config")" && pwd)/$(basename "$config")"
array=$(sbatch --parsable --array="0-$((shards - 1))" --output="$out/slurm-shard-%a.out" \
  "$here/montecarlo-shard.sbatch")
array="${array%%;*}"
merge=$(sbatch --parsable --dependency="afterany:$array" --output="$out/slurm-merge.out" \
  ${wait:+--wait} "$here/montecarlo-merge.sbatch") || status=$?
merge="${merge%%;*}"
echo "shards: job $array (array 0-$((shards - 1))); merge: job $merge" >&2
if [ -n "$wait" ]; then
  if [ "${status:-0}" -ne 0 ]; then
    echo "error: the merge failed (status ${status}); $out/slurm-merge.out says why:" >&2
    cat "$out/slurm-merge.out" >&2 || true
    exit "${status}"
  fi
  cat "$out/summary.json"
fi
