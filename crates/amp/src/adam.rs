//! Adam with one pass over each parameter per step, in place of burn's `ModuleOptimizer`.
//!
//! burn's Adam makes a dozen elementwise passes over every parameter per step (the moments,
//! their bias corrections, the square root, the division, the update), each a separate kernel
//! over the whole tensor. For the 2×1024 networks that was 18 % of a training run. This one
//! reads the gradient, the parameter and the two moments once and writes them once, with the
//! same `f32` operations in the same order as burn's, so its parameters are bit for bit those of
//! `AdamConfig::new().with_epsilon(ε).init()` (`tests/adam.rs`). The global gradient-norm
//! clipping factor is applied in the same pass.
//!
//! The moments are kept per parameter in the order `Module::map` visits a network's parameters,
//! which is fixed by the network's type, so a checkpoint stores them as plain `f32` arrays.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// burn's and PyTorch's default first-moment decay.
const BETA_1: f32 = 0.9;
/// burn's and PyTorch's default second-moment decay.
const BETA_2: f32 = 0.999;

/// One parameter's Adam state.
#[derive(Clone, Debug, Default, PartialEq)]
struct Moments {
    /// Steps taken; the moments are empty until the first one.
    steps: usize,
    first: Vec<f32>,
    second: Vec<f32>,
}

/// Adam (β₁ 0.9, β₂ 0.999) over one network's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    epsilon: f32,
    /// One entry per float parameter, in visiting order; grown on the first step.
    moments: Vec<Moments>,
    /// Whether a step since the last [`Adam::take_non_finite`] left a parameter NaN or
    /// infinite (read in the update's own pass, so it costs nothing extra).
    non_finite: bool,
}

/// The per-step constants of the update, as burn computes them.
#[derive(Clone, Copy)]
struct StepConstants {
    lr: f32,
    grad_scale: f32,
    /// `√(1 − β₂ᵗ) / (1 − β₁ᵗ)`.
    combined_factor: f32,
    /// `ε·√(1 − β₂ᵗ)`.
    epsilon: f32,
}

impl StepConstants {
    fn at(steps: usize, lr: f32, grad_scale: f32, epsilon: f32) -> Self {
        let t = i32::try_from(steps).unwrap_or(i32::MAX);
        let bias_correction2_sqrt = (1.0 - BETA_2.powi(t)).sqrt();
        Self {
            lr,
            grad_scale,
            combined_factor: bias_correction2_sqrt / (1.0 - BETA_1.powi(t)),
            epsilon: epsilon * bias_correction2_sqrt,
        }
    }
}

/// One Adam step of `param` in place; `first_step` starts the moments from the gradient
/// (burn's first step is not the general one applied to zero moments: `0 + x` loses the sign
/// of a negative zero).
/// Returns whether every updated value is finite.
fn update(
    param: &mut [f32],
    grad: &[f32],
    first: &mut [f32],
    second: &mut [f32],
    k: StepConstants,
    first_step: bool,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: this CPU has AVX2.
        return unsafe { update_avx2(param, grad, first, second, k, first_step) };
    }
    update_lanes(param, grad, first, second, k, first_step)
}

/// [`update`] compiled for eight lanes: the same operations (Rust fuses no multiply-add of
/// its own), so the same bits, 1.2–1.3× as fast as the baseline x86-64 build's four lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_avx2(
    param: &mut [f32],
    grad: &[f32],
    first: &mut [f32],
    second: &mut [f32],
    k: StepConstants,
    first_step: bool,
) -> bool {
    update_lanes(param, grad, first, second, k, first_step)
}

#[inline(always)]
fn update_lanes(
    param: &mut [f32],
    grad: &[f32],
    first: &mut [f32],
    second: &mut [f32],
    k: StepConstants,
    first_step: bool,
) -> bool {
    let (f1, f2) = (1.0 - BETA_1, 1.0 - BETA_2);
    let moments = first.iter_mut().zip(second.iter_mut());
    let mut finite = true;
    for ((p, &g), (m, v)) in param.iter_mut().zip(grad).zip(moments) {
        let g = g * k.grad_scale;
        if first_step {
            *m = g * f1;
            *v = g * g * f2;
        } else {
            *m = *m * BETA_1 + g * f1;
            *v = *v * BETA_2 + g * g * f2;
        }
        let delta = *m * k.combined_factor / (v.sqrt() + k.epsilon);
        *p -= delta * k.lr;
        finite &= p.is_finite();
    }
    finite
}

