//! A network trained on plain buffers for the length of one update: the forward pass with
//! its activations kept, the backward pass written out, gradients in the weights' own layout.
//!
//! The PPO update takes hundreds of minibatch steps an iteration (160 of 32 rows in the
//! paper's configuration), and through burn's autodiff each one records a graph of tensors,
//! allocates every intermediate and multiplies `[1024, 1024]` weights whose rows lie 4 KiB
//! apart, a stride that maps a column onto one L1 cache set. Here the network's layers are
//! copied once into rows padded by a cache line (as the rollout's
//! [`crate::nets::InferenceMlp`] does), the activations and gradients live in buffers reused
//! by every step, the products are the gemm calls burn-flex makes, and the trained numbers go
//! back into the burn module once, at the end ([`assign_parameters`]). The losses' gradients
//! with respect to the outputs are the caller's ([`crate::ppo`]); the tests hold every
//! gradient against burn's autodiff. A training step ([`HostNet::step`]) takes the backward
//! pass and Adam together: where a wide layer's gradient is dearer than the Gram matrices
//! that give its norm, it is computed a block of rows at a time and stepped in cache.

use std::collections::VecDeque;

use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::{Tensor, TensorData};

use crate::adam::Adam;
#[cfg(test)]
use crate::adam::HostParam;
use crate::clip::norm_and_clip_factor;
use crate::nets::{HostLayer, Mlp, Strides, parallelism};

/// One layer (`y = x·W + b`, then the ReLU unless it is the last) with its gradients and
/// working buffers.
struct Layer {
    params: HostLayer,
    /// The weight's gradient, laid out as the weight, where it is computed whole: by
    /// [`HostNet::backward`], and by [`HostNet::step`] for layers it does not fuse.
    grad_weight: Vec<f32>,
    /// The bias's gradient.
    grad_bias: Vec<f32>,
    /// `[rows, stride]`: the layer's output of the last forward pass, after its ReLU.
    output: Vec<f32>,
    /// `[rows, stride]`: the loss's gradient with respect to the layer's output before its
    /// ReLU, in the backward pass.
    delta: Vec<f32>,
}

impl Layer {
    /// The sum of the squares of the whole weight gradient in `grad_weight`.
    fn weight_grad_squares(&self) -> f64 {
        self.params.padded_squared_sum(&self.grad_weight)
    }
}

/// Floats of a weight's gradient that [`HostNet::step`] computes and steps at a time: 128 KiB,
/// which stays in a core's L2 cache between the product and the optimiser.
const STEP_BLOCK_FLOATS: usize = 32 * 1024;

/// The largest minibatch whose hidden layers [`HostNet`] lays out column-major.
const COLUMN_MAJOR_MAX_ROWS: usize = 64;

/// A ReLU MLP's parameters and working buffers on the host.
pub(crate) struct HostNet {
    layers: Vec<Layer>,
    /// Rows of the last forward pass.
    rows: usize,
}

/// `dst[m, n] = lhs[m, k]·rhs[k, n]`, each operand laid out as its [`Strides`] say.
///
/// # Safety
///
/// Every operand's slice holds its shape at its strides ([`Strides::span`]).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn product(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_at: Strides,
    lhs: &[f32],
    lhs_at: Strides,
    rhs: &[f32],
    rhs_at: Strides,
) {
    if m == 0 || n == 0 {
        return;
    }
    debug_assert!(dst.len() >= dst_at.span(m, n) && lhs.len() >= lhs_at.span(m, k));
    debug_assert!(rhs.len() >= rhs_at.span(k, n));
    // SAFETY: the caller's bounds; gemm reads `dst` only with `read_dst`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_at.col as isize,
            dst_at.row as isize,
            false,
            lhs.as_ptr(),
            lhs_at.col as isize,
            lhs_at.row as isize,
            rhs.as_ptr(),
            rhs_at.col as isize,
            rhs_at.row as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism(m * n * k, true),
        );
    }
}

