#!/usr/bin/env bash
# Resident memory of a training run over its life: `stride train --motion walk` for
# ITERATIONS iterations, reading the process's resident size every second. Prints the peak,
# the least and most resident in each quarter of the run (a checkpoint in memory lifts it for a
# while), and how much the least grew from the third quarter to the last, after the replay
# buffer has filled (100 iterations at the defaults). Not run in CI.
#
#     benches/memory.sh [default|2x1024] [ITERATIONS]     # default: default 400
#
# `2x1024` trains 2×1024 actor, critic and discriminator with 5 epochs of 256 (the peer
# benchmark's big configuration). Needs the walk clip, as `stride train --motion walk` does.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
which="${1:-default}"
iterations="${2:-400}"
if ! [[ "$iterations" =~ ^[0-9]+$ ]] || [ "$iterations" -lt 8 ]; then
    echo "usage: $0 [default|2x1024] [ITERATIONS ≥ 8]" >&2
    exit 2
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
flags=(--motion walk --seed 0 --iterations "$iterations" --quiet --out "$work/run")
case "$which" in
    default) ;;
    2x1024)
        cat > "$work/2x1024.toml" <<'TOML'
[train]
actor_hidden = [1024, 1024]
critic_hidden = [1024, 1024]
disc_hidden = [1024, 1024]
epochs = 5
minibatch_size = 256
disc_updates_per_iteration = 4
TOML
        flags+=(--config "$work/2x1024.toml")
        ;;
    *)
        echo "usage: $0 [default|2x1024] [ITERATIONS ≥ 8]" >&2
        exit 2
        ;;
esac

(cd "$root" && cargo build --release --locked --quiet)
"$root/target/release/stride" train "${flags[@]}" > "$work/train.log" 2>&1 &
pid=$!
start=$(date +%s)
: > "$work/rss"
while kill -0 "$pid" 2>/dev/null; do
    rss=$(awk '/^VmRSS:/ { print $2 }' "/proc/$pid/status" 2>/dev/null || true)
    hwm=$(awk '/^VmHWM:/ { print $2 }' "/proc/$pid/status" 2>/dev/null || true)
    [ -n "$rss" ] && echo "$(($(date +%s) - start)) $rss $hwm" >> "$work/rss"
    sleep 1
done
if ! wait "$pid"; then
    echo "stride train failed:" >&2
    tail -n 20 "$work/train.log" >&2
    exit 1
fi

python3 - "$work/rss" "$which" "$iterations" "$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -n 1)" <<'PY'
import sys

path, which, iterations, cpu = sys.argv[1:5]
readings = [tuple(int(x) for x in line.split()) for line in open(path) if len(line.split()) == 3]
if len(readings) < 8:
    sys.exit("memory: the run ended before 8 readings; give it more iterations")
mb = lambda kib: kib / 1024
peak = max(r[2] for r in readings)
n = len(readings)
print(f"{which}, {iterations} iterations of walk on {cpu}: {n} readings over {readings[-1][0]} s")
print(f"peak resident {mb(peak):.0f} MB")
# Per quarter, the least and the most resident: a checkpoint taken in memory (a copy of the
# replay buffer, written on another thread) lifts it for a while, every `checkpoint_every`.
quarters = [readings[i * n // 4 : (i + 1) * n // 4] for i in range(4)]
for i, q in enumerate(quarters):
    low, high = min(r[1] for r in q), max(r[1] for r in q)
    print(f"  quarter {i + 1} ({q[0][0]:>4}–{q[-1][0]:>4} s): {mb(low):.0f}–{mb(high):.0f} MB resident")
# The least resident is the run between checkpoints: what would grow with the iterations.
grown = min(r[1] for r in quarters[3]) - min(r[1] for r in quarters[2])
print(f"growth of the least resident from the third quarter to the last: {mb(grown):+.1f} MB")
PY
