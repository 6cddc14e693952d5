//! The one-pass Adam against burn's own: the same parameters, bit for bit, step after step,
//! with and without the global-norm clipping, and its state through bytes and back.

use amp::adam::Adam;
use amp::clip_global_grad_norm;
use amp::config::TrainConfig;
use amp::nets::Actor;
use amp::rng::seeded;
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};

const EPSILON: f32 = 1e-5;
const LR: f32 = 3e-3;

/// Every float parameter's values, in visiting order.
struct Values(Vec<Vec<f32>>);

impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let data = param.val().into_data().try_into_vec::<f32>().unwrap();
        self.0.push(data);
    }
}

fn values(actor: &Actor) -> Vec<Vec<f32>> {
    let mut v = Values(Vec::new());
    actor.visit(&mut v);
    v.0
}

fn assert_same_bits(a: &Actor, b: &Actor, step: usize) {
    for (i, (x, y)) in values(a).iter().zip(values(b)).enumerate() {
        let differ = x.iter().zip(&y).filter(|(p, q)| p.to_bits() != q.to_bits());
        assert_eq!(differ.count(), 0, "parameter {i} differs after step {step}");
    }
}

/// A policy with a trained log-std (a one-dimensional parameter beside the layers' two).
fn actor(device: &Device) -> Actor {
    let config = TrainConfig {
        actor_hidden: vec![48, 24],
        learn_log_std: true,
        output_init_scale: 0.5,
        ..TrainConfig::default()
    };
    Actor::new(11, 5, &config, &mut seeded(7), device)
}

/// Gradients of a loss that moves from step to step, with large ones every third step so the
/// clipping engages.
fn grads(actor: &Actor, step: usize, device: &Device) -> GradientsParams {
    let rows = 16;
    let x: Vec<f32> = (0..rows * 11)
        .map(|i| ((i * 7 + step * 13) % 23) as f32 / 11.0 - 1.0)
        .collect();
    let x = Tensor::<2>::from_data(TensorData::new(x, [rows, 11]), device);
    let scale = if step.is_multiple_of(3) { 40.0 } else { 1.0 };
    let mean = actor.forward(x);
    let log_std = actor.log_std.as_ref().unwrap().val();
    let loss = (mean.powi_scalar(2).sum() + log_std.exp().sum()).mul_scalar(scale);
    GradientsParams::from_grads(loss.backward(), actor)
}

const MAX_NORM: f32 = 2.0;

/// `steps` steps of burn's Adam and of this one from the same start, checked after each;
/// returns this side's network and optimiser, and how many steps were clipped.
fn run_both(steps: usize, max_norm: Option<f32>) -> (Actor, Adam, usize) {
    let device = Device::flex().autodiff();
    let mut theirs = actor(&device);
    let mut ours = theirs.clone();
    let mut burn_adam = AdamConfig::new().with_epsilon(EPSILON).init();
    let mut adam = Adam::new(EPSILON);
    let mut clipped = 0;
    for step in 0..steps {
        let mut g = grads(&theirs, step, &device);
        let norm = match max_norm {
            Some(max) => clip_global_grad_norm(&theirs, &mut g, max),
            None => amp::global_grad_norm(&theirs, &g),
        };
        theirs = burn_adam.step(f64::from(LR), theirs, g);

        let g = grads(&ours, step, &device);
        let our_norm = amp::global_grad_norm(&ours, &g);
        assert_eq!(
            our_norm.to_bits(),
            norm.to_bits(),
            "gradient norm at {step}"
        );
        let factor = match max_norm {
            Some(max) if max / (norm + 1e-6) < 1.0 => {
                clipped += 1;
                max / (norm + 1e-6)
            }
            _ => 1.0,
        };
        ours = adam.step(LR, ours, g, factor);
        assert_same_bits(&theirs, &ours, step);
    }
    (ours, adam, clipped)
}

#[test]
fn steps_match_burns_adam_bit_for_bit() {
    assert_eq!(run_both(12, None).2, 0);
}

#[test]
fn clipped_steps_match_burns_adam_bit_for_bit() {
    let clipped = run_both(12, Some(MAX_NORM)).2;
    assert!(clipped > 0 && clipped < 12, "clipped {clipped} of 12");
}

#[test]
fn state_through_bytes_continues_the_same_steps() {
    let device = Device::flex().autodiff();
    let (net, adam, _) = run_both(4, Some(MAX_NORM));
    let bytes = adam.to_bytes();
    let mut restored = Adam::from_bytes(EPSILON, &bytes, &net).expect("its own bytes");
    assert_eq!(restored, adam);
    let mut original = adam;
    let (mut a, mut b) = (net.clone(), net);
    for step in 4..8 {
        let (ga, gb) = (grads(&a, step, &device), grads(&b, step, &device));
        a = original.step(LR, a, ga, 1.0);
        b = restored.step(LR, b, gb, 1.0);
        assert_same_bits(&a, &b, step);
    }
    // The parameters did move.
    assert_ne!(values(&a), values(&actor(&device)));
}

#[test]
fn bad_state_bytes_are_refused_with_a_reason() {
    let device = Device::flex().autodiff();
    let (net, adam, _) = run_both(2, None);
    let bytes = adam.to_bytes();
    let err = |b: &[u8], n: &Actor| Adam::from_bytes(EPSILON, b, n).unwrap_err();
    assert!(err(&bytes[..bytes.len() - 3], &net).contains("truncated"));
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(err(&longer, &net).contains("after the optimiser state"));
    // Another architecture: same parameter count, other sizes.
    let other = Actor::new(
        11,
        5,
        &TrainConfig {
            actor_hidden: vec![40, 24],
            learn_log_std: true,
            ..TrainConfig::default()
        },
        &mut seeded(1),
        &device,
    );
    assert!(err(&bytes, &other).contains("parameter 0"));
    // A fresh optimiser's state fits any network.
    let fresh = Adam::new(EPSILON).to_bytes();
    assert_eq!(
        Adam::from_bytes(EPSILON, &fresh, &other).unwrap(),
        Adam::new(EPSILON)
    );
}
