#!/usr/bin/env bash
# Peer benchmark: stride's training throughput next to Stable-Baselines3 PPO and torch on
# this machine, as ratios (stride ÷ peer) measured in one run. Not run in CI: it installs
# torch, SB3 and gymnasium[mujoco] into target/peer-venv (from PyPI; a few GB the first
# time) and takes minutes. Run it by hand, from any directory:
#
#     benches/peer/run.sh [ITERATIONS]          # ITERATIONS for cargo bench, default 5
#
# Environment knobs:
#     PEER_SB3_ITERATIONS=N    timed SB3 iterations after the warm-up (default 3)
#     PEER_SB3_OUTPUT=FILE     reuse a saved benches/peer/sb3.py output instead of running it
#     PEER_STRIDE_OUTPUT=FILE  reuse a saved `cargo bench --bench training` output
#     PEER_FEATURES=LIST       build stride's side with these cargo features (e.g. avx512)
#
# Both outputs are kept in target/peer/ (sb3.txt, stride.txt). Ratios hold for the machine
# and the load they were measured under only.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$root/target/peer-venv"
out="$root/target/peer"
requirements="$here/requirements.txt"
iterations="${1:-5}"
sb3_iterations="${PEER_SB3_ITERATIONS:-3}"
cpu_index="https://download.pytorch.org/whl/cpu"

if ! [[ "$iterations" =~ ^[0-9]+$ ]] || [ "$iterations" -lt 1 ]; then
    echo "usage: $0 [ITERATIONS ≥ 1]" >&2
    exit 2
fi
mkdir -p "$out"

# --- The Python side: a venv with the pinned versions, installed once per requirements.txt.
stamp="$venv/.peer-requirements"
if [ -z "${PEER_SB3_OUTPUT:-}" ] && ! { [ -x "$venv/bin/python" ] && cmp -s "$requirements" "$stamp"; }; then
    if [ ! -x "$venv/bin/python" ]; then
        echo "== creating $venv" >&2
        python3 -m venv "$venv"
    fi
    pip=("$venv/bin/python" -m pip)
    torch_pin="$(grep -E '^torch==' "$requirements")"
    torch_installed() {
        "$venv/bin/python" -c 'import importlib.metadata as m, sys; sys.exit(m.version("torch").split("+")[0] != sys.argv[1])' \
            "${torch_pin#torch==}" 2>/dev/null
    }
    if ! torch_installed; then
        echo "== installing $torch_pin, CPU-only from $cpu_index if reachable" >&2
        if "${pip[@]}" install --quiet --retries 0 --timeout 20 --index-url "$cpu_index" "$torch_pin"; then
            echo "== torch from the CPU index" >&2
        else
            echo "== the CPU index is not reachable: torch from PyPI instead (a CUDA build; same CPU kernels)" >&2
            "${pip[@]}" install --quiet "$torch_pin"
        fi
    fi
    "${pip[@]}" install --quiet -r "$requirements"
    echo "== torch $("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("torch"))') in $venv" >&2
    cp "$requirements" "$stamp"
fi

# --- SB3 and torch.
if [ -n "${PEER_SB3_OUTPUT:-}" ]; then
    sb3_out="$PEER_SB3_OUTPUT"
    echo "== SB3/torch: reusing $sb3_out" >&2
else
    sb3_out="$out/sb3.txt"
    echo "== SB3 PPO and torch (OMP_NUM_THREADS=2)" >&2
    OMP_NUM_THREADS=2 MKL_NUM_THREADS=2 "$venv/bin/python" "$here/sb3.py" \
        --iterations "$sb3_iterations" | tee "$sb3_out"
fi

# --- stride.
if [ -n "${PEER_STRIDE_OUTPUT:-}" ]; then
    stride_out="$PEER_STRIDE_OUTPUT"
    echo "== stride: reusing $stride_out" >&2
else
    stride_out="$out/stride.txt"
    features=()
    [ -n "${PEER_FEATURES:-}" ] && features=(--features "$PEER_FEATURES")
    echo "== cargo bench --bench training ${features[*]} -- $iterations" >&2
    (cd "$root" && cargo bench --bench training "${features[@]}" -- "$iterations") 2>&1 | tee "$stride_out"
fi

# --- The table.
cpu="$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -n 1)"
python=python3
[ -x "$venv/bin/python" ] && python="$venv/bin/python"
"$python" - "$stride_out" "$sb3_out" "$cpu" "$(nproc)" <<'PY'
import re
import sys

