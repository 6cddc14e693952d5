//! The training loop: rollout, style rewards, the balancer, PPO and the discriminator, one
//! iteration per call.

use std::time::Instant;

use balancer::{Balancer, IterationRewards, mix};
use burn::tensor::Device;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::config::{Budget, ConfigError, TrainConfig};
use crate::cpu_time::process_cpu_seconds;
use crate::disc::{DiscLearner, Replay, style_reward};
use crate::env::{Done, EnvError, ReferenceMotion, StepBuffers, VecEnv};
use crate::metrics::IterationMetrics;
use crate::nets::{Actor, InferenceMlp, Mlp};
use crate::normalizer::Normalizer;
use crate::ppo::{PpoBatch, PpoLearner, current_log_std, gae};
use crate::rng::{TrainRng, fill_standard_normal, seeded};
use crate::rollout::{Carry, Policy, Rollout, observe, rollout};
use crate::timeline::{self, Phase};

/// Why training cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error("invalid training configuration: {0}")]
    Config(#[from] ConfigError),
    /// The environment failed.
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    /// The environment's sizes do not fit (zero, or changed buffers).
    #[error("environment {what} is {got}, expected {expected}")]
    Shape {
        what: &'static str,
        expected: String,
        got: String,
    },
    /// A network to start from does not fit the trainer's (its sizes or numbers).
    #[error("the {what} is {got}, expected {expected}")]
    Network {
        what: &'static str,
        expected: String,
        got: String,
    },
    /// The environment returned NaN or infinity (an exploded simulation should end its episode
    /// as a failure instead); training stops before the value poisons the networks.
    #[error("environment {env} returned a non-finite {what} ({value})")]
    NonFinite {
        what: &'static str,
        env: usize,
        value: f32,
    },
    /// An update left a loss, a gradient norm or a parameter NaN or infinite: the networks
    /// diverged. The trainer is not to be checkpointed or trained further after it; the last
    /// checkpoint taken before it holds finite networks.
    #[error("training diverged at iteration {iteration}: the {network}'s {quantity} is not finite")]
    Diverged {
        iteration: u64,
        network: &'static str,
        quantity: &'static str,
    },
    /// A policy run by another runtime (an exported file) failed.
    #[error("the policy could not be run: {0}")]
    Inference(String),
}

/// The sizes of the environment a trainer was built for.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Environments stepped together.
    pub num_envs: usize,
    /// Policy observation length.
    pub obs_dim: usize,
    /// Action length.
    pub action_dim: usize,
    /// AMP observation length (two frames).
    pub amp_obs_dim: usize,
    /// Names of the environment's extra metrics.
    pub extra_metrics: Vec<String>,
}

impl Dims {
    /// The sizes `env` reports.
    pub fn of<E: VecEnv + ?Sized>(env: &E) -> Self {
        Self {
            num_envs: env.num_envs(),
            obs_dim: env.obs_dim(),
            action_dim: env.action_dim(),
            amp_obs_dim: env.amp_obs_dim(),
            extra_metrics: env.extra_metric_names(),
        }
    }

    fn check_nonzero(&self) -> Result<(), TrainError> {
        for (what, v) in [
            ("num_envs", self.num_envs),
            ("obs_dim", self.obs_dim),
            ("action_dim", self.action_dim),
            ("amp_obs_dim", self.amp_obs_dim),
        ] {
            if v == 0 {
                return Err(TrainError::Shape {
                    what,
                    expected: ">= 1".into(),
                    got: "0".into(),
                });
            }
        }
        Ok(())
    }
}

/// A trained network with its input normalisation, as plain numbers for another runtime:
/// `x ↦ ((x − shift)·scale).clamp(−clip, clip)` in `f32`, then the layers with ReLU between
/// them — what [`Trainer::mean_actions`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportedNetwork {
    pub shift: Vec<f32>,
    pub scale: Vec<f32>,
    pub clip: f32,
    pub layers: Vec<crate::nets::DenseLayer>,
}

impl ExportedNetwork {
    fn new(norm: &Normalizer, net: &Mlp) -> Self {
        let (shift, scale) = norm.shift_scale();
        ExportedNetwork {
            shift,
            scale,
            clip: norm.clip(),
            layers: net.dense_layers(),
        }
    }
}

