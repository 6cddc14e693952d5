//! The training configuration: every number of PPO, the discriminator and the balancer, with
//! the paper's values as defaults and validation that names the offending field.

use balancer::{BalancerConfig, Scheme};
use serde::{Deserialize, Serialize};

/// How long training runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Budget {
    /// A number of PPO iterations.
    Iterations(u64),
    /// A number of environment steps (samples); training stops after the iteration that
    /// reaches it.
    Samples(u64),
}

/// The form of the style reward and, with it, of the discriminator loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum StyleReward {
    /// Least-squares GAN (targets +1 reference, −1 policy); reward `2·max(0, 1 − 0.25·(d − 1)²)`.
    #[default]
    Lsgan,
    /// Binary cross-entropy on logits; reward `−log(max(1 − σ(d), 1e-4))`.
    Log,
}

/// Everything the trainer needs besides the environment and the seed.
///
/// Deserialising fills missing fields with the defaults, so a config file lists only what it
/// changes. Check a hand-built or deserialised config with [`TrainConfig::validate`]
/// ([`crate::Trainer::new`] does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    // ---- run ----
    /// How long to train: `{ iterations = N }` or `{ samples = N }`.
    pub budget: Budget,
    /// Environment steps per environment per iteration (rollout length); the batch holds
    /// `steps_per_env · num_envs` samples.
    pub steps_per_env: usize,

    // ---- networks ----
    /// Hidden layer widths of the policy (ReLU).
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the value function (ReLU).
    pub critic_hidden: Vec<usize>,
    /// Hidden layer widths of the discriminator (ReLU).
    pub disc_hidden: Vec<usize>,
    /// Output layers start with weights uniform in ±this and zero bias, so the first policy is
    /// near the zero action and the first values and logits are near zero.
    pub output_init_scale: f32,

    // ---- policy ----
    /// Standard deviation of the Gaussian policy (per action dimension); the initial value
    /// when `learn_log_std` is on.
    pub action_std: f32,
    /// Train the log standard deviation as a parameter instead of keeping it fixed.
    pub learn_log_std: bool,
    /// Mean actions outside ±this are penalised (the action-bound loss).
    pub action_bound: f32,
    /// Weight of the action-bound loss (squared excess of the mean over the bound, summed over
    /// action dimensions, averaged over samples).
    pub action_bound_weight: f32,

    // ---- PPO ----
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub lambda: f32,
    /// Clip range ε of the probability ratio.
    pub clip: f32,
    /// Passes over the batch per iteration.
    pub epochs: usize,
    /// Samples per PPO minibatch.
    pub minibatch_size: usize,
    /// Adam learning rate of the policy.
    pub actor_lr: f64,
    /// Adam learning rate of the value function.
    pub critic_lr: f64,
    /// Weight of the value loss `½·(V − R)²` (the critic has its own optimiser, so this scales
    /// its step like a learning rate would).
    pub value_loss_weight: f32,
    /// Clip the global gradient norm of each network to this value; `None` for no clipping.
    pub max_grad_norm: Option<f32>,
    /// Normalise advantages to zero mean and unit variance over the whole batch.
    pub normalize_advantages: bool,
    /// Adam ε (CleanRL and burn: 1e-5).
    pub adam_epsilon: f32,

    // ---- observation normalisation ----
    /// Normalised observations are clipped to ±this.
    pub obs_clip: f32,
    /// Stop updating the normalisers after this many samples; `None` never stops.
    pub normalizer_max_samples: Option<u64>,

    // ---- discriminator ----
    /// Form of the style reward and discriminator loss: `lsgan` or `log`.
    pub style_reward: StyleReward,
    /// Adam learning rate of the discriminator.
    pub disc_lr: f64,
    /// Policy samples per discriminator minibatch (the same number of reference samples is
    /// drawn alongside).
    pub disc_minibatch_size: usize,
    /// Discriminator steps per iteration.
    pub disc_updates_per_iteration: usize,
    /// Gradient penalty weight w_gp: the loss adds `w_gp/2 · E‖∇_x D(x)‖²` on reference samples.
    pub disc_grad_penalty: f32,
    /// Logit regularisation: weight of the squared output-layer weights.
    pub disc_logit_reg: f32,
    /// Weight decay of the discriminator's weight matrices (L2, gradient `wd·W`).
    pub disc_weight_decay: f32,
    /// Policy AMP observations kept in the replay buffer.
    pub replay_capacity: usize,
    /// Fraction of each discriminator minibatch's policy samples drawn from the replay buffer
    /// (the rest come from the current iteration).
    pub replay_fraction: f32,

    // ---- balancer ----
    /// The balancing scheme: fixed, basic, bounded, phase, smoothing, full or auto.
    pub scheme: Scheme,
    /// The motion name, for the per-motion α bounds (walk, jog, run).
    pub motion: String,
    /// When set, replaces the scheme's preset entirely (every number of the balancer).
    pub balancer: Option<BalancerConfig>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            budget: Budget::Iterations(2000),
            steps_per_env: 64,
            actor_hidden: vec![1024, 1024],
            critic_hidden: vec![1024, 1024],
            disc_hidden: vec![1024, 1024],
            output_init_scale: 0.01,
            action_std: 0.05,
            learn_log_std: false,
            action_bound: 1.0,
            action_bound_weight: 10.0,
            gamma: 0.95,
            lambda: 0.95,
            clip: 0.2,
            epochs: 5,
            minibatch_size: 512,
            actor_lr: 2e-4,
            critic_lr: 1e-3,
            value_loss_weight: 1.0,
            max_grad_norm: Some(1.0),
            normalize_advantages: true,
            adam_epsilon: 1e-5,
            obs_clip: 5.0,
            normalizer_max_samples: None,
            style_reward: StyleReward::Lsgan,
            disc_lr: 1e-3,
            disc_minibatch_size: 512,
            disc_updates_per_iteration: 10,
            disc_grad_penalty: 10.0,
            disc_logit_reg: 0.05,
            disc_weight_decay: 5e-4,
            replay_capacity: 100_000,
            replay_fraction: 0.5,
            scheme: Scheme::Full,
            motion: "walk".to_owned(),
            balancer: None,
        }
    }
}