impl HostNet {
    /// A copy of `net`'s current weights.
    pub fn new(net: &Mlp) -> Self {
        let layers = net
            .dense_layers()
            .into_iter()
            .map(|dense| {
                let params = HostLayer::new(dense);
                Layer {
                    grad_weight: Vec::new(),
                    grad_bias: vec![0.0; params.d_out],
                    params,
                    output: Vec::new(),
                    delta: Vec::new(),
                }
            })
            .collect();
        Self { layers, rows: 0 }
    }

    /// Width of the input.
    pub fn input_dim(&self) -> usize {
        self.layers.first().map_or(0, |l| l.params.d_in)
    }

    /// Width of the output.
    pub fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.params.d_out)
    }

    /// How layer `i`'s output and its gradient are laid out for `rows` rows (its input, for
    /// layer `i + 1`). A hidden layer's are column-major for minibatches of up to
    /// [`COLUMN_MAJOR_MAX_ROWS`]: gemm 0.19 multiplies 32 rows by a `[1024, 1024]` weight
    /// 1.4–1.5× as fast into a column-major result as into a row-major one; at the default's
    /// 1,024 rows the column-major update was 1.15× slower, so larger minibatches keep rows,
    /// padded as the weights are. The last layer's are row-major, as the losses read them.
    fn output_layout(&self, i: usize, rows: usize) -> Strides {
        let params = &self.layers[i].params;
        if i + 1 == self.layers.len() {
            Strides::row_major(params.d_out)
        } else if rows <= COLUMN_MAJOR_MAX_ROWS {
            Strides::col_major(rows)
        } else {
            Strides::row_major(params.stride)
        }
    }

    /// Layer `i`'s input and its layout: the network's (row-major) or the layer before's
    /// output.
    fn input_layout(&self, i: usize, rows: usize) -> Strides {
        match i {
            0 => Strides::row_major(self.input_dim()),
            _ => self.output_layout(i - 1, rows),
        }
    }

    /// The network on `rows` rows of `input` (`[rows, input_dim]`, row-major); returns the
    /// output, `[rows, output_dim]`, row-major.
    pub fn forward(&mut self, input: &[f32], rows: usize) -> &[f32] {
        assert_eq!(input.len(), rows * self.input_dim(), "input of {rows} rows");
        self.rows = rows;
        let last = self.layers.len() - 1;
        for i in 0..self.layers.len() {
            let (x_at, out_at) = (self.input_layout(i, rows), self.output_layout(i, rows));
            let (before, rest) = self.layers.split_at_mut(i);
            let layer = &mut rest[0];
            let x = before.last().map_or(input, |prev| &prev.output[..]);
            layer
                .output
                .resize(out_at.span(rows, layer.params.d_out), 0.0);
            layer
                .params
                .forward(x, x_at, rows, i < last, true, &mut layer.output, out_at);
        }
        &self.layers[last].output
    }

    #[cfg(test)]
    /// The gradients of every weight and bias, from the loss's gradient with respect to the
    /// last forward pass's output (`[rows, output_dim]`, row-major) and that pass's `input`.
    pub fn backward(&mut self, input: &[f32], grad_output: &[f32]) {
        self.backward_deltas(grad_output);
        for i in 0..self.layers.len() {
            self.whole_weight_gradient(i, input);
        }
    }

    /// Layer `i`'s whole weight gradient into its `grad_weight`, from the last backward
    /// pass's `δ`.
    fn whole_weight_gradient(&mut self, i: usize, input: &[f32]) {
        let mut grad = std::mem::take(&mut self.layers[i].grad_weight);
        let params = &self.layers[i].params;
        grad.resize(params.weight.len(), 0.0);
        self.weight_gradient_rows(i, input, 0, params.d_in, &mut grad);
        self.layers[i].grad_weight = grad;
    }

    /// Every layer's `δ` (the loss's gradient with respect to its output before its ReLU)
    /// and its bias's gradient, from the loss's gradient with respect to the last forward
    /// pass's output (`[rows, output_dim]`, row-major). The weights' gradients are left to
    /// [`HostNet::backward`] or [`HostNet::step`].
    fn backward_deltas(&mut self, grad_output: &[f32]) {
        let rows = self.rows;
        let last = self.layers.len() - 1;
        let out = &mut self.layers[last];
        assert_eq!(
            grad_output.len(),
            rows * out.params.d_out,
            "a gradient per output"
        );
        out.delta.clear();
        out.delta.extend_from_slice(grad_output);
        for i in (0..self.layers.len()).rev() {
            let (x_at, delta_at) = (self.input_layout(i, rows), self.output_layout(i, rows));
            let (before, rest) = self.layers.split_at_mut(i);
            let layer = &mut rest[0];
            let (d_in, d_out, stride) =
                (layer.params.d_in, layer.params.d_out, layer.params.stride);
            column_sums(&layer.delta, delta_at, rows, &mut layer.grad_bias);
            // ∂L/∂x = δ·Wᵀ, through the ReLU of the layer before; nothing for the input.
            let Some(prev) = before.last_mut() else {
                break;
            };
            prev.delta.resize(x_at.span(rows, d_in), 0.0);
            // SAFETY: δ is `rows × d_out` at its strides, Wᵀ `d_out × d_in` read from the
            // weight (`d_in` rows at stride `stride`), the result `rows × d_in` at the layer
            // before's output strides, sized for them above.
            unsafe {
                product(
                    rows,
                    d_in,
                    d_out,
                    &mut prev.delta,
                    x_at,
                    &layer.delta,
                    delta_at,
                    &layer.params.weight,
                    Strides {
                        row: 1,
                        col: stride,
                    },
                );
            }
            relu_backward(&mut prev.delta, &prev.output);
        }
    }

    /// Rows `first..first + count` of layer `i`'s weight gradient, `∂L/∂W = xᵀ·δ`, into
    /// `dst` (`count` rows at the weight's stride), from the last backward pass's `δ`.
    fn weight_gradient_rows(
        &self,
        i: usize,
        input: &[f32],
        first: usize,
        count: usize,
        dst: &mut [f32],
    ) {
        let rows = self.rows;
        let (x_at, delta_at) = (self.input_layout(i, rows), self.output_layout(i, rows));
        let layer = &self.layers[i];
        let x = match i {
            0 => input,
            _ => &self.layers[i - 1].output[..],
        };
        assert!(first + count <= layer.params.d_in, "rows of the weight");
        // SAFETY: xᵀ's rows `first..first + count` are `count × rows` read from `x` at its
        // strides swapped, starting at column `first`; δ is `rows × d_out` at its own; the
        // gradient `count` rows of `stride ≥ d_out`, which the assertion in `product` holds.
        unsafe {
            product(
                count,
                layer.params.d_out,
                rows,
                dst,
                Strides::row_major(layer.params.stride),
                &x[first * x_at.col..],
                Strides {
                    row: x_at.col,
                    col: x_at.row,
                },
                &layer.delta,
                delta_at,
            );
        }
    }

    #[cfg(test)]
    /// The sum of the squared gradients of every parameter, after [`HostNet::backward`].
    pub fn grad_squared_sum(&self) -> f64 {
        self.layers
            .iter()
            .map(|l| l.weight_grad_squares() + squared_sum(&l.grad_bias))
            .sum()
    }

    /// Whether [`HostNet::step`] fuses layer `i`'s weight gradient with its Adam step: where
    /// the Gram matrices that give its norm take under a quarter of the gradient's
    /// multiply-adds, `4·rows·(d_in + d_out) < d_in·d_out` (minibatches of up to 64 rows of
    /// 1024-wide layers). The Gram matrices are work on top of the gradient, which is still
    /// computed, a block at a time; at 256 rows of 1024 they added half of it, and the 2×1024
    /// update ran 1.11× as fast unfused (docs/speed.md).
    fn fuses(&self, i: usize) -> bool {
        let p = &self.layers[i].params;
        4 * self.rows * (p.d_in + p.d_out) < p.d_in * p.d_out
    }

    /// The sum of the squared entries of layer `i`'s weight gradient after the last backward
    /// pass (deltas only), from the Gram matrices of its input and `δ`: `‖xᵀδ‖² = ⟨x·xᵀ,
    /// δ·δᵀ⟩`. It is the gradient's up to rounding (a part in 10⁵ in the tests), summed in
    /// another order.
    fn weight_grad_squares_from_grams(&self, i: usize, input: &[f32]) -> f64 {
        let rows = self.rows;
        let gram = |values: &[f32], at: Strides, cols: usize| {
            let mut dst = vec![0.0f32; rows * rows];
            // SAFETY: `values` is `rows × cols` at `at`, read again transposed; `dst` is
            // `rows × rows`, row-major.
            unsafe {
                product(
                    rows,
                    rows,
                    cols,
                    &mut dst,
                    Strides::row_major(rows),
                    values,
                    at,
                    values,
                    Strides {
                        row: at.col,
                        col: at.row,
                    },
                );
            }
            dst
        };
        let layer = &self.layers[i];
        let x = match i {
            0 => input,
            _ => &self.layers[i - 1].output[..],
        };
        let (x_at, delta_at) = (self.input_layout(i, rows), self.output_layout(i, rows));
        let x_gram = gram(x, x_at, layer.params.d_in);
        let delta_gram = gram(&layer.delta, delta_at, layer.params.d_out);
        x_gram
            .iter()
            .zip(&delta_gram)
            .map(|(&a, &b)| f64::from(a) * f64::from(b))
            .sum()
    }

    /// The backward pass from the loss's gradient with respect to the last forward pass's
    /// output (as [`HostNet::backward`]) and one Adam step of every parameter at learning rate
    /// `lr`, the gradients clipped to the global norm `max_norm` over this network's and
    /// `extra_squares` (the squared gradients of a parameter the caller steps); returns the
    /// norm and the clipping factor ([`norm_and_clip_factor`]).
    ///
    /// Where it pays ([`HostNet::fuses`]) a weight's gradient is computed a block of rows at a
    /// time and stepped while the block is in cache, never written out whole: its norm is
    /// taken first from Gram matrices, and the step reads the weight and its moments and
    /// nothing else of a weight's size. The parameters are [`HostNet::backward`]'s and
    /// [`Adam::step_host`]'s, to the bit in the tests' shapes unless the gradients are clipped
    /// (then the norm's rounding); gemm may round a block's last bit otherwise than the whole
    /// product's (seen at 20 rows of `[96, 1024]` and `[1024, 96]` weights).
    pub fn step(
        &mut self,
        input: &[f32],
        grad_output: &[f32],
        optim: &mut Adam,
        lr: f32,
        extra_squares: f64,
        max_norm: Option<f32>,
    ) -> (f32, f32) {
        self.backward_deltas(grad_output);
        // Summed in [`HostNet::grad_squared_sum`]'s order, so that where nothing fuses the
        // norm is the same to the bit.
        let squares: f64 = (0..self.layers.len())
            .map(|i| {
                let weight = if self.fuses(i) {
                    self.weight_grad_squares_from_grams(i, input)
                } else {
                    self.whole_weight_gradient(i, input);
                    self.layers[i].weight_grad_squares()
                };
                weight + squared_sum(&self.layers[i].grad_bias)
            })
            .sum();
        let (norm, scale) = norm_and_clip_factor(squares + extra_squares, max_norm);
        let mut block = Vec::new();
        for i in 0..self.layers.len() {
            let (d_in, d_out, stride) = {
                let p = &self.layers[i].params;
                (p.d_in, p.d_out, p.stride)
            };
            let mut weight_step = optim.slot_step(2 * i, d_in, d_out, lr, scale);
            if self.fuses(i) {
                let block_rows = (STEP_BLOCK_FLOATS / stride).clamp(1, d_in.max(1));
                block.resize(block_rows * stride, 0.0);
                for first in (0..d_in).step_by(block_rows) {
                    let count = block_rows.min(d_in - first);
                    self.weight_gradient_rows(i, input, first, count, &mut block);
                    let weight = &mut self.layers[i].params.weight[first * stride..];
                    weight_step.rows(first, weight, stride, &block, stride, count);
                }
            } else {
                let layer = &mut self.layers[i];
                let grad = &layer.grad_weight;
                weight_step.rows(0, &mut layer.params.weight, stride, grad, stride, d_in);
            }
            let layer = &mut self.layers[i];
            optim.slot_step(2 * i + 1, 1, d_out, lr, scale).rows(
                0,
                &mut layer.params.bias,
                d_out,
                &layer.grad_bias,
                d_out,
                1,
            );
        }
        (norm, scale)
    }

    /// How many parameters [`HostNet::step`] steps: a weight and a bias per layer.
    pub fn param_count(&self) -> usize {
        2 * self.layers.len()
    }

    #[cfg(test)]
    /// The parameters with their gradients, in the order burn visits the network's
    /// (per layer the weight, then the bias), for the optimiser.
    pub fn params(&mut self) -> impl Iterator<Item = HostParam<'_>> {
        self.layers.iter_mut().flat_map(|l| {
            [
                HostParam {
                    values: &mut l.params.weight,
                    grad: &l.grad_weight,
                    rows: l.params.d_in,
                    cols: l.params.d_out,
                    stride: l.params.stride,
                },
                HostParam {
                    values: &mut l.params.bias,
                    grad: &l.grad_bias,
                    rows: 1,
                    cols: l.params.d_out,
                    stride: l.params.d_out,
                },
            ]
        })
    }

    /// The current values of the parameters, unpadded, in [`HostNet::params`]'s order.
    pub fn values(&self) -> impl Iterator<Item = Vec<f32>> + '_ {
        self.layers.iter().flat_map(|l| l.params.values())
    }
}

