//! PPO and the AMP discriminator on burn's CPU backend, with the balancer in the loop.
//!
//! WIP.

pub mod checkpoint;
mod clip;
pub mod config;
pub mod denormals;
pub mod disc;
pub mod env;
pub mod eval;
pub mod humanoid;
pub mod metrics;
pub mod nets;
pub mod normalizer;
pub mod ppo;
pub mod rng;
pub mod trainer;

pub use checkpoint::CheckpointError;
pub use config::{Budget, ConfigError, StyleReward, TrainConfig};
pub use env::{Done, EnvError, ReferenceMotion, StepBuffers, VecEnv};
pub use eval::EvalReport;
pub use humanoid::HumanoidTask;
pub use metrics::IterationMetrics;
pub use trainer::{Dims, TrainError, Trainer};