/// The networks, optimisers and statistics — everything that learns.
pub(crate) struct Learners {
    pub actor: Actor,
    pub critic: Mlp,
    pub disc: Mlp,
    pub actor_optim: Adam,
    pub critic_optim: Adam,
    pub disc_optim: Adam,
    pub obs_norm: Normalizer,
    pub amp_norm: Normalizer,
    pub replay: Replay,
    pub balancer: Balancer,
}

/// Progress counters and the per-environment episode bookkeeping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Progress {
    pub iteration: u64,
    pub samples: u64,
    /// Steps so far of each environment's running episode.
    pub episode_len: Vec<u64>,
    /// Task return so far of each environment's running episode.
    pub episode_return: Vec<f64>,
}

/// PPO + AMP training of a policy on an environment, with the balancer weighting task
/// against style reward.
///
/// One seed fixes everything the trainer draws (network initialisation, action noise,
/// minibatch order, discriminator samples, reference clip times); with one worker thread
/// (`RAYON_NUM_THREADS=1`) and an environment that is itself seeded, a run is reproducible,
/// and one resumed from a checkpoint continues exactly as if it had not stopped (when the
/// environment supports [`VecEnv::snapshot`]).
pub struct Trainer<E> {
    pub(crate) config: TrainConfig,
    pub(crate) env: E,
    pub(crate) dims: Dims,
    pub(crate) device: Device,
    pub(crate) learners: Learners,
    pub(crate) rng: TrainRng,
    pub(crate) seed: u64,
    /// The environments' current raw observations, `[num_envs, obs_dim]`.
    pub(crate) obs: Vec<f32>,
    pub(crate) progress: Progress,
    step_buffers: StepBuffers,
}

