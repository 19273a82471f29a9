#!/usr/bin/env bash
# `make demo`: the whole job end to end on the simulator, in a few minutes:
# expert demonstrations -> features -> labels -> max-ent weights -> drive-robot --policy maxent
# with a Rerun log and a JSON report. Outputs under $1 (default out/demo).
set -euo pipefail
OUT=${1:-out/demo}
BIN=${INTERSEG:-.venv/bin/interseg}
mkdir -p "$OUT"
echo "== 1/6 demonstrations: expert policy on the simulated robot"
$BIN drive-robot --robot sim --policy expert --episodes 3 --seed 100 --objects 3-5 \
  --max-actions 6 --record-dir "$OUT/demos" --report "$OUT/demos/report.json"
echo "== 2/6 inspect one recording"
$BIN inspect "$(ls "$OUT"/demos/*.mcap | head -n 1)"
echo "== 3/6 features"
$BIN extract-features "$OUT"/demos/*.mcap fixtures/bags/*.mcap --out "$OUT/features.parquet" --jobs 2
echo "== 4/6 labels from ground truth"
$BIN label "$OUT/features.parquet" --out "$OUT/labeled.parquet" --from-ground-truth --overwrite
echo "== 5/6 max-ent weights"
$BIN train-maxent "$OUT/labeled.parquet" --out "$OUT/weights.json"
echo "== 6/6 online loop on a new scene with feature-gradient adaptation"
$BIN drive-robot --robot sim --policy maxent --weights "$OUT/weights.json" --episodes 1 \
  --seed 9001 --objects 4-6 --max-actions 8 --record "$OUT/online.mcap" \
  --rrd "$OUT/online.rrd" --report "$OUT/online_report.json"
.venv/bin/python - "$OUT/online_report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))["episodes"][0]
seg = r.get("segmentation") or {}
b, a = seg.get("before") or {}, seg.get("after") or {}
print(f"online loop: {r['n_actions']} action(s), stopped because {r['stopped_because']}")
for k in ("overlap_f", "boundary_f", "f75", "singulated"):
    print(f"  {k:10s} before {b.get(k, float('nan')):.3f}  after {a.get(k, float('nan')):.3f}")
PY
echo "demo: wrote $OUT/online_report.json and $OUT/online.rrd (open with: .venv/bin/rerun $OUT/online.rrd)"
