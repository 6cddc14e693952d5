#!/usr/bin/env bash
# stride's kernels pick their instruction set at run time (burn-flex's elementwise kernels
# through macerator, the matrix products through gemm), so one binary built on any x86_64
# machine must run on CPUs without AVX-512, or without AVX2, too. This runs the matmul test
# and a short training run under QEMU's user-mode emulation of two such CPUs: Haswell (AVX2
# and FMA, no AVX-512) and Nehalem (SSE4.2 only). An instruction the emulated CPU lacks stops
# the program with SIGILL.
# With `--features avx512` it checks the build with gemm's AVX-512 products compiled in.
# Usage: scripts/older-cpu-test.sh [--features avx512]
# Builds what it runs (cargo build --release). Installs qemu-user with apt if it is missing
# (run as root). Skips on other architectures.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "$(uname -m)" != x86_64 ]; then
  echo "older-cpu-test: not an x86_64 machine, skipped"
  exit 0
fi
features=()
case "${1:-}" in
  "") ;;
  --features) features=(--features "${2:?--features needs a list}") ;;
  *) echo "usage: $0 [--features LIST]" >&2; exit 2 ;;
esac
if ! command -v qemu-x86_64 >/dev/null; then
  echo "installing qemu-user"
  apt-get update -qq && apt-get install -y -qq qemu-user >/dev/null
fi

# The binaries of this build, as cargo reports them: the `stride` program and the matmul test.
# Without features they are the ones `cargo test --workspace --release` built (nothing
# rebuilds); with features one test build makes both (the `train` tests need the program).
binary() { # target name, its kind (bin or test), then cargo's arguments
  local name="$1" kind="$2"
  shift 2
  cargo "$@" --release --locked --message-format=json |
    python3 -c 'import json, sys
name, kind = sys.argv[1:3]
for line in sys.stdin:
    m = json.loads(line)
    if (m.get("reason") == "compiler-artifact" and m.get("executable")
            and m["target"]["name"] == name and kind in m["target"]["kind"]
            and m["profile"]["test"] == (kind == "test")):
        print(m["executable"])' "$name" "$kind"
}
echo "older-cpu-test: building${features[*]:+ with ${features[*]}}"
if [ ${#features[@]} -eq 0 ]; then
  build=(test --workspace --no-run)
else
  build=(test -p stride -p amp --test matmul --test train --no-run "${features[@]}")
fi
stride="$(binary stride bin "${build[@]}")"
matmul="$(binary matmul test "${build[@]}")"
for binary in "$stride" "$matmul"; do
  [ -x "$binary" ] || { echo "older-cpu-test: cargo did not report both binaries" >&2; exit 1; }
done

# QEMU warns about each feature of the CPU model that it cannot emulate and that nothing here
# uses (pcid, x2apic, …); those lines are dropped.
emulate() {
  local cpu="$1"
  shift
  qemu-x86_64 -cpu "$cpu" "$@" 2> >(grep -v "TCG doesn't support requested feature" >&2)
}

work="$(mktemp -d /tmp/stride-older-cpu.XXXXXX)"
trap 'rm -rf "$work"' EXIT
echo "older-cpu-test: matrix products on this CPU"
"$matmul" --exact matrix_products_match_an_f64_reference_on_the_training_shapes
for cpu in Haswell Nehalem; do
  echo "older-cpu-test: matrix products on an emulated $cpu"
  # Products up to 1M multiply-adds: every layout and kernel tail, in seconds under emulation.
  STRIDE_MATMUL_MAX_WORK=1000000 emulate "$cpu" "$matmul" --exact \
    matrix_products_match_an_f64_reference_on_the_training_shapes
done
echo "older-cpu-test: two training iterations on an emulated Haswell"
LD_LIBRARY_PATH="$(pwd)/target/mujoco/lib" emulate Haswell "$stride" train --motion jog \
  --config configs/quick.toml --iterations 2 --quiet --out "$work/run"
[ -f "$work/run/checkpoint.ckpt" ] || { echo "older-cpu-test: the emulated run wrote no checkpoint" >&2; exit 1; }
echo "older-cpu-test: its exported policy run by tract on an emulated Haswell"
LD_LIBRARY_PATH="$(pwd)/target/mujoco/lib" "$stride" export "$work/run"
LD_LIBRARY_PATH="$(pwd)/target/mujoco/lib" emulate Haswell "$stride" eval \
  --policy "$work/run/policy.onnx" --episodes 1 > /dev/null
[ -f "$work/run/policy-eval.json" ] || { echo "older-cpu-test: the emulated eval of the export wrote nothing" >&2; exit 1; }
echo "older-cpu-test: passed"
