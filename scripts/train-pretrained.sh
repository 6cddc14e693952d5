#!/usr/bin/env bash
# Trains the policies shipped in assets/policies and exports them there: walk, jog and run,
# the default configuration for 1.6M, 6M and 6M samples (the budgets they were trained with;
# jog's default is 2M since), seed 0, one thread a run (jog and
# run side by side, then walk), then `stride eval` of each from the clip's start and from
# random phases for the model card (assets/policies/README.md, written by hand from the
# printed figures). Resumable: run it again and finished runs are kept, stopped ones resumed.
#
#   scripts/train-pretrained.sh [RUNS_DIR]     (default runs/pretrained)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
runs="${1:-runs/pretrained}"
cargo build --release --quiet --manifest-path "$root/Cargo.toml"
stride="$root/target/release/stride"
mkdir -p "$runs"
train() {
  local dir="$runs/$1" samples="$2"
  if [ -f "$dir/summary.json" ] && grep -q '"complete": true' "$dir/summary.json"; then
    return
  elif [ -f "$dir/checkpoint.ckpt" ]; then
    "$stride" train --resume "$dir" --quiet
  else
    "$stride" train --motion "$1" --samples "$samples" --seed 0 --threads 1 --quiet --out "$dir"
  fi
}
train jog 6000000 > "$runs/jog.log" 2>&1 &
jog=$!
train run 6000000 > "$runs/run.log" 2>&1 &
run=$!
wait "$jog"
wait "$run"
train walk 1600000 > "$runs/walk.log" 2>&1
for motion in walk jog run; do
  "$stride" export "$runs/$motion" --out "$root/assets/policies/$motion.onnx"
  echo "== $motion"
  "$stride" eval --policy "$root/assets/policies/$motion.onnx" --episodes 10
  "$stride" eval --policy "$root/assets/policies/$motion.onnx" --episodes 20 --phase random
  rm -f "$root/assets/policies/$motion"-*.json "$root/assets/policies/$motion"-*.csv
done
