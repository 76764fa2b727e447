#!/usr/bin/env bash
# The merge of a campaign's shards: runs after every task of the array has
# ended (afterany, so that a failed shard is reported rather than the merge
# never running) and writes $CAMPAIGN_DIR/summary.json, or the names of the
# missing or incomplete shards to its log and fails.
#SBATCH --job-name=aar-mc-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
: "${AAR_HIL:?path of the aar-hil binary}"
: "${CAMPAIGN_DIR:?folder for the shard files}"
shopt -s nullglob
files=("$CAMPAIGN_DIR"/shard-*.jsonl)
if [ ${#files[@]} -eq 0 ]; then
  echo "error: no shard files in $CAMPAIGN_DIR: every shard failed" >&2
  exit 2
fi
"$AAR_HIL" montecarlo merge "${files[@]}" > "$CAMPAIGN_DIR/summary.json.part"
mv "$CAMPAIGN_DIR/summary.json.part" "$CAMPAIGN_DIR/summary.json"
cat "$CAMPAIGN_DIR/summary.json"
