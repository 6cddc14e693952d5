#!/usr/bin/env bash
# Copies what `stride report` reads of a grid into a results folder, small enough to commit:
# grid.json, and per finished cell its summary.json, config.toml, eval.json, eval-random.json
# and (steered grids) eval-steer.json, and its metrics.csv as metrics.csv.gz with the learning
# columns only (no timings; a steered run's heading_error_deg and a dataset's per-clip columns
# too). Checkpoints stay behind.
# `stride report DEST` then reports from DEST alone.
#
#   scripts/archive-grid.sh GRID DEST
set -euo pipefail
if [ $# -ne 2 ] || [ ! -f "$1/grid.json" ]; then
  echo "usage: $0 GRID DEST (GRID: a folder stride ablate made, with grid.json)" >&2
  exit 2
fi
src="$1"
dest="$2"
mkdir -p "$dest"
cp "$src/grid.json" "$dest/grid.json"
columns="iteration,samples,alpha,alpha_raw,task_reward,disc_reward,reward,episode_length,episodes,falls,task_ema,style_ema,disc_loss,disc_accuracy,disc_logit_reference,disc_logit_policy,pose_error,heading_error_deg"
archived=0
for cell in "$src"/*/; do
  cell="${cell%/}"
  name="$(basename "$cell")"
  [ -f "$cell/summary.json" ] && [ -f "$cell/metrics.csv" ] || continue
  grep -q '"complete": true' "$cell/summary.json" || continue
  mkdir -p "$dest/$name"
  for file in summary.json config.toml eval.json eval-random.json eval-steer.json; do
    [ -f "$cell/$file" ] && cp "$cell/$file" "$dest/$name/$file"
  done
  python3 - "$cell/metrics.csv" "$columns" <<'EOF' | gzip -9 -n > "$dest/$name/.metrics.csv.gz.tmp"
import csv, sys
rows = csv.reader(open(sys.argv[1], newline=""))
header = next(rows)
wanted = sys.argv[2].split(",")
# A dataset's columns split by clip: NAME of steps_NAME, then each learning column _NAME.
clips = [h[len("steps_"):] for h in header if h.startswith("steps_")]
per_clip = ["steps", "falls", "episodes", "episode_length", "pose_error", "heading_error_deg"]
wanted += [f"{c}_{clip}" for clip in clips for c in per_clip]
keep = [header.index(c) for c in wanted if c in header]
out = csv.writer(sys.stdout, lineterminator="\n")
out.writerow([header[i] for i in keep])
for row in rows:
    out.writerow([row[i] for i in keep])
EOF
  mv "$dest/$name/.metrics.csv.gz.tmp" "$dest/$name/metrics.csv.gz"
  archived=$((archived + 1))
done
echo "archived $archived finished cells of $src into $dest"
