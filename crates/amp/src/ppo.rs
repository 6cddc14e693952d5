//! Proximal policy optimisation: generalised advantage estimation over the rollout, then
//! epochs of minibatch steps on the clipped surrogate, the value loss and the action-bound
//! penalty.

use burn::optim::GradientsParams;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use rand::Rng;

use crate::adam::Adam;
use crate::clip::grad_norm_and_clip_factor;
use crate::config::TrainConfig;
use crate::env::Done;
use crate::nets::{Actor, Mlp, tensor2};
use crate::rng::permutation;

/// `½·ln(2π)`, the per-dimension constant of the Gaussian log-density.
const HALF_LN_TAU: f32 = 0.918_938_5;

/// GAE(λ) advantages and the returns the value function is trained on.
///
/// Every buffer is time-major, `[steps, num_envs]` flattened (index `t·num_envs + e`), except
/// `last_values` (`[num_envs]`, the values of the observations after the last step).
/// At a [`Done::Failure`] the return after the step is zero; at a [`Done::TimeOut`] it is
/// bootstrapped from `terminal_values` (the value of the episode's last observation); in both
/// cases the advantage does not run on into the next episode.
///
/// Returns `(advantages, returns)` with `returns = advantages + values`.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[Done],
    terminal_values: &[f32],
    last_values: &[f32],
    num_envs: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let len = rewards.len();
    assert!(
        values.len() == len && dones.len() == len && terminal_values.len() == len,
        "rollout buffers of equal length expected"
    );
    assert_eq!(last_values.len(), num_envs);
    assert_eq!(len % num_envs, 0);
    let steps = len / num_envs;
    let mut advantages = vec![0.0f32; len];
    for (e, &last_value) in last_values.iter().enumerate() {
        let mut carry = 0.0f32; // the advantage of the next step, γλ-discounted below
        for t in (0..steps).rev() {
            let i = t * num_envs + e;
            let next_value = if t + 1 < steps {
                values[i + num_envs]
            } else {
                last_value
            };
            let (bootstrap, next_nonterminal) = match dones[i] {
                Done::Running => (next_value, 1.0),
                Done::TimeOut => (terminal_values[i], 0.0),
                Done::Failure => (0.0, 0.0),
            };
            let delta = rewards[i] + gamma * bootstrap - values[i];
            carry = delta + gamma * lambda * next_nonterminal * carry;
            advantages[i] = carry;
        }
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    (advantages, returns)
}

/// One iteration's flattened training data for the policy and value function.
pub(crate) struct PpoBatch<'a> {
    /// `[n, obs_dim]`, normalised as the policy saw them.
    pub obs: &'a [f32],
    /// `[n, action_dim]`.
    pub actions: &'a [f32],
    /// `[n]`: log π_old(a|s) at rollout time.
    pub log_probs: &'a [f32],
    /// `[n]`.
    pub advantages: &'a [f32],
    /// `[n]`.
    pub returns: &'a [f32],
}

/// Averages over the minibatch steps of one PPO update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PpoStats {
    /// The clipped surrogate loss (negated objective).
    pub policy_loss: f64,
    /// `½·(V − R)²`.
    pub value_loss: f64,
    /// Mean squared excess of the mean action over the bound.
    pub action_bound_loss: f64,
    /// `E[(r − 1) − ln r]`, an estimate of KL(π_old‖π).
    pub approx_kl: f64,
    /// Fraction of samples whose ratio was clipped.
    pub clip_fraction: f64,
    /// Global gradient norm of the policy before clipping.
    pub actor_grad_norm: f64,
    /// Global gradient norm of the value function before clipping.
    pub critic_grad_norm: f64,
    /// Minibatch steps taken.
    pub steps: usize,
}

/// The policy's log-density of `actions` given the mean: `[m, action_dim] → [m, 1]`.
fn log_prob(actor: &Actor, mean: Tensor<2>, actions: Tensor<2>, fixed_log_std: f32) -> Tensor<2> {
    let action_dim = mean.dims()[1];
    let constant = action_dim as f32 * HALF_LN_TAU;
    match &actor.log_std {
        Some(log_std) => {
            let log_std = log_std.val();
            let std = log_std.clone().exp().unsqueeze_dim::<2>(0);
            let z = (actions - mean) / std;
            let log_std_sum = log_std.sum().unsqueeze_dim::<2>(0);
            (z.powi_scalar(2).sum_dim(1).mul_scalar(-0.5) - log_std_sum).sub_scalar(constant)
        }
        None => {
            let z = (actions - mean).div_scalar(fixed_log_std.exp());
            z.powi_scalar(2)
                .sum_dim(1)
                .mul_scalar(-0.5)
                .sub_scalar(constant + action_dim as f32 * fixed_log_std)
        }
    }
}