impl<E: VecEnv + ReferenceMotion + Send> Trainer<E> {
    /// A trainer at iteration 0: networks drawn from `seed`, environments reset.
    ///
    /// # Errors
    ///
    /// An invalid configuration, an environment with a zero size, or a failed reset.
    pub fn new(config: TrainConfig, mut env: E, seed: u64) -> Result<Self, TrainError> {
        config.validate()?;
        let dims = Dims::of(&env);
        dims.check_nonzero()?;
        let device = Device::flex().autodiff();
        let mut rng = seeded(seed);
        // Drawn in a fixed order from the trainer's generator (see `nets`).
        let actor = Actor::new(dims.obs_dim, dims.action_dim, &config, &mut rng, &device);
        let critic = Mlp::new(
            dims.obs_dim,
            &config.critic_hidden,
            1,
            config.output_init_scale,
            &mut rng,
            &device,
        );
        let disc = Mlp::new(
            dims.amp_obs_dim,
            &config.disc_hidden,
            1,
            config.output_init_scale,
            &mut rng,
            &device,
        );
        let learners = Learners {
            actor,
            critic,
            disc,
            actor_optim: Adam::new(config.adam_epsilon),
            critic_optim: Adam::new(config.adam_epsilon),
            disc_optim: Adam::new(config.adam_epsilon),
            obs_norm: Normalizer::new(dims.obs_dim, config.obs_clip),
            amp_norm: Normalizer::new(dims.amp_obs_dim, config.obs_clip),
            replay: Replay::new(dims.amp_obs_dim, config.replay_capacity),
            balancer: Balancer::new(config.balancer_config()?)
                .map_err(|e| TrainError::Config(ConfigError::Balancer(e)))?,
        };
        let mut obs = vec![0.0; dims.num_envs * dims.obs_dim];
        env.reset(&mut obs)?;
        let mut trainer = Self::assemble(config, env, dims, device, learners, rng, seed, obs);
        let max_samples = trainer.config.normalizer_max_samples;
        observe(&mut trainer.learners.obs_norm, max_samples, &trainer.obs);
        Ok(trainer)
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn assemble(
        config: TrainConfig,
        env: E,
        dims: Dims,
        device: Device,
        learners: Learners,
        rng: TrainRng,
        seed: u64,
        obs: Vec<f32>,
    ) -> Self {
        let step_buffers = StepBuffers::new(&env);
        let progress = Progress {
            iteration: 0,
            samples: 0,
            episode_len: vec![0; dims.num_envs],
            episode_return: vec![0.0; dims.num_envs],
        };
        Self {
            config,
            env,
            dims,
            device,
            learners,
            rng,
            seed,
            obs,
            progress,
            step_buffers,
        }
    }

    fn amp_normalizer_active(&self) -> bool {
        self.config
            .normalizer_max_samples
            .is_none_or(|max| self.learners.amp_norm.count() < max as f64)
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// The seed the run started from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The environment's sizes.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The environment, mutably (e.g. to change a curriculum; not part of checkpoints).
    pub fn env_mut(&mut self) -> &mut E {
        &mut self.env
    }

    /// Gives the environment back.
    pub fn into_env(self) -> E {
        self.env
    }

    /// Starts from `from`'s policy, value, discriminator and normalisers instead of the
    /// networks drawn at [`Trainer::new`]: a run of the same network sizes and actions whose
    /// observation may be shorter (an imitation run warm-starting a steered one, whose extra
    /// inputs start with zero weights and unit variance). The optimisers, the replay buffer,
    /// the balancer and the counters stay fresh. Call it before the first iteration.
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] naming what differs (the observation may only grow).
    pub fn warm_start<F>(&mut self, from: &Trainer<F>) -> Result<(), TrainError> {
        let shape = |what: &'static str, expected: String, got: String| TrainError::Shape {
            what,
            expected,
            got,
        };
        let (ours, their_dims) = (&self.dims, &from.dims);
        for (what, a, b) in [
            ("action_dim", ours.action_dim, their_dims.action_dim),
            ("amp_obs_dim", ours.amp_obs_dim, their_dims.amp_obs_dim),
        ] {
            if a != b {
                return Err(shape(what, a.to_string(), b.to_string()));
            }
        }
        if their_dims.obs_dim > ours.obs_dim {
            return Err(shape(
                "obs_dim",
                format!("at most {}", ours.obs_dim),
                their_dims.obs_dim.to_string(),
            ));
        }
        let (mine, other) = (&self.config, &from.config);
        for (what, a, b) in [
            ("actor_hidden", &mine.actor_hidden, &other.actor_hidden),
            ("critic_hidden", &mine.critic_hidden, &other.critic_hidden),
            ("disc_hidden", &mine.disc_hidden, &other.disc_hidden),
        ] {
            if a != b {
                return Err(shape(what, format!("{a:?}"), format!("{b:?}")));
            }
        }
        if self.learners.actor.log_std.is_some() != from.learners.actor.log_std.is_some() {
            return Err(shape(
                "learn_log_std",
                mine.learn_log_std.to_string(),
                other.learn_log_std.to_string(),
            ));
        }
        let theirs = &from.learners;
        let device = &self.device;
        let widen = |net: &Mlp, d_in: usize| {
            net.widened(d_in, device)
                .expect("the sizes were checked above")
        };
        self.learners.actor.mean = widen(&theirs.actor.mean, ours.obs_dim);
        self.learners.actor.log_std = theirs.actor.log_std.clone();
        self.learners.critic = widen(&theirs.critic, ours.obs_dim);
        self.learners.disc = widen(&theirs.disc, ours.amp_obs_dim);
        self.learners.obs_norm = theirs
            .obs_norm
            .widened(ours.obs_dim)
            .expect("the sizes were checked above");
        self.learners.amp_norm = theirs.amp_norm.clone();
        Ok(())
    }

