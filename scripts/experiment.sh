#!/usr/bin/env bash
# `make experiment`: the full study (>= 1,500 interactions over the policies), then copy its
# report, summary, table and plots to docs/results/ (the per-episode files stay in $OUT).
set -euo pipefail
OUT=${1:-out/experiment}
EPISODES=${EPISODES:-75}
TRAIN_EPISODES=${TRAIN_EPISODES:-30}
BIN=${INTERSEG:-.venv/bin/interseg}
"$BIN" evaluate --episodes "$EPISODES" --policies static,random,heuristic,svm,maxent,maxent-fg \
  --objects 3-8 --max-actions 8 --seed 0 --train-episodes "$TRAIN_EPISODES" --jobs 2 --out "$OUT"
mkdir -p docs/results
cp "$OUT"/report.md "$OUT"/summary.json "$OUT"/results.parquet "$OUT"/*.png docs/results/
cp "$OUT"/train/weights_maxent.json "$OUT"/train/weights_svm.json docs/results/
echo "experiment: docs/results/report.md"