/// The host-side log-density of an action drawn as `mean + std·noise`: it depends only on the
/// noise and the log-stds.
pub(crate) fn log_prob_of_noise(noise: &[f32], log_std: &[f32]) -> f32 {
    let quad: f32 = noise.iter().map(|z| z * z).sum();
    let log_std_sum: f32 = log_std.iter().sum();
    -0.5 * quad - log_std_sum - noise.len() as f32 * HALF_LN_TAU
}

fn gather(src: &[f32], dim: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * dim);
    for &i in idx {
        out.extend_from_slice(&src[i * dim..(i + 1) * dim]);
    }
    out
}

/// The policy and value function with their optimisers.
pub(crate) struct PpoLearner<'a> {
    pub actor: &'a mut Actor,
    pub critic: &'a mut Mlp,
    pub actor_optim: &'a mut Adam,
    pub critic_optim: &'a mut Adam,
}

impl PpoLearner<'_> {
    /// `config.epochs` passes over `batch` in random minibatches.
    pub fn update(
        &mut self,
        batch: &PpoBatch<'_>,
        config: &TrainConfig,
        rng: &mut dyn Rng,
        device: &Device,
    ) -> PpoStats {
        let n = batch.log_probs.len();
        let mut stats = PpoStats::default();
        for _epoch in 0..config.epochs {
            let order = permutation(rng, n);
            for idx in order.chunks(config.minibatch_size) {
                // The actor's and the critic's losses share no parameters, so each network
                // takes its own backward pass and optimiser step, side by side: small matrix
                // products run on one thread, and this keeps a second core busy.
                let (actor, critic) = (&mut *self.actor, &mut *self.critic);
                let (actor_optim, critic_optim) = (&mut *self.actor_optim, &mut *self.critic_optim);
                let (a, (v_loss, critic_norm)) = rayon::join(
                    || actor_step(actor, actor_optim, batch, idx, config, device),
                    || critic_step(critic, critic_optim, batch, idx, config, device),
                );
                stats.policy_loss += f64::from(a.policy_loss);
                stats.value_loss += f64::from(v_loss);
                stats.action_bound_loss += f64::from(a.action_bound_loss);
                stats.approx_kl += f64::from(a.approx_kl);
                stats.clip_fraction += f64::from(a.clip_fraction);
                stats.actor_grad_norm += f64::from(a.grad_norm);
                stats.critic_grad_norm += f64::from(critic_norm);
                stats.steps += 1;
            }
        }
        let k = stats.steps.max(1) as f64;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.action_bound_loss /= k;
        stats.approx_kl /= k;
        stats.clip_fraction /= k;
        stats.actor_grad_norm /= k;
        stats.critic_grad_norm /= k;
        stats
    }
}

/// What one actor step reports.
struct ActorStepStats {
    policy_loss: f32,
    action_bound_loss: f32,
    approx_kl: f32,
    clip_fraction: f32,
    grad_norm: f32,
}

impl PpoBatch<'_> {
    fn rows(&self) -> usize {
        self.log_probs.len()
    }

    /// Rows `idx` of `src` (`dim` columns) as a tensor.
    fn gathered(&self, src: &[f32], idx: &[usize], device: &Device) -> Tensor<2> {
        let dim = src.len() / self.rows().max(1);
        tensor2(gather(src, dim, idx), idx.len(), dim, device)
    }
}

/// One minibatch step of the actor on the clipped surrogate and the action-bound penalty.
fn actor_step(
    actor: &mut Actor,
    optim: &mut Adam,
    batch: &PpoBatch<'_>,
    idx: &[usize],
    config: &TrainConfig,
    device: &Device,
) -> ActorStepStats {
    let obs = batch.gathered(batch.obs, idx, device);
    let actions = batch.gathered(batch.actions, idx, device);
    let old_log_probs = batch.gathered(batch.log_probs, idx, device);
    let advantages = batch.gathered(batch.advantages, idx, device);

    // ALGO: clipped surrogate objective.
    let mean = actor.forward(obs);
    let new_log_probs = log_prob(actor, mean.clone(), actions, config.action_std.ln());
    let log_ratio = new_log_probs - old_log_probs;
    let ratio = log_ratio.clone().exp();
    let pg_loss1 = -advantages.clone() * ratio.clone();
    let pg_loss2 = -advantages * ratio.clone().clamp(1.0 - config.clip, 1.0 + config.clip);
    let pg_loss = pg_loss1.max_pair(pg_loss2).mean();

    // Action-bound penalty: squared excess of the mean action beyond ±bound.
    let bound = config.action_bound;
    let excess = relu(mean.clone().sub_scalar(bound)) + relu((-mean).sub_scalar(bound));
    let bound_loss = excess.powi_scalar(2).sum_dim(1).mean();
    let loss = pg_loss.clone() + bound_loss.clone().mul_scalar(config.action_bound_weight);

    // Diagnostics, read before the graph is consumed.
    let ratio_host = ratio.inner();
    let log_ratio_host = log_ratio.inner();
    let approx_kl = (ratio_host.clone().sub_scalar(1.0) - log_ratio_host)
        .mean()
        .into_scalar::<f32>();
    let clip_fraction = ratio_host
        .sub_scalar(1.0)
        .abs()
        .greater_elem(config.clip)
        .float()
        .mean()
        .into_scalar::<f32>();

    let mut grads = loss.backward();
    let actor_grads = GradientsParams::from_module(&mut grads, &*actor);
    let (grad_norm, clip) = grad_norm_and_clip_factor(&*actor, &actor_grads, config.max_grad_norm);
    *actor = optim.step(
        config.actor_lr as f32,
        std::mem::take(actor),
        actor_grads,
        clip,
    );
    ActorStepStats {
        policy_loss: pg_loss.into_scalar::<f32>(),
        action_bound_loss: bound_loss.into_scalar::<f32>(),
        approx_kl,
        clip_fraction,
        grad_norm,
    }
}

