//! Properties that hold for every input the balancer accepts.

use balancer::{Balancer, BalancerConfig, IterationRewards, Scheme, mix};
use proptest::prelude::*;

fn rewards() -> impl Strategy<Value = IterationRewards> {
    (0.0f32..10.0, 0.0f32..10.0, -5.0f32..5.0, 0.0f32..=1.0).prop_map(
        |(task_abs, style_abs, style_mean, progress)| {
            IterationRewards::new(task_abs, style_abs, style_mean, progress)
        },
    )
}

fn schemes() -> impl Strategy<Value = Scheme> {
    prop::sample::select(Scheme::ALL.to_vec())
}

fn motions() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec!["walk", "jog", "run"])
}

proptest! {
    #[test]
    fn alpha_stays_within_the_scheme_bounds(
        scheme in schemes(),
        motion in motions(),
        trace in prop::collection::vec(rewards(), 1..40),
    ) {
        let config = BalancerConfig::for_motion(scheme, motion).unwrap();
        let mut balancer = Balancer::new(config).unwrap();
        for r in trace {
            let u = balancer.update(r).unwrap();
            let in_use = match config.fixed_alpha {
                Some(fixed) => u.alpha == fixed,
                None if r.progress < config.warmup_fraction => u.alpha == config.warmup_alpha,
                None => balancer.bounds().contains(u.alpha),
            };
            prop_assert!(in_use, "{scheme} on {motion}: α = {} outside {}", u.alpha, balancer.bounds());
            let (chosen, outer) = (balancer.bounds(), config.bounds);
            prop_assert!(outer.min <= chosen.min && chosen.max <= outer.max && chosen.min <= chosen.max);
            prop_assert!((0.0..=1.0).contains(&u.alpha_raw));
        }
    }

    #[test]
    fn gamma_lies_in_its_clamp_after_the_first_update(
        trace in prop::collection::vec(rewards(), 2..40),
    ) {
        let mut balancer = Balancer::new(BalancerConfig::for_motion(Scheme::Full, "jog").unwrap()).unwrap();
        let first = balancer.update(trace[0]).unwrap();
        prop_assert_eq!(first.gamma, 1.0);
        for r in &trace[1..] {
            let g = balancer.update(*r).unwrap().gamma;
            prop_assert!((0.1..=0.5).contains(&g), "γ = {g}");
        }
    }

    /// Swapping what is called task and style mirrors the softmax around one half, so equal
    /// magnitudes get exactly equal weight whichever order they come in.
    #[test]
    fn softmax_does_not_depend_on_the_order_of_equal_inputs(
        trace in prop::collection::vec((0.0f32..10.0, 0.0f32..10.0), 1..20),
    ) {
        let config = BalancerConfig::for_motion(Scheme::Basic, "walk").unwrap();
        let (mut ab, mut ba, mut same) = (
            Balancer::new(config).unwrap(),
            Balancer::new(config).unwrap(),
            Balancer::new(config).unwrap(),
        );
        let at = |task_abs, style_abs| IterationRewards::new(task_abs, style_abs, 0.0, 0.0);
        for (x, y) in trace {
            let forward = ab.update(at(x, y)).unwrap().alpha_raw;
            let swapped = ba.update(at(y, x)).unwrap().alpha_raw;
            prop_assert!((forward + swapped - 1.0).abs() < 1e-5, "{forward} + {swapped} != 1");
            prop_assert_eq!(same.update(at(x, x)).unwrap().alpha_raw, 0.5);
        }
    }

    /// The weight depends on the ratio of the magnitudes, not their scale.
    #[test]
    fn softmax_is_invariant_to_the_reward_scale(
        task in 0.01f32..10.0, style in 0.01f32..10.0, scale in 0.1f32..100.0,
    ) {
        let config = BalancerConfig::for_motion(Scheme::Bounded, "walk").unwrap();
        let at = |task_abs, style_abs| IterationRewards::new(task_abs, style_abs, 0.0, 0.0);
        let a = Balancer::new(config).unwrap().update(at(task, style)).unwrap().alpha_raw;
        let b = Balancer::new(config).unwrap().update(at(task * scale, style * scale)).unwrap().alpha_raw;
        prop_assert!((a - b).abs() < 1e-5);
    }

    #[test]
    fn mixing_equal_rewards_returns_them(
        alpha in 0.0f32..=1.0,
        rewards in prop::collection::vec(-100.0f32..100.0, 0..300),
    ) {
        let mut out = vec![0.0; rewards.len()];
        mix(alpha, &rewards, &rewards, &mut out);
        prop_assert_eq!(out, rewards);
    }

    #[test]
    fn mixing_matches_the_weighted_sum(
        alpha in 0.0f32..=1.0,
        pairs in prop::collection::vec((-10.0f32..10.0, -10.0f32..10.0), 0..300),
    ) {
        let (task, style): (Vec<f32>, Vec<f32>) = pairs.into_iter().unzip();
        let mut out = vec![0.0; task.len()];
        mix(alpha, &task, &style, &mut out);
        for i in 0..task.len() {
            let expected = alpha * task[i] + (1.0 - alpha) * style[i];
            prop_assert!((out[i] - expected).abs() <= 1e-5 * (1.0 + expected.abs()));
        }
    }
}