/// Steps every parameter that has a gradient, advancing a slot per float parameter.
struct Step<'a> {
    adam: &'a mut Adam,
    grads: GradientsParams,
    lr: f32,
    grad_scale: f32,
    slot: usize,
}

impl ModuleMapper for Step<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let slot = self.slot;
        self.slot += 1;
        let (id, tensor, mapper) = param.consume();
        let Some(grad) = self.grads.remove::<D>(id) else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        let device = tensor.device();
        let require_grad = tensor.is_require_grad();
        // Both are moved out of their tensors without a copy where they are not shared, and
        // the parameter's bytes are updated where they lie.
        let mut data = tensor.inner().into_data();
        let grad = grad.into_data();
        let values = data
            .as_mut_slice::<f32>()
            .expect("the crate's tensors are f32");
        let grad = grad.as_slice::<f32>().expect("the crate's tensors are f32");
        assert_eq!(
            grad.len(),
            values.len(),
            "a gradient of its parameter's size"
        );
        let len = values.len();
        self.adam
            .slot_step(slot, 1, len, self.lr, self.grad_scale)
            .rows(0, values, len, grad, len, 1);
        let mut tensor = Tensor::from_data(data, &device);
        if require_grad {
            tensor = tensor.require_grad();
        }
        Param::from_mapped_value(id, tensor, mapper)
    }
}

/// The element counts of a module's float parameters, in visiting order.
struct Sizes(Vec<usize>);

impl ModuleVisitor for Sizes {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.shape().num_elements());
    }
}

/// One parameter on the host for [`Adam::step_host`]: `rows` rows of `cols` values at row
/// stride `stride` in `values`, its gradient laid out the same in `grad`.
pub(crate) struct HostParam<'a> {
    pub values: &'a mut [f32],
    pub grad: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub stride: usize,
}

/// One parameter's Adam step, taken in blocks of rows ([`Adam::slot_step`]).
pub(crate) struct SlotStep<'a> {
    state: &'a mut Moments,
    k: StepConstants,
    first_step: bool,
    cols: usize,
    non_finite: &'a mut bool,
}

impl SlotStep<'_> {
    /// Steps the parameter's rows `first_row..first_row + rows`: their values at row stride
    /// `values_stride` in `values`, their gradients at `grad_stride` in `grad`.
    pub fn rows(
        &mut self,
        first_row: usize,
        values: &mut [f32],
        values_stride: usize,
        grad: &[f32],
        grad_stride: usize,
        rows: usize,
    ) {
        let cols = self.cols;
        let at = first_row * cols..(first_row + rows) * cols;
        let first = self.state.first[at.clone()].chunks_exact_mut(cols.max(1));
        let second = self.state.second[at].chunks_exact_mut(cols.max(1));
        let mut finite = true;
        for (r, (first, second)) in first.zip(second).enumerate() {
            finite &= update(
                &mut values[r * values_stride..r * values_stride + cols],
                &grad[r * grad_stride..r * grad_stride + cols],
                first,
                second,
                self.k,
                self.first_step,
            );
        }
        *self.non_finite |= !finite;
    }
}

