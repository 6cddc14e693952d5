#!/usr/bin/env bash
# `stride ablate --slurm` against a real Slurm: starts a single-node cluster on localhost
# (scripts/slurm-cluster.sh), submits a small grid (configs/quick.toml, two cells at a time on
# two cores), requeues one task while it runs, waits for the grid through `--status`, checks
# every cell finished and `stride report` reads it, then stops the cluster.
# Usage: scripts/slurm-test.sh [path/to/stride]   (default target/release/stride; run as root)
set -euo pipefail
cd "$(dirname "$0")/.."

stride="$(realpath "${1:-target/release/stride}")"
[ -x "$stride" ] || { echo "slurm-test: no stride binary at $stride (cargo build --release)" >&2; exit 1; }
grid="$(mktemp -d /tmp/stride-slurm-grid.XXXXXX)"
export SLURM_CONF="${SLURM_CLUSTER_DIR:-/tmp/stride-slurm}/slurm.conf"

cleanup() { scripts/slurm-cluster.sh stop >/dev/null 2>&1 || true; }
trap cleanup EXIT
scripts/slurm-cluster.sh start >/dev/null

fail() {
  echo "slurm-test: $*" >&2
  "$stride" ablate --status "$grid" >&2 || true
  tail -n 20 "$grid"/slurm/*.out >&2 2>/dev/null || true
  exit 1
}

# One motion × two schemes × three seeds = 6 cells; jog ships with stride, so no download.
"$stride" ablate --motions jog --schemes fixed,auto --seeds 3 --config configs/quick.toml \
  --iterations 40 --out "$grid" --slurm --cpus-per-task 1 --time 00:10:00 --dry-run
grep -q '^#SBATCH --array=0-5$' "$grid/ablate.sbatch" || fail "the dry run's script lacks the array 0-5"
[ ! -e "$grid/slurm-job" ] || fail "a dry run submitted a job"

"$stride" ablate --motions jog --schemes fixed,auto --seeds 3 --config configs/quick.toml \
  --iterations 40 --out "$grid" --slurm --cpus-per-task 1 --time 00:10:00
job="$(cat "$grid/slurm-job")"
[ -n "$job" ] || fail "no job id recorded"

# Submitting again while the job is queued is refused (exit 2), not doubled.
if "$stride" ablate --motions jog --schemes fixed,auto --seeds 3 --config configs/quick.toml \
  --iterations 40 --out "$grid" --slurm 2>/dev/null; then
  fail "a second submission of a busy grid was accepted"
fi

# Requeue the first task that runs: it must come back and finish its run from its checkpoint
# or from the start, with its folder intact.
requeued=""
for _ in $(seq 1 120); do
  if [ -z "$requeued" ]; then
    task="$(squeue --noheader --array --jobs "$job" --states RUNNING --format '%i' | head -n 1)"
    if [ -n "$task" ]; then
      scontrol requeue "$task" && requeued="$task"
    fi
  fi
  status="$("$stride" ablate --status "$grid")"
  case "$status" in *": 6 cells: 6 done"*) break ;; esac
  sleep 2
done
[ -n "$requeued" ] || fail "no task was seen running to requeue"
case "$status" in *": 6 cells: 6 done"*) ;; *) fail "the grid did not finish: $status" ;; esac
echo "slurm-test: grid finished under job $job (requeued $requeued)"

"$stride" report "$grid" >/dev/null
rows="$(tail -n +2 "$grid/report.csv" | wc -l)"
[ "$rows" -eq 2 ] || fail "report.csv has $rows rows, expected 2"
grep -q "auto" "$grid/report.md" || fail "report.md lacks the auto rows"
rm -rf "$grid"
echo "slurm-test: ok"
