"""Peer side of benches/peer/run.sh: Stable-Baselines3 PPO and torch on this machine.

Prints one machine-parsable line per figure (everything else starts with `#`):

    sb3 2x1024 samples_per_s 1015.2
    sb3 2x256 samples_per_s 3012.7
    torch gemm 1024x1024x1024 gflops 150.3
    torch gemm 256x1024x1024 gflops 140.1
    torch mlp 2x256 batch 32 ms 0.041
    ...

Run it through run.sh, or directly from the peer venv:

    OMP_NUM_THREADS=2 target/peer-venv/bin/python benches/peer/sb3.py [--iterations N] [--only sb3|torch]
"""

import argparse
import os
import statistics
import sys
import time

# Two cores: torch's intra-op pool and MKL/OpenMP get two threads, set before torch loads.
THREADS = 2
os.environ.setdefault("OMP_NUM_THREADS", str(THREADS))
os.environ.setdefault("MKL_NUM_THREADS", str(THREADS))

import torch  # noqa: E402

torch.set_num_threads(THREADS)

# stride's policy: sim::env::OBS_DIM inputs (crates/sim/src/env/mod.rs,
# 1 + 3·14 + 6·15 + 3·15·2 + 4 + 2) and sim::env::ACTION_DIM outputs.
STRIDE_OBS_DIM = 229
STRIDE_ACTION_DIM = 28

N_ENVS = 8
N_STEPS = 512
BATCH_SIZE = 256
N_EPOCHS = 5
WIDTHS = {"2x256": 256, "2x1024": 1024}


def sb3_samples_per_s(width: int, timed_iterations: int) -> float:
    """Timesteps per wall second of SB3 PPO on Humanoid-v5 over whole rollout+update
    iterations, after one warm-up iteration that is not counted."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    class IterationTimer(BaseCallback):
        """Marks the start of every rollout and the end of training: consecutive marks
        bound one whole iteration (rollout, then PPO's update)."""

        def __init__(self):
            super().__init__()
            self.marks = []

        def _on_rollout_start(self) -> None:
            self.marks.append(time.perf_counter())

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.marks.append(time.perf_counter())

    env = make_vec_env("Humanoid-v5", n_envs=N_ENVS, seed=1, vec_env_cls=DummyVecEnv)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=N_STEPS,
        batch_size=BATCH_SIZE,
        n_epochs=N_EPOCHS,
        policy_kwargs=dict(
            net_arch=dict(pi=[width, width], vf=[width, width]),
            activation_fn=torch.nn.ReLU,
        ),
        device="cpu",
        seed=1,
        verbose=0,
    )
    per_iteration = N_STEPS * N_ENVS
    timer = IterationTimer()
    model.learn(total_timesteps=(1 + timed_iterations) * per_iteration, callback=timer)
    env.close()
    # marks: start of each of the 1 + timed rollouts, then the end of the last update.
    durations = [b - a for a, b in zip(timer.marks, timer.marks[1:])]
    if len(durations) != 1 + timed_iterations:
        raise RuntimeError(f"expected {1 + timed_iterations} iterations, timed {len(durations)}")
    timed = durations[1:]
    print(
        f"# sb3 {width}: warm-up {durations[0]:.2f} s, timed "
        + ", ".join(f"{d:.2f}" for d in timed)
        + f" s ({per_iteration} timesteps each)",
        flush=True,
    )
    return len(timed) * per_iteration / sum(timed)


def gemm_gflops(m: int, k: int, n: int, repetitions: int = 10) -> float:
    """GFLOP/s of torch.mm on float32 [m, k] × [k, n], best of `repetitions`."""
    a = torch.randn(m, k, dtype=torch.float32)
    b = torch.randn(k, n, dtype=torch.float32)
    torch.mm(a, b)  # first call picks kernels and allocates
    best = float("inf")
    for _ in range(repetitions):
        start = time.perf_counter()
        c = torch.mm(a, b)
        best = min(best, time.perf_counter() - start)
    del c
    return 2.0 * m * k * n / best / 1e9


def mlp_ms(width: int, batch: int, repetitions: int = 200) -> float:
    """Median milliseconds of one no-grad forward pass of a ReLU MLP
    OBS_DIM → width → width → ACTION_DIM at `batch` rows."""
    net = torch.nn.Sequential(
        torch.nn.Linear(STRIDE_OBS_DIM, width),
        torch.nn.ReLU(),
        torch.nn.Linear(width, width),
        torch.nn.ReLU(),
        torch.nn.Linear(width, STRIDE_ACTION_DIM),
    ).eval()
    x = torch.randn(batch, STRIDE_OBS_DIM)
    times = []
    with torch.no_grad():
        for _ in range(20):
            net(x)
        for _ in range(repetitions):
            start = time.perf_counter()
            y = net(x)
            times.append(time.perf_counter() - start)
    del y
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--iterations", type=int, default=3, help="timed SB3 iterations after the warm-up (≥ 3)"
    )
    parser.add_argument("--only", choices=["sb3", "torch"], help="run one half only")
    parser.add_argument(
        "--nets", default="2x256,2x1024", help="comma-separated SB3 net sizes: 2x256, 2x1024"
    )
    args = parser.parse_args()
    print(
        f"# torch {torch.__version__} on {torch.get_num_threads()} threads "
        f"(OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}), python {sys.version.split()[0]}",
        flush=True,
    )
    if args.only != "sb3":
        for m, k, n in [(1024, 1024, 1024), (256, 1024, 1024)]:
            print(f"torch gemm {m}x{k}x{n} gflops {gemm_gflops(m, k, n):.1f}", flush=True)
        for name, width in WIDTHS.items():
            for batch in (32, 64):
                print(f"torch mlp {name} batch {batch} ms {mlp_ms(width, batch):.4f}", flush=True)
    if args.only != "torch":
        import gymnasium
        import stable_baselines3

        print(
            f"# stable-baselines3 {stable_baselines3.__version__}, gymnasium {gymnasium.__version__}: "
            f"PPO on Humanoid-v5, {N_ENVS} envs (DummyVecEnv), n_steps {N_STEPS}, "
            f"batch {BATCH_SIZE}, {N_EPOCHS} epochs",
            flush=True,
        )
        for name in args.nets.split(","):
            rate = sb3_samples_per_s(WIDTHS[name.strip()], args.iterations)
            print(f"sb3 {name.strip()} samples_per_s {rate:.1f}", flush=True)


if __name__ == "__main__":
    main()
