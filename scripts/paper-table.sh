#!/usr/bin/env bash
# The paper's whole experiment in one command: the Section 6 grid on walk, jog and run, the
# Section 6.3 sweeps of β, T and the bounds on run, and the log-form style reward on run;
# then one report over all of it.
#
#   scripts/paper-table.sh [OUT]          (default OUT: runs/paper)
#
# Every grid runs seed by seed, two single-thread runs side by side, so a stopped script
# continues where it stopped when run again and a partial grid still compares every scheme.
# About 200M samples: some six hours on two cores. STRIDE (default target/release/stride)
# names the binary; it is built when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/paper}"
stride="${STRIDE:-target/release/stride}"
[ -x "$stride" ] || cargo build --release --locked
schemes="fixed,basic,bounded,phase,smoothing,auto"
grid() { "$stride" ablate --jobs 2 --threads 1 "$@"; }

for seeds in 1 2 3; do
  grid --motions walk --schemes "$schemes" --seeds "$seeds" --samples 1600000 --out "$out/walk-1.6M"
done
for seeds in 1 2 3; do
  grid --motions jog --schemes "$schemes" --seeds "$seeds" --samples 3000000 --out "$out/jog-3M"
done
for seeds in 1 2 3; do
  grid --motions run --schemes "$schemes" --seeds "$seeds" --samples 3000000 --out "$out/run-3M"
done
# Section 6.3 on run with `full`: the paper's β = 0.9, T = 2 and run's own bounds are the
# defaults, so the β sweep's 0.9 runs are the reference of all three.
for seeds in 1 2 3; do
  grid --motions run --schemes full --seeds "$seeds" --samples 3000000 \
    --set balancer.beta=0.85,0.9,0.95 --out "$out/sweeps-3M/beta"
  grid --motions run --schemes full --seeds "$seeds" --samples 3000000 \
    --set balancer.temperature=1,4 --out "$out/sweeps-3M/temperature"
  grid --motions run --schemes full --seeds "$seeds" --samples 3000000 \
    --set 'balancer.bounds={min=0.2,max=0.8}' --out "$out/sweeps-3M/bounds"
done
# The style reward's log form against the LSGAN form of the grids above.
for seeds in 1 2 3; do
  grid --motions run --schemes fixed,bounded,full --seeds "$seeds" --samples 3000000 \
    --set train.style_reward=log --out "$out/run-log-3M"
done

for g in walk-1.6M jog-3M run-3M; do "$stride" report "$out/$g" > /dev/null; done
"$stride" report "$out/walk-1.6M" "$out/jog-3M" "$out/run-3M" "$out"/sweeps-3M/* \
  "$out/run-log-3M" --out "$out/table"