impl Adam {
    /// One step of host parameters, given in the order [`Adam::step`] visits the module they
    /// were copied from from its position `first_slot` on, with the same arithmetic: the
    /// moments stay those of the module.
    ///
    /// # Panics
    ///
    /// If a parameter's buffers do not hold its rows, or its size is not the one this
    /// optimiser has stepped before in its place.
    pub(crate) fn step_host<'a>(
        &mut self,
        first_slot: usize,
        lr: f32,
        params: impl IntoIterator<Item = HostParam<'a>>,
        grad_scale: f32,
    ) {
        for (i, p) in params.into_iter().enumerate() {
            let span = p.rows.saturating_sub(1) * p.stride + p.cols;
            assert!(
                p.cols <= p.stride && p.values.len() >= span && p.grad.len() >= span,
                "buffers holding the parameter's rows"
            );
            let mut step = self.slot_step(first_slot + i, p.rows, p.cols, lr, grad_scale);
            step.rows(0, p.values, p.stride, p.grad, p.stride, p.rows);
        }
    }

    /// The step of parameter `slot` (`rows × cols` values), taken row block by row block with
    /// [`SlotStep::rows`] as its gradient is computed; every row must be stepped once.
    pub(crate) fn slot_step(
        &mut self,
        slot: usize,
        rows: usize,
        cols: usize,
        lr: f32,
        grad_scale: f32,
    ) -> SlotStep<'_> {
        let epsilon = self.epsilon;
        if self.moments.len() <= slot {
            self.moments.resize_with(slot + 1, Moments::default);
        }
        let state = &mut self.moments[slot];
        let (first_step, len) = (state.steps == 0, rows * cols);
        if first_step {
            state.first = vec![0.0; len];
            state.second = vec![0.0; len];
        }
        assert_eq!(state.first.len(), len, "moments of the parameter's size");
        state.steps += 1;
        SlotStep {
            k: StepConstants::at(state.steps, lr, grad_scale, epsilon),
            first_step,
            cols,
            state,
            non_finite: &mut self.non_finite,
        }
    }

    /// A fresh optimiser; `epsilon` is added to the square root of the second moment.
    pub fn new(epsilon: f32) -> Self {
        Self {
            epsilon,
            moments: Vec::new(),
            non_finite: false,
        }
    }

    /// Whether a step since the last call left a parameter NaN or infinite; clears it.
    pub fn take_non_finite(&mut self) -> bool {
        std::mem::take(&mut self.non_finite)
    }

    /// One step of `module` on `grads` (every gradient multiplied by `grad_scale` first, the
    /// global-norm clipping factor, 1 for none) at learning rate `lr`.
    ///
    /// # Panics
    ///
    /// If `module` is not the network this optimiser has stepped before (other sizes).
    pub fn step<M: Module>(
        &mut self,
        lr: f32,
        module: M,
        grads: GradientsParams,
        grad_scale: f32,
    ) -> M {
        module.map(&mut Step {
            adam: self,
            grads,
            lr,
            grad_scale,
            slot: 0,
        })
    }

    /// The state as bytes: the slot count (u32 LE), then per slot its steps (u64 LE), its
    /// length (u64 LE) and the two moments (f32 LE).
    pub fn to_bytes(&self) -> Vec<u8> {
        let floats: usize = self.moments.iter().map(|m| 2 * m.first.len()).sum();
        let mut out = Vec::with_capacity(4 + 16 * self.moments.len() + 4 * floats);
        let slots = u32::try_from(self.moments.len()).expect("fewer than 2³² parameters");
        out.extend_from_slice(&slots.to_le_bytes());
        for m in &self.moments {
            out.extend_from_slice(&(m.steps as u64).to_le_bytes());
            out.extend_from_slice(&(m.first.len() as u64).to_le_bytes());
            for x in m.first.iter().chain(&m.second) {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out
    }

    /// Reads what [`Adam::to_bytes`] wrote, for `module`'s parameters.
    ///
    /// # Errors
    ///
    /// Truncated or trailing bytes, or moments that do not fit `module`'s parameters.
    pub fn from_bytes<M: Module>(epsilon: f32, bytes: &[u8], module: &M) -> Result<Self, String> {
        let mut sizes = Sizes(Vec::new());
        module.visit(&mut sizes);
        let mut rest = bytes;
        let mut take = |n: usize| -> Result<&[u8], String> {
            if rest.len() < n {
                return Err("the optimiser state is truncated".into());
            }
            let (head, tail) = rest.split_at(n);
            rest = tail;
            Ok(head)
        };
        let word = |b: &[u8]| u64::from_le_bytes(b.try_into().expect("eight bytes"));
        let slots = u32::from_le_bytes(take(4)?.try_into().expect("four bytes")) as usize;
        // No state yet (no step taken) is the only count other than one per parameter.
        if slots != 0 && slots != sizes.0.len() {
            return Err(format!(
                "state for {slots} parameters, the network has {}",
                sizes.0.len()
            ));
        }
        let mut moments = Vec::with_capacity(slots);
        for (slot, &size) in sizes.0.iter().enumerate().take(slots) {
            let steps = usize::try_from(word(take(8)?)).map_err(|e| e.to_string())?;
            let len = usize::try_from(word(take(8)?)).map_err(|e| e.to_string())?;
            if (steps == 0) != (len == 0) || (len != 0 && len != size) {
                return Err(format!(
                    "parameter {slot}: moments of {len} values after {steps} steps, the \
                     parameter has {size}"
                ));
            }
            let floats = take(8 * len)?;
            let mut values = floats
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("four bytes")));
            let first = values.by_ref().take(len).collect();
            let second = values.collect();
            moments.push(Moments {
                steps,
                first,
                second,
            });
        }
        if !rest.is_empty() {
            return Err(format!("{} bytes after the optimiser state", rest.len()));
        }
        Ok(Self {
            epsilon,
            moments,
            non_finite: false,
        })
    }
}
