//! End-to-end training throughput on the humanoid, next to stepping the same environments
//! alone (the ceiling), for the default configuration and the paper's network sizes.
//!
//! ```text
//! cargo bench --bench training [-- ITERATIONS]
//! ```
//!
//! Prints, per configuration, samples per second and the split of an iteration between
//! simulation, inference, the PPO update, the discriminator update and the balancer. Needs the
//! walk clip: set `STRIDE_MOTION_PATH` to a folder holding `humanoid3d_walk.txt`, or let the
//! first use fill the cache from PyPI (see the README).

use std::sync::Arc;
use std::time::Instant;

use amp::{Budget, HumanoidTask, IterationMetrics, TrainConfig, Trainer};
use sim::env::{ACTION_DIM, VecEnvConfig};

const NUM_ENVS: usize = 32;

fn task(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>, threads: usize) -> HumanoidTask {
    let config = VecEnvConfig {
        env: sim::EnvConfig::default(),
        num_envs: NUM_ENVS,
        seed: 1,
        threads,
    };
    HumanoidTask::new(Arc::clone(humanoid), Arc::clone(clip), config).expect("environments")
}

/// Environment steps per second with zero actions: what training could reach at most.
fn env_only(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>, threads: usize) -> f64 {
    let mut envs = sim::VecEnv::new(
        Arc::clone(humanoid),
        Arc::clone(clip),
        VecEnvConfig {
            env: sim::EnvConfig::default(),
            num_envs: NUM_ENVS,
            seed: 1,
            threads,
        },
    )
    .expect("environments");
    let actions = vec![0.0f32; NUM_ENVS * ACTION_DIM];
    let steps = 200;
    let start = Instant::now();
    for _ in 0..steps {
        envs.step(&actions).expect("step");
    }
    (steps * NUM_ENVS) as f64 / start.elapsed().as_secs_f64()
}

fn measure(name: &str, config: TrainConfig, env: HumanoidTask, iterations: u64, ceiling: f64) {
    let config = TrainConfig {
        budget: Budget::Iterations(iterations + 1),
        ..config
    };
    let samples_per_iteration = (config.steps_per_env * NUM_ENVS) as f64;
    let mut trainer = Trainer::new(config, env, 1).expect("trainer");
    // The first iteration warms up allocations and caches; it is not counted.
    trainer.iteration().expect("iteration");
    let mut all: Vec<IterationMetrics> = Vec::new();
    while !trainer.is_done() {
        all.push(trainer.iteration().expect("iteration"));
    }
    let sum = |f: fn(&IterationMetrics) -> f64| all.iter().map(f).sum::<f64>();
    let total = sum(|m| m.time_total_s);
    let per_s = all.len() as f64 * samples_per_iteration / total;
    let share = |f: fn(&IterationMetrics) -> f64| 100.0 * sum(f) / total;
    println!(
        "{name:<34} {per_s:>8.0} samples/s ({:>4.1} % of stepping alone)  sim {:>4.1} %  inference {:>4.1} %  ppo {:>4.1} %  disc {:>4.1} %  balancer {:.4} %",
        100.0 * per_s / ceiling,
        share(|m| m.time_simulation_s),
        share(|m| m.time_inference_s),
        share(|m| m.time_ppo_s),
        share(|m| m.time_disc_s),
        share(|m| m.time_balancer_s),
    );
}

fn main() {
    // `cargo bench` passes `--bench`; a number is the iteration count.
    let iterations = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(5);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let motion = sim::Resolver::from_env()
        .resolve("walk", &mut |notice| eprintln!("{notice}"))
        .expect("the walk clip (set STRIDE_MOTION_PATH or allow the first-use download)");
    let humanoid = Arc::new(sim::Humanoid::new().expect("model"));
    let clip = Arc::new(motion.clip);
    let ceiling = env_only(&humanoid, &clip, threads);
    println!("stepping {NUM_ENVS} environments alone on {threads} threads: {ceiling:.0} steps/s");
    let default = stride_default();
    measure(
        "default (2×256, minibatch 256)",
        default.clone(),
        task(&humanoid, &clip, threads),
        iterations,
        ceiling,
    );
    let paper_nets = TrainConfig {
        actor_hidden: vec![1024, 1024],
        critic_hidden: vec![1024, 1024],
        disc_hidden: vec![1024, 1024],
        ..default.clone()
    };
    measure(
        "2×1024, 5 epochs, minibatch 256",
        paper_nets.clone(),
        task(&humanoid, &clip, threads),
        iterations.min(3),
        ceiling,
    );
    let paper = TrainConfig {
        minibatch_size: 32,
        disc_minibatch_size: 32,
        ..paper_nets
    };
    measure(
        "paper (2×1024, minibatch 32)",
        paper,
        task(&humanoid, &clip, threads),
        1,
        ceiling,
    );
}

/// The `[train]` section of `configs/default.toml`: stride's default trainer settings.
fn stride_default() -> TrainConfig {
    let text = include_str!("../configs/default.toml");
    let table: toml::Table = toml::from_str(text).expect("configs/default.toml is TOML");
    let train = table["train"].clone();
    TrainConfig {
        motion: "walk".into(),
        ..train
            .try_into()
            .expect("configs/default.toml has a valid [train] section")
    }
}
