//! Environment throughput: the overhead of [`sim::Env`] over bare MuJoCo stepping, and the
//! speed-up of [`sim::VecEnv`] from one to two threads.
//!
//! `cargo bench -p sim --bench env`. Groups:
//!
//! * `env_overhead`: one policy step = 4 physics steps. `bare_mj_step` writes 28 controls and
//!   calls `mj_step` 4 times on the same model and the same situation (the zero pose standing
//!   on zero PD targets, two feet on the floor); `env_step` is [`sim::Env::step`] on a clip
//!   that holds that pose, with zero actions. The difference is what the environment adds:
//!   termination checks, kinematics of the simulated and the reference state, observations,
//!   AMP frame, reward. `env_step_walk` steps the walk clip with its reference targets (falls
//!   and resets included), when DeepMimic's data is found.
//! * `vec_env`: 32 standing environments stepped by a [`sim::VecEnv`] on 1 and on 2 threads.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::env::env_rng;
use sim::{ACTION_DIM, Clip, Env, EnvConfig, Humanoid, VecEnv, VecEnvConfig};

/// Long episodes: the overhead measurement should not be about resets.
fn long_episodes() -> EnvConfig {
    EnvConfig {
        episode_seconds: 1e6,
        ..EnvConfig::eval()
    }
}

fn env_overhead(c: &mut Criterion) {
    let humanoid = Arc::new(Humanoid::new().expect("model loads"));
    let substeps = long_episodes().substeps;
    let mut group = c.benchmark_group("env_overhead");
    group.throughput(Throughput::Elements(1));
    group.measurement_time(Duration::from_secs(6));

    let mut data = humanoid.new_data();
    data.forward();
    let zeros = [0.0f64; ACTION_DIM];
    group.bench_function("bare_mj_step", |b| {
        b.iter(|| {
            data.ctrl_mut().copy_from_slice(black_box(&zeros));
            for _ in 0..substeps {
                data.step();
            }
        })
    });

    let mut env = Env::new(
        humanoid.clone(),
        common::standing_clip(1.0, true),
        long_episodes(),
        env_rng(0, 0),
    )
    .expect("env builds");
    let action = [0.0f32; ACTION_DIM];
    group.bench_function("env_step", |b| {
        b.iter(|| {
            let out = env.step(black_box(&action)).expect("valid action");
            if out.done.is_done() {
                env.reset();
            }
            out.reward
        })
    });

    if let Some(walk) =
        common::clip_path("walk").map(|p| Arc::new(Clip::from_path(p).expect("walk clip loads")))
    {
        let mut env = Env::new(humanoid.clone(), walk, EnvConfig::default(), env_rng(0, 0))
            .expect("env builds");
        let mut targets = [0.0f32; ACTION_DIM];
        group.bench_function("env_step_walk", |b| {
            b.iter(|| {
                env.reference_targets(env.motion_time() + env.policy_dt(), &mut targets);
                let out = env.step(&targets).expect("valid action");
                if out.done.is_done() {
                    env.reset();
                }
                out.reward
            })
        });
    }
    group.finish();
}

fn vec_env(c: &mut Criterion) {
    const NUM_ENVS: usize = 32;
    let humanoid = Arc::new(Humanoid::new().expect("model loads"));
    let clip = common::standing_clip(1.0, true);
    let mut group = c.benchmark_group("vec_env");
    group.throughput(Throughput::Elements(NUM_ENVS as u64));
    group.measurement_time(Duration::from_secs(8));
    let actions = vec![0.0f32; NUM_ENVS * ACTION_DIM];
    for threads in [1, 2] {
        let mut envs = VecEnv::new(
            humanoid.clone(),
            clip.clone(),
            VecEnvConfig {
                env: long_episodes(),
                num_envs: NUM_ENVS,
                seed: 0,
                threads,
            },
        )
        .expect("vector env builds");
        group.bench_function(format!("{NUM_ENVS}_envs_{threads}_threads"), |b| {
            b.iter(|| envs.step(black_box(&actions)).expect("valid actions"))
        });
    }
    group.finish();
}

criterion_group!(benches, env_overhead, vec_env);
criterion_main!(benches);