stride_path, sb3_path, cpu, cores = sys.argv[1:5]
stride = open(stride_path, encoding="utf-8", errors="replace").read()
sb3 = open(sb3_path, encoding="utf-8", errors="replace").read()
NUM = r"([0-9]+(?:\.[0-9]+)?)"


def one(pattern, text, what, required=True):
    match = re.search(pattern, text, re.MULTILINE)
    if match is None and required:
        sys.exit(f"peer: no {what} in the output (pattern {pattern!r})")
    return match


peer = {}
for line in sb3.splitlines():
    fields = line.split()
    if fields[:1] == ["sb3"] and len(fields) == 4:
        peer[("sb3", fields[1])] = float(fields[3])
    elif fields[:2] == ["torch", "gemm"] and len(fields) == 5:
        peer[("gemm", fields[2])] = float(fields[4])
    elif fields[:2] == ["torch", "mlp"] and len(fields) == 7:
        peer[("mlp", fields[2], fields[4])] = float(fields[6])

rows = []  # (figure, stride, peer, unit)


def row(figure, mine, theirs, unit):
    rows.append((figure, mine, theirs, unit))


for net in ("2×1024", "2×256"):
    m = one(rf"^{net}, 5 epochs of 256, 4 disc\s+{NUM} samples/s", stride, f"stride {net} line")
    row(f"training {net}, samples/s", float(m.group(1)), peer.get(("sb3", net.replace("×", "x"))), "samples/s")

m = one(
    rf"^burn-flex matmul ceiling: \[1024, 1024\]×\[1024, 1024\] {NUM} GFLOP/s, \[256, 1024\]×\[1024, 1024\] {NUM} GFLOP/s",
    stride,
    "burn-flex matmul line",
)
flex = {"1024x1024x1024": float(m.group(1)), "256x1024x1024": float(m.group(2))}
for shape in flex:
    row(f"matmul {shape}, GFLOP/s", flex[shape], peer.get(("gemm", shape)), "GFLOP/s")
torch_gemm = [peer[("gemm", s)] for s in flex if ("gemm", s) in peer]
row("matmul best of both shapes", max(flex.values()), max(torch_gemm) if torch_gemm else None, "GFLOP/s")
# The PPO update's rate against the machine's best matrix product, burn-flex's or torch's.
update = one(
    rf"^2×1024, 5 epochs of 256, 4 disc\s.*\n.*ppo update ≈ {NUM} GFLOP/s", stride, "2×1024 update rate"
)
row("2×1024 PPO update vs best matmul", float(update.group(1)), max([*flex.values(), *torch_gemm]), "GFLOP/s")

inference = one(
    rf"^policy inference, one forward pass: 2×256 32 rows {NUM} ms, 64 rows {NUM} ms; 2×1024 32 rows {NUM} ms, 64 rows {NUM} ms",
    stride,
    "policy inference line",
    required=False,
)
if inference:
    for (net, rows_), value in zip(
        [("2x256", "32"), ("2x256", "64"), ("2x1024", "32"), ("2x1024", "64")], inference.groups()
    ):
        row(f"inference {net.replace('x', '×')} at {rows_} rows, ms", float(value), peer.get(("mlp", net, rows_)), "ms")
threads = one(r"^threads: .*$", stride, "thread-scaling line", required=False)

print()
print(f"stride ÷ peer on {cpu} ({cores} cores); peer = Stable-Baselines3 PPO and torch")
print(f"{'figure':<36} {'stride':>10} {'peer':>10}  {'ratio':>7}")
for figure, mine, theirs, unit in rows:
    ratio = f"{mine / theirs:6.2f}×" if theirs else "    n/a"
    theirs_text = f"{theirs:10.4g}" if theirs is not None else f"{'missing':>10}"
    print(f"{figure:<36} {mine:10.4g} {theirs_text}  {ratio}")
if not inference:
    print("inference: no 'policy inference, one forward pass' line in stride's output (skipped)")
if threads:
    print(f"stride {threads.group(0)}")
else:
    print("threads: no thread-scaling line in stride's output (skipped)")
print(
    "samples/s > 1 and GFLOP/s > 1 favour stride; inference ms < 1 favours stride. stride's samples/s "
    "include its AMP discriminator and its own humanoid; SB3 runs plain PPO on Humanoid-v5."
)
print(f"These ratios hold for this machine ({cpu}) and the load it had during this run only.")
PY
