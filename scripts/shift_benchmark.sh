#!/usr/bin/env bash
# `make shift-benchmark`: offline max-ent against max-ent with the online update (weights carried
# across the scenes, one session) on a shifted scene distribution and in distribution, same
# scenes and the same action budget for both; weights trained on the default distribution (the
# study's docs/results/weights_maxent.json unless WEIGHTS is set). Copies each study's report,
# summary, table and plots to docs/results/shift/<shift>/.
set -euo pipefail
OUT=${1:-out/shift}
SHIFT=${SHIFT:-camera_high}
EPISODES=${EPISODES:-75}
WEIGHTS=${WEIGHTS:-docs/results/weights_maxent.json}
BIN=${INTERSEG:-.venv/bin/python -m interseg_cli.cli}
run() {  # $1 = shift name
  $BIN evaluate --episodes "$EPISODES" --policies maxent,maxent-fg --carry-weights \
    --shift "$1" --weights "$WEIGHTS" --objects 3-8 --max-actions 8 --seed 0 --jobs 2 \
    --out "$OUT/$1"
  mkdir -p "docs/results/shift/$1"
  cp "$OUT/$1"/report.md "$OUT/$1"/summary.json "$OUT/$1"/results.parquet "$OUT/$1"/*.png \
    "$OUT/$1"/episodes/maxent-fg/session.json "docs/results/shift/$1/"
}
run "$SHIFT" &
shifted=$!
run none &
indist=$!
wait "$shifted" "$indist"
echo "shift-benchmark: docs/results/shift/{$SHIFT,none}/report.md"
