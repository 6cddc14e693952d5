//! Global gradient-norm clipping (torch's `clip_grad_norm_`): burn's built-in clipping works
//! per parameter tensor, which changes the direction of the update; this scales all of one
//! network's gradients by the same factor.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// Sums the squared gradients of every float parameter it visits.
struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    total: f64,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.total += f64::from(g.powi_scalar(2).sum().into_scalar::<f32>());
        }
    }
}

/// Multiplies the gradient of every float parameter it visits by `factor`.
struct Scale<'a> {
    grads: &'a mut GradientsParams,
    factor: f32,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads
                .register::<D>(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// The L2 norm of all of `module`'s gradients taken together.
pub fn global_grad_norm<M: Module>(module: &M, grads: &GradientsParams) -> f32 {
    let mut visitor = SquaredNorm { grads, total: 0.0 };
    module.visit(&mut visitor);
    visitor.total.sqrt() as f32
}

/// Scales `module`'s gradients so that their global norm is at most `max_norm`; returns the
/// norm before clipping.
pub fn clip_global_grad_norm<M: Module>(
    module: &M,
    grads: &mut GradientsParams,
    max_norm: f32,
) -> f32 {
    let norm = global_grad_norm(module, grads);
    let factor = clip_factor(norm, max_norm);
    if factor < 1.0 {
        let mut visitor = Scale { grads, factor };
        module.visit(&mut visitor);
    }
    norm
}

/// What the gradients are multiplied by to bring their global norm `norm` to at most
/// `max_norm`: 1 when it already is.
fn clip_factor(norm: f32, max_norm: f32) -> f32 {
    // The same small guard as torch, so a zero gradient stays zero instead of NaN.
    let factor = max_norm / (norm + 1e-6);
    factor.min(1.0)
}

/// The global norm of `module`'s gradients (as the trainers log it) and the factor that clips
/// them to `max_norm` (1 without a limit), for [`crate::adam::Adam::step`] to apply.
#[cfg(test)]
pub(crate) fn grad_norm_and_clip_factor<M: Module>(
    module: &M,
    grads: &GradientsParams,
    max_norm: Option<f32>,
) -> (f32, f32) {
    let norm = global_grad_norm(module, grads);
    (norm, max_norm.map_or(1.0, |max| clip_factor(norm, max)))
}

/// As [`grad_norm_and_clip_factor`], from the sum of the squared gradients.
pub(crate) fn norm_and_clip_factor(squared_sum: f64, max_norm: Option<f32>) -> (f32, f32) {
    let norm = squared_sum.sqrt() as f32;
    (norm, max_norm.map_or(1.0, |max| clip_factor(norm, max)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::Mlp;
    use crate::rng::seeded;
    use burn::tensor::Device;

    #[test]
    fn clipping_scales_all_gradients_to_the_global_norm() {
        let device = Device::flex().autodiff();
        let net = Mlp::new(3, &[5], 2, 1.0, &mut seeded(1), &device);
        let x = Tensor::<2>::ones([4, 3], &device).mul_scalar(10.0);
        let loss = net.forward(x).powi_scalar(2).sum();
        let mut grads = GradientsParams::from_grads(loss.backward(), &net);
        let before = global_grad_norm(&net, &grads);
        assert!(before > 1.0, "{before}");
        // The direction is kept: every gradient is scaled by the same factor.
        let w0 = grads.get::<2>(net.layers[0].weight.id).unwrap().into_data();
        let w0 = w0.try_into_vec::<f32>().unwrap();
        let returned = clip_global_grad_norm(&net, &mut grads, 0.5);
        assert_eq!(returned, before);
        let after = global_grad_norm(&net, &grads);
        assert!((after - 0.5).abs() < 1e-4, "{after}");
        let w0_after = grads.get::<2>(net.layers[0].weight.id).unwrap().into_data();
        let w0_after = w0_after.try_into_vec::<f32>().unwrap();
        let factor = 0.5 / (before + 1e-6);
        for (a, b) in w0.iter().zip(&w0_after) {
            assert!((a * factor - b).abs() <= 1e-6 * a.abs().max(1.0));
        }
        // Below the limit nothing changes.
        assert_eq!(clip_global_grad_norm(&net, &mut grads, 10.0), after);
        assert_eq!(global_grad_norm(&net, &grads), after);
    }
}
