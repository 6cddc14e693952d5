//! End-to-end training throughput on the humanoid, next to stepping the same environments
//! alone (the ceiling), for the default configuration and the paper's network sizes.
//!
//! ```text
//! cargo bench --bench training [-- ITERATIONS]
//! ```
//!
//! Prints, per configuration, samples per second, the split of an iteration between
//! simulation, inference, the updates (PPO's and the discriminator's, which run side by side)
//! and the balancer, and how many cores the updates and the whole iteration kept busy (CPU
//! seconds of all threads over wall seconds); then the time of one policy forward pass at the
//! rollout's batch, one Adam step (burn's and stride's), one discriminator step (through
//! burn's autodiff and on host buffers), the default configuration and
//! stepping alone on one thread against all of them, as ratios, the time line of one default
//! iteration (which thread does what, [`amp::timeline`]) with the environments stepped whole
//! and on the rollout's two workers, and the time a checkpoint takes to take and to write. Needs the
//! walk clip: set `STRIDE_MOTION_PATH` to a folder holding `humanoid3d_walk.txt`, or let the
//! first use fill the cache from PyPI (see the README).

use std::sync::Arc;
use std::time::Instant;

use amp::{Budget, HumanoidTask, IterationMetrics, TrainConfig, Trainer};
use sim::env::{ACTION_DIM, VecEnvConfig};

const NUM_ENVS: usize = 32;

/// The environments, stepped on the caller's rayon pool, as `stride train` steps them.
fn task(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>) -> HumanoidTask {
    let config = VecEnvConfig {
        env: sim::EnvConfig::default(),
        num_envs: NUM_ENVS,
        seed: 1,
        threads: 0,
    };
    HumanoidTask::new(Arc::clone(humanoid), Arc::clone(clip), config).expect("environments")
}

/// Environment steps per second with zero actions: what training could reach at most.
fn env_only(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>) -> f64 {
    let mut envs = sim::VecEnv::new(
        Arc::clone(humanoid),
        Arc::clone(clip),
        VecEnvConfig {
            env: sim::EnvConfig::default(),
            num_envs: NUM_ENVS,
            seed: 1,
            threads: 0,
        },
    )
    .expect("environments");
    let actions = vec![0.0f32; NUM_ENVS * ACTION_DIM];
    let steps = 200;
    // On a worker of the pool, like the training runs it is the ceiling of.
    let seconds = rayon::scope(|_| {
        let start = Instant::now();
        for _ in 0..steps {
            envs.step(&actions).expect("step");
        }
        start.elapsed().as_secs_f64()
    });
    (steps * NUM_ENVS) as f64 / seconds
}

/// Multiply-adds of one forward pass through an MLP `input → hidden… → output`.
fn mlp_multiply_adds(input: usize, hidden: &[usize], output: usize) -> f64 {
    let widths: Vec<usize> = std::iter::once(input)
        .chain(hidden.iter().copied())
        .chain(std::iter::once(output))
        .collect();
    widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum()
}

/// FLOPs per sample of the PPO update: every epoch runs the policy and the value function
/// forward and backward over each sample, counted as 6 FLOPs per multiply-add (2 forward,
/// 4 backward). A lower bound: the elementwise work is left out.
fn ppo_flops_per_sample(config: &TrainConfig) -> f64 {
    let actor = mlp_multiply_adds(sim::env::OBS_DIM, &config.actor_hidden, ACTION_DIM);
    let critic = mlp_multiply_adds(sim::env::OBS_DIM, &config.critic_hidden, 1);
    6.0 * config.epochs as f64 * (actor + critic)
}

/// GFLOP/s of burn-flex's matrix product `[m, k] × [k, n]`, best of a few repetitions: what
/// the update's layers could reach at most on this machine.
fn matmul_gflops(m: usize, k: usize, n: usize) -> f64 {
    use burn::tensor::{Device, Tensor, TensorData};
    let device = Device::flex();
    let values = |len: usize| (0..len).map(|i| (i % 7) as f32 * 0.1).collect::<Vec<f32>>();
    let a: Tensor<2> = Tensor::from_data(TensorData::new(values(m * k), [m, k]), &device);
    let b: Tensor<2> = Tensor::from_data(TensorData::new(values(k * n), [k, n]), &device);
    let mut best = f64::INFINITY;
    for _ in 0..10 {
        let start = Instant::now();
        let product = a.clone().matmul(b.clone()).into_data();
        best = best.min(start.elapsed().as_secs_f64());
        std::hint::black_box(product);
    }
    2.0 * (m * k * n) as f64 / best / 1e9
}

