//! Evaluation: episodes with the mean action (no exploration noise), scored with the same
//! style reward and environment metrics as training.

use burn::module::Module;
use burn::tensor::Device;

use crate::disc::style_reward;
use crate::env::{Done, ReferenceMotion, StepBuffers, VecEnv};
use crate::nets::forward_host;
use crate::trainer::{Dims, TrainError, Trainer};

/// The outcome of [`Trainer::evaluate`]. Per-step means are over the steps of the counted
/// episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalReport {
    /// Episodes counted (the first ones to finish, across all environments).
    pub episodes: usize,
    /// Mean style (discriminator) reward per step.
    pub disc_reward: f64,
    /// Mean task reward per step.
    pub task_reward: f64,
    /// Mean episode length in steps.
    pub episode_length: f64,
    /// Episodes that ended in failure.
    pub falls: usize,
    /// Environment metrics (e.g. `pose_error`), per-step means, under the environment's names.
    pub extra: Vec<(String, f64)>,
    /// Frames of the first episode of environment 0 ([`VecEnv::trajectory_frame`]), from the
    /// reset up to (not including) the state after its last step; empty when the environment
    /// records none.
    pub trajectory: Vec<Vec<f32>>,
    /// Whether the step limit stopped evaluation before `episodes` episodes finished.
    pub truncated: bool,
}

#[derive(Clone, Default)]
struct Running {
    steps: u64,
    style: f64,
    task: f64,
    extra: Vec<f64>,
}

impl<E: VecEnv + ReferenceMotion> Trainer<E> {
    /// Runs `env` (which may be the training environment's twin with other settings, e.g. no
    /// random starts) with the mean action until `episodes` episodes have finished or each
    /// environment has taken `max_steps` steps. Learning state is not touched: the
    /// normalisers are read, not updated.
    ///
    /// # Errors
    ///
    /// `env` has other observation, action or AMP sizes than the training environment, or
    /// fails.
    pub fn evaluate<V: VecEnv>(
        &self,
        env: &mut V,
        episodes: usize,
        max_steps: usize,
    ) -> Result<EvalReport, TrainError> {
        let dims = Dims::of(env);
        for (what, got, expected) in [
            ("obs_dim", dims.obs_dim, self.dims.obs_dim),
            ("action_dim", dims.action_dim, self.dims.action_dim),
            ("amp_obs_dim", dims.amp_obs_dim, self.dims.amp_obs_dim),
        ] {
            if got != expected {
                return Err(TrainError::Shape {
                    what,
                    expected: expected.to_string(),
                    got: got.to_string(),
                });
            }
        }
        let n = dims.num_envs;
        let n_extra = dims.extra_metrics.len();
        let device = Device::flex();
        let actor = self.learners.actor.mean.valid();
        let disc = self.learners.disc.valid();
        let mut obs = vec![0.0f32; n * dims.obs_dim];
        env.reset(&mut obs)?;
        let mut buffers = StepBuffers::new(env);
        let mut running = vec![
            Running {
                extra: vec![0.0; n_extra],
                ..Running::default()
            };
            n
        ];
        let mut report = EvalReport {
            extra: dims
                .extra_metrics
                .iter()
                .map(|n| (n.clone(), 0.0))
                .collect(),
            ..EvalReport::default()
        };
        let mut recording = true;
        if let Some(frame) = env.trajectory_frame(0) {
            report.trajectory.push(frame);
        }
        let (mut steps_counted, mut length_sum) = (0u64, 0u64);
        let mut step = 0;
        while report.episodes < episodes && step < max_steps {
            step += 1;
            let x = self.learners.obs_norm.normalize(&obs);
            let actions = forward_host(&actor, &x, n, &device);
            env.step(&actions, &mut buffers)?;
            let amp = self.learners.amp_norm.normalize(&buffers.amp_obs);
            let style = style_reward(
                &forward_host(&disc, &amp, n, &device),
                self.config.style_reward,
            );
            for e in 0..n {
                let r = &mut running[e];
                r.steps += 1;
                r.style += f64::from(style[e]);
                r.task += f64::from(buffers.task_reward[e]);
                for (k, s) in r.extra.iter_mut().enumerate() {
                    *s += f64::from(buffers.extra[e * n_extra + k]);
                }
                let done = buffers.done[e];
                if e == 0 && recording {
                    if done.is_done() {
                        recording = false;
                    } else if let Some(frame) = env.trajectory_frame(0) {
                        report.trajectory.push(frame);
                    }
                }
                if done.is_done() {
                    if report.episodes < episodes {
                        report.episodes += 1;
                        report.falls += usize::from(done == Done::Failure);
                        steps_counted += r.steps;
                        length_sum += r.steps;
                        report.disc_reward += r.style;
                        report.task_reward += r.task;
                        for (k, s) in r.extra.iter().enumerate() {
                            report.extra[k].1 += s;
                        }
                    }
                    *r = Running {
                        extra: vec![0.0; n_extra],
                        ..Running::default()
                    };
                }
            }
            obs.copy_from_slice(&buffers.obs);
        }
        report.truncated = report.episodes < episodes;
        if steps_counted > 0 {
            let s = steps_counted as f64;
            report.disc_reward /= s;
            report.task_reward /= s;
            for (_, v) in &mut report.extra {
                *v /= s;
            }
            report.episode_length = length_sum as f64 / report.episodes as f64;
        }
        Ok(report)
    }
}