/// The ReLU's backward pass in place: each gradient in `grads` kept where the layer's output
/// at the same place (`outputs`, laid out alike) is above zero, zeroed where it is not.
pub(crate) fn relu_backward(grads: &mut [f32], outputs: &[f32]) {
    for (d, &y) in grads.iter_mut().zip(outputs) {
        // burn's ReLU passes a gradient only where its output is above zero. A store of
        // either value, not a store only where the output is zero: the compiler vectorises
        // the one and branches on every value for the other (2–3× slower).
        *d = if y <= 0.0 { 0.0 } else { *d };
    }
}

/// `∂L/∂b`: the column sums of `delta` (`rows × sums.len()` at `at`) into `sums`, each column
/// added from its first row to its last. Row-major rows are added one after another (a column
/// read down 1,024 rows of 256 floats took 20× as long), column-major columns are read whole;
/// both add a column's values in the same order, so the sums are the same to the bit.
pub(crate) fn column_sums(delta: &[f32], at: Strides, rows: usize, sums: &mut [f32]) {
    if at.col == 1 {
        // -0.0, as `Iterator::sum` starts, so that a column of zeros sums alike too.
        sums.fill(-0.0);
        for r in 0..rows {
            let row = &delta[r * at.row..][..sums.len()];
            for (s, d) in sums.iter_mut().zip(row) {
                *s += d;
            }
        }
    } else {
        for (j, s) in sums.iter_mut().enumerate() {
            *s = (0..rows).map(|r| delta[r * at.row + j * at.col]).sum();
        }
    }
}