/// A configuration the trainer cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field holds a value outside its range.
    #[error("{field} is {value}, expected {expected}")]
    Field {
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    /// The balancer configuration (preset or override) is invalid.
    #[error("balancer: {0}")]
    Balancer(#[from] balancer::ConfigError),
}

impl ConfigError {
    /// The name of the offending field (`balancer.<field>` for balancer errors).
    pub fn field(&self) -> String {
        match self {
            ConfigError::Field { field, .. } => (*field).to_owned(),
            ConfigError::Balancer(e) => format!("balancer.{}", e.field()),
        }
    }
}

fn field(field: &'static str, value: impl std::fmt::Debug, expected: &'static str) -> ConfigError {
    ConfigError::Field {
        field,
        value: format!("{value:?}"),
        expected,
    }
}

impl TrainConfig {
    /// The balancer configuration this run uses: the override if set, else the scheme's preset
    /// for the motion.
    ///
    /// # Errors
    ///
    /// The scheme needs motion bounds and the motion has none built in, or the override is
    /// invalid.
    pub fn balancer_config(&self) -> Result<BalancerConfig, ConfigError> {
        let config = match self.balancer {
            Some(config) => config,
            None => BalancerConfig::for_motion(self.scheme, &self.motion)?,
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    ///
    /// [`ConfigError::Field`] naming the field, or [`ConfigError::Balancer`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |name: &'static str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(field(name, v, "a finite number > 0"))
            }
        };
        let non_negative = |name: &'static str, v: f32| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(field(name, v, "a finite number >= 0"))
            }
        };
        let lr = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(field(name, v, "a finite learning rate > 0"))
            }
        };
        let count = |name: &'static str, v: usize| {
            if v > 0 {
                Ok(())
            } else {
                Err(field(name, v, "a count >= 1"))
            }
        };
        let widths = |name: &'static str, v: &[usize]| {
            if v.contains(&0) {
                Err(field(name, v, "hidden widths >= 1"))
            } else {
                Ok(())
            }
        };
        match self.budget {
            Budget::Iterations(0) | Budget::Samples(0) => {
                return Err(field("budget", self.budget, "a budget >= 1"));
            }
            _ => {}
        }
        count("steps_per_env", self.steps_per_env)?;
        widths("actor_hidden", &self.actor_hidden)?;
        widths("critic_hidden", &self.critic_hidden)?;
        widths("disc_hidden", &self.disc_hidden)?;
        if self.disc_hidden.is_empty() {
            // The gradient penalty's explicit input gradient is written for a ReLU MLP with at
            // least one hidden layer; a linear discriminator has a constant input gradient.
            return Err(field(
                "disc_hidden",
                &self.disc_hidden,
                "at least one hidden layer",
            ));
        }
        non_negative("output_init_scale", self.output_init_scale)?;
        positive("action_std", self.action_std)?;
        positive("action_bound", self.action_bound)?;
        non_negative("action_bound_weight", self.action_bound_weight)?;
        for (name, v) in [("gamma", self.gamma), ("lambda", self.lambda)] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(field(name, v, "a number in [0, 1]"));
            }
        }
        positive("clip", self.clip)?;
        count("epochs", self.epochs)?;
        count("minibatch_size", self.minibatch_size)?;
        lr("actor_lr", self.actor_lr)?;
        lr("critic_lr", self.critic_lr)?;
        positive("value_loss_weight", self.value_loss_weight)?;
        if let Some(norm) = self.max_grad_norm {
            positive("max_grad_norm", norm)?;
        }
        positive("adam_epsilon", self.adam_epsilon)?;
        positive("obs_clip", self.obs_clip)?;
        lr("disc_lr", self.disc_lr)?;
        count("disc_minibatch_size", self.disc_minibatch_size)?;
        non_negative("disc_grad_penalty", self.disc_grad_penalty)?;
        non_negative("disc_logit_reg", self.disc_logit_reg)?;
        non_negative("disc_weight_decay", self.disc_weight_decay)?;
        count("replay_capacity", self.replay_capacity)?;
        if !(self.replay_fraction.is_finite() && (0.0..=1.0).contains(&self.replay_fraction)) {
            return Err(field(
                "replay_fraction",
                self.replay_fraction,
                "a number in [0, 1]",
            ));
        }
        self.balancer_config()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        TrainConfig::default().validate().unwrap();
    }

    #[test]
    fn errors_name_the_field() {
        let config = TrainConfig {
            gamma: 1.5,
            ..TrainConfig::default()
        };
        let err = config.validate().unwrap_err();
        assert_eq!(err.field(), "gamma");
        assert!(err.to_string().contains("gamma is 1.5"), "{err}");

        let config = TrainConfig {
            motion: "cartwheel".into(),
            ..TrainConfig::default()
        };
        let err = config.validate().unwrap_err();
        assert_eq!(err.field(), "balancer.bounds");

        let config = TrainConfig {
            disc_hidden: vec![],
            ..TrainConfig::default()
        };
        assert_eq!(config.validate().unwrap_err().field(), "disc_hidden");
    }

    #[test]
    fn serde_fills_defaults_and_refuses_unknown_fields() {
        let config: TrainConfig =
            serde_json::from_str(r#"{"gamma": 0.99, "budget": {"samples": 1000}}"#).unwrap();
        assert_eq!(config.gamma, 0.99);
        assert_eq!(config.budget, Budget::Samples(1000));
        assert_eq!(config.lambda, 0.95);
        let err = serde_json::from_str::<TrainConfig>(r#"{"gama": 0.99}"#).unwrap_err();
        assert!(err.to_string().contains("gama"), "{err}");
    }
}