    /// Starts from an exported policy (and value function, when the export has one) instead
    /// of the networks drawn at [`Trainer::new`]: `policy`'s layers become the actor's mean,
    /// its normaliser the observation normaliser, as if it had seen `samples` observations
    /// (the export's training samples, so new ones move it as they would have moved the
    /// original's). The observation may be longer than the export's, as in
    /// [`warm_start`](Self::warm_start). The discriminator, the value function without
    /// `value`, the optimisers and the rest stay fresh. Call it before the first iteration.
    ///
    /// # Errors
    ///
    /// [`TrainError::Network`] naming what differs from this trainer's networks.
    pub fn warm_start_exported(
        &mut self,
        policy: &ExportedNetwork,
        value: Option<&ExportedNetwork>,
        samples: u64,
    ) -> Result<(), TrainError> {
        let dims = self.dims.clone();
        let device = self.device.clone();
        let network = |what: &'static str,
                       net: &ExportedNetwork,
                       hidden: &[usize],
                       d_out: usize|
         -> Result<(Mlp, Normalizer), TrainError> {
            let shape = |expected: String, got: String| TrainError::Network {
                what,
                expected,
                got,
            };
            let sizes = |hidden: &[usize], d_out: usize| format!("{hidden:?} then {d_out}");
            let (got_out, got_hidden) = match net.layers.split_last() {
                Some((last, hidden)) => (last.d_out, hidden.iter().map(|l| l.d_out).collect()),
                None => (0, Vec::new()),
            };
            if got_hidden != hidden || got_out != d_out {
                return Err(shape(sizes(hidden, d_out), sizes(&got_hidden, got_out)));
            }
            let d_in = net.shift.len();
            if net.layers.first().map(|l| l.d_in) != Some(d_in) || d_in > dims.obs_dim {
                return Err(shape(
                    format!("at most {} inputs", dims.obs_dim),
                    format!("{d_in} inputs"),
                ));
            }
            let mlp = Mlp::from_dense_layers(net.layers.clone(), dims.obs_dim, &device)
                .ok_or_else(|| {
                    shape(
                        "layers whose numbers fit their sizes".into(),
                        "others".into(),
                    )
                })?;
            let norm = Normalizer::from_shift_scale(
                &net.shift,
                &net.scale,
                net.clip,
                samples.max(1) as f64,
            )
            .and_then(|n| n.widened(dims.obs_dim))
            .ok_or_else(|| {
                shape(
                    "a finite normaliser with positive scales".into(),
                    "another".into(),
                )
            })?;
            Ok((mlp, norm))
        };
        let (actor, obs_norm) = network(
            "policy network",
            policy,
            &self.config.actor_hidden,
            dims.action_dim,
        )?;
        let critic = value
            .map(|v| network("value network", v, &self.config.critic_hidden, 1))
            .transpose()?;
        self.learners.actor.mean = actor;
        self.learners.obs_norm = obs_norm;
        if let Some((critic, _)) = critic {
            self.learners.critic = critic;
        }
        Ok(())
    }

    /// Iterations completed.
    pub fn iterations_done(&self) -> u64 {
        self.progress.iteration
    }

    /// Environment steps taken.
    pub fn samples_done(&self) -> u64 {
        self.progress.samples
    }

    /// The current task weight.
    pub fn alpha(&self) -> f32 {
        self.learners.balancer.alpha()
    }

    /// The balancer, with its state.
    pub fn balancer(&self) -> &Balancer {
        &self.learners.balancer
    }

    /// The running statistics the discriminator's inputs are normalised with.
    pub fn amp_normalizer(&self) -> &Normalizer {
        &self.learners.amp_norm
    }

    /// Changes the budget (e.g. to extend a resumed run).
    ///
    /// # Errors
    ///
    /// A zero budget.
    pub fn set_budget(&mut self, budget: Budget) -> Result<(), ConfigError> {
        let config = TrainConfig {
            budget,
            ..self.config.clone()
        };
        config.validate()?;
        self.config = config;
        Ok(())
    }

    /// Changes the Adam learning rates (the policy's, the value function's and the
    /// discriminator's) from the next update on: what a run resumed from its last good
    /// checkpoint after diverging needs. The optimisers' moments are kept.
    ///
    /// # Errors
    ///
    /// A rate that is not finite and positive (naming the field).
    pub fn set_learning_rates(
        &mut self,
        actor_lr: f64,
        critic_lr: f64,
        disc_lr: f64,
    ) -> Result<(), ConfigError> {
        let config = TrainConfig {
            actor_lr,
            critic_lr,
            disc_lr,
            ..self.config.clone()
        };
        config.validate()?;
        self.config = config;
        Ok(())
    }

    /// Fraction of the budget done, in [0, 1].
    pub fn progress(&self) -> f32 {
        let fraction = match self.config.budget {
            Budget::Iterations(n) => self.progress.iteration as f64 / n as f64,
            Budget::Samples(n) => self.progress.samples as f64 / n as f64,
        };
        fraction.clamp(0.0, 1.0) as f32
    }

