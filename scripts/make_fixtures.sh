#!/usr/bin/env bash
# `make fixtures`: regenerate the committed simulator recordings in $1 (default fixtures/bags),
# deterministically (same seeds -> byte-identical files). Budget: all together < 25 MB.
#   sim_3obj_full.mcap    3 objects, expert, 10 Hz frames during motion, PointCloud2 + Bumblebee2
#   sim_6obj_motion.mcap  6-7 objects, expert, 10 Hz frames during motion (tracking)
#   sim_labels_expert.mcap  many expert actions, settled views only (labels for learning)
#   sim_labels_random.mcap  random actions, settled views only (the other label class)
#   sim_ros1.bag          a short random episode written as ROS1 (reader coverage)
set -euo pipefail
OUT=${1:-fixtures/bags}
BIN=${INTERSEG:-.venv/bin/interseg}
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT"
rm -f "$OUT"/sim_*.mcap "$OUT"/sim_*.bag "$OUT"/sim_*.json
run() { echo "+ drive-robot $*"; $BIN drive-robot --robot sim "$@"; }
run --policy expert --episodes 1 --seed 11 --objects 3-3 --max-actions 1 --cloud \
  --record "$OUT/sim_3obj_full.mcap" --report "$OUT/sim_3obj_full.json"
run --policy expert --episodes 1 --seed 12 --objects 6-7 --max-actions 2 --no-bumblebee \
  --record "$OUT/sim_6obj_motion.mcap" --report "$OUT/sim_6obj_motion.json"
run --policy expert --episodes 7 --seed 13 --objects 5-8 --max-actions 8 --no-bumblebee \
  --no-motion-frames --record "$OUT/sim_labels_expert.mcap" --report "$OUT/sim_labels_expert.json"
run --policy random --episodes 4 --seed 14 --objects 4-6 --max-actions 5 --no-bumblebee \
  --no-motion-frames --record "$OUT/sim_labels_random.mcap" --report "$OUT/sim_labels_random.json"
run --policy random --episodes 1 --seed 17 --objects 3-3 --max-actions 1 --no-bumblebee \
  --no-motion-frames --compression lz4 --record "$OUT/sim_ros1.bag" --report "$OUT/sim_ros1.json"
du -ch "$OUT"/sim_* | tail -n 1
