//! Proximal policy optimisation: generalised advantage estimation over the rollout, then
//! epochs of minibatch steps on the clipped surrogate, the value loss and the action-bound
//! penalty.

use rand::Rng;

use crate::adam::{Adam, HostParam};
use crate::config::TrainConfig;
use crate::env::Done;
use crate::host_net::{HostNet, assign_parameters, squared_sum};
use crate::nets::{Actor, Mlp};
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

/// The trained log-std on the host, with its gradient.
struct HostLogStd {
    values: Vec<f32>,
    grad: Vec<f32>,
}

impl PpoLearner<'_> {
    /// `config.epochs` passes over `batch` in random minibatches, on host copies of the two
    /// networks ([`HostNet`]) written back at the end.
    pub fn update(
        &mut self,
        batch: &PpoBatch<'_>,
        config: &TrainConfig,
        rng: &mut dyn Rng,
    ) -> PpoStats {
        let n = batch.log_probs.len();
        let mut actor = HostNet::new(&self.actor.mean);
        let mut log_std = self.actor.log_std.is_some().then(|| {
            let values = current_log_std(self.actor, actor.output_dim(), config);
            HostLogStd {
                grad: vec![0.0; values.len()],
                values,
            }
        });
        let mut critic = HostNet::new(self.critic);
        let mut stats = PpoStats::default();
        for _epoch in 0..config.epochs {
            let order = permutation(rng, n);
            for idx in order.chunks(config.minibatch_size) {
                // The actor's and the critic's losses share no parameters, so each network
                // takes its own backward pass and optimiser step, side by side: small matrix
                // products run on one thread, and this keeps a second core busy.
                let (actor_optim, critic_optim) = (&mut *self.actor_optim, &mut *self.critic_optim);
                let (a, (v_loss, critic_norm)) = rayon::join(
                    || {
                        actor_step(
                            &mut actor,
                            log_std.as_mut(),
                            actor_optim,
                            batch,
                            idx,
                            config,
                        )
                    },
                    || critic_step(&mut critic, critic_optim, batch, idx, config),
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
        let actor_values = actor.values().chain(log_std.map(|l| l.values));
        *self.actor = assign_parameters(std::mem::take(self.actor), actor_values);
        *self.critic = assign_parameters(std::mem::take(self.critic), critic.values());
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
#[derive(Debug)]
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

    /// Rows `idx` of `src` (`dim` columns, from the batch's row count).
    fn gathered(&self, src: &[f32], idx: &[usize]) -> Vec<f32> {
        let dim = src.len() / self.rows().max(1);
        gather(src, dim, idx)
    }
}

/// The clipped surrogate and the action-bound penalty of a minibatch, and their gradients
/// with respect to the mean actions (`mean` and `grad_mean` both `[m, action_dim]`) and to the
/// trained log-std (added to `grad_log_std` when there is one).
///
/// With `z = (a − μ)/σ`, `ln π = −½·Σz² − Σ ln σ − const`: `∂ln π/∂μ = z/σ` and
/// `∂ln π/∂ln σ = z² − 1`. The surrogate of a row is `max(−A·r, −A·clip(r))` with
/// `r = exp(ln π − ln π_old)`; its gradient is `−A·r·∂ln π` where the first term is the larger
/// (or they tie, inside the clip range) and zero where the clipped one is.
#[allow(clippy::too_many_arguments)]
fn surrogate_gradient(
    mean: &[f32],
    actions: &[f32],
    old_log_probs: &[f32],
    advantages: &[f32],
    log_std: &[f32],
    config: &TrainConfig,
    grad_mean: &mut [f32],
    mut grad_log_std: Option<&mut [f32]>,
) -> ActorStepStats {
    let m = old_log_probs.len();
    let dim = log_std.len();
    let inv_m = 1.0 / m as f32;
    let inv_std: Vec<f32> = log_std.iter().map(|l| (-l).exp()).collect();
    let constant = dim as f32 * HALF_LN_TAU + log_std.iter().sum::<f32>();
    let (clip, bound) = (config.clip, config.action_bound);
    let bound_weight = config.action_bound_weight;
    let (mut pg_sum, mut bound_sum, mut kl_sum, mut clipped) = (0.0f32, 0.0f32, 0.0f32, 0usize);
    for i in 0..m {
        let mu = &mean[i * dim..(i + 1) * dim];
        let a = &actions[i * dim..(i + 1) * dim];
        let g = &mut grad_mean[i * dim..(i + 1) * dim];
        let mut quad = 0.0f32;
        let mut excess_sq = 0.0f32;
        for j in 0..dim {
            let z = (a[j] - mu[j]) * inv_std[j];
            quad += z * z;
            let (over, under) = ((mu[j] - bound).max(0.0), (-mu[j] - bound).max(0.0));
            excess_sq += over * over + under * under;
            // The penalty's gradient: ∂/∂μ of w·mean_i Σ_j excess².
            g[j] = bound_weight * 2.0 * (over - under) * inv_m;
        }
        let log_ratio = -0.5 * quad - constant - old_log_probs[i];
        let ratio = log_ratio.exp();
        let adv = advantages[i];
        let unclipped = -adv * ratio;
        let clipped_term = -adv * ratio.clamp(1.0 - clip, 1.0 + clip);
        pg_sum += unclipped.max(clipped_term);
        bound_sum += excess_sq;
        kl_sum += (ratio - 1.0) - log_ratio;
        if (ratio - 1.0).abs() > clip {
            clipped += 1;
        }
        // ∂(surrogate)/∂ln π of this row, over the minibatch's mean.
        let d_log_prob = if unclipped >= clipped_term {
            -adv * ratio * inv_m
        } else {
            0.0
        };
        for j in 0..dim {
            let z = (a[j] - mu[j]) * inv_std[j];
            g[j] += d_log_prob * z * inv_std[j];
        }
        if let Some(grad_log_std) = grad_log_std.as_deref_mut() {
            for j in 0..dim {
                let z = (a[j] - mu[j]) * inv_std[j];
                grad_log_std[j] += d_log_prob * (z * z - 1.0);
            }
        }
    }
    ActorStepStats {
        policy_loss: pg_sum * inv_m,
        action_bound_loss: bound_sum * inv_m,
        approx_kl: kl_sum * inv_m,
        clip_fraction: clipped as f32 * inv_m,
        grad_norm: 0.0,
    }
}

/// One minibatch step of the actor on the clipped surrogate and the action-bound penalty.
fn actor_step(
    actor: &mut HostNet,
    mut log_std: Option<&mut HostLogStd>,
    optim: &mut Adam,
    batch: &PpoBatch<'_>,
    idx: &[usize],
    config: &TrainConfig,
) -> ActorStepStats {
    let obs = batch.gathered(batch.obs, idx);
    let actions = batch.gathered(batch.actions, idx);
    let old_log_probs = batch.gathered(batch.log_probs, idx);
    let advantages = batch.gathered(batch.advantages, idx);
    let action_dim = actor.output_dim();
    let fixed: Vec<f32>;
    let (log_std_values, grad_log_std): (&[f32], Option<&mut [f32]>) = match log_std.as_deref_mut()
    {
        Some(HostLogStd { values, grad }) => {
            grad.fill(0.0);
            (values, Some(grad))
        }
        None => {
            fixed = vec![config.action_std.ln(); action_dim];
            (&fixed, None)
        }
    };
    let mut grad_mean = vec![0.0f32; idx.len() * action_dim];
    let mean = actor.forward(&obs, idx.len());
    let mut stats = surrogate_gradient(
        mean,
        &actions,
        &old_log_probs,
        &advantages,
        log_std_values,
        config,
        &mut grad_mean,
        grad_log_std,
    );
    let log_std_squares = log_std.as_deref().map_or(0.0, |l| squared_sum(&l.grad));
    let lr = config.actor_lr as f32;
    let (grad_norm, clip) = actor.step(
        &obs,
        &grad_mean,
        optim,
        lr,
        log_std_squares,
        config.max_grad_norm,
    );
    if let Some(l) = log_std {
        let param = HostParam {
            cols: l.values.len(),
            stride: l.values.len(),
            rows: 1,
            values: &mut l.values,
            grad: &l.grad,
        };
        optim.step_host(actor.param_count(), lr, [param], clip);
    }
    stats.grad_norm = grad_norm;
    stats
}

/// One minibatch step of the critic on the value loss; returns the loss (before its weight)
/// and the gradient norm.
fn critic_step(
    critic: &mut HostNet,
    optim: &mut Adam,
    batch: &PpoBatch<'_>,
    idx: &[usize],
    config: &TrainConfig,
) -> (f32, f32) {
    let obs = batch.gathered(batch.obs, idx);
    let returns = batch.gathered(batch.returns, idx);
    let m = idx.len();
    let values = critic.forward(&obs, m);
    // ½·mean (V − R)², its gradient scaled by the loss's weight.
    let scale = config.value_loss_weight / m as f32;
    let mut loss = 0.0f32;
    let grad: Vec<f32> = returns
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let error = values[i] - r;
            loss += error * error;
            scale * error
        })
        .collect();
    let (grad_norm, _) = critic.step(
        &obs,
        &grad,
        optim,
        config.critic_lr as f32,
        0.0,
        config.max_grad_norm,
    );
    (0.5 * loss / m as f32, grad_norm)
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
    use crate::nets::tensor2 as tensor;
    use crate::rng::seeded;
    use burn::optim::GradientsParams;
    use burn::tensor::activation::relu;
    use burn::tensor::{Device, Tensor};
    use rand::RngExt;

    /// burn's log-density of `actions` given the mean: `[m, action_dim] → [m, 1]`.
    fn log_prob(
        actor: &Actor,
        mean: Tensor<2>,
        actions: Tensor<2>,
        fixed_log_std: f32,
    ) -> Tensor<2> {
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

    /// The actor's losses written with burn's tensors, differentiated by its autodiff: the
    /// surrogate, the penalty, approx-KL, the clip fraction, and every parameter's gradient
    /// in visiting order (the log-std last).
    fn burn_actor_gradients(
        actor: &Actor,
        obs: Vec<f32>,
        actions: Vec<f32>,
        old_log_probs: Vec<f32>,
        advantages: Vec<f32>,
        config: &TrainConfig,
        device: &Device,
    ) -> ([f32; 4], Vec<Vec<f32>>) {
        let m = old_log_probs.len();
        let (obs_dim, action_dim) = (obs.len() / m, actions.len() / m);
        let mean = actor.forward(tensor(obs, m, obs_dim, device));
        let actions = tensor(actions, m, action_dim, device);
        let old_log_probs = tensor(old_log_probs, m, 1, device);
        let advantages = tensor(advantages, m, 1, device);
        let new_log_probs = log_prob(actor, mean.clone(), actions, config.action_std.ln());
        let log_ratio = new_log_probs - old_log_probs;
        let ratio = log_ratio.clone().exp();
        let pg_loss1 = -advantages.clone() * ratio.clone();
        let pg_loss2 = -advantages * ratio.clone().clamp(1.0 - config.clip, 1.0 + config.clip);
        let pg_loss = pg_loss1.max_pair(pg_loss2).mean();
        let bound = config.action_bound;
        let excess = relu(mean.clone().sub_scalar(bound)) + relu((-mean).sub_scalar(bound));
        let bound_loss = excess.powi_scalar(2).sum_dim(1).mean();
        let loss = pg_loss.clone() + bound_loss.clone().mul_scalar(config.action_bound_weight);
        let (ratio, log_ratio) = (ratio.inner(), log_ratio.inner());
        let approx_kl = (ratio.clone().sub_scalar(1.0) - log_ratio)
            .mean()
            .into_scalar::<f32>();
        let clip_fraction = ratio
            .sub_scalar(1.0)
            .abs()
            .greater_elem(config.clip)
            .float()
            .mean()
            .into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), actor);
        let mut all = Vec::new();
        for layer in &actor.mean.layers {
            let w = grads.get::<2>(layer.weight.id).unwrap().into_data();
            let b = grads
                .get::<1>(layer.bias.as_ref().unwrap().id)
                .unwrap()
                .into_data();
            all.push(w.try_into_vec::<f32>().unwrap());
            all.push(b.try_into_vec::<f32>().unwrap());
        }
        if let Some(log_std) = &actor.log_std {
            let g = grads.get::<1>(log_std.id).unwrap().into_data();
            all.push(g.try_into_vec::<f32>().unwrap());
        }
        let stats = [
            pg_loss.into_scalar::<f32>(),
            bound_loss.into_scalar::<f32>(),
            approx_kl,
            clip_fraction,
        ];
        (stats, all)
    }

    /// The host actor step's losses and gradients against burn's autodiff, with a trained
    /// and a fixed log-std, mean actions past the bound and ratios on both sides of the clip
    /// range, on 2×1024 (padded) layers.
    #[test]
    fn the_host_actor_gradients_are_burns() {
        let device = Device::flex().autodiff();
        for learn_log_std in [true, false] {
            let config = TrainConfig {
                actor_hidden: vec![1024, 1024],
                learn_log_std,
                action_std: 0.3,
                action_bound: 0.05,
                output_init_scale: 0.5,
                ..TrainConfig::default()
            };
            let mut rng = seeded(11);
            let (m, obs_dim, action_dim) = (29, 17, 6);
            let actor = Actor::new(obs_dim, action_dim, &config, &mut rng, &device);
            let mut random = |n: usize, scale: f32| -> Vec<f32> {
                (0..n)
                    .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * scale)
                    .collect()
            };
            let obs = random(m * obs_dim, 3.0);
            let actions = random(m * action_dim, 0.6);
            let advantages = random(m, 2.0);
            // Old log-probs around the current ones, so that some ratios leave [0.8, 1.2].
            let mut host = HostNet::new(&actor.mean);
            let stride = host.output_dim();
            let mean = host.forward(&obs, m).to_vec();
            let log_std = current_log_std(&actor, action_dim, &config);
            let noise = random(m, 0.5);
            let old_log_probs: Vec<f32> = (0..m)
                .map(|i| {
                    let z: Vec<f32> = (0..action_dim)
                        .map(|j| {
                            (actions[i * action_dim + j] - mean[i * stride + j]) / log_std[j].exp()
                        })
                        .collect();
                    log_prob_of_noise(&z, &log_std) + noise[i]
                })
                .collect();

            let mut grad_mean = vec![0.0; m * action_dim];
            let mut grad_log_std = vec![0.0; action_dim];
            let stats = surrogate_gradient(
                &mean,
                &actions,
                &old_log_probs,
                &advantages,
                &log_std,
                &config,
                &mut grad_mean,
                learn_log_std.then_some(&mut grad_log_std[..]),
            );
            host.backward(&obs, &grad_mean);
            let mut host_grads: Vec<Vec<f32>> = host
                .params()
                .map(|p| {
                    p.grad
                        .chunks(p.stride)
                        .take(p.rows)
                        .flat_map(|r| &r[..p.cols])
                        .copied()
                        .collect()
                })
                .collect();
            if learn_log_std {
                host_grads.push(grad_log_std);
            }

            let (burn_stats, burn_grads) = burn_actor_gradients(
                &actor,
                obs,
                actions,
                old_log_probs,
                advantages,
                &config,
                &device,
            );
            let host_stats = [
                stats.policy_loss,
                stats.action_bound_loss,
                stats.approx_kl,
                stats.clip_fraction,
            ];
            for (a, b) in host_stats.iter().zip(&burn_stats) {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                    "{host_stats:?} vs {burn_stats:?}"
                );
            }
            assert!(
                stats.clip_fraction > 0.1 && stats.clip_fraction < 0.9,
                "{stats:?}"
            );
            assert!(stats.action_bound_loss > 0.0, "{stats:?}");
            assert_eq!(host_grads.len(), burn_grads.len());
            for (h, b) in host_grads.iter().zip(&burn_grads) {
                assert_eq!(h.len(), b.len());
                let scale = b.iter().fold(0.0f32, |s, g| s.max(g.abs())).max(1e-6);
                for (x, y) in h.iter().zip(b) {
                    assert!(
                        (x - y).abs() <= 1e-4 * scale,
                        "{x} vs {y} (largest {scale})"
                    );
                }
            }
        }
    }

    /// The critic's step against burn's: the loss, and parameters after a step of each from
    /// the same start within a part in 10⁴ of a step.
    #[test]
    fn the_host_critic_step_is_burns() {
        let device = Device::flex().autodiff();
        let config = TrainConfig {
            critic_hidden: vec![1024, 1024],
            value_loss_weight: 0.7,
            max_grad_norm: Some(0.5),
            ..TrainConfig::default()
        };
        let mut rng = seeded(5);
        let (n, obs_dim) = (40, 9);
        let critic = Mlp::new(obs_dim, &config.critic_hidden, 1, 1.0, &mut rng, &device);
        let obs: Vec<f32> = (0..n * obs_dim)
            .map(|_| rng.random::<f32>() - 0.5)
            .collect();
        let returns: Vec<f32> = (0..n).map(|_| rng.random::<f32>() * 4.0).collect();
        let zeros = vec![0.0; n];
        let batch = PpoBatch {
            obs: &obs,
            actions: &zeros,
            log_probs: &zeros,
            advantages: &zeros,
            returns: &returns,
        };
        let idx: Vec<usize> = (0..n).rev().step_by(2).collect();

        let mut host = HostNet::new(&critic);
        let (loss, norm) = critic_step(&mut host, &mut Adam::new(1e-5), &batch, &idx, &config);

        let values = critic.forward(tensor(
            batch.gathered(&obs, &idx),
            idx.len(),
            obs_dim,
            &device,
        ));
        let target = tensor(batch.gathered(&returns, &idx), idx.len(), 1, &device);
        let burn_loss = (values - target).powi_scalar(2).mean().mul_scalar(0.5);
        let grads = GradientsParams::from_grads(
            burn_loss
                .clone()
                .mul_scalar(config.value_loss_weight)
                .backward(),
            &critic,
        );
        let (burn_norm, clip) =
            crate::clip::grad_norm_and_clip_factor(&critic, &grads, config.max_grad_norm);
        assert!(clip < 1.0, "the clipping is exercised: {burn_norm}");
        let stepped = Adam::new(1e-5).step(config.critic_lr as f32, critic, grads, clip);
        let burn_loss = burn_loss.into_scalar::<f32>();
        assert!(
            (loss - burn_loss).abs() <= 1e-5 * burn_loss,
            "{loss} vs {burn_loss}"
        );
        assert!(
            (norm - burn_norm).abs() <= 1e-4 * burn_norm,
            "{norm} vs {burn_norm}"
        );
        let lr = config.critic_lr as f32;
        for (h, b) in host.values().zip(HostNet::new(&stepped).values()) {
            for (x, y) in h.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-4 * lr, "{x} vs {y}");
            }
        }
    }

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
