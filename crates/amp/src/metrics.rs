//! What one training iteration reports, under stable names (the columns of `metrics.csv`).

/// The metrics of one iteration. Rewards are per-step means over the iteration's batch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationMetrics {
    /// Iterations completed, this one included (1 for the first).
    pub iteration: u64,
    /// Environment steps taken since the start of training, this iteration's included.
    pub samples: u64,
    /// The task weight α the iteration's rewards were mixed with.
    pub alpha: f64,
    /// The balancer's softmax output before bounds and smoothing.
    pub alpha_raw: f64,
    /// Mean task reward r_t per step.
    pub task_reward: f64,
    /// Mean style (discriminator) reward r_s per step: the paper's "discriminator reward".
    pub disc_reward: f64,
    /// Mean mixed reward `α·r_t + (1−α)·r_s` per step.
    pub reward: f64,
    /// Mean length (steps) of the episodes that ended in this iteration; when none ended, the
    /// mean age of the running episodes (a lower bound).
    pub episode_length: f64,
    /// Mean undiscounted task return of the episodes that ended in this iteration (NaN when
    /// none ended).
    pub episode_task_return: f64,
    /// Episodes that ended in this iteration.
    pub episodes: u64,
    /// Of those, how many ended in failure (falls).
    pub falls: u64,
    /// Environment steps per second of wall time over the whole iteration.
    pub samples_per_s: f64,
    /// The balancer's EMA of |r_t|.
    pub task_ema: f64,
    /// The balancer's EMA of |r_s|.
    pub style_ema: f64,
    /// Balancer updates refused so far for non-finite rewards (α then stays where it was).
    pub balancer_skipped: u64,
    /// PPO clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss `½·(V − R)²`.
    pub value_loss: f64,
    /// Action-bound penalty (before its weight).
    pub action_bound_loss: f64,
    /// Estimated KL(π_old‖π) over the update.
    pub approx_kl: f64,
    /// Fraction of ratios outside the clip range.
    pub clip_fraction: f64,
    /// `1 − Var(R − V)/Var(R)` of the rollout's values.
    pub explained_variance: f64,
    /// Mean global gradient norm of the policy (before clipping).
    pub actor_grad_norm: f64,
    /// Mean global gradient norm of the value function (before clipping).
    pub critic_grad_norm: f64,
    /// Discriminator total loss.
    pub disc_loss: f64,
    /// `E‖∇ₓD‖²` on reference samples.
    pub disc_grad_penalty: f64,
    /// Discriminator accuracy (reference D > 0, policy D < 0).
    pub disc_accuracy: f64,
    /// Mean logit of reference samples.
    pub disc_logit_reference: f64,
    /// Mean logit of policy samples.
    pub disc_logit_policy: f64,
    /// Mean global gradient norm of the discriminator (before clipping).
    pub disc_grad_norm: f64,
    /// Seconds in the environment (steps and resets).
    pub time_simulation_s: f64,
    /// Seconds in network inference for the rollout (policy, values, style rewards).
    pub time_inference_s: f64,
    /// Seconds in GAE and the PPO update.
    pub time_ppo_s: f64,
    /// Seconds in reference sampling and the discriminator update (which runs beside PPO's).
    pub time_disc_s: f64,
    /// Seconds in the balancer update and reward mixing.
    pub time_balancer_s: f64,
    /// Wall seconds of the whole iteration.
    pub time_total_s: f64,
    /// Wall seconds of the two updates, which run side by side: less than `time_ppo_s` +
    /// `time_disc_s` when they overlap.
    pub time_update_s: f64,
    /// CPU seconds of all the process's threads during the updates; over `time_update_s`, the
    /// cores they kept busy (NaN where the platform has no process CPU clock).
    pub cpu_update_s: f64,
    /// CPU seconds of the whole iteration; over `time_total_s`, the cores it kept busy.
    pub cpu_total_s: f64,
    /// CPU seconds during `time_simulation_s` (not in `metrics.csv`, whose columns stay those
    /// of [`IterationMetrics::COLUMNS`] so that older runs resume). Summed over many short
    /// intervals with two threads at work, this and `cpu_inference_s` can be well off: Linux's
    /// process clock takes in another thread's time on a core only at its next tick or switch.
    /// [`crate::timeline`] reads every thread's own clock.
    pub cpu_simulation_s: f64,
    /// CPU seconds during `time_inference_s` (not in `metrics.csv` either).
    pub cpu_inference_s: f64,
    /// Per-step values the environment reports (e.g. `pose_error`), averaged over the batch,
    /// under the environment's names.
    pub extra: Vec<(String, f64)>,
}

