//! PPO and the AMP discriminator on burn's CPU backend (`flex`), with the
//! [`balancer`] weighting the task reward against the style reward every iteration.
//!
//! This crate is the learning half of stride: give it an environment that implements
//! [`VecEnv`] (a batch of environments stepped together) and [`ReferenceMotion`] (reference
//! AMP observations from the motion clips), and a [`Trainer`] runs Adversarial Motion Priors:
//! a Gaussian policy and a value function trained with PPO, a discriminator trained to tell
//! reference transitions from the policy's, and a reward per step of
//! `α·r_task + (1−α)·r_style` with α from the balancer.
//!
//! What it is not: it has no simulator (the `sim` crate has it; [`humanoid::HumanoidTask`]
//! puts it behind the traits, and the tests use a pure-Rust toy task), no command line,
//! progress bars or signal handling (the CLI's job: it gets an [`IterationMetrics`] per
//! iteration with stable column names, writes them to `metrics.csv` and, in the format
//! [`tensorboard`] defines here so that tests and other tools can read it back, to TensorBoard
//! event files), and no GPU support.
//!
//! # One iteration ([`Trainer::iteration`])
//!
//! 1. Rollout: `steps_per_env` steps of every environment with one batched forward pass of the
//!    policy and value function per step; actions `μ + σ·ε` with the noise drawn on the host.
//!    With two threads and an environment that splits ([`VecEnv::split_mut`]), two workers
//!    each act for half of the environments and step them, the first one done taking what is
//!    left of the other's, meeting twice a step for the observation normaliser; the rollout is
//!    the same bit for bit.
//! 2. Style rewards of the rollout's AMP observations: LSGAN `2·max(0, 1 − 0.25·(d − 1)²)` or
//!    the log form `−log(max(1 − σ(d), 1e-4))` ([`StyleReward`]).
//! 3. The balancer gets the batch means ([`balancer::IterationRewards::from_batch`], with the
//!    fraction of the budget done as progress) and returns α; the rewards are mixed with it.
//! 4. GAE(λ) (bootstrapped at time-outs from the terminal observation's value, not at failures),
//!    then epochs of minibatch PPO steps: clipped surrogate, value loss, action-bound penalty,
//!    global gradient-norm clipping, Adam with separate learning rates ([`adam::Adam`], one pass
//!    per parameter), on host copies of the two networks with the backward pass written out
//!    (`host_net`) rather than through burn's autodiff; at small minibatches each wide layer's
//!    weight gradient is stepped a block of rows at a time, never written out whole.
//! 5. Discriminator steps: reference samples against policy samples from this rollout and the
//!    replay buffer; gradient penalty on reference samples, logit regularisation, weight decay,
//!    on a host copy of the network with the penalty's double backward pass written out
//!    (`host_disc`; [`disc::disc_loss`] is the same loss through burn, which the tests hold it
//!    to).
//!
//! Observations are normalised with running statistics ([`normalizer::Normalizer`]; the
//! discriminator's over reference and policy samples alike) saved in
//! checkpoints with everything else ([`Trainer::save_checkpoint`], [`Trainer::load_checkpoint`];
//! [`Trainer::checkpoint`] takes one in memory, to be written on another thread). The rollout
//! runs the networks through [`nets::InferenceMlp`], a copy laid out for small batches.
//! [`Trainer::evaluate`] runs episodes with the mean action.
//!
//! # Example
//!
//! ```no_run
//! # fn run<E: amp::VecEnv + amp::ReferenceMotion + Send>(env: E) -> Result<(), Box<dyn std::error::Error>> {
//! use amp::{Budget, TrainConfig, Trainer};
//!
//! let config = TrainConfig {
//!     budget: Budget::Samples(10_000_000),
//!     motion: "walk".into(),
//!     ..TrainConfig::default()
//! };
//! let mut trainer = Trainer::new(config, env, 42)?;
//! while !trainer.is_done() {
//!     let metrics = trainer.iteration()?;
//!     println!("{} α={:.3} disc_reward={:.3}", metrics.iteration, metrics.alpha, metrics.disc_reward);
//!     if metrics.iteration % 100 == 0 {
//!         trainer.save_checkpoint("run/checkpoint.amp")?;
//!     }
//! }
//! # Ok(()) }
//! ```
//!
//! # Threads and determinism
//!
//! burn-flex runs its kernels on rayon's current pool (set the size with `RAYON_NUM_THREADS` or
//! run inside `ThreadPool::install`); small matrix products stay on one thread. The trainer
//! draws every random number from its own serialisable generator seeded by the `seed` argument
//! (initial weights, action noise, minibatch order, discriminator and reference samples) and
//! never uses burn's process-global generator, so with one thread and a seeded environment a
//! run is reproducible, and a run resumed from a checkpoint reproduces the uninterrupted one
//! bit for bit when the environment implements [`VecEnv::snapshot`]. Denormal flushing
//! ([`denormals`]) is left to the caller.

pub mod adam;
pub mod checkpoint;
mod clip;
pub mod config;
pub mod cpu_time;
pub mod denormals;
pub mod disc;
pub mod env;
pub mod eval;
mod host_disc;
mod host_net;
pub mod humanoid;
pub mod metrics;
pub mod nets;
pub mod normalizer;
pub mod ppo;
pub mod rng;
mod rollout;
pub mod tensorboard;
pub mod time_warp;
pub mod timeline;
pub mod trainer;

pub use adam::Adam;
pub use checkpoint::{Checkpoint, CheckpointError};
pub use clip::{clip_global_grad_norm, global_grad_norm};
pub use config::{Budget, ConfigError, StyleReward, TrainConfig};
pub use env::{
    Done, EnvError, JointPositions, ReferenceMotion, RootPositions, StepBuffers, VecEnv, VecEnvPart,
};
pub use eval::{
    EpisodeEnd, EvalReport, PathFigures, PolicyResult, RootPath, evaluate_with,
    falls_by_start_phase,
};
pub use humanoid::HumanoidTask;
pub use metrics::IterationMetrics;
pub use trainer::{Dims, ExportedNetwork, TrainError, Trainer};
