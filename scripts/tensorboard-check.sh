#!/usr/bin/env bash
# Checks a run's TensorBoard event files with TensorBoard itself: trains a short jog run (or
# takes RUN_DIR), starts `tensorboard --logdir` on it, and reads back over TensorBoard's HTTP
# API that every metrics.csv column is a scalar with the file's values at its samples, and
# that the configuration is there as text. TensorBoard is installed from PyPI into a virtual
# environment under ~/.cache/stride/tensorboard-venv on the first run. Outside CI: it needs
# PyPI and a free port.
#
#   scripts/tensorboard-check.sh [RUN_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="${STRIDE_TENSORBOARD_VENV:-$HOME/.cache/stride/tensorboard-venv}"
if [ ! -x "$venv/bin/tensorboard" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet tensorboard
fi
if [ $# -ge 1 ]; then
  run="$1"
else
  run="$(mktemp -d)/jog"
  cargo build --release --quiet --manifest-path "$root/Cargo.toml"
  "$root/target/release/stride" train --motion jog --config "$root/configs/quick.toml" \
    --iterations 6 --threads 1 --quiet --out "$run" > /dev/null
fi
[ -d "$run/tb" ] || { echo "$run has no tb/ folder of event files" >&2; exit 2; }
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$venv/bin/tensorboard" --logdir "$run" --host 127.0.0.1 --port "$port" > "$run/.tensorboard.log" 2>&1 &
server=$!
trap 'kill $server 2> /dev/null || true' EXIT
"$venv/bin/python" - "$run" "$port" <<'EOF'
import csv, json, math, sys, time, urllib.parse, urllib.request

run, port = sys.argv[1], sys.argv[2]
base = f"http://127.0.0.1:{port}"

def get(path, **query):
    url = base + path + ("?" + urllib.parse.urlencode(query) if query else "")
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.load(response)

for _ in range(120):
    try:
        if "tb" in get("/data/runs"):
            break
    except OSError:
        pass
    time.sleep(0.5)
else:
    sys.exit("TensorBoard did not list the run's tb/ folder")

groups = ("reward", "loss", "balancer", "ppo", "disc", "episode", "eval", "time")
tags = get("/data/plugin/scalars/tags")["tb"]
rows = list(csv.DictReader(open(f"{run}/metrics.csv", newline="")))
columns = [c for c in rows[0] if c != "samples"]
checked = 0
for column in columns:
    tag = next((t for t in tags if t.split("/", 1)[1] == column), None)
    if tag is None:
        sys.exit(f"no scalar for the metrics.csv column {column}")
    if tag.split("/", 1)[0] not in groups:
        sys.exit(f"{tag}: not in one of the groups {groups}")
    points = get("/data/plugin/scalars/scalars", run="tb", tag=tag)
    if [p[1] for p in points] != [int(r["samples"]) for r in rows]:
        sys.exit(f"{tag}: steps {[p[1] for p in points]} are not metrics.csv's samples")
    for point, row in zip(points, rows):
        want, got = float(row[column]), float(point[2])
        if math.isnan(want) and got != got:
            continue
        if abs(got - want) > 1e-6 * max(1.0, abs(want)):
            sys.exit(f"{tag} at {point[1]}: TensorBoard has {got}, metrics.csv {want}")
    checked += 1
texts = get("/data/plugin/text/text", run="tb", tag="config")
if not texts or "[train]" not in texts[-1]["text"]:
    sys.exit("the configuration is not in TensorBoard's text plugin")
print(f"tensorboard-check: {checked} scalars × {len(rows)} steps and the configuration read "
      f"back through TensorBoard's HTTP API from {run}/tb")
EOF