    /// Whether the budget is used up.
    pub fn is_done(&self) -> bool {
        match self.config.budget {
            Budget::Iterations(n) => self.progress.iteration >= n,
            Budget::Samples(n) => self.progress.samples >= n,
        }
    }

    /// The policy's mean network with its observation normaliser, as host numbers.
    pub fn exported_policy(&self) -> ExportedNetwork {
        ExportedNetwork::new(&self.learners.obs_norm, &self.learners.actor.mean)
    }

    /// The value function with the observation normaliser, as host numbers.
    pub fn exported_value(&self) -> ExportedNetwork {
        ExportedNetwork::new(&self.learners.obs_norm, &self.learners.critic)
    }

    /// The discriminator (logits) with its AMP-observation normaliser, as host numbers.
    pub fn exported_discriminator(&self) -> ExportedNetwork {
        ExportedNetwork::new(&self.learners.amp_norm, &self.learners.disc)
    }

    /// The policy's mean actions for raw observations (`[rows, obs_dim]`), normalised with the
    /// current statistics; no noise.
    pub fn mean_actions(&self, obs: &[f32]) -> Vec<f32> {
        let rows = obs.len() / self.dims.obs_dim;
        let x = self.learners.obs_norm.normalize(obs);
        InferenceMlp::new(&self.learners.actor.mean).forward_host(&x, rows)
    }

    /// The value function on raw observations.
    pub fn values(&self, obs: &[f32]) -> Vec<f32> {
        let rows = obs.len() / self.dims.obs_dim;
        let x = self.learners.obs_norm.normalize(obs);
        InferenceMlp::new(&self.learners.critic).forward_host(&x, rows)
    }

    /// Discriminator logits of raw AMP observations (`[rows, amp_obs_dim]`).
    pub fn disc_logits(&self, amp_obs: &[f32]) -> Vec<f32> {
        let rows = amp_obs.len() / self.dims.amp_obs_dim;
        let x = self.learners.amp_norm.normalize(amp_obs);
        InferenceMlp::new(&self.learners.disc).forward_host(&x, rows)
    }

    /// Style rewards of raw AMP observations.
    pub fn style_rewards(&self, amp_obs: &[f32]) -> Vec<f32> {
        style_reward(&self.disc_logits(amp_obs), self.config.style_reward)
    }