/// One minibatch step of the critic on the value loss; returns the loss (before its weight)
/// and the gradient norm.
fn critic_step(
    critic: &mut Mlp,
    optim: &mut Adam,
    batch: &PpoBatch<'_>,
    idx: &[usize],
    config: &TrainConfig,
    device: &Device,
) -> (f32, f32) {
    let obs = batch.gathered(batch.obs, idx, device);
    let returns = batch.gathered(batch.returns, idx, device);
    let values = critic.forward(obs);
    let v_loss = (values - returns).powi_scalar(2).mean().mul_scalar(0.5);
    let mut grads = v_loss
        .clone()
        .mul_scalar(config.value_loss_weight)
        .backward();
    let critic_grads = GradientsParams::from_module(&mut grads, &*critic);
    let (grad_norm, clip) =
        grad_norm_and_clip_factor(&*critic, &critic_grads, config.max_grad_norm);
    *critic = optim.step(
        config.critic_lr as f32,
        std::mem::take(critic),
        critic_grads,
        clip,
    );
    (v_loss.into_scalar::<f32>(), grad_norm)
}

/// The log-stds the policy samples with: the trained ones, or the fixed one repeated.
pub(crate) fn current_log_std(actor: &Actor, action_dim: usize, config: &TrainConfig) -> Vec<f32> {
    match &actor.log_std {
        Some(p) => p
            .val()
            .inner()
            .into_data()
            .try_into_vec::<f32>()
            .expect("the crate's tensors are f32"),
        None => vec![config.action_std.ln(); action_dim],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_bootstraps_time_outs_and_not_failures() {
        // One env, three steps: run, time-out, failure.
        let rewards = [1.0, 1.0, 1.0];
        let values = [0.5, 0.5, 0.5];
        let dones = [Done::Running, Done::TimeOut, Done::Failure];
        let terminal_values = [0.0, 2.0, 9.0]; // 9.0 must be ignored (failure)
        let (gamma, lambda) = (0.9, 0.8);
        let (adv, ret) = gae(
            &rewards,
            &values,
            &dones,
            &terminal_values,
            &[7.0],
            1,
            gamma,
            lambda,
        );
        let a2 = 1.0 - 0.5; // failure: no bootstrap
        let a1 = 1.0 + gamma * 2.0 - 0.5; // time-out: terminal value, chain cut
        let a0 = (1.0 + gamma * 0.5 - 0.5) + gamma * lambda * a1;
        for (got, want) in adv.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-6, "{adv:?}");
        }
        assert!((ret[0] - (a0 + 0.5)).abs() < 1e-6);
    }

    #[test]
    fn gae_runs_into_the_last_value_and_keeps_envs_apart() {
        // Two envs interleaved, two steps, no dones: λ = 1 gives discounted returns.
        let rewards = [1.0, 0.0, 1.0, 0.0];
        let values = [0.0; 4];
        let dones = [Done::Running; 4];
        let (_, ret) = gae(
            &rewards,
            &values,
            &dones,
            &[0.0; 4],
            &[10.0, 20.0],
            2,
            0.5,
            1.0,
        );
        assert!((ret[0] - (1.0 + 0.5 * 1.0 + 0.25 * 10.0)).abs() < 1e-6);
        assert!((ret[1] - (0.25 * 20.0)).abs() < 1e-6);
        assert!((ret[2] - (1.0 + 0.5 * 10.0)).abs() < 1e-6);
    }

    #[test]
    fn log_prob_of_noise_is_the_gaussian_density() {
        let noise = [0.3f32, -1.2];
        let log_std = [0.1f32, -0.5];
        let mut want = 0.0f64;
        for (z, s) in noise.iter().zip(&log_std) {
            let sigma = f64::from(*s).exp();
            let x = f64::from(*z) * sigma;
            want += -0.5 * (x / sigma).powi(2) - sigma.ln() - 0.5 * std::f64::consts::TAU.ln();
        }
        assert!((f64::from(log_prob_of_noise(&noise, &log_std)) - want).abs() < 1e-5);
    }
}
