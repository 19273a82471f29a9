#!/usr/bin/env bash
# `make shift-benchmark`: an offline policy against the same policy with the online update
# (weights carried across the scenes, one session) on a shifted scene distribution and in
# distribution, same scenes and the same action budget for both. Copies each study's report,
# summary, table, plots and session to docs/results/shift/<name>/.
#
# SUITE=maxent (default): the paper's policy, maxent vs maxent-fg, weights trained on the default
#   distribution (the study's docs/results/weights_maxent.json unless WEIGHTS is set), on SHIFT
#   (default camera_high) and on `none`.
# SUITE=ranker: the candidate ranker, ranker-cand vs ranker-cand-fg (the online residual on the
#   ranker's score; estimator and return reading from ONLINE). The held-out family shift: DAgger
#   on the training families (box, cylinder, capsule, ellipsoid), tests on compound and mesh
#   objects; in distribution: the same ranker on scenes of its training families; reference: the
#   ranker trained on every family (docs/results/ranker_candidates.json) on the held-out scenes.
set -euo pipefail
OUT=${1:-out/shift}
SUITE=${SUITE:-maxent}
SHIFT=${SHIFT:-camera_high}
EPISODES=${EPISODES:-75}
WEIGHTS=${WEIGHTS:-docs/results/weights_maxent.json}
ONLINE=${ONLINE:---set online.estimator=outcome --set online.return_reading=separation}
BIN=${INTERSEG:-.venv/bin/python -m interseg_cli.cli}
COMMON=(--episodes "$EPISODES" --objects 3-8 --max-actions 8 --seed 0)

keep() {  # $1 = study folder, $2 = name under docs/results/shift
  mkdir -p "docs/results/shift/$2"
  cp "$1"/report.md "$1"/summary.json "$1"/results.parquet "$1"/*.png "docs/results/shift/$2/"
  for s in "$1"/episodes/*/session.json; do
    [ -e "$s" ] && cp "$s" "docs/results/shift/$2/session_$(basename "$(dirname "$s")").json"
  done
  return 0
}

if [ "$SUITE" = maxent ]; then
  run() {  # $1 = shift name
    $BIN evaluate "${COMMON[@]}" --policies maxent,maxent-fg --carry-weights \
      --shift "$1" --weights "$WEIGHTS" --jobs 2 --out "$OUT/$1"
    keep "$OUT/$1" "$1"
  }
  run "$SHIFT" &
  shifted=$!
  run none &
  indist=$!
  wait "$shifted" "$indist"
  echo "shift-benchmark: docs/results/shift/{$SHIFT,none}/report.md"
elif [ "$SUITE" = ranker ]; then
  # shellcheck disable=SC2086  # ONLINE is a list of options
  $BIN evaluate "${COMMON[@]}" --policies ranker-cand,ranker-cand-fg --carry-weights \
    --shift held_out_family $ONLINE --jobs 2 --out "$OUT/held_out_family_ranker"
  ranker="$OUT/held_out_family_ranker/train/dagger/ranker_candidates.json"
  # shellcheck disable=SC2086
  $BIN evaluate "${COMMON[@]}" --policies ranker-cand,ranker-cand-fg --carry-weights \
    --candidate-ranker "$ranker" --set 'sim.families=["box","cylinder","capsule","ellipsoid"]' \
    $ONLINE --jobs 1 --out "$OUT/training_families_ranker" &
  indist=$!
  $BIN evaluate "${COMMON[@]}" --policies ranker-cand --shift held_out_family \
    --candidate-ranker docs/results/ranker_candidates.json --jobs 1 \
    --out "$OUT/held_out_family_every_family_ranker" &
  reference=$!
  wait "$indist" "$reference"
  keep "$OUT/held_out_family_ranker" held_out_family_ranker
  cp "$ranker" docs/results/shift/held_out_family_ranker/ranker_candidates.json
  keep "$OUT/training_families_ranker" training_families_ranker
  keep "$OUT/held_out_family_every_family_ranker" held_out_family_every_family_ranker
  echo "shift-benchmark: docs/results/shift/{held_out_family_ranker,training_families_ranker,held_out_family_every_family_ranker}/report.md"
else
  echo "shift-benchmark: SUITE=$SUITE: choose maxent or ranker" >&2
  exit 2
fi