/// Trains `iterations` iterations (after one warm-up) and prints their rates and time split;
/// returns samples per second.
fn measure(
    name: &str,
    config: TrainConfig,
    env: HumanoidTask,
    iterations: u64,
    ceiling: f64,
) -> f64 {
    let config = TrainConfig {
        budget: Budget::Iterations(iterations + 1),
        ..config
    };
    let samples_per_iteration = (config.steps_per_env * NUM_ENVS) as f64;
    let ppo_flops_per_iteration = ppo_flops_per_sample(&config) * samples_per_iteration;
    // On a worker of the current pool, as `stride train` runs (`stride::train::on_global_pool`):
    // kernels and environment steps start there rather than being handed over each time.
    let all = rayon::scope(|_| {
        let mut trainer = Trainer::new(config, env, 1).expect("trainer");
        // The first iteration warms up allocations and caches; it is not counted.
        trainer.iteration().expect("iteration");
        let mut all: Vec<IterationMetrics> = Vec::new();
        while !trainer.is_done() {
            all.push(trainer.iteration().expect("iteration"));
        }
        all
    });
    let sum = |f: fn(&IterationMetrics) -> f64| all.iter().map(f).sum::<f64>();
    let total = sum(|m| m.time_total_s);
    let per_s = all.len() as f64 * samples_per_iteration / total;
    let share = |f: fn(&IterationMetrics) -> f64| 100.0 * sum(f) / total;
    // CPU seconds of all threads over wall seconds: how many cores a phase kept busy.
    let cores = |cpu: fn(&IterationMetrics) -> f64, wall: fn(&IterationMetrics) -> f64| {
        sum(cpu) / sum(wall)
    };
    println!(
        "{name:<34} {per_s:>8.0} samples/s ({:>4.1} % of stepping alone)  sim {:>4.1} %  inference {:>4.1} %  updates {:>4.1} % (ppo {:>4.1} % beside disc {:>4.1} %)  balancer {:.4} %",
        100.0 * per_s / ceiling,
        share(|m| m.time_simulation_s),
        share(|m| m.time_inference_s),
        share(|m| m.time_update_s),
        share(|m| m.time_ppo_s),
        share(|m| m.time_disc_s),
        share(|m| m.time_balancer_s),
    );
    // How many cores the updates and the whole iteration kept busy: CPU seconds of all
    // threads over wall seconds. Shorter phases are left to the time line (`timelines`):
    // Linux's process clock takes in another thread's time on a core only at its next tick or
    // switch, which is milliseconds off for phases a fraction of a millisecond long.
    println!(
        "{:<34} cores busy of {}: updates {:.2}, whole iteration {:.2};  ppo update ≈ {:.1} GFLOP/s",
        "",
        rayon::current_num_threads(),
        cores(|m| m.cpu_update_s, |m| m.time_update_s),
        cores(|m| m.cpu_total_s, |m| m.time_total_s),
        ppo_flops_per_iteration * all.len() as f64 / sum(|m| m.time_ppo_s) / 1e9,
    );
    per_s
}

