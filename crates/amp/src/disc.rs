//! The AMP discriminator: its loss (LSGAN or BCE, gradient penalty on reference samples, logit
//! regularisation, weight decay), its training step (taken on host buffers by
//! [`crate::host_disc`]), the style reward it gives the policy, and the replay buffer of policy
//! samples it trains against.

use burn::tensor::Tensor;
use burn::tensor::activation::softplus;
use rand::Rng;

use crate::adam::Adam;
use crate::config::{StyleReward, TrainConfig};
use crate::host_disc::HostDisc;
use crate::host_net::assign_parameters;
use crate::nets::Mlp;
use crate::normalizer::Normalizer;
use crate::rng::{TrainRng, index};

/// The style reward of each discriminator logit `d`:
/// LSGAN `2·max(0, 1 − 0.25·(d − 1)²)` (2 at d = 1, the reference target; 0 at d ≤ −1), or
/// the log form `−log(max(1 − σ(d), 1e-4))`.
pub fn style_reward(logits: &[f32], form: StyleReward) -> Vec<f32> {
    match form {
        StyleReward::Lsgan => logits
            .iter()
            .map(|&d| 2.0 * (1.0 - 0.25 * (d - 1.0) * (d - 1.0)).max(0.0))
            .collect(),
        StyleReward::Log => logits
            .iter()
            .map(|&d| {
                let p = 1.0 / (1.0 + (-d).exp());
                -(1.0 - p).max(1e-4).ln()
            })
            .collect(),
    }
}

/// `E‖∇ₓD(x)‖²` over the rows of `x`, differentiable with respect to the weights (see
/// [`Mlp::forward_with_input_gradient`]). Also returns the logits.
pub fn gradient_penalty(disc: &Mlp, x: Tensor<2>) -> (Tensor<1>, Tensor<2>) {
    let (logits, grad) = disc.forward_with_input_gradient(x);
    (grad.powi_scalar(2).sum_dim(1).mean(), logits)
}

/// The discriminator's loss on one minibatch, and its parts as tensors.
pub struct DiscLoss {
    /// The total: classification + `w_gp/2`·penalty + logit reg + weight decay.
    pub loss: Tensor<1>,
    /// The classification part alone.
    pub classification: Tensor<1>,
    /// `E‖∇ₓD‖²` on the reference samples (before weighting).
    pub grad_penalty: Tensor<1>,
    /// Logits of the reference samples, `[m, 1]`.
    pub reference_logits: Tensor<2>,
    /// Logits of the policy samples, `[m, 1]`.
    pub policy_logits: Tensor<2>,
}

/// The loss for normalised `reference` and `policy` AMP observations, through burn: the
/// definition [`disc_steps`]' written-out gradients are tested against.
///
/// LSGAN: `½·E_ref[(D − 1)²] + ½·E_π[(D + 1)²]`; log form: `½·(E_ref[softplus(−D)] +
/// E_π[softplus(D)])` (binary cross-entropy on logits). Both add `w_gp/2·E_ref‖∇ₓD‖²`,
/// `w_logit·‖w_out‖²` and `wd/2·Σ‖W‖²` (weights only, not biases).
pub fn disc_loss(
    disc: &Mlp,
    reference: Tensor<2>,
    policy: Tensor<2>,
    config: &TrainConfig,
) -> DiscLoss {
    let (grad_penalty, reference_logits) = gradient_penalty(disc, reference);
    let policy_logits = disc.forward(policy);
    let classification = match config.style_reward {
        StyleReward::Lsgan => {
            let pos = reference_logits
                .clone()
                .sub_scalar(1.0)
                .powi_scalar(2)
                .mean();
            let neg = policy_logits.clone().add_scalar(1.0).powi_scalar(2).mean();
            (pos + neg).mul_scalar(0.5)
        }
        StyleReward::Log => {
            let pos = softplus(-reference_logits.clone(), 1.0).mean();
            let neg = softplus(policy_logits.clone(), 1.0).mean();
            (pos + neg).mul_scalar(0.5)
        }
    };
    let loss = classification.clone()
        + grad_penalty
            .clone()
            .mul_scalar(0.5 * config.disc_grad_penalty)
        + disc
            .output_weight_sq_sum()
            .mul_scalar(config.disc_logit_reg)
        + disc
            .weight_sq_sum()
            .mul_scalar(0.5 * config.disc_weight_decay);
    DiscLoss {
        loss,
        classification,
        grad_penalty,
        reference_logits,
        policy_logits,
    }
}

