//! The public API, item by item with its signature: an incompatible change (a removed or
//! renamed item, a changed signature, a lost trait) stops this file compiling, and the
//! assertions pin the names and presets users rely on. Additions need no change here.

use std::error::Error;
use std::fmt::{Debug, Display};
use std::str::FromStr;

use balancer::{
    Balancer, BalancerConfig, Bounds, ConfigError, InputError, IterationRewards, Scheme,
    UnknownScheme, Update, mix,
};

fn plain_data<T: Clone + Copy + Debug + PartialEq + Send + Sync + 'static>() {}
fn error<T: Error + Display + Debug + Clone + PartialEq + Send + Sync + 'static>() {}

#[test]
fn every_public_item_keeps_its_signature() {
    plain_data::<Balancer>();
    plain_data::<BalancerConfig>();
    plain_data::<Bounds>();
    plain_data::<Scheme>();
    plain_data::<IterationRewards>();
    plain_data::<Update>();
    plain_data::<InputError>();
    error::<InputError>();
    error::<ConfigError>();
    error::<UnknownScheme>();

    let _: fn(f32, &[f32], &[f32], &mut [f32]) = mix;

    let _: fn(BalancerConfig) -> Result<Balancer, ConfigError> = Balancer::new;
    let _: fn(&mut Balancer, IterationRewards) -> Result<Update, InputError> = Balancer::update;
    let _: fn(&Balancer) -> f32 = Balancer::alpha;
    let _: fn(&Balancer) -> f32 = Balancer::alpha_raw;
    let _: fn(&Balancer) -> f32 = Balancer::task_ema;
    let _: fn(&Balancer) -> f32 = Balancer::style_ema;
    let _: fn(&Balancer) -> u64 = Balancer::updates;
    let _: fn(&Balancer) -> u64 = Balancer::skipped;
    let _: fn(&Balancer) -> &BalancerConfig = Balancer::config;

    let _: fn(Scheme, Bounds) -> BalancerConfig = BalancerConfig::preset;
    let _: fn(Scheme, &str) -> Result<BalancerConfig, ConfigError> = BalancerConfig::for_motion;
    let _: fn(&BalancerConfig) -> Result<(), ConfigError> = BalancerConfig::validate;
    let _: fn(&ConfigError) -> &'static str = ConfigError::field;

    let _: fn(f32, f32) -> Bounds = Bounds::new;
    let _: fn(&str) -> Option<Bounds> = Bounds::for_motion;
    let _: fn(&Bounds, f32) -> f32 = Bounds::clamp;
    let _: fn(&Bounds, f32) -> bool = Bounds::contains;
    let _: Bounds = Bounds::UNBOUNDED;

    let _: &'static [Scheme] = Scheme::ALL;
    let _: fn(Scheme) -> &'static str = Scheme::name;
    let _: fn(Scheme) -> bool = Scheme::uses_motion_bounds;
    let _: fn(&str) -> Result<Scheme, UnknownScheme> = Scheme::from_str;

    let _: fn(f32, f32, f32, f32) -> IterationRewards = IterationRewards::new;
    let _: fn(&[f32], &[f32], f32) -> IterationRewards = IterationRewards::from_batch;

    // Public fields, by name and type.
    let config = BalancerConfig::preset(Scheme::Full, Bounds::new(0.2, 0.6));
    let _: (Option<f32>, f32, f32, f32, Bounds, bool) = (
        config.fixed_alpha,
        config.temperature,
        config.beta,
        config.epsilon,
        config.bounds,
        config.smoothing,
    );
    let _: (f32, f32, f32, f32, f32) = (
        config.gamma_min,
        config.gamma_max,
        config.alpha0,
        config.warmup_fraction,
        config.warmup_alpha,
    );
    let bounds = config.bounds;
    let _: (f32, f32) = (bounds.min, bounds.max);
    let rewards = IterationRewards::new(0.5, 0.5, 0.5, 0.0);
    let _: (f32, f32, f32, f32) = (
        rewards.task_abs,
        rewards.style_abs,
        rewards.style_mean,
        rewards.progress,
    );
    let update = Balancer::new(config).unwrap().update(rewards).unwrap();
    let _: (f32, f32, f32) = (update.alpha, update.alpha_raw, update.gamma);
    let UnknownScheme(_name): UnknownScheme = "nope".parse::<Scheme>().unwrap_err();

    // Variants, by name and payload.
    let described = |e: &InputError| match *e {
        InputError::NonFinite { field, value } => (field, value),
        InputError::NegativeMagnitude { field, value } => (field, value),
        InputError::ProgressOutOfRange(p) => ("progress", p),
        _ => ("", 0.0),
    };
    let err = Balancer::new(config)
        .unwrap()
        .update(IterationRewards::new(-1.0, 0.5, 0.5, 0.0))
        .unwrap_err();
    assert_eq!(described(&err), ("task_abs", -1.0));
    let named = |e: &ConfigError| match e {
        ConfigError::Field { field, .. } => field.to_string(),
        ConfigError::BoundsOrder(b) => format!("{b}"),
        ConfigError::NoMotionBounds { scheme, motion } => format!("{scheme} {motion}"),
        _ => String::new(),
    };
    let err = BalancerConfig::for_motion(Scheme::Full, "cartwheel").unwrap_err();
    assert_eq!(named(&err), "full cartwheel");
}

#[test]
fn scheme_names_and_presets_are_pinned() {
    let names: Vec<&str> = Scheme::ALL.iter().map(|s| s.name()).collect();
    assert_eq!(
        names,
        [
            "fixed",
            "basic",
            "bounded",
            "phase",
            "smoothing",
            "full",
            "auto"
        ]
    );
    let auto = BalancerConfig::for_motion(Scheme::Auto, "cartwheel").unwrap();
    assert_eq!(
        (auto.bounds, auto.smoothing, auto.calibration_fraction),
        (Bounds::UNBOUNDED, true, 0.1)
    );
    assert_eq!(
        (
            auto.calibration_sigmas,
            auto.half_width_min,
            auto.half_width_max
        ),
        (3.0, 0.1, 0.2)
    );
    for (motion, min, max) in [("walk", 0.4, 0.8), ("jog", 0.3, 0.7), ("run", 0.2, 0.6)] {
        assert_eq!(Bounds::for_motion(motion), Some(Bounds::new(min, max)));
    }
    let full = BalancerConfig::for_motion(Scheme::Full, "run").unwrap();
    assert_eq!(
        (full.temperature, full.beta, full.smoothing, full.alpha0),
        (2.0, 0.9, true, 0.5)
    );
    assert_eq!(
        BalancerConfig::for_motion(Scheme::Fixed, "walk")
            .unwrap()
            .fixed_alpha,
        Some(0.5)
    );
}