/// Milliseconds of one forward pass of the policy network (`OBS_DIM → hidden → ACTION_DIM`)
/// over `rows` observations, host to host: median of 200. `rollout` runs it as the rollout
/// does (`InferenceMlp`: gemm on plain buffers, weight rows padded); otherwise it is burn's
/// `Mlp::forward` on the weights as trained.
fn inference_ms(hidden: &[usize], rows: usize, rollout: bool) -> f64 {
    use burn::tensor::{Device, Tensor, TensorData};
    let device = Device::flex();
    let mut rng = amp::rng::seeded(1);
    let net = amp::nets::Mlp::new(
        sim::env::OBS_DIM,
        hidden,
        ACTION_DIM,
        0.01,
        &mut rng,
        &device,
    );
    let padded = amp::nets::InferenceMlp::new(&net);
    let input: Vec<f32> = (0..rows * sim::env::OBS_DIM)
        .map(|i| (i % 13) as f32 * 0.1 - 0.6)
        .collect();
    let mut times: Vec<f64> = (0..200)
        .map(|_| {
            let start = Instant::now();
            if rollout {
                std::hint::black_box(padded.forward_host(&input, rows));
            } else {
                let x: Tensor<2> = Tensor::from_data(
                    TensorData::new(input.clone(), [rows, sim::env::OBS_DIM]),
                    &device,
                );
                std::hint::black_box(net.forward(x).into_data());
            }
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    1e3 * times[times.len() / 2]
}

/// Milliseconds per discriminator step of a 2×1024 network on 256 reference and 256 policy
/// samples, on this process's threads, as the training takes them (4 steps an iteration):
/// through burn's autodiff (`disc_loss` differentiated, the input gradient's graph
/// differentiated again, then Adam, unclipped) and on host buffers with the penalty's double
/// backward pass written out (`amp::disc::disc_steps`, one host copy for the 4 steps);
/// median of 6 iterations each.
fn disc_step_ms() -> (f64, f64) {
    use burn::optim::GradientsParams;
    use burn::tensor::{Device, Tensor, TensorData};
    const STEPS: usize = 4;
    let device = Device::flex().autodiff();
    let config = TrainConfig::default();
    let (dim, rows) = (sim::env::AMP_OBS_DIM, 256);
    let mut disc = amp::nets::Mlp::new(
        dim,
        &[1024, 1024],
        1,
        1.0,
        &mut amp::rng::seeded(1),
        &device,
    );
    let mut samples = vec![0.0f32; 2 * rows * dim];
    amp::rng::fill_standard_normal(&mut amp::rng::seeded(2), &mut samples);
    let (reference, policy) = samples.split_at(rows * dim);
    let tensor =
        |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [rows, dim]), &device);
    let (mut burn_adam, mut host_adam) = (amp::Adam::new(1e-5), amp::Adam::new(1e-5));
    let mut host = disc.clone();
    let (mut t_burn, mut t_host) = (Vec::new(), Vec::new());
    for _ in 0..8 {
        let start = Instant::now();
        for _ in 0..STEPS {
            let parts = amp::disc::disc_loss(&disc, tensor(reference), tensor(policy), &config);
            let grads = GradientsParams::from_grads(parts.loss.backward(), &disc);
            disc = burn_adam.step(config.disc_lr as f32, disc, grads, 1.0);
        }
        t_burn.push(start.elapsed().as_secs_f64() / STEPS as f64);
        let start = Instant::now();
        let minibatches = (0..STEPS).map(|_| (reference, policy));
        amp::disc::disc_steps(&mut host, &mut host_adam, minibatches, &config);
        t_host.push(start.elapsed().as_secs_f64() / STEPS as f64);
    }
    let median = |mut t: Vec<f64>| {
        t.drain(..2); // the first steps allocate the moments
        t.sort_by(f64::total_cmp);
        1e3 * t[t.len() / 2]
    };
    (median(t_burn), median(t_host))
}

/// Milliseconds per optimiser step of a 2×1024 policy on one thread: burn's Adam and stride's
/// one-pass Adam (the same parameters bit for bit, `crates/amp/tests/adam.rs`), median of 25
/// steps each on gradients of the same minibatch.
fn adam_step_ms() -> (f64, f64) {
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Device, Tensor, TensorData};
    let device = Device::flex().autodiff();
    let config = TrainConfig {
        actor_hidden: vec![1024, 1024],
        ..TrainConfig::default()
    };
    let obs_dim = sim::env::OBS_DIM;
    let actor = amp::nets::Actor::new(
        obs_dim,
        ACTION_DIM,
        &config,
        &mut amp::rng::seeded(1),
        &device,
    );
    let x: Vec<f32> = (0..256 * obs_dim)
        .map(|i| (i % 11) as f32 * 0.1 - 0.5)
        .collect();
    let grads = |actor: &amp::nets::Actor| {
        let x = Tensor::<2>::from_data(TensorData::new(x.clone(), [256, obs_dim]), &device);
        GradientsParams::from_grads(actor.forward(x).powi_scalar(2).sum().backward(), actor)
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    one.install(|| {
        let (mut theirs, mut ours) = (actor.clone(), actor);
        let mut burn_adam = AdamConfig::new().with_epsilon(config.adam_epsilon).init();
        let mut adam = amp::Adam::new(config.adam_epsilon);
        let (mut t_burn, mut t_ours) = (Vec::new(), Vec::new());
        for _ in 0..30 {
            let g = grads(&theirs);
            let start = Instant::now();
            theirs = burn_adam.step(config.actor_lr, theirs, g);
            t_burn.push(start.elapsed().as_secs_f64());
            let g = grads(&ours);
            let start = Instant::now();
            ours = adam.step(config.actor_lr as f32, ours, g, 1.0);
            t_ours.push(start.elapsed().as_secs_f64());
        }
        let median = |mut t: Vec<f64>| {
            t.drain(..5); // the first steps allocate the moments
            t.sort_by(f64::total_cmp);
            1e3 * t[t.len() / 2]
        };
        (median(t_burn), median(t_ours))
    })
}