/// Averages over the discriminator steps of one iteration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DiscStats {
    /// The total loss.
    pub loss: f64,
    /// `E‖∇ₓD‖²` on reference samples.
    pub grad_penalty: f64,
    /// Mean logit of reference samples.
    pub logit_reference: f64,
    /// Mean logit of policy samples.
    pub logit_policy: f64,
    /// Fraction classified right (reference D > 0, policy D < 0), both halves weighted equally.
    pub accuracy: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Steps taken.
    pub steps: usize,
}

impl DiscStats {
    /// Turns the sums the steps accumulate into means.
    pub fn finish(mut self) -> Self {
        let k = self.steps.max(1) as f64;
        self.loss /= k;
        self.grad_penalty /= k;
        self.logit_reference /= k;
        self.logit_policy /= k;
        self.accuracy /= k;
        self.grad_norm /= k;
        self
    }
}

/// Optimiser steps of the discriminator, one per minibatch of normalised `(reference,
/// policy)` samples (row-major, `amp_obs_dim` wide each), with the loss of [`disc_loss`], on
/// one host copy of the network written back at the end; returns the steps' averages.
pub fn disc_steps<R, P>(
    disc: &mut Mlp,
    optim: &mut Adam,
    minibatches: impl IntoIterator<Item = (R, P)>,
    config: &TrainConfig,
) -> DiscStats
where
    R: AsRef<[f32]>,
    P: AsRef<[f32]>,
{
    let mut host = HostDisc::new(disc);
    let mut stats = DiscStats::default();
    for (reference, policy) in minibatches {
        host.step(
            reference.as_ref(),
            policy.as_ref(),
            optim,
            config,
            &mut stats,
        );
    }
    *disc = assign_parameters(std::mem::take(disc), host.values());
    stats.finish()
}

/// The discriminator with what its update touches, borrowed apart from the policy's so the
/// two updates can run side by side.
pub(crate) struct DiscLearner<'a> {
    pub disc: &'a mut Mlp,
    pub optim: &'a mut Adam,
    pub normalizer: &'a Normalizer,
    pub replay: &'a mut Replay,
}

impl DiscLearner<'_> {
    /// `disc_updates_per_iteration` steps ([`disc_steps`]) on `reference` samples (raw, one
    /// minibatch after another) against policy samples from this rollout (`amp_obs`, raw) and
    /// the replay buffer; then the rollout joins the replay.
    pub fn update(
        &mut self,
        amp_obs: &[f32],
        reference: &[f32],
        config: &TrainConfig,
        rng: &mut TrainRng,
    ) -> DiscStats {
        let dim = self.replay.dim();
        let m = config.disc_minibatch_size;
        let rows = amp_obs.len() / dim;
        let from_replay = if self.replay.is_empty() {
            0
        } else {
            ((m as f32) * config.replay_fraction).round() as usize
        };
        let (normalizer, replay) = (self.normalizer, &*self.replay);
        let minibatches = reference.chunks_exact(m * dim).map(|reference_k| {
            let mut policy = Vec::with_capacity(m * dim);
            for _ in 0..m - from_replay {
                let i = index(rng, rows);
                policy.extend_from_slice(&amp_obs[i * dim..(i + 1) * dim]);
            }
            replay.sample_into(rng, from_replay, &mut policy);
            normalizer.normalize_in_place(&mut policy);
            (normalizer.normalize(reference_k), policy)
        });
        let stats = disc_steps(self.disc, self.optim, minibatches, config);
        self.replay.push(amp_obs);
        stats
    }
}