    /// Runs one iteration: a rollout of `steps_per_env` steps in every environment, the style
    /// rewards, the balancer update and reward mixing, the PPO update and the discriminator
    /// update.
    ///
    /// # Errors
    ///
    /// The environment failed, returned buffers of the wrong size or a non-finite value. The
    /// trainer's state is then partly advanced; restart from a checkpoint.
    pub fn iteration(&mut self) -> Result<IterationMetrics, TrainError> {
        let _phase = timeline::enter(Phase::Trainer);
        let start = Instant::now();
        let cpu_start = process_cpu_seconds();
        let Dims {
            num_envs: n,
            action_dim,
            ..
        } = self.dims;
        let n_extra = self.dims.extra_metrics.len();
        let steps = self.config.steps_per_env;
        let rows = n * steps;
        let progress = self.progress();
        let mut time_sim = 0.0;
        let mut time_inference = 0.0;
        let mut cpu_sim = 0.0;
        let mut cpu_inference = 0.0;

        // ---- rollout (no autodiff) ----
        let t = Instant::now();
        let cpu = process_cpu_seconds();
        let inference = timeline::enter(Phase::Inference);
        let actor = InferenceMlp::new(&self.learners.actor.mean);
        let critic = InferenceMlp::new(&self.learners.critic);
        let log_std = current_log_std(&self.learners.actor, action_dim, &self.config);
        let std: Vec<f32> = log_std.iter().map(|s| s.exp()).collect();
        drop(inference);
        time_inference += t.elapsed().as_secs_f64();
        cpu_inference += process_cpu_seconds() - cpu;

        // The action noise of every step, drawn as the steps would draw it, so the rollout is
        // the same on one thread or two.
        let mut noise = vec![0.0f32; rows * action_dim];
        for step_noise in noise.chunks_exact_mut(n * action_dim) {
            fill_standard_normal(&mut self.rng, step_noise);
        }
        let policy = Policy {
            actor: &actor,
            critic: &critic,
            std: &std,
            log_std: &log_std,
        };
        let carry = Carry {
            obs: &mut self.obs,
            obs_norm: &mut self.learners.obs_norm,
            normalizer_max_samples: self.config.normalizer_max_samples,
            step_buffers: &mut self.step_buffers,
        };
        let rolled = rollout(&mut self.env, &policy, &noise, carry, &self.dims, steps)?;
        let split_metrics = self.env.take_split_metrics();
        time_sim += rolled.times.sim;
        time_inference += rolled.times.inference;
        cpu_sim += rolled.times.cpu_sim;
        cpu_inference += rolled.times.cpu_inference;
        let Rollout {
            obs: obs_buf,
            actions: actions_buf,
            log_probs,
            values,
            task,
            dones,
            amp_obs: amp_buf,
            extra,
            timeouts,
            ..
        } = rolled;

        // Episode bookkeeping, in step order.
        let mut extra_sum = vec![0.0f64; n_extra];
        for (i, v) in extra.iter().enumerate() {
            extra_sum[i % n_extra] += f64::from(*v);
        }
        let mut completed_len = Vec::new();
        let mut completed_return = Vec::new();
        let mut falls = 0u64;
        for (row, (&reward, &done)) in task.iter().zip(&dones).enumerate() {
            let e = row % n;
            self.progress.episode_len[e] += 1;
            self.progress.episode_return[e] += f64::from(reward);
            if done.is_done() {
                completed_len.push(self.progress.episode_len[e] as f64);
                completed_return.push(self.progress.episode_return[e]);
                self.progress.episode_len[e] = 0;
                self.progress.episode_return[e] = 0.0;
            }
            if done == Done::Failure {
                falls += 1;
            }
        }
        let timeout_rows: Vec<usize> = timeouts.iter().map(|(row, _)| *row).collect();
        let mut timeout_obs: Vec<f32> = timeouts.into_iter().flat_map(|(_, o)| o).collect();
        self.progress.samples += rows as u64;

        // ---- bootstrap values and style rewards ----
        let t = Instant::now();
        let cpu = process_cpu_seconds();
        let inference = timeline::enter(Phase::Inference);
        let mut terminal_values = vec![0.0f32; rows];
        if !timeout_rows.is_empty() {
            self.learners.obs_norm.normalize_in_place(&mut timeout_obs);
            let v = critic.forward_host(&timeout_obs, timeout_rows.len());
            for (&row, value) in timeout_rows.iter().zip(v) {
                terminal_values[row] = value;
            }
        }
        let last_obs = self.learners.obs_norm.normalize(&self.obs);
        let last_values = critic.forward_host(&last_obs, n);
        let amp_normalized = self.learners.amp_norm.normalize(&amp_buf);
        let logits = InferenceMlp::new(&self.learners.disc).forward_host(&amp_normalized, rows);
        let style = style_reward(&logits, self.config.style_reward);
        drop(inference);
        time_inference += t.elapsed().as_secs_f64();
        cpu_inference += process_cpu_seconds() - cpu;

        // ---- the balancer: α from this iteration's rewards, then the mixed reward ----
        let t = Instant::now();
        let balancer_phase = timeline::enter(Phase::Balancer);
        let balancer = &mut self.learners.balancer;
        let (alpha, alpha_raw) =
            match balancer.update(IterationRewards::from_batch(&task, &style, progress)) {
                Ok(update) => (update.alpha, update.alpha_raw),
                // A non-finite reward: the balancer counts the refusal and keeps α.
                Err(_) => (balancer.alpha(), balancer.alpha_raw()),
            };
        let mut rewards = vec![0.0f32; rows];
        mix(alpha, &task, &style, &mut rewards);
        drop(balancer_phase);
        let time_balancer = t.elapsed().as_secs_f64();

        // ---- the updates: PPO and the discriminator side by side ----
        // Each alone keeps 1.4–1.6 of two cores busy (the elementwise work and the small
        // layers run on one); together they fill both. The discriminator draws from a
        // generator split off the trainer's, so a seeded run still repeats.
        let t = Instant::now();
        let cpu = process_cpu_seconds();
        let mut disc_rng = seeded(self.rng.next_u64());
        let reference_count =
            self.config.disc_updates_per_iteration * self.config.disc_minibatch_size;
        let update_amp_normalizer = self.amp_normalizer_active();
        let Learners {
            actor,
            critic,
            disc,
            actor_optim,
            critic_optim,
            disc_optim,
            amp_norm,
            replay,
            ..
        } = &mut self.learners;
        let (config, rng, env) = (&self.config, &mut self.rng, &mut self.env);
        let ((ppo_stats, explained_variance, time_ppo), disc_side) = rayon::join(
            || {
                let _phase = timeline::enter(Phase::Ppo);
                let t = Instant::now();
                let (mut advantages, returns) = gae(
                    &rewards,
                    &values,
                    &dones,
                    &terminal_values,
                    &last_values,
                    n,
                    config.gamma,
                    config.lambda,
                );
                let explained_variance = explained_variance(&values, &returns);
                if config.normalize_advantages {
                    normalize(&mut advantages);
                }
                let mut learner = PpoLearner {
                    actor,
                    critic,
                    actor_optim,
                    critic_optim,
                };
                let batch = PpoBatch {
                    obs: &obs_buf,
                    actions: &actions_buf,
                    log_probs: &log_probs,
                    advantages: &advantages,
                    returns: &returns,
                };
                let stats = learner.update(&batch, config, rng);
                (stats, explained_variance, t.elapsed().as_secs_f64())
            },
            // The reference draw is on this side too: it is a few milliseconds of
            // kinematics that would otherwise leave one core idle before the join.
            || -> Result<_, TrainError> {
                let _phase = timeline::enter(Phase::Disc);
                let t = Instant::now();
                let reference = draw_disc_reference(
                    env,
                    reference_count,
                    amp_norm,
                    update_amp_normalizer,
                    &amp_buf,
                    &mut disc_rng,
                )?;
                let mut learner = DiscLearner {
                    disc,
                    optim: disc_optim,
                    normalizer: amp_norm,
                    replay,
                };
                let stats = learner.update(&amp_buf, &reference, config, &mut disc_rng);
                Ok((stats, t.elapsed().as_secs_f64()))
            },
        );
        let (disc_stats, time_disc) = disc_side?;
        let diverged = |network, quantity| TrainError::Diverged {
            iteration: self.progress.iteration + 1,
            network,
            quantity,
        };
        for (network, quantity, value) in [
            (
                "policy",
                "loss",
                ppo_stats.policy_loss + ppo_stats.action_bound_loss,
            ),
            ("policy", "gradient norm", ppo_stats.actor_grad_norm),
            ("value function", "loss", ppo_stats.value_loss),
            (
                "value function",
                "gradient norm",
                ppo_stats.critic_grad_norm,
            ),
            ("discriminator", "loss", disc_stats.loss),
            ("discriminator", "gradient norm", disc_stats.grad_norm),
        ] {
            if !value.is_finite() {
                return Err(diverged(network, quantity));
            }
        }
        for (network, optim) in [
            ("policy", &mut *actor_optim),
            ("value function", &mut *critic_optim),
            ("discriminator", &mut *disc_optim),
        ] {
            if optim.take_non_finite() {
                return Err(diverged(network, "parameters"));
            }
        }
        let time_update = t.elapsed().as_secs_f64();
        let cpu_update = process_cpu_seconds() - cpu;

        self.progress.iteration += 1;
        let time_total = start.elapsed().as_secs_f64();
        let cpu_total = process_cpu_seconds() - cpu_start;
        let mean = |xs: &[f32]| xs.iter().map(|&x| f64::from(x)).sum::<f64>() / xs.len() as f64;
        let mean64 = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
        let episode_length = if completed_len.is_empty() {
            mean64(
                &self
                    .progress
                    .episode_len
                    .iter()
                    .map(|&l| l as f64)
                    .collect::<Vec<_>>(),
            )
        } else {
            mean64(&completed_len)
        };
        let balancer = &self.learners.balancer;
        Ok(IterationMetrics {
            iteration: self.progress.iteration,
            samples: self.progress.samples,
            alpha: f64::from(alpha),
            alpha_raw: f64::from(alpha_raw),
            task_reward: mean(&task),
            disc_reward: mean(&style),
            reward: mean(&rewards),
            episode_length,
            episode_task_return: if completed_return.is_empty() {
                f64::NAN
            } else {
                mean64(&completed_return)
            },
            episodes: completed_len.len() as u64,
            falls,
            samples_per_s: rows as f64 / time_total,
            task_ema: f64::from(balancer.task_ema()),
            style_ema: f64::from(balancer.style_ema()),
            balancer_skipped: balancer.skipped(),
            policy_loss: ppo_stats.policy_loss,
            value_loss: ppo_stats.value_loss,
            action_bound_loss: ppo_stats.action_bound_loss,
            approx_kl: ppo_stats.approx_kl,
            clip_fraction: ppo_stats.clip_fraction,
            explained_variance,
            actor_grad_norm: ppo_stats.actor_grad_norm,
            critic_grad_norm: ppo_stats.critic_grad_norm,
            disc_loss: disc_stats.loss,
            disc_grad_penalty: disc_stats.grad_penalty,
            disc_accuracy: disc_stats.accuracy,
            disc_logit_reference: disc_stats.logit_reference,
            disc_logit_policy: disc_stats.logit_policy,
            disc_grad_norm: disc_stats.grad_norm,
            time_simulation_s: time_sim,
            time_inference_s: time_inference,
            time_ppo_s: time_ppo,
            time_disc_s: time_disc,
            time_balancer_s: time_balancer,
            time_total_s: time_total,
            time_update_s: time_update,
            cpu_update_s: cpu_update,
            cpu_simulation_s: cpu_sim,
            cpu_inference_s: cpu_inference,
            cpu_total_s: cpu_total,
            extra: self
                .dims
                .extra_metrics
                .iter()
                .cloned()
                .zip(extra_sum.iter().map(|s| s / rows as f64))
                .chain(split_metrics)
                .collect(),
        })
    }