/// `Σ x²`: in eight `f32` lanes over blocks of 1,024 values, the blocks added in `f64` (a
/// million squares added one by one in `f32` lose a part in 10⁴; one by one in `f64` they
/// took a tenth of the update).
pub(crate) fn squared_sum(values: &[f32]) -> f64 {
    values
        .chunks(1024)
        .map(|block| {
            let mut lanes = [0.0f32; 8];
            let mut chunks = block.chunks_exact(8);
            for chunk in &mut chunks {
                for (lane, x) in lanes.iter_mut().zip(chunk) {
                    *lane += x * x;
                }
            }
            let tail: f32 = chunks.remainder().iter().map(|x| x * x).sum();
            f64::from(lanes.iter().sum::<f32>() + tail)
        })
        .sum()
}

/// Replaces the values of `module`'s float parameters, in visiting order, by `values`, each
/// keeping its id, shape and whether it takes gradients.
///
/// # Panics
///
/// If `values` has fewer entries than the module has float parameters, or an entry of
/// another size than its parameter: the caller built them from this module.
pub(crate) fn assign_parameters<M: Module>(module: M, values: impl Iterator<Item = Vec<f32>>) -> M {
    struct Assign(VecDeque<Vec<f32>>);
    impl ModuleMapper for Assign {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (id, tensor, mapper) = param.consume();
            let values = self.0.pop_front().expect("a value per parameter");
            let shape = tensor.shape();
            assert_eq!(values.len(), shape.num_elements(), "a parameter's size");
            let device = tensor.device();
            let mut fresh = Tensor::from_data(TensorData::new(values, shape), &device);
            if tensor.is_require_grad() {
                fresh = fresh.require_grad();
            }
            Param::from_mapped_value(id, fresh, mapper)
        }
    }
    let mut assign = Assign(values.collect());
    let module = module.map(&mut assign);
    assert!(assign.0.is_empty(), "a parameter per value");
    module
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded;
    use burn::optim::GradientsParams;
    use burn::tensor::Device;
    use rand::RngExt;

    fn random(n: usize, rng: &mut dyn rand::Rng) -> Vec<f32> {
        (0..n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect()
    }

    /// burn's gradients of `Σ c·y` for fixed `c`, against the host backward pass, on a
    /// network with padded (1024-wide) and unpadded layers, at row counts off the kernels'
    /// tile sizes with column-major (37) and row-major (100) hidden layers.
    #[test]
    fn forward_and_gradients_match_burn_autodiff() {
        for rows in [37, 100] {
            forward_and_gradients_match_burn_autodiff_at(rows);
        }
    }

    fn forward_and_gradients_match_burn_autodiff_at(rows: usize) {
        let device = Device::flex().autodiff();
        let mut rng = seeded(7);
        let (input, output) = (13, 5);
        let net = Mlp::new(input, &[1024, 64], output, 0.5, &mut rng, &device);
        let x = random(rows * input, &mut rng);
        let c = random(rows * output, &mut rng);

        let mut host = HostNet::new(&net);
        let stride = host.output_dim();
        let y_host: Vec<f32> = host
            .forward(&x, rows)
            .chunks_exact(stride)
            .flat_map(|r| &r[..output])
            .copied()
            .collect();
        host.backward(&x, &c);

        let y = net.forward(Tensor::from_data(
            TensorData::new(x, [rows, input]),
            &device,
        ));
        let loss =
            (y.clone() * Tensor::from_data(TensorData::new(c, [rows, output]), &device)).sum();
        let y_burn = y.into_data().try_into_vec::<f32>().unwrap();
        for (a, b) in y_host.iter().zip(&y_burn) {
            assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{a} vs {b}");
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        let mut checked = 0;
        for (layer, host_layer) in net.layers.iter().zip(&host.layers) {
            let gw = grads.get::<2>(layer.weight.id).unwrap().into_data();
            let gw = gw.try_into_vec::<f32>().unwrap();
            let host_gw: Vec<f32> = host_layer
                .grad_weight
                .chunks_exact(host_layer.params.stride)
                .flat_map(|r| &r[..host_layer.params.d_out])
                .copied()
                .collect();
            let gb = grads
                .get::<1>(layer.bias.as_ref().unwrap().id)
                .unwrap()
                .into_data()
                .try_into_vec::<f32>()
                .unwrap();
            for (a, b) in host_gw
                .iter()
                .zip(&gw)
                .chain(host_layer.grad_bias.iter().zip(&gb))
            {
                assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0), "{a} vs {b}");
                checked += 1;
            }
        }
        assert_eq!(checked, 13 * 1024 + 1024 + 1024 * 64 + 64 + 64 * 5 + 5);
        let norm: f64 = net
            .layers
            .iter()
            .flat_map(|l| {
                let w = grads.get::<2>(l.weight.id).unwrap().into_data();
                let b = grads
                    .get::<1>(l.bias.as_ref().unwrap().id)
                    .unwrap()
                    .into_data();
                let mut v = w.try_into_vec::<f32>().unwrap();
                v.extend(b.try_into_vec::<f32>().unwrap());
                v
            })
            .map(|g| f64::from(g) * f64::from(g))
            .sum();
        assert!(
            (host.grad_squared_sum() - norm).abs() <= 1e-4 * norm,
            "{norm}"
        );
    }

    /// A central difference of the loss along one weight, against the backward pass.
    #[test]
    fn gradients_match_finite_differences() {
        let device = Device::flex();
        let mut rng = seeded(3);
        let (input, output, rows) = (6, 3, 9);
        let net = Mlp::new(input, &[16, 16], output, 1.0, &mut rng, &device);
        let x = random(rows * input, &mut rng);
        let c = random(rows * output, &mut rng);
        let loss = |host: &mut HostNet| -> f64 {
            let stride = host.output_dim();
            let y = host.forward(&x, rows);
            y.chunks_exact(stride)
                .flat_map(|r| &r[..output])
                .zip(&c)
                .map(|(y, c)| f64::from(y * c))
                .sum()
        };
        let mut host = HostNet::new(&net);
        loss(&mut host);
        host.backward(&x, &c);
        for (layer, index) in [(0usize, 5usize), (1, 16 * 3 + 7), (2, 2)] {
            let analytic = host.layers[layer].grad_weight[index];
            let h = 1e-2f32;
            let at = |host: &mut HostNet, delta: f32| {
                host.layers[layer].params.weight[index] += delta;
                let l = loss(host);
                host.layers[layer].params.weight[index] -= delta;
                l
            };
            let numeric = (at(&mut host, h) - at(&mut host, -h)) / f64::from(2.0 * h);
            assert!(
                (f64::from(analytic) - numeric).abs() <= 2e-3 * numeric.abs().max(1.0),
                "layer {layer} weight {index}: {analytic} vs {numeric}"
            );
        }
    }

    /// Adam on the host buffers, given burn's gradients, steps to burn's parameters bit for
    /// bit (padded rows included), with clipping, over two steps.
    #[test]
    fn host_adam_steps_are_the_modules_bit_for_bit() {
        let device = Device::flex().autodiff();
        let mut rng = seeded(2);
        let mut net = Mlp::new(5, &[1024], 3, 0.5, &mut rng, &device);
        let mut host = HostNet::new(&net);
        let (mut module_adam, mut host_adam) = (Adam::new(1e-5), Adam::new(1e-5));
        for step in 0..2 {
            let x = random(7 * 5, &mut rng);
            let y = net.forward(Tensor::from_data(TensorData::new(x, [7, 5]), &device));
            let grads = GradientsParams::from_grads(y.powi_scalar(2).sum().backward(), &net);
            for (layer, host_layer) in net.layers.iter().zip(&mut host.layers) {
                let gw = grads.get::<2>(layer.weight.id).unwrap().into_data();
                let gw = gw.try_into_vec::<f32>().unwrap();
                host_layer
                    .grad_weight
                    .resize(host_layer.params.weight.len(), 0.0);
                for (to, from) in host_layer
                    .grad_weight
                    .chunks_exact_mut(host_layer.params.stride)
                    .zip(gw.chunks_exact(host_layer.params.d_out))
                {
                    to[..host_layer.params.d_out].copy_from_slice(from);
                }
                let gb = grads.get::<1>(layer.bias.as_ref().unwrap().id).unwrap();
                host_layer.grad_bias = gb.into_data().try_into_vec::<f32>().unwrap();
            }
            let scale = 0.5 + 0.25 * step as f32;
            net = module_adam.step(1e-3, net, grads, scale);
            host_adam.step_host(0, 1e-3, host.params(), scale);
        }
        let expected: Vec<Vec<f32>> = HostNet::new(&net).values().collect();
        assert_eq!(host.values().collect::<Vec<_>>(), expected);
        assert_eq!(host_adam, module_adam);
    }

    /// The fused step (deltas, the norm from Gram matrices, the weights' gradients a block
    /// at a time with Adam) against the backward pass, the squared sum and `step_host`, over
    /// three steps, unclipped and clipped: at 11 rows (column-major hidden layers) the two
    /// wide layers fuse, their rows not dividing into whole blocks, and the narrow ones do
    /// not; at 100 rows (row-major hidden layers) none does.
    #[test]
    fn fused_steps_match_backward_then_adam() {
        for (rows, max_norm) in [(11, None), (11, Some(0.1)), (100, None), (100, Some(0.1))] {
            let device = Device::flex().autodiff();
            let mut rng = seeded(5);
            let (input, output) = (13, 4);
            let net = Mlp::new(input, &[64, 1024, 48], output, 0.5, &mut rng, &device);
            let (mut fused, mut plain) = (HostNet::new(&net), HostNet::new(&net));
            fused.rows = rows;
            let fusing: Vec<bool> = (0..4).map(|i| fused.fuses(i)).collect();
            let expected = if rows == 11 {
                [false, true, true, false]
            } else {
                [false; 4]
            };
            assert_eq!(fusing, expected, "{rows} rows");
            let (mut fused_adam, mut plain_adam) = (Adam::new(1e-5), Adam::new(1e-5));
            for _ in 0..3 {
                let x = random(rows * input, &mut rng);
                let c = random(rows * output, &mut rng);
                fused.forward(&x, rows);
                plain.forward(&x, rows);
                let extra = 0.25;
                let (norm, scale) = fused.step(&x, &c, &mut fused_adam, 1e-3, extra, max_norm);
                plain.backward(&x, &c);
                let squares = plain.grad_squared_sum() + extra;
                let (plain_norm, plain_scale) = norm_and_clip_factor(squares, max_norm);
                assert!(
                    (norm - plain_norm).abs() <= 1e-5 * plain_norm,
                    "{norm} vs {plain_norm}"
                );
                assert_eq!(scale < 1.0, max_norm.is_some(), "{norm}");
                assert!((scale - plain_scale).abs() <= 1e-5 * plain_scale);
                plain_adam.step_host(0, 1e-3, plain.params(), plain_scale);
            }
            for (f, p) in fused.values().zip(plain.values()) {
                for (a, b) in f.iter().zip(&p) {
                    // Unclipped the same bits; clipped, a scale a part in 10⁵ apart.
                    let tolerance = if max_norm.is_some() { 1e-6 } else { 0.0 };
                    assert!((a - b).abs() <= tolerance, "{a} vs {b} ({rows} rows)");
                }
            }
        }
    }

    #[test]
    fn assigned_parameters_keep_their_ids_and_come_back_as_written() {
        let device = Device::flex().autodiff();
        let net = Mlp::new(4, &[1024], 2, 0.5, &mut seeded(1), &device);
        let ids: Vec<_> = net.layers.iter().map(|l| l.weight.id).collect();
        let mut host = HostNet::new(&net);
        for p in host.params() {
            p.values.iter_mut().for_each(|v| *v += 1.0);
        }
        let expected: Vec<Vec<f32>> = host.values().collect();
        let net = assign_parameters(net, host.values());
        assert_eq!(
            ids,
            net.layers.iter().map(|l| l.weight.id).collect::<Vec<_>>()
        );
        assert!(net.layers[0].weight.val().is_require_grad());
        let back: Vec<Vec<f32>> = HostNet::new(&net).values().collect();
        assert_eq!(back, expected);
    }

    #[test]
    fn column_sums_add_each_column_in_row_order_in_either_layout() {
        let (rows, cols, stride) = (37, 5, 8);
        let mut rng = seeded(3);
        let values = random(rows * cols, &mut rng);
        // Each column added from its first row on, one value at a time.
        let want: Vec<f32> = (0..cols)
            .map(|j| (0..rows).fold(-0.0f32, |s, r| s + values[r * cols + j]))
            .collect();
        let mut row_major = vec![0.0f32; rows * stride];
        let mut col_major = vec![0.0f32; rows * cols];
        for r in 0..rows {
            for j in 0..cols {
                row_major[r * stride + j] = values[r * cols + j];
                col_major[j * rows + r] = values[r * cols + j];
            }
        }
        for (delta, at) in [
            (&row_major, Strides::row_major(stride)),
            (&col_major, Strides::col_major(rows)),
        ] {
            let mut sums = vec![7.0f32; cols];
            column_sums(delta, at, rows, &mut sums);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&sums), bits(&want), "{at:?}");
        }
    }
}