/// The environments as one vector that does not split: the trainer steps it whole, on the
/// pool, as it did before the rollout ran on two workers.
struct Whole(HumanoidTask);

impl amp::VecEnv for Whole {
    fn num_envs(&self) -> usize {
        self.0.num_envs()
    }
    fn obs_dim(&self) -> usize {
        self.0.obs_dim()
    }
    fn action_dim(&self) -> usize {
        self.0.action_dim()
    }
    fn amp_obs_dim(&self) -> usize {
        self.0.amp_obs_dim()
    }
    fn extra_metric_names(&self) -> Vec<String> {
        self.0.extra_metric_names()
    }
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), amp::EnvError> {
        self.0.reset(obs)
    }
    fn step(&mut self, actions: &[f32], out: &mut amp::StepBuffers) -> Result<(), amp::EnvError> {
        self.0.step(actions, out)
    }
}

impl amp::ReferenceMotion for Whole {
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn rand::Rng,
        out: &mut [f32],
    ) -> Result<(), amp::EnvError> {
        self.0.sample_reference(count, rng, out)
    }
}

/// Which thread does what during one iteration of the default configuration on the pool's
/// threads (the third after two warm-ups), with the environments stepped whole and on the
/// rollout's two workers.
fn timelines(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>) {
    fn one<E: amp::VecEnv + amp::ReferenceMotion + Send>(env: E) -> (f64, amp::timeline::Timeline) {
        rayon::scope(|_| {
            let mut trainer = Trainer::new(stride_default(), env, 1).expect("trainer");
            for _ in 0..2 {
                trainer.iteration().expect("iteration");
            }
            let (metrics, timeline) =
                amp::timeline::record(std::time::Duration::from_micros(250), || {
                    trainer.iteration().expect("iteration")
                });
            (metrics.samples_per_s, timeline)
        })
    }
    for (name, (per_s, timeline)) in [
        (
            "the environments stepped whole on the pool",
            one(Whole(task(humanoid, clip))),
        ),
        ("the rollout on two workers", one(task(humanoid, clip))),
    ] {
        println!("time line of one default iteration, {name} ({per_s:.0} samples/s):");
        print!("{}", timeline.render(120));
    }
}

