//! The discriminator: the explicit input gradient and the gradient penalty against autodiff and
//! finite differences, and learning to tell reference transitions from others.

mod common;

use amp::adam::Adam;
use amp::disc::{disc_loss, disc_steps, gradient_penalty};
use amp::nets::Mlp;
use amp::rng::{fill_standard_normal, seeded};
use amp::{StyleReward, TrainConfig};
use burn::tensor::{Device, Tensor, TensorData};
use rand::RngExt;

fn tensor(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

fn host(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

/// A discriminator with every layer at unit output scale, so that gradients are not tiny.
fn test_disc(device: &Device) -> Mlp {
    Mlp::new(6, &[16, 12], 1, 1.0, &mut seeded(11), device)
}

fn inputs(rows: usize) -> Vec<f32> {
    let mut x = vec![0.0; rows * 6];
    fill_standard_normal(&mut seeded(5), &mut x);
    x
}

/// The forward-expression input gradient equals what autodiff computes for ∂D/∂x.
#[test]
fn explicit_input_gradient_matches_autodiff() {
    let device = Device::flex().autodiff();
    let disc = test_disc(&device);
    let x = tensor(inputs(32), 32, 6, &device).require_grad();
    let (_, explicit) = disc.forward_with_input_gradient(x.clone());
    let grads = disc.forward(x.clone()).sum().backward();
    let autodiff = host(x.grad(&grads).unwrap());
    let explicit = host(explicit.inner());
    let max_err = explicit
        .iter()
        .zip(&autodiff)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!("max |explicit − autodiff| = {max_err:e}");
    assert!(max_err < 1e-5, "{max_err}");
}

/// The network's weights and biases as `f64` host arrays (weights `[in, out]`).
fn host_layers(disc: &Mlp) -> Vec<(Vec<f64>, Vec<f64>, usize, usize)> {
    disc.layers
        .iter()
        .map(|lin| {
            let [d_in, d_out] = lin.weight.dims();
            let w = lin
                .weight
                .val()
                .inner()
                .into_data()
                .try_into_vec::<f32>()
                .unwrap();
            let b = lin.bias.as_ref().unwrap().val().inner().into_data();
            let b = b.try_into_vec::<f32>().unwrap();
            let f = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<_>>();
            (f(w), f(b), d_in, d_out)
        })
        .collect()
}

/// An independent `f64` reference: `E‖∇ₓD‖²` of a ReLU MLP by the chain rule, and the ReLU
/// pattern (which pre-activations are positive) it went through.
fn penalty_f64(
    layers: &[(Vec<f64>, Vec<f64>, usize, usize)],
    x: &[f32],
    rows: usize,
) -> (f64, Vec<bool>) {
    let mut total = 0.0;
    let mut pattern = Vec::new();
    let d0 = layers[0].2;
    for r in 0..rows {
        let mut h: Vec<f64> = x[r * d0..(r + 1) * d0]
            .iter()
            .map(|&v| f64::from(v))
            .collect();
        let mut masks = Vec::new();
        for (w, b, d_in, d_out) in &layers[..layers.len() - 1] {
            let z: Vec<f64> = (0..*d_out)
                .map(|j| b[j] + (0..*d_in).map(|i| h[i] * w[i * d_out + j]).sum::<f64>())
                .collect();
            let m: Vec<bool> = z.iter().map(|&v| v > 0.0).collect();
            h = z.iter().map(|&v| v.max(0.0)).collect();
            pattern.extend(&m);
            masks.push(m);
        }
        let (w_out, _, h_last, _) = &layers[layers.len() - 1];
        let mut g: Vec<f64> = (0..*h_last).map(|i| w_out[i]).collect();
        for ((w, _, d_in, d_out), m) in layers[..layers.len() - 1].iter().zip(&masks).rev() {
            g = (0..*d_in)
                .map(|i| {
                    (0..*d_out)
                        .map(|j| if m[j] { g[j] * w[i * d_out + j] } else { 0.0 })
                        .sum()
                })
                .collect();
        }
        total += g.iter().map(|v| v * v).sum::<f64>();
    }
    (total / rows as f64, pattern)
}

/// ∂(E‖∇ₓD‖²)/∂W from one backward pass through the explicit gradient matches central finite
/// differences of an independent `f64` implementation of the penalty, for weights of every
/// layer (entries whose ±h step would cross a ReLU kink, where the penalty jumps, are skipped).
#[test]
fn gradient_penalty_matches_finite_differences() {
    let device = Device::flex().autodiff();
    let disc = test_disc(&device);
    let rows = 16;
    let x = inputs(rows);
    let (penalty, _) = gradient_penalty(&disc, tensor(x.clone(), rows, 6, &device));
    let burn_value = f64::from(penalty.clone().inner().into_scalar::<f32>());
    let grads = penalty.backward();

    let layers = host_layers(&disc);
    let (value, pattern) = penalty_f64(&layers, &x, rows);
    assert!(
        (burn_value - value).abs() < 1e-5 * value.max(1.0),
        "{burn_value} vs {value}"
    );

    let h = 1e-6;
    let (mut checked, mut skipped) = (0, 0);
    for (layer, lin) in disc.layers.iter().enumerate() {
        let analytic = host(lin.weight.val().grad(&grads).unwrap());
        for index in (0..analytic.len()).step_by(7) {
            let at = |delta: f64| {
                let mut l = layers.clone();
                l[layer].0[index] += delta;
                penalty_f64(&l, &x, rows)
            };
            let ((plus, p1), (minus, p2)) = (at(h), at(-h));
            if p1 != pattern || p2 != pattern {
                skipped += 1;
                continue;
            }
            let numeric = (plus - minus) / (2.0 * h);
            let a = f64::from(analytic[index]);
            assert!(
                (a - numeric).abs() < 1e-4 + 1e-3 * numeric.abs(),
                "layer {layer} weight {index}: autodiff {a} vs finite difference {numeric}"
            );
            checked += 1;
        }
    }
    eprintln!("penalty {value:.6}; {checked} weights checked, {skipped} skipped at a kink");
    assert!(
        checked >= 40 && skipped * 10 <= checked,
        "{checked} checked, {skipped} skipped"
    );
}

/// The penalty term is part of the loss with weight w_gp/2: zero weight, zero contribution.
#[test]
fn loss_includes_the_weighted_penalty() {
    let device = Device::flex();
    let disc = test_disc(&device);
    let reference = tensor(inputs(8), 8, 6, &device);
    let policy = tensor(inputs(8).iter().map(|v| -v).collect(), 8, 6, &device);
    let base = TrainConfig {
        disc_grad_penalty: 0.0,
        disc_logit_reg: 0.0,
        disc_weight_decay: 0.0,
        ..TrainConfig::default()
    };
    let with_gp = TrainConfig {
        disc_grad_penalty: 10.0,
        ..base.clone()
    };
    let a = disc_loss(&disc, reference.clone(), policy.clone(), &base);
    let b = disc_loss(&disc, reference, policy, &with_gp);
    let gp = f64::from(a.grad_penalty.into_scalar::<f32>());
    let la = f64::from(a.loss.into_scalar::<f32>());
    let lb = f64::from(b.loss.into_scalar::<f32>());
    assert!(
        (lb - la - 5.0 * gp).abs() < 1e-4 * lb.abs().max(1.0),
        "{la} {lb} {gp}"
    );
}

/// Reference transitions (the PD expert: consecutive frames that belong together) against the
/// same frames with the second half taken from another sample: a 2×64 discriminator gets
/// above 90 % accuracy on held-out samples within 300 steps, with either loss.
#[test]
fn discriminator_separates_reference_from_mismatched_transitions() {
    for form in [StyleReward::Lsgan, StyleReward::Log] {
        let device = Device::flex().autodiff();
        let mut rng = seeded(2);
        let mut disc = Mlp::new(8, &[64, 64], 1, 0.01, &mut rng, &device);
        let mut optim = Adam::new(1e-5);
        let config = TrainConfig {
            style_reward: form,
            ..TrainConfig::default()
        };
        let m = 128;
        let batch = |rng: &mut amp::rng::TrainRng| {
            let mut reference = vec![0.0f32; m * 8];
            common::sample_expert(rng, m, &mut reference);
            let mut other = vec![0.0f32; m * 8];
            common::sample_expert(rng, m, &mut other);
            // Keep each first frame, take the second frame from another row.
            let mut mismatched = other.clone();
            for i in 0..m {
                let j = rng.random_range(0..m);
                mismatched[i * 8 + 4..i * 8 + 8].copy_from_slice(&other[j * 8 + 4..j * 8 + 8]);
            }
            (reference, mismatched)
        };
        let batches = (0..300).map(|_| batch(&mut rng)).collect::<Vec<_>>();
        let stats = disc_steps(&mut disc, &mut optim, batches, &config);
        assert_eq!(stats.steps, 300);
        // Held-out accuracy.
        let (reference, mismatched) = batch(&mut seeded(99));
        let plain = Device::flex();
        let d_ref = host(disc.forward(tensor(reference, m, 8, &plain)));
        let d_mis = host(disc.forward(tensor(mismatched, m, 8, &plain)));
        let correct =
            d_ref.iter().filter(|&&d| d > 0.0).count() + d_mis.iter().filter(|&&d| d < 0.0).count();
        let accuracy = correct as f64 / (2 * m) as f64;
        let style_ref = amp::disc::style_reward(&d_ref, form);
        let style_mis = amp::disc::style_reward(&d_mis, form);
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        eprintln!(
            "{form:?}: held-out accuracy {accuracy:.3}, style reward reference {:.3} vs mismatched {:.3}",
            mean(&style_ref),
            mean(&style_mis)
        );
        assert!(accuracy > 0.9, "{form:?}: accuracy {accuracy}");
        assert!(mean(&style_ref) > mean(&style_mis));
    }
}
