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

/// One layer of an [`Mlp`] as host numbers: `y = x·W + b` with `W` `[d_in, d_out]` row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseLayer {
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub d_in: usize,
    pub d_out: usize,
}

impl Mlp {
    /// A copy of this network taking `d_in` inputs, at least its own: the inputs beyond its
    /// own (appended) start with zero weights, so the copy computes what this one does until
    /// training moves them. `None` when `d_in` is smaller or the network has no layer.
    pub fn widened(&self, d_in: usize, device: &Device) -> Option<Mlp> {
        Self::from_dense_layers(self.dense_layers(), d_in, device)
    }

    /// The network of `layers` (host numbers, e.g. an exported policy's), taking `d_in`
    /// inputs, at least the first layer's: the inputs beyond (appended) start with zero
    /// weights, as in [`Mlp::widened`]. `None` when `d_in` is smaller, there is no layer, or a
    /// layer's numbers do not fit its sizes or the layer before.
    pub fn from_dense_layers(
        mut layers: Vec<DenseLayer>,
        d_in: usize,
        device: &Device,
    ) -> Option<Mlp> {
        let fits = layers
            .iter()
            .all(|l| l.weight.len() == l.d_in * l.d_out && l.bias.len() == l.d_out && l.d_out > 0)
            && layers.windows(2).all(|w| w[0].d_out == w[1].d_in);
        let first = layers.first_mut()?;
        if !fits || d_in < first.d_in {
            return None;
        }
        // Weights are `[in, out]`, row-major: new inputs are new rows at the end.
        first
            .weight
            .resize(first.weight.len() + (d_in - first.d_in) * first.d_out, 0.0);
        first.d_in = d_in;
        Some(Mlp {
            layers: layers
                .into_iter()
                .map(|l| linear(l.weight, l.bias, l.d_in, l.d_out, device))
                .collect(),
        })
    }