impl IterationMetrics {
    /// The names of the fixed columns, in the order of [`IterationMetrics::values`]. Extra
    /// metrics follow them under their own names.
    pub const COLUMNS: [&'static str; 38] = [
        "iteration",
        "samples",
        "alpha",
        "alpha_raw",
        "task_reward",
        "disc_reward",
        "reward",
        "episode_length",
        "episode_task_return",
        "episodes",
        "falls",
        "samples_per_s",
        "task_ema",
        "style_ema",
        "balancer_skipped",
        "policy_loss",
        "value_loss",
        "action_bound_loss",
        "approx_kl",
        "clip_fraction",
        "explained_variance",
        "actor_grad_norm",
        "critic_grad_norm",
        "disc_loss",
        "disc_grad_penalty",
        "disc_accuracy",
        "disc_logit_reference",
        "disc_logit_policy",
        "disc_grad_norm",
        "time_simulation_s",
        "time_inference_s",
        "time_ppo_s",
        "time_disc_s",
        "time_balancer_s",
        "time_total_s",
        "time_update_s",
        "cpu_update_s",
        "cpu_total_s",
    ];

    /// The fixed columns' values, in the order of [`IterationMetrics::COLUMNS`].
    pub fn values(&self) -> [f64; 38] {
        [
            self.iteration as f64,
            self.samples as f64,
            self.alpha,
            self.alpha_raw,
            self.task_reward,
            self.disc_reward,
            self.reward,
            self.episode_length,
            self.episode_task_return,
            self.episodes as f64,
            self.falls as f64,
            self.samples_per_s,
            self.task_ema,
            self.style_ema,
            self.balancer_skipped as f64,
            self.policy_loss,
            self.value_loss,
            self.action_bound_loss,
            self.approx_kl,
            self.clip_fraction,
            self.explained_variance,
            self.actor_grad_norm,
            self.critic_grad_norm,
            self.disc_loss,
            self.disc_grad_penalty,
            self.disc_accuracy,
            self.disc_logit_reference,
            self.disc_logit_policy,
            self.disc_grad_norm,
            self.time_simulation_s,
            self.time_inference_s,
            self.time_ppo_s,
            self.time_disc_s,
            self.time_balancer_s,
            self.time_total_s,
            self.time_update_s,
            self.cpu_update_s,
            self.cpu_total_s,
        ]
    }

    /// Every metric as `(name, value)`: the fixed columns, then the extra ones.
    pub fn named_values(&self) -> Vec<(String, f64)> {
        Self::COLUMNS
            .iter()
            .map(|c| (*c).to_owned())
            .zip(self.values())
            .chain(self.extra.iter().cloned())
            .collect()
    }

    /// The value of a metric by name (fixed or extra).
    pub fn get(&self, name: &str) -> Option<f64> {
        if let Some(i) = Self::COLUMNS.iter().position(|c| *c == name) {
            return Some(self.values()[i]);
        }
        self.extra.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// A copy without the clock fields (`samples_per_s`, `time_*`, `cpu_*`), for comparing runs
    /// that must be identical.
    pub fn without_timings(&self) -> Self {
        Self {
            samples_per_s: 0.0,
            time_simulation_s: 0.0,
            time_inference_s: 0.0,
            time_ppo_s: 0.0,
            time_disc_s: 0.0,
            time_balancer_s: 0.0,
            time_total_s: 0.0,
            time_update_s: 0.0,
            cpu_update_s: 0.0,
            cpu_total_s: 0.0,
            cpu_simulation_s: 0.0,
            cpu_inference_s: 0.0,
            ..self.clone()
        }
    }
}
