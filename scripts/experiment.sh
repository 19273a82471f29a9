#!/usr/bin/env bash
# `make experiment`: the full study (>= 1,500 interactions over the policies), then copy its
# report, summary, table and plots to docs/results/ (the per-episode files stay in $OUT).
# Env: EPISODES (75), TRAIN_EPISODES (30), CANDIDATE_WEIGHTS and CANDIDATE_RANKER (maxent-cand
# weights and ranker-cand ranker from `interseg demonstrate`; default: DAgger rounds inside the
# study, DAGGER_ROUNDS x DAGGER_EPISODES driven by DAGGER_LEARNER: ranker, default, or maxent),
# STUDY_SET (space-separated TABLE.KEY=VALUE overrides, e.g. features.colour_camera=xtion).
set -euo pipefail
OUT=${1:-out/experiment}
EPISODES=${EPISODES:-75}
TRAIN_EPISODES=${TRAIN_EPISODES:-30}
BIN=${INTERSEG:-.venv/bin/interseg}
EXTRA=()
if [[ -n "${CANDIDATE_WEIGHTS:-}" ]]; then
  EXTRA+=(--candidate-weights "$CANDIDATE_WEIGHTS" --candidate-ranker "${CANDIDATE_RANKER:?CANDIDATE_RANKER too}")
else
  EXTRA+=(--dagger-rounds "${DAGGER_ROUNDS:-4}" --dagger-episodes "${DAGGER_EPISODES:-40}" --dagger-learner "${DAGGER_LEARNER:-ranker}")
fi
for kv in ${STUDY_SET:-}; do EXTRA+=(--set "$kv"); done
"$BIN" evaluate --episodes "$EPISODES" \
  --policies static,random,heuristic,svm,maxent,maxent-fg,maxent-cand,ranker-cand \
  --objects 3-8 --max-actions 8 --seed 0 --train-episodes "$TRAIN_EPISODES" --jobs 2 --out "$OUT" \
  "${EXTRA[@]}"
mkdir -p docs/results
cp "$OUT"/report.md "$OUT"/summary.json "$OUT"/results.parquet "$OUT"/*.png docs/results/
cp "$OUT"/train/weights_maxent.json "$OUT"/train/weights_svm.json docs/results/
if [[ -n "${CANDIDATE_WEIGHTS:-}" ]]; then
  cp "$CANDIDATE_WEIGHTS" docs/results/weights_candidates.json
  cp "$CANDIDATE_RANKER" docs/results/ranker_candidates.json
else
  cp "$OUT"/train/dagger/weights_candidates.json "$OUT"/train/dagger/ranker_candidates.json docs/results/
fi
echo "experiment: docs/results/report.md"