    /// The layers' current weights and biases on the host (ReLU follows all but the last).
    pub fn dense_layers(&self) -> Vec<DenseLayer> {
        self.layers
            .iter()
            .map(|layer| {
                let weight = layer.weight.val();
                let [d_in, d_out] = weight.dims();
                let bias = match &layer.bias {
                    Some(b) => b
                        .val()
                        .into_data()
                        .try_into_vec::<f32>()
                        .expect("the crate's tensors are f32"),
                    None => vec![0.0; d_out],
                };
                DenseLayer {
                    weight: to_vec(weight),
                    bias,
                    d_in,
                    d_out,
                }
            })
            .collect()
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
#[cfg(test)]
pub(crate) fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

/// Floats of padding at the end of each weight row in [`InferenceMlp`]: one cache line.
const ROW_PADDING: usize = 16;

/// The narrowest layer whose weight rows [`InferenceMlp`] pads: rows of 4 KiB. Narrower rows
/// gain nothing (256-wide layers ran at 0.87–1.01× padded), and a one-wide output takes gemm's
/// matrix–vector path, which rounds differently on a strided view.
const PADDED_MIN_WIDTH: usize = 1024;

/// A host copy of a row-major weight `d_out` wide, its rows padded by a cache line from
/// [`PADDED_MIN_WIDTH`]; returns the copy and its row stride.
pub(crate) fn padded_rows(weight: &[f32], d_out: usize) -> (Vec<f32>, usize) {
    let stride = if d_out >= PADDED_MIN_WIDTH {
        d_out + ROW_PADDING
    } else {
        d_out
    };
    let rows = weight.len() / d_out.max(1);
    let mut padded = vec![0.0f32; rows * stride];
    for (to, from) in padded
        .chunks_exact_mut(stride)
        .zip(weight.chunks_exact(d_out))
    {
        to[..d_out].copy_from_slice(from);
    }
    (padded, stride)
}

/// A network's weights for inference on host rows: plain `f32` buffers without autodiff, with
/// the rows of its wide layers padded by one cache line, multiplied by gemm directly.
///
/// A `[in, out]` weight with rows of 1,024 floats puts its rows 4 KiB apart, so a column's
/// elements all fall in the same L1 cache set, and gemm 0.19 multiplies 32 rows by it 1.6–1.9×
/// (AVX-512) and 2.8–3.8× (AVX2 and FMA) slower than by the same weight with padded rows. The
/// rollout multiplies small batches by fixed weights for a whole iteration, so it makes the
/// padded copy once. Each layer is the call burn-flex makes for a matrix product (the same
/// strides, the same gemm), then the bias and the ReLU in one pass over the output, where burn
/// makes a tensor for each; so the outputs are bit for bit those of [`Mlp::forward`]
/// (`tests/matmul.rs`), without its allocations and copies.
pub struct InferenceMlp {
    layers: Vec<HostLayer>,
}

/// One layer on the host, for [`InferenceMlp`] and the PPO update's [`crate::host_net`].
pub(crate) struct HostLayer {
    /// `[d_in, stride]`, the weight in the first `d_out` values of each row.
    pub weight: Vec<f32>,
    pub stride: usize,
    pub bias: Vec<f32>,
    pub d_in: usize,
    pub d_out: usize,
}

/// burn-flex's rule for splitting a product over rayon's threads: from 192³ multiply-adds.
const PARALLEL_THRESHOLD: usize = 192 * 192 * 192;

/// How gemm splits a product of `multiply_adds` over the current rayon pool, if `parallel`:
/// as burn-flex does.
pub(crate) fn parallelism(multiply_adds: usize, parallel: bool) -> gemm::Parallelism {
    if parallel && multiply_adds >= PARALLEL_THRESHOLD {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    }
}

impl HostLayer {
    /// The layer of `dense`, its rows padded (see [`padded_rows`]).
    pub fn new(dense: DenseLayer) -> Self {
        let DenseLayer {
            weight,
            bias,
            d_in,
            d_out,
        } = dense;
        let (weight, stride) = padded_rows(&weight, d_out);
        Self {
            weight,
            stride,
            bias,
            d_in,
            d_out,
        }
    }

    /// `Σ v²` over a `[d_in, d_out]` matrix laid out as the weight (`values`: the weight or
    /// its gradient), its padding left out.
    pub fn padded_squared_sum(&self, values: &[f32]) -> f64 {
        values
            .chunks_exact(self.stride)
            .map(|row| crate::host_net::squared_sum(&row[..self.d_out]))
            .sum()
    }

    /// The weight, unpadded, and the bias: the layer's parameters in the order burn visits
    /// them.
    pub fn values(&self) -> [Vec<f32>; 2] {
        let weight = self
            .weight
            .chunks_exact(self.stride)
            .flat_map(|row| &row[..self.d_out])
            .copied()
            .collect();
        [weight, self.bias.clone()]
    }

    /// `out = x·W + b` for `rows` rows of `x`, then the ReLU if `relu`; `x` holds `rows × d_in`
    /// values laid out as `x_at` says, `out` `rows × d_out` as `out_at` says.
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        x: &[f32],
        x_at: Strides,
        rows: usize,
        relu: bool,
        parallel: bool,
        out: &mut [f32],
        out_at: Strides,
    ) {
        let (k, n) = (self.d_in, self.d_out);
        assert!(
            x.len() >= x_at.span(rows, k) && out.len() >= out_at.span(rows, n),
            "buffer sizes"
        );
        if rows > 0 {
            // SAFETY: `out` holds `rows × n` and `x` `rows × k` at their strides, checked
            // above, and the weight `k` rows of `n` values at row stride `stride >= n`, built
            // so; with `read_dst` false, gemm only writes `out`.
            unsafe {
                gemm::gemm(
                    rows,
                    n,
                    k,
                    out.as_mut_ptr(),
                    out_at.col as isize,
                    out_at.row as isize,
                    false,
                    x.as_ptr(),
                    x_at.col as isize,
                    x_at.row as isize,
                    self.weight.as_ptr(),
                    1,
                    self.stride as isize,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    parallelism(rows * n * k, parallel),
                );
            }
        }
        // burn-flex's ReLU: NaN passes through.
        let activate = |v: &mut f32, b: f32| {
            let z = *v + b;
            *v = if !relu || z.is_nan() || z > 0.0 {
                z
            } else {
                0.0
            };
        };
        if out_at.col == 1 {
            for row in out.chunks_mut(out_at.row).take(rows) {
                for (v, &b) in row[..n].iter_mut().zip(&self.bias) {
                    activate(v, b);
                }
            }
        } else {
            for (j, &b) in self.bias.iter().enumerate() {
                for r in 0..rows {
                    activate(&mut out[r * out_at.row + j * out_at.col], b);
                }
            }
        }
    }
}

/// Where element `(r, c)` of a matrix lies in its buffer: at `r·row + c·col`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Strides {
    pub row: usize,
    pub col: usize,
}

