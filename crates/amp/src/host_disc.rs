//! The discriminator's training step on plain buffers: the classification loss, the gradient
//! penalty's double backward pass written out, logit regularisation, weight decay and Adam.
//!
//! Through burn's autodiff the penalty `E‖∇ₓD‖²` records the input gradient's own graph and
//! differentiates it again, allocating every intermediate; with 2×1024 layers that made the
//! discriminator 40 % of an iteration beside PPO. On a ReLU network the masks `Mᵢ` of the
//! forward pass are constant almost everywhere, so the input gradient is a chain of products,
//! `δ_{L−1} = M_{L−1} ⊙ wᵀ`, `δᵢ₋₁ = Mᵢ₋₁ ⊙ (δᵢ·Wᵢᵀ)`, `g = δ₀·W₀ᵀ`, and the penalty's
//! gradient runs back up it with `G = ∂P/∂g`: `∂W₀ = Gᵀδ₀`, `Cᵢ = Mᵢ ⊙ (Cᵢ₋₁·Wᵢ)` from
//! `C₋₁ = G`, `∂Wᵢ = Cᵢ₋₁ᵀδᵢ`, the output weight's the column sums of `C_{L−1}`, and the
//! biases nothing. Each layer's input buffer holds the forward pass's rows (reference, then
//! policy) with that layer's `Cᵢ₋₁` below them, and its delta buffer the classification's
//! `∂L/∂z` with the penalty's `δᵢ` below, so one product per layer gives the whole weight
//! gradient. The definition the tests hold it to is [`crate::disc::disc_loss`], through burn.

use crate::adam::Adam;
use crate::clip::norm_and_clip_factor;
use crate::config::{StyleReward, TrainConfig};
use crate::disc::DiscStats;
use crate::host_net::{column_sums, product, relu_backward, squared_sum};
use crate::nets::{HostLayer, Mlp, Strides};

/// A discriminator's parameters, gradients and working buffers on the host.
pub(crate) struct HostDisc {
    layers: Vec<HostLayer>,
    /// Per layer, row-major at its input's stride: the forward pass's input rows, then the
    /// penalty's gradient with respect to the layer's input in the input-gradient chain
    /// (`G` for the first layer, `Cᵢ₋₁` after).
    inputs: Vec<Vec<f32>>,
    /// Per layer, row-major at its output's stride: the classification loss's gradient with
    /// respect to the layer's output before its ReLU, then the input-gradient chain's `δᵢ`
    /// (ones for the output layer, whose weight the penalty reaches as a column sum).
    deltas: Vec<Vec<f32>>,
    /// Per layer, laid out as its weight.
    grad_weights: Vec<Vec<f32>>,
    grad_biases: Vec<Vec<f32>>,
    logits: Vec<f32>,
}

impl HostDisc {
    /// A copy of `disc`'s current weights; its output must be one logit.
    pub fn new(disc: &Mlp) -> Self {
        let layers: Vec<HostLayer> = disc
            .dense_layers()
            .into_iter()
            .map(HostLayer::new)
            .collect();
        assert_eq!(layers.last().map(|l| l.d_out), Some(1), "one logit");
        let n = layers.len();
        Self {
            grad_weights: layers.iter().map(|l| vec![0.0; l.weight.len()]).collect(),
            grad_biases: layers.iter().map(|l| vec![0.0; l.d_out]).collect(),
            layers,
            inputs: vec![Vec::new(); n],
            deltas: vec![Vec::new(); n],
            logits: Vec::new(),
        }
    }

    /// Width of the input.
    pub fn input_dim(&self) -> usize {
        self.layers[0].d_in
    }

    /// Row stride of layer `i`'s input buffer.
    fn input_stride(&self, i: usize) -> usize {
        match i {
            0 => self.input_dim(),
            _ => self.layers[i - 1].stride,
        }
    }