/// A ring buffer of past policy AMP observations (raw, not normalised), so the discriminator
/// does not forget what earlier policies did.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    dim: usize,
    capacity: usize,
    /// `[len, dim]`, filled up to `capacity` rows, then overwritten from `head`.
    data: Vec<f32>,
    head: usize,
}

impl Replay {
    /// An empty buffer of `capacity` rows of `dim` features.
    pub fn new(dim: usize, capacity: usize) -> Self {
        Self {
            dim,
            capacity,
            data: Vec::new(),
            head: 0,
        }
    }

    /// Rows stored.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim.max(1)
    }

    /// Whether no row is stored.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row width.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Maximum rows.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds rows (`[n, dim]`), overwriting the oldest once full.
    pub fn push(&mut self, rows: &[f32]) {
        for row in rows.chunks_exact(self.dim) {
            if self.len() < self.capacity {
                self.data.extend_from_slice(row);
            } else {
                let at = self.head * self.dim;
                self.data[at..at + self.dim].copy_from_slice(row);
                self.head = (self.head + 1) % self.capacity;
            }
        }
    }

    /// Appends `count` rows drawn uniformly (with replacement) to `out`.
    pub fn sample_into(&self, rng: &mut dyn Rng, count: usize, out: &mut Vec<f32>) {
        let len = self.len();
        for _ in 0..count {
            let i = index(rng, len);
            out.extend_from_slice(&self.data[i * self.dim..(i + 1) * self.dim]);
        }
    }

    /// The stored rows and the ring position, for a checkpoint.
    pub(crate) fn parts(&self) -> (&[f32], usize) {
        (&self.data, self.head)
    }

    /// A buffer from checkpointed parts; `None` if they do not fit together.
    pub(crate) fn from_parts(
        dim: usize,
        capacity: usize,
        data: Vec<f32>,
        head: usize,
    ) -> Option<Self> {
        let rows = data.len() / dim.max(1);
        let fits = dim > 0
            && data.len().is_multiple_of(dim)
            && rows <= capacity
            && (head == 0 || head < rows);
        fits.then_some(Self {
            dim,
            capacity,
            data,
            head,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded;

    #[test]
    fn lsgan_reward_peaks_at_the_reference_target() {
        let r = style_reward(&[1.0, -1.0, 3.0, 0.0, -5.0], StyleReward::Lsgan);
        assert_eq!(r[0], 2.0);
        assert_eq!(r[1], 0.0);
        assert_eq!(r[2], 0.0);
        assert!((r[3] - 1.5).abs() < 1e-6);
        assert_eq!(r[4], 0.0);
    }

    #[test]
    fn log_reward_is_clipped() {
        let r = style_reward(&[0.0, 100.0, -100.0], StyleReward::Log);
        assert!((r[0] - std::f32::consts::LN_2).abs() < 1e-6);
        assert!((r[1] - (1e4f32).ln()).abs() < 1e-3);
        assert!(r[2].abs() < 1e-6);
    }

    #[test]
    fn replay_overwrites_the_oldest() {
        let mut replay = Replay::new(1, 3);
        replay.push(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(replay.len(), 3);
        let (data, head) = replay.parts();
        assert_eq!(data, &[4.0, 5.0, 3.0]);
        assert_eq!(head, 2);
        let mut out = Vec::new();
        replay.sample_into(&mut seeded(0), 50, &mut out);
        assert!(out.iter().all(|x| [3.0, 4.0, 5.0].contains(x)));
        assert!(Replay::from_parts(1, 3, data.to_vec(), head).is_some());
        assert!(Replay::from_parts(1, 2, data.to_vec(), head).is_none());
    }
}