impl Strides {
    /// Rows of `stride` values, one after another.
    pub fn row_major(stride: usize) -> Self {
        Self {
            row: stride,
            col: 1,
        }
    }

    /// Columns of `rows` values, one after another.
    pub fn col_major(rows: usize) -> Self {
        Self { row: 1, col: rows }
    }

    /// The length a `rows × cols` matrix laid out so needs.
    pub fn span(self, rows: usize, cols: usize) -> usize {
        if rows == 0 || cols == 0 {
            0
        } else {
            (rows - 1) * self.row + (cols - 1) * self.col + 1
        }
    }
}

impl InferenceMlp {
    /// A copy of `net`'s current weights.
    pub fn new(net: &Mlp) -> Self {
        let layers = net.dense_layers().into_iter().map(HostLayer::new).collect();
        Self { layers }
    }

    /// Width of the input.
    pub fn input_dim(&self) -> usize {
        self.layers.first().map_or(0, |l| l.d_in)
    }

    /// Width of the output.
    pub fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.d_out)
    }

    /// The network on `rows` host rows of `input` (`[rows, input]`), its large products
    /// split over the current rayon pool as burn-flex splits them.
    pub fn forward_host(&self, input: &[f32], rows: usize) -> Vec<f32> {
        self.forward_rows(input, rows, true)
    }

    /// As [`InferenceMlp::forward_host`], every product on the calling thread: for a thread
    /// that has a core of its own to itself (a rollout worker).
    pub fn forward_host_here(&self, input: &[f32], rows: usize) -> Vec<f32> {
        self.forward_rows(input, rows, false)
    }

    /// In chunks of rows, so that a large batch needs only a chunk's hidden activations.
    fn forward_rows(&self, input: &[f32], rows: usize, parallel: bool) -> Vec<f32> {
        const CHUNK: usize = 4096;
        let cols = self.input_dim();
        assert_eq!(input.len(), rows * cols, "input of {rows} rows of {cols}");
        let widest = self.layers.iter().map(|l| l.d_out).max().unwrap_or(0);
        let chunk = rows.min(CHUNK);
        let mut buffers = [vec![0.0f32; chunk * widest], vec![0.0f32; chunk * widest]];
        let mut out = Vec::with_capacity(rows * self.output_dim());
        let last = self.layers.len().saturating_sub(1);
        for (start, x) in (0..rows)
            .step_by(CHUNK)
            .zip(input.chunks(CHUNK * cols.max(1)))
        {
            let m = (rows - start).min(CHUNK);
            // Layer i reads the input or buffer (i + 1) % 2 and writes buffer i % 2.
            for (i, layer) in self.layers.iter().enumerate() {
                let [even, odd] = &mut buffers;
                let (src, dst) = if i % 2 == 0 {
                    (&*odd, even)
                } else {
                    (&*even, odd)
                };
                let src: &[f32] = if i == 0 { x } else { src };
                let (x_at, out_at) = (
                    Strides::row_major(layer.d_in),
                    Strides::row_major(layer.d_out),
                );
                layer.forward(src, x_at, m, i < last, parallel, dst, out_at);
            }
            let from = &buffers[last % 2];
            out.extend_from_slice(&from[..m * self.output_dim()]);
        }
        out
    }
}

#[cfg(test)]
mod widening_tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_widened_network_computes_the_same_until_its_new_inputs_move() {
        let device = Device::flex();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let net = Mlp::new(3, &[5, 4], 2, 0.5, &mut rng, &device);
        let widened = net.widened(5, &device).unwrap();
        assert_eq!(widened.dense_layers()[0].d_in, 5);
        let (narrow, wide) = (InferenceMlp::new(&net), InferenceMlp::new(&widened));
        let rows = [[0.3f32, -1.0, 2.0], [1.5, 0.0, -0.7]];
        for row in rows {
            let mut extended = row.to_vec();
            extended.extend([7.0, -9.0]);
            let (a, b) = (
                narrow.forward_host(&row, 1),
                wide.forward_host(&extended, 1),
            );
            assert_eq!(a, b, "the appended inputs must not change the output");
        }
        assert!(net.widened(2, &device).is_none());
    }
}