    /// The current parameters, unpadded, in the order burn visits the network's (per layer
    /// the weight, then the bias), for [`crate::host_net::assign_parameters`].
    pub fn values(&self) -> impl Iterator<Item = Vec<f32>> + '_ {
        self.layers.iter().flat_map(HostLayer::values)
    }

    /// One optimiser step on normalised `reference` and `policy` samples (row-major,
    /// `input_dim` wide each): the loss of [`crate::disc::disc_loss`], its gradients clipped
    /// to the global norm `config.max_grad_norm`, Adam at `config.disc_lr`. Adds the step's
    /// figures to `stats`.
    pub fn step(
        &mut self,
        reference: &[f32],
        policy: &[f32],
        optim: &mut Adam,
        config: &TrainConfig,
        stats: &mut DiscStats,
    ) {
        let figures = self.gradients(reference, policy, config);
        let (norm, scale) = norm_and_clip_factor(self.grad_squared_sum(), config.max_grad_norm);
        let lr = config.disc_lr as f32;
        for (i, layer) in self.layers.iter_mut().enumerate() {
            let (d_in, d_out, stride) = (layer.d_in, layer.d_out, layer.stride);
            optim.slot_step(2 * i, d_in, d_out, lr, scale).rows(
                0,
                &mut layer.weight,
                stride,
                &self.grad_weights[i],
                stride,
                d_in,
            );
            optim.slot_step(2 * i + 1, 1, d_out, lr, scale).rows(
                0,
                &mut layer.bias,
                d_out,
                &self.grad_biases[i],
                d_out,
                1,
            );
        }
        stats.loss += figures.loss;
        stats.grad_penalty += figures.grad_penalty;
        stats.logit_reference += figures.logit_reference;
        stats.logit_policy += figures.logit_policy;
        stats.accuracy += figures.accuracy;
        stats.grad_norm += f64::from(norm);
        stats.steps += 1;
    }

    /// Every parameter's gradient of the loss on `reference` and `policy` (see
    /// [`HostDisc::step`]) into `grad_weights` and `grad_biases`; returns the step's figures
    /// (the gradient norm left at 0).
    fn gradients(&mut self, reference: &[f32], policy: &[f32], config: &TrainConfig) -> DiscStats {
        let d_in = self.input_dim();
        assert!(
            reference.len().is_multiple_of(d_in) && policy.len().is_multiple_of(d_in),
            "rows of {d_in} features"
        );
        let (n_ref, n_pol) = (reference.len() / d_in, policy.len() / d_in);
        assert!(n_ref > 0 && n_pol > 0, "samples of both kinds");
        let rows = n_ref + n_pol;
        let all = rows + n_ref;
        for i in 0..self.layers.len() {
            let (s_in, s_out) = (self.input_stride(i), self.layers[i].stride);
            self.inputs[i].resize(all * s_in, 0.0);
            self.deltas[i].resize(all * s_out, 0.0);
        }
        self.logits.resize(rows, 0.0);
        self.inputs[0][..n_ref * d_in].copy_from_slice(reference);
        self.inputs[0][n_ref * d_in..rows * d_in].copy_from_slice(policy);

        self.forward(rows);
        let penalty = self.input_gradient(rows, n_ref);
        // G = ∂(w_gp/2·P)/∂g with P = Σ‖g‖²/n_ref; everything below is linear in it.
        let g_scale = config.disc_grad_penalty / n_ref as f32;
        self.inputs[0][rows * d_in..]
            .iter_mut()
            .for_each(|g| *g *= g_scale);
        self.penalty_backward(rows, n_ref);
        let classification = self.classification_deltas(n_ref, config.style_reward);
        self.classification_backward(rows);
        let (output_squares, weight_squares) = self.weight_squares();
        self.weight_gradients(rows, all, config);

        let (reference_logits, policy_logits) = self.logits.split_at(n_ref);
        let mean = |v: &[f32]| v.iter().map(|&d| f64::from(d)).sum::<f64>() / v.len() as f64;
        let share = |v: &[f32], right: fn(f32) -> bool| {
            v.iter().filter(|&&d| right(d)).count() as f64 / v.len() as f64
        };
        DiscStats {
            loss: classification
                + 0.5 * f64::from(config.disc_grad_penalty) * penalty
                + f64::from(config.disc_logit_reg) * output_squares
                + 0.5 * f64::from(config.disc_weight_decay) * weight_squares,
            grad_penalty: penalty,
            logit_reference: mean(reference_logits),
            logit_policy: mean(policy_logits),
            accuracy: 0.5
                * (share(reference_logits, |d| d > 0.0) + share(policy_logits, |d| d < 0.0)),
            grad_norm: 0.0,
            steps: 1,
        }
    }

    /// The sum of the squared gradients of every parameter, after [`HostDisc::gradients`].
    fn grad_squared_sum(&self) -> f64 {
        self.layers
            .iter()
            .zip(self.grad_weights.iter().zip(&self.grad_biases))
            .map(|(l, (weight, bias))| l.padded_squared_sum(weight) + squared_sum(bias))
            .sum()
    }

    /// The forward pass over the first `rows` rows of the first layer's input buffer: each
    /// hidden layer's output (after its ReLU) into the next layer's input buffer, the logits
    /// into `logits`.
    fn forward(&mut self, rows: usize) {
        let last = self.layers.len() - 1;
        for i in 0..=last {
            let (x_at, s_out) = (
                Strides::row_major(self.input_stride(i)),
                self.layers[i].stride,
            );
            let (before, after) = self.inputs.split_at_mut(i + 1);
            let out = match after.first_mut() {
                Some(next) => &mut next[..rows * s_out],
                None => &mut self.logits[..],
            };
            self.layers[i].forward(
                &before[i],
                x_at,
                rows,
                i < last,
                true,
                out,
                Strides::row_major(s_out),
            );
        }
    }

    /// The input gradient `g = ∂D/∂x` of the first `n_ref` rows (the reference samples) into
    /// the first layer's input buffer below the forward pass's `rows` rows, the chain's `δᵢ`
    /// below each delta buffer's; returns the penalty `Σ‖g‖²/n_ref`.
    fn input_gradient(&mut self, rows: usize, n_ref: usize) -> f64 {
        let last = self.layers.len() - 1;
        let d_in = self.input_dim();
        // The output weight, one value per row (`[H, 1]`), broadcast over the reference rows.
        let output = &self.layers[last];
        let w: Vec<f32> = output
            .weight
            .chunks_exact(output.stride)
            .map(|r| r[0])
            .collect();
        if last == 0 {
            for row in self.inputs[0][rows * d_in..].chunks_exact_mut(d_in) {
                row.copy_from_slice(&w);
            }
        } else {
            let s = self.layers[last - 1].stride;
            let (mask, delta) = (&self.inputs[last], &mut self.deltas[last - 1]);
            for r in 0..n_ref {
                let (m, d) = (
                    &mask[r * s..][..w.len()],
                    &mut delta[(rows + r) * s..][..w.len()],
                );
                for ((d, &y), &w) in d.iter_mut().zip(m).zip(&w) {
                    *d = if y > 0.0 { w } else { 0.0 };
                }
            }
            // δᵢ₋₁ = Mᵢ₋₁ ⊙ (δᵢ·Wᵢᵀ), down to δ₀.
            for i in (1..last).rev() {
                let layer = &self.layers[i];
                let (s_prev, s_i) = (self.layers[i - 1].stride, layer.stride);
                let (lower, upper) = self.deltas.split_at_mut(i);
                // SAFETY: δᵢ is `n_ref × d_out` at stride `s_i` below the `rows` rows, Wᵢᵀ
                // `d_out × d_in` read from the weight's rows, the result `n_ref × d_in` at
                // stride `s_prev` below the layer before's `rows`; all sized in `gradients`.
                unsafe {
                    product(
                        n_ref,
                        layer.d_in,
                        layer.d_out,
                        &mut lower[i - 1][rows * s_prev..],
                        Strides::row_major(s_prev),
                        &upper[0][rows * s_i..],
                        Strides::row_major(s_i),
                        &layer.weight,
                        Strides { row: 1, col: s_i },
                    );
                }
                mask_rows(
                    &mut lower[i - 1][rows * s_prev..],
                    &self.inputs[i],
                    s_prev,
                    n_ref,
                    layer.d_in,
                );
            }
            let first = &self.layers[0];
            // SAFETY: as above; g is `n_ref × d_in`, row-major below the input's `rows` rows.
            unsafe {
                product(
                    n_ref,
                    d_in,
                    first.d_out,
                    &mut self.inputs[0][rows * d_in..],
                    Strides::row_major(d_in),
                    &self.deltas[0][rows * first.stride..],
                    Strides::row_major(first.stride),
                    &first.weight,
                    Strides {
                        row: 1,
                        col: first.stride,
                    },
                );
            }
        }
        squared_sum(&self.inputs[0][rows * d_in..]) / n_ref as f64
    }

    /// The penalty's backward pass from `G` (below the first input buffer's `rows` rows):
    /// `Cᵢ = Mᵢ ⊙ (Cᵢ₋₁·Wᵢ)` below each next input buffer's rows, and ones below the output
    /// layer's delta rows.
    fn penalty_backward(&mut self, rows: usize, n_ref: usize) {
        let last = self.layers.len() - 1;
        for i in 0..last {
            let layer = &self.layers[i];
            let (s_in, s_out) = (self.input_stride(i), layer.stride);
            let (lower, upper) = self.inputs.split_at_mut(i + 1);
            let (c_prev, next) = (&lower[i][rows * s_in..], &mut upper[0]);
            let (forward_rows, c) = next.split_at_mut(rows * s_out);
            // SAFETY: Cᵢ₋₁ is `n_ref × d_in` at stride `s_in`, Wᵢ `d_in × d_out` at its
            // stride, Cᵢ `n_ref × d_out` at `s_out`; sized in `gradients`.
            unsafe {
                product(
                    n_ref,
                    layer.d_out,
                    layer.d_in,
                    c,
                    Strides::row_major(s_out),
                    c_prev,
                    Strides::row_major(s_in),
                    &layer.weight,
                    Strides::row_major(s_out),
                );
            }
            mask_rows(c, forward_rows, s_out, n_ref, layer.d_out);
        }
        self.deltas[last][rows..].fill(1.0);
    }

    /// The classification loss's gradient with respect to the logits into the output
    /// layer's delta rows (the first `n_ref` rows are reference samples, the rest policy);
    /// returns the loss.
    fn classification_deltas(&mut self, n_ref: usize, form: StyleReward) -> f64 {
        let rows = self.logits.len();
        let (k_ref, k_pol) = (1.0 / n_ref as f32, 1.0 / (rows - n_ref) as f32);
        let last = self.layers.len() - 1;
        let delta = &mut self.deltas[last][..rows];
        let (mut pos, mut neg) = (0.0f64, 0.0f64);
        for (r, (d, &z)) in delta.iter_mut().zip(&self.logits).enumerate() {
            let reference = r < n_ref;
            *d = match (form, reference) {
                // ½·E_ref[(D − 1)²] + ½·E_π[(D + 1)²]
                (StyleReward::Lsgan, true) => (z - 1.0) * k_ref,
                (StyleReward::Lsgan, false) => (z + 1.0) * k_pol,
                // ½·E_ref[softplus(−D)] + ½·E_π[softplus(D)]
                (StyleReward::Log, true) => -0.5 * sigmoid(-z) * k_ref,
                (StyleReward::Log, false) => 0.5 * sigmoid(z) * k_pol,
            };
            let part = match form {
                StyleReward::Lsgan if reference => f64::from((z - 1.0) * (z - 1.0)),
                StyleReward::Lsgan => f64::from((z + 1.0) * (z + 1.0)),
                StyleReward::Log if reference => softplus(-f64::from(z)),
                StyleReward::Log => softplus(f64::from(z)),
            };
            if reference {
                pos += part;
            } else {
                neg += part;
            }
        }
        0.5 * (pos / n_ref as f64 + neg / (rows - n_ref) as f64)
    }

    /// The classification deltas down the layers over the forward pass's `rows` rows:
    /// `δcᵢ = Mᵢ ⊙ (δcᵢ₊₁·Wᵢ₊₁ᵀ)`.
    fn classification_backward(&mut self, rows: usize) {
        let last = self.layers.len() - 1;
        for i in (0..last).rev() {
            let upper_layer = &self.layers[i + 1];
            let (s_i, s_up) = (self.layers[i].stride, upper_layer.stride);
            let (lower, upper) = self.deltas.split_at_mut(i + 1);
            // SAFETY: δcᵢ₊₁ is `rows × d_out` at stride `s_up`, Wᵢ₊₁ᵀ `d_out × d_in` read
            // from the weight's rows, δcᵢ `rows × d_in` at `s_i`; sized in `gradients`.
            unsafe {
                product(
                    rows,
                    upper_layer.d_in,
                    upper_layer.d_out,
                    &mut lower[i][..rows * s_i],
                    Strides::row_major(s_i),
                    &upper[0][..rows * s_up],
                    Strides::row_major(s_up),
                    &upper_layer.weight,
                    Strides { row: 1, col: s_up },
                );
            }
            mask_rows(
                &mut lower[i][..rows * s_i],
                &self.inputs[i + 1],
                s_i,
                rows,
                upper_layer.d_in,
            );
        }
    }

    /// `Σ w²` of the output layer's weight and of every layer's weight (before the step).
    fn weight_squares(&self) -> (f64, f64) {
        let squares = |l: &HostLayer| l.padded_squared_sum(&l.weight);
        let output = squares(self.layers.last().expect("a layer"));
        (output, self.layers.iter().map(squares).sum())
    }

    /// Every weight's gradient, `inputsᵢᵀ·deltasᵢ` over all `all` rows of both buffers (the
    /// classification's and the penalty's parts in one product), plus weight decay and the
    /// output weight's logit regularisation; every bias's, the column sums of the
    /// classification deltas' `rows` rows.
    fn weight_gradients(&mut self, rows: usize, all: usize, config: &TrainConfig) {
        let last = self.layers.len() - 1;
        for i in 0..=last {
            let s_in = self.input_stride(i);
            let layer = &self.layers[i];
            let grad = &mut self.grad_weights[i];
            // SAFETY: the input buffer's transpose is `d_in × all` read at its strides
            // swapped, the deltas `all × d_out` at the layer's stride, the gradient `d_in`
            // rows of `stride ≥ d_out`; sized in `gradients` and `new`.
            unsafe {
                product(
                    layer.d_in,
                    layer.d_out,
                    all,
                    grad,
                    Strides::row_major(layer.stride),
                    &self.inputs[i],
                    Strides { row: 1, col: s_in },
                    &self.deltas[i],
                    Strides::row_major(layer.stride),
                );
            }
            let decay = config.disc_weight_decay
                + if i == last {
                    2.0 * config.disc_logit_reg
                } else {
                    0.0
                };
            for (g_row, w_row) in grad
                .chunks_exact_mut(layer.stride)
                .zip(layer.weight.chunks_exact(layer.stride))
            {
                for (g, &w) in g_row[..layer.d_out].iter_mut().zip(&w_row[..layer.d_out]) {
                    *g += decay * w;
                }
            }
            column_sums(
                &self.deltas[i][..rows * layer.stride],
                Strides::row_major(layer.stride),
                rows,
                &mut self.grad_biases[i],
            );
        }
    }
}