    /// Trains until the budget is used up, calling `on_iteration` after every iteration; stops
    /// early when it returns `false`.
    ///
    /// # Errors
    ///
    /// As [`Trainer::iteration`].
    pub fn train(
        &mut self,
        mut on_iteration: impl FnMut(&Self, &IterationMetrics) -> bool,
    ) -> Result<(), TrainError> {
        while !self.is_done() {
            let metrics = self.iteration()?;
            if !on_iteration(self, &metrics) {
                break;
            }
        }
        Ok(())
    }
}

/// The reference samples (raw) for an iteration's `count` discriminator samples, drawn from
/// `env` with `rng`. With `update_normalizer` the discriminator's normaliser then learns from
/// them and from the rollout's policy samples `amp_obs`: a feature the clip holds constant (a
/// joint that never moves) would otherwise be scaled by ε alone, and the discriminator would
/// tell the policy apart by that feature's noise.
fn draw_disc_reference<E: ReferenceMotion + ?Sized>(
    env: &mut E,
    count: usize,
    normalizer: &mut Normalizer,
    update_normalizer: bool,
    amp_obs: &[f32],
    rng: &mut TrainRng,
) -> Result<Vec<f32>, TrainError> {
    let mut reference = vec![0.0f32; count * normalizer.dim()];
    if count == 0 {
        return Ok(reference);
    }
    env.sample_reference(count, rng, &mut reference)?;
    if update_normalizer {
        normalizer.update(&reference);
        normalizer.update(amp_obs);
    }
    Ok(reference)
}

/// `1 − Var(R − V)/Var(R)`: 1 for perfect values, 0 for a constant guess.
fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let var = |xs: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = xs.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let var_r = var(&mut returns.iter().map(|&r| f64::from(r)));
    let var_d = var(&mut returns
        .iter()
        .zip(values)
        .map(|(&r, &v)| f64::from(r) - f64::from(v)));
    if var_r > 0.0 {
        1.0 - var_d / var_r
    } else {
        f64::NAN
    }
}

/// Shifts and scales `xs` to zero mean and unit variance.
fn normalize(xs: &mut [f32]) {
    let n = xs.len() as f64;
    let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = xs
        .iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / n;
    let scale = 1.0 / (var.sqrt() + 1e-8);
    for x in xs {
        *x = ((f64::from(*x) - mean) * scale) as f32;
    }
}
