#!/usr/bin/env bash
# `make train`: fixtures -> extract-features -> label --from-ground-truth -> train-maxent (the
# paper's max-degree-vertex weights, $OUT/weights.json), then DAgger rounds of counterfactual
# demonstrations -> the candidate-space weights ($OUT/dagger/weights_candidates.json) and the
# candidate ranker ($OUT/dagger/ranker_candidates.json).
# Outputs under $1 (default out/train).
# Env: INTERSEG (the CLI), FIXTURES (recordings folder), CV (K-fold CV for lambda; default 0 = config lambda),
#      DAGGER_ROUNDS (4), DAGGER_EPISODES (40 per round), DAGGER_LEARNER (ranker: the policy that
#      drives rounds 1..; or maxent), JOBS (2).
set -euo pipefail
OUT=${1:-out/train}
BIN=${INTERSEG:-.venv/bin/interseg}
FIX=${FIXTURES:-fixtures/bags}
CV=${CV:-0}   # 0: [learning] lam; on ~70 demonstrations CV picks a lambda that zeroes every weight
mkdir -p "$OUT"
shopt -s nullglob
recordings() { RECS=("$FIX"/*.mcap "$FIX"/*.bag); for d in "$FIX"/*/; do
  [[ -f "$d/metadata.yaml" ]] && RECS+=("${d%/}"); done; }
recordings
if (( ${#RECS[@]} == 0 )); then
  echo "== 0/3 no recordings in $FIX: making the fixtures"
  bash scripts/make_fixtures.sh "$FIX"
  recordings
fi
echo "== 1/4 features of ${#RECS[@]} recording(s)"
"$BIN" extract-features "${RECS[@]}" --out "$OUT/features.parquet" --jobs 2
echo "== 2/4 labels from ground truth"
"$BIN" label "$OUT/features.parquet" --out "$OUT/labeled.parquet" --from-ground-truth --overwrite
echo "== 3/4 max-ent weights"
if (( CV > 0 )); then
  "$BIN" train-maxent "$OUT/labeled.parquet" --out "$OUT/weights.json" --cv "$CV" --seed 0
else
  "$BIN" train-maxent "$OUT/labeled.parquet" --out "$OUT/weights.json" --seed 0
fi
echo "== 4/4 counterfactual demonstrations, ${DAGGER_ROUNDS:-4} DAgger rounds"
"$BIN" demonstrate --out "$OUT/dagger" --rounds "${DAGGER_ROUNDS:-4}" \
  --episodes "${DAGGER_EPISODES:-40}" --learner "${DAGGER_LEARNER:-ranker}" --jobs "${JOBS:-2}" --seed 0
echo "train: wrote $OUT/weights.json, $OUT/dagger/weights_candidates.json and $OUT/dagger/ranker_candidates.json"