/// [`relu_backward`] on the first `cols` values of each of `rows` rows of `values` (row
/// stride `stride`), against the forward pass's outputs laid out alike.
fn mask_rows(values: &mut [f32], outputs: &[f32], stride: usize, rows: usize, cols: usize) {
    for (v_row, y_row) in values
        .chunks_mut(stride)
        .zip(outputs.chunks(stride))
        .take(rows)
    {
        relu_backward(&mut v_row[..cols], &y_row[..cols]);
    }
}

fn sigmoid(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

/// `ln(1 + eˣ)` without overflow.
fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clip::grad_norm_and_clip_factor;
    use crate::disc::disc_loss;
    use crate::nets::tensor2;
    use crate::rng::{fill_standard_normal, seeded};
    use burn::optim::GradientsParams;
    use burn::tensor::Device;

    fn normal(n: usize, seed: u64) -> Vec<f32> {
        let mut v = vec![0.0; n];
        fill_standard_normal(&mut seeded(seed), &mut v);
        v
    }

    /// The host gradients of every weight and bias, the loss, the penalty and the gradient
    /// norm against burn's autodiff of [`disc_loss`], for both losses, on networks with a
    /// padded (1024-wide) layer, with one hidden layer and with none, at reference and policy
    /// counts off the kernels' tile sizes; then one clipped Adam step against burn's.
    #[test]
    fn gradients_and_step_match_burn_autodiff_of_the_loss() {
        let cases: [(&[usize], StyleReward); 4] = [
            (&[1024, 24], StyleReward::Lsgan),
            (&[1024, 24], StyleReward::Log),
            (&[40], StyleReward::Lsgan),
            (&[], StyleReward::Log),
        ];
        for (hidden, form) in cases {
            let device = Device::flex().autodiff();
            let (d_in, n_ref, n_pol) = (13, 37, 29);
            let disc = Mlp::new(d_in, hidden, 1, 1.0, &mut seeded(4), &device);
            let reference = normal(n_ref * d_in, 1);
            let policy: Vec<f32> = normal(n_pol * d_in, 2)
                .iter()
                .map(|v| 0.5 * v + 0.3)
                .collect();
            let config = TrainConfig {
                style_reward: form,
                disc_grad_penalty: 10.0,
                disc_logit_reg: 0.05,
                disc_weight_decay: 5e-2,
                max_grad_norm: Some(0.5),
                disc_lr: 1e-3,
                ..TrainConfig::default()
            };

            let mut host = HostDisc::new(&disc);
            let figures = host.gradients(&reference, &policy, &config);
            let parts = disc_loss(
                &disc,
                tensor2(reference.clone(), n_ref, d_in, &device),
                tensor2(policy.clone(), n_pol, d_in, &device),
                &config,
            );
            let close = |a: f64, b: f64, what: &str| {
                assert!(
                    (a - b).abs() <= 1e-4 * b.abs().max(1.0),
                    "{hidden:?} {form:?} {what}: {a} vs {b}"
                );
            };
            let burn_loss = f64::from(parts.loss.clone().into_scalar::<f32>());
            close(figures.loss, burn_loss, "loss");
            let burn_penalty = f64::from(parts.grad_penalty.clone().into_scalar::<f32>());
            close(figures.grad_penalty, burn_penalty, "penalty");
            let grads = GradientsParams::from_grads(parts.loss.backward(), &disc);
            let mut checked = 0;
            for (i, layer) in disc.layers.iter().enumerate() {
                let burn_w = grads.get::<2>(layer.weight.id).unwrap().into_data();
                let burn_b = grads.get::<1>(layer.bias.as_ref().unwrap().id).unwrap();
                let burn_b = burn_b.into_data().try_into_vec::<f32>().unwrap();
                let l = &host.layers[i];
                let host_w = host.grad_weights[i]
                    .chunks_exact(l.stride)
                    .flat_map(|row| &row[..l.d_out]);
                let pairs = host_w
                    .zip(burn_w.try_into_vec::<f32>().unwrap())
                    .chain(host.grad_biases[i].iter().zip(burn_b));
                for (&a, b) in pairs {
                    assert!(
                        (a - b).abs() <= 2e-4 * b.abs().max(1e-2),
                        "{hidden:?} {form:?} layer {i}: {a} vs {b}"
                    );
                    checked += 1;
                }
            }
            let params: usize = host.layers.iter().map(|l| l.d_in * l.d_out + l.d_out).sum();
            assert_eq!(checked, params);
            let (burn_norm, burn_scale) =
                grad_norm_and_clip_factor(&disc, &grads, config.max_grad_norm);
            let (norm, scale) = norm_and_clip_factor(host.grad_squared_sum(), config.max_grad_norm);
            close(f64::from(norm), f64::from(burn_norm), "norm");
            assert!(scale < 1.0, "{hidden:?}: clipped ({norm})");

            // One step each way: the parameters agree to a small part of the step.
            let stepped = Adam::new(1e-5).step(1e-3, disc.clone(), grads, burn_scale);
            let mut stats = DiscStats::default();
            let mut host = HostDisc::new(&disc);
            host.step(
                &reference,
                &policy,
                &mut Adam::new(1e-5),
                &config,
                &mut stats,
            );
            let want: Vec<Vec<f32>> = HostDisc::new(&stepped).values().collect();
            for (a, b) in host.values().flatten().zip(want.into_iter().flatten()) {
                assert!((a - b).abs() <= 1e-6, "{hidden:?} {form:?}: {a} vs {b}");
            }
            assert_eq!(stats.steps, 1);
            close(stats.grad_norm, f64::from(burn_norm), "the reported norm");
        }
    }
}
