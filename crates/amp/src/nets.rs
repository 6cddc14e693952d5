//! The three networks — policy, value function, discriminator — as ReLU MLPs on burn.
//!
//! Parameters are drawn on the host from the trainer's own seeded generator instead of burn's
//! process-global one, so a seed fixes the initial networks whatever else runs in the process.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, RngExt};

use crate::config::TrainConfig;

/// A fully connected network: ReLU after every layer but the last.
#[derive(Module, Debug, Default)]
pub struct Mlp {
    /// Hidden layers, then the output layer. Weights are `[in, out]` (burn's layout).
    pub layers: Vec<Linear>,
}

fn uniform(rng: &mut dyn Rng, n: usize, bound: f32) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound)
        .collect()
}

fn linear(weight: Vec<f32>, bias: Vec<f32>, d_in: usize, d_out: usize, device: &Device) -> Linear {
    Linear {
        weight: Param::from_data(TensorData::new(weight, [d_in, d_out]), device),
        bias: Some(Param::from_data(TensorData::new(bias, [d_out]), device)),
    }
}

impl Mlp {
    /// `input → hidden… → output`. Hidden layers start like PyTorch's default
    /// (weights and biases uniform in ±1/√fan_in); the output layer's weights are uniform in
    /// ±`output_scale` and its bias is zero, so the network starts near a zero output.
    pub fn new(
        input: usize,
        hidden: &[usize],
        output: usize,
        output_scale: f32,
        rng: &mut dyn Rng,
        device: &Device,
    ) -> Self {
        let mut layers = Vec::with_capacity(hidden.len() + 1);
        let mut d_in = input;
        for &d_out in hidden {
            let bound = 1.0 / (d_in as f32).sqrt();
            let weight = uniform(rng, d_in * d_out, bound);
            let bias = uniform(rng, d_out, bound);
            layers.push(linear(weight, bias, d_in, d_out, device));
            d_in = d_out;
        }
        let weight = uniform(rng, d_in * output, output_scale);
        layers.push(linear(weight, vec![0.0; output], d_in, output, device));
        Self { layers }
    }

    /// `[batch, input] → [batch, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut h = x;
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h);
            if i < last {
                h = relu(h);
            }
        }
        h
    }

    /// The output and its gradient with respect to the input, for a network with one output:
    /// `([batch, 1], [batch, input])`.
    ///
    /// The input gradient is written as a forward expression — for a ReLU MLP
    /// `∇ₓD = W₁·diag(m₁)·W₂·…·diag(m_L)·w_out`, with the ReLU masks `m_l = [z_l > 0]` — so
    /// that a first-order backward pass through it gives the gradient of a penalty on it with
    /// respect to the weights (burn has no second-order autodiff). The masks are constants,
    /// which is exact almost everywhere because ReLU'' = 0.
    pub fn forward_with_input_gradient(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let last = self.layers.len() - 1;
        let mut masks = Vec::with_capacity(last);
        let mut h = x;
        for layer in &self.layers[..last] {
            let z = layer.forward(h);
            masks.push(z.clone().greater_elem(0.0).float());
            h = relu(z);
        }
        let out = self.layers[last].forward(h);
        // Backwards through the layers: g ← (g ⊙ m_l)·W_lᵀ, starting from the output weights
        // ([H, 1] → [1, H], broadcast over the batch by the first mask).
        let mut g = self.layers[last].weight.val().transpose();
        for (layer, mask) in self.layers[..last].iter().zip(masks).rev() {
            g = (mask * g).matmul(layer.weight.val().transpose());
        }
        (out, g)
    }

    /// Width of the input.
    pub fn input_dim(&self) -> usize {
        self.layers.first().map_or(0, |l| l.weight.dims()[0])
    }

    /// Width of the output.
    pub fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.weight.dims()[1])
    }

    /// Sum of the squared weights of the output layer (logit regularisation).
    pub fn output_weight_sq_sum(&self) -> Tensor<1> {
        let w = self.layers[self.layers.len() - 1].weight.val();
        w.powi_scalar(2).sum()
    }

    /// Sum of the squared weights of every layer, biases excluded (weight decay).
    pub fn weight_sq_sum(&self) -> Tensor<1> {
        let mut total: Option<Tensor<1>> = None;
        for layer in &self.layers {
            let s = layer.weight.val().powi_scalar(2).sum();
            total = Some(match total {
                Some(t) => t + s,
                None => s,
            });
        }
        total.expect("an MLP has at least one layer")
    }
}

/// The Gaussian policy: a mean network and a standard deviation that is either fixed (from the
/// configuration) or a trained per-dimension log-std.
#[derive(Module, Debug, Default)]
pub struct Actor {
    /// The mean of the action distribution.
    pub mean: Mlp,
    /// The trained log standard deviation (`[action_dim]`), when it is trained.
    pub log_std: Option<Param<Tensor<1>>>,
}

impl Actor {
    /// A policy for `obs_dim → action_dim` with the configured hidden layers; with
    /// `learn_log_std` it trains a log-std that starts at `ln(action_std)`.
    pub fn new(
        obs_dim: usize,
        action_dim: usize,
        config: &TrainConfig,
        rng: &mut dyn Rng,
        device: &Device,
    ) -> Self {
        let mean = Mlp::new(
            obs_dim,
            &config.actor_hidden,
            action_dim,
            config.output_init_scale,
            rng,
            device,
        );
        let action_std = config.action_std;
        let log_std = config.learn_log_std.then(|| {
            Param::from_data(
                TensorData::new(vec![action_std.ln(); action_dim], [action_dim]),
                device,
            )
        });
        Self { mean, log_std }
    }

    /// `[batch, obs_dim] → [batch, action_dim]`: the mean action.
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<2> {
        self.mean.forward(obs)
    }
}

/// Reads a float tensor back into a `Vec<f32>`.
///
/// # Panics
///
/// If the tensor is not `f32` — every tensor this crate creates is.
pub(crate) fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("the crate's tensors are f32")
}

/// A `[rows, cols]` tensor from host data.
pub(crate) fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

/// Runs `net` on `rows` host rows of `input` in chunks, without autodiff.
pub(crate) fn forward_host(net: &Mlp, input: &[f32], rows: usize, device: &Device) -> Vec<f32> {
    const CHUNK: usize = 4096;
    let cols = net.input_dim();
    let mut out = Vec::with_capacity(rows * net.output_dim());
    let mut start = 0;
    while start < rows {
        let end = (start + CHUNK).min(rows);
        let x = tensor2(
            input[start * cols..end * cols].to_vec(),
            end - start,
            cols,
            device,
        );
        out.extend(to_vec(net.forward(x)));
        start = end;
    }
    out
}