/// The default configuration trained on one thread (environments and kernels) and on
/// `threads`, in the same run, next to stepping the environments alone on as many: how well
/// an iteration uses the second core, and how well the simulation alone would.
fn thread_scaling(
    humanoid: &Arc<sim::Humanoid>,
    clip: &Arc<sim::Clip>,
    iterations: u64,
    threads: usize,
    ceiling: f64,
) {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let (on_one, ceiling_one) = one.install(|| {
        let ceiling_one = env_only(humanoid, clip);
        let rate = measure(
            "default, 1 thread",
            stride_default(),
            task(humanoid, clip),
            iterations,
            ceiling_one,
        );
        (rate, ceiling_one)
    });
    let on_all = measure(
        &format!("default, {threads} threads"),
        stride_default(),
        task(humanoid, clip),
        iterations,
        ceiling,
    );
    println!(
        "threads: default config {on_one:.0} samples/s on 1 thread, {on_all:.0} samples/s on {threads} threads: {:.2}×; stepping alone {ceiling_one:.0} and {ceiling:.0} steps/s: {:.2}×",
        on_all / on_one,
        ceiling / ceiling_one,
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
    let ceiling = env_only(&humanoid, &clip);
    println!("stepping {NUM_ENVS} environments alone on {threads} threads: {ceiling:.0} steps/s");
    let matmul_1024 = matmul_gflops(1024, 1024, 1024);
    let matmul_256 = matmul_gflops(256, 1024, 1024);
    println!(
        "burn-flex matmul ceiling: [1024, 1024]×[1024, 1024] {matmul_1024:.1} GFLOP/s, [256, 1024]×[1024, 1024] {matmul_256:.1} GFLOP/s"
    );
    // [net][rollout?][32 rows, 64 rows]
    let nets: [&[usize]; 2] = [&[256, 256], &[1024, 1024]];
    let ms = nets.map(|hidden| {
        [false, true].map(|rollout| [32, 64].map(|rows| inference_ms(hidden, rows, rollout)))
    });
    let line = |rollout: usize| {
        let [small, big] = [0, 1].map(|net| {
            let [a, b] = ms[net][rollout];
            format!(
                "{}×{} 32 rows {a:.3} ms, 64 rows {b:.3} ms",
                nets[net].len(),
                nets[net][0]
            )
        });
        format!("{small}; {big}")
    };
    println!("policy inference, one forward pass: {}", line(1));
    println!(
        "  through burn (`Mlp::forward`, rows unpadded): {}; the rollout's is {:.2}× and {:.2}× as fast at 32 rows",
        line(0),
        ms[0][0][0] / ms[0][1][0],
        ms[1][0][0] / ms[1][1][0]
    );
    let (burn_ms, ours_ms) = adam_step_ms();
    println!(
        "Adam step of the 2×1024 policy on one thread: burn's {burn_ms:.2} ms, one pass {ours_ms:.2} ms: {:.1}× as fast",
        burn_ms / ours_ms
    );
    let (burn_ms, host_ms) = disc_step_ms();
    println!(
        "discriminator step, 2×1024, 256 + 256 samples: through burn's autodiff {burn_ms:.1} ms, on host buffers {host_ms:.1} ms: {:.2}× as fast",
        burn_ms / host_ms
    );
    if threads > 1 {
        thread_scaling(&humanoid, &clip, iterations, threads, ceiling);
        timelines(&humanoid, &clip);
    }
    let default = stride_default();
    let five_epochs = TrainConfig {
        epochs: 5,
        minibatch_size: 256,
        disc_updates_per_iteration: 4,
        ..default.clone()
    };
    let paper_nets = TrainConfig {
        actor_hidden: vec![1024, 1024],
        critic_hidden: vec![1024, 1024],
        disc_hidden: vec![1024, 1024],
        ..five_epochs.clone()
    };
    let runs = [
        ("default (2×256, 2 epochs of 1024)", default, iterations),
        ("2×256, 5 epochs of 256, 4 disc", five_epochs, iterations),
        (
            "2×1024, 5 epochs of 256, 4 disc",
            paper_nets.clone(),
            iterations.min(3),
        ),
        (
            "2×1024, 5 epochs of 1024, 2 disc",
            TrainConfig {
                minibatch_size: 1024,
                disc_updates_per_iteration: 2,
                ..paper_nets.clone()
            },
            iterations.min(3),
        ),
        (
            "paper (2×1024, minibatch 32)",
            TrainConfig {
                minibatch_size: 32,
                disc_minibatch_size: 32,
                ..paper_nets.clone()
            },
            1,
        ),
    ];
    checkpoint_timing(&humanoid, &clip, iterations);
    for (name, config, iterations) in runs {
        let _ = measure(name, config, task(&humanoid, &clip), iterations, ceiling);
    }
    let needed = 2000.0 * ppo_flops_per_sample(&paper_nets) / 1e9;
    println!(
        "2,000 samples/s with 2×1024 and 5 epochs needs ≥ {needed:.0} GFLOP/s in the PPO update alone: {:.1}× this machine's best matmul",
        needed / matmul_1024.max(matmul_256)
    );
}

/// A default run's checkpoint after `iterations`: taking it (what `stride train` waits for)
/// against writing it to the temporary directory and flushing it to disk (which `stride train`
/// does on another thread). The replay buffer grows by 1,024 samples an iteration up to 100,000;
/// it is most of the file.
fn checkpoint_timing(humanoid: &Arc<sim::Humanoid>, clip: &Arc<sim::Clip>, iterations: u64) {
    let config = TrainConfig {
        budget: Budget::Iterations(iterations),
        ..stride_default()
    };
    let mut trainer = Trainer::new(config, task(humanoid, clip), 1).expect("trainer");
    while !trainer.is_done() {
        trainer.iteration().expect("iteration");
    }
    let path = std::env::temp_dir().join(format!("stride-bench-{}.ckpt", std::process::id()));
    let start = Instant::now();
    let checkpoint = trainer.checkpoint().expect("checkpoint");
    let taken = start.elapsed().as_secs_f64();
    let start = Instant::now();
    checkpoint.write(&path).expect("checkpoint written");
    let written = start.elapsed().as_secs_f64();
    let megabytes = std::fs::metadata(&path).map_or(0.0, |m| m.len() as f64 / 1e6);
    let _ = std::fs::remove_file(&path);
    println!(
        "checkpoint of the default run after {iterations} iterations ({megabytes:.0} MB): taking it {:.0} ms, writing and flushing it {:.0} ms on another thread: {:.1}× less waiting",
        taken * 1e3,
        written * 1e3,
        (taken + written) / taken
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
