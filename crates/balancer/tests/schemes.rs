//! Each preset replayed over one five-iteration trace, against values worked out by hand.
//!
//! The trace (|r_t|, |r_s|, r_s) and the first two updates of the T = 2 schemes, by hand:
//!
//! * k = 1: m_t = 0.64, m_s = 0.04 (EMAs start at the first sample);
//!   α_raw = √0.04 / (√0.04 + √0.64) = 0.2 / 1.0 = 0.2.
//! * k = 2: m_t = 0.9·0.64 + 0.1·0.36 = 0.612, m_s = 0.9·0.04 + 0.1·0.16 = 0.052;
//!   α_raw = √0.052 / (√0.052 + √0.612) = 0.228035 / 1.010347 = 0.225700.
//!   With smoothing, γ = clamp(|0.34 − 0.04|, 0.1, 0.5) = 0.3; for run ([0.2, 0.6]) the
//!   first α is 0.2, so α_2 = 0.7·0.2 + 0.3·0.225700 = 0.207710.
//! * basic (T = 1, β = 0.95), k = 1: α_raw = 0.04 / (0.04 + 0.64) = 0.058824.
//!
//! Later rows continue the same arithmetic (γ = 0.5 at k = 3, where r_s jumps by 1.62; γ = 0.16
//! at k = 4; γ = 0.1 at k = 5, where it moves by 0.02).

use balancer::{Balancer, BalancerConfig, Bounds, IterationRewards, Scheme};

const TRACE: [(f32, f32, f32); 5] = [
    (0.64, 0.04, 0.04),
    (0.36, 0.16, 0.34),
    (0.04, 1.96, 1.96),
    (0.01, 1.96, 1.80),
    (0.01, 1.96, 1.82),
];

/// Replays TRACE; progress of row k is k/5, as in a CSV replay.
fn replay(config: BalancerConfig) -> Vec<(f32, f32)> {
    let mut balancer = Balancer::new(config).unwrap();
    TRACE
        .iter()
        .enumerate()
        .map(|(k, &(task_abs, style_abs, style_mean))| {
            let u = balancer
                .update(IterationRewards::new(
                    task_abs,
                    style_abs,
                    style_mean,
                    k as f32 / TRACE.len() as f32,
                ))
                .unwrap();
            (u.alpha_raw, u.alpha)
        })
        .collect()
}

fn assert_close(got: &[(f32, f32)], expected: &[(f32, f32)]) {
    for (k, (g, e)) in got.iter().zip(expected).enumerate() {
        assert!(
            (g.0 - e.0).abs() < 2e-6 && (g.1 - e.1).abs() < 2e-6,
            "update {}: got (alpha_raw, alpha) = {g:?}, expected {e:?}",
            k + 1
        );
    }
    assert_eq!(got.len(), expected.len());
}

fn preset(scheme: Scheme, motion: &str) -> BalancerConfig {
    BalancerConfig::for_motion(scheme, motion).unwrap()
}

#[test]
fn fixed_holds_one_half() {
    assert_close(&replay(preset(Scheme::Fixed, "walk")), &[(0.5, 0.5); 5]);
}

#[test]
fn basic_is_unbounded_softmax_at_t1() {
    assert_close(
        &replay(preset(Scheme::Basic, "run")),
        &[
            (0.058824, 0.058824),
            (0.068452, 0.068452),
            (0.191901, 0.191901),
            (0.290776, 0.290776),
            (0.371568, 0.371568),
        ],
    );
}

#[test]
fn bounded_clips_to_walk_bounds() {
    assert_close(
        &replay(preset(Scheme::Bounded, "walk")),
        &[
            (0.2, 0.4),
            (0.225701, 0.4),
            (0.398149, 0.4),
            (0.476501, 0.476501),
            (0.528954, 0.528954),
        ],
    );
}

#[test]
fn bounded_clips_to_run_bounds() {
    assert_close(
        &replay(preset(Scheme::Bounded, "run")),
        &[
            (0.2, 0.2),
            (0.225701, 0.225701),
            (0.398149, 0.398149),
            (0.476501, 0.476501),
            (0.528954, 0.528954),
        ],
    );
}

#[test]
fn phase_holds_its_warmup_weight_then_bounds() {
    // Progress 0/5 < 0.2 holds 0.7 (the EMAs still update); from 1/5 on it is `bounded`.
    assert_close(
        &replay(preset(Scheme::Phase, "jog")),
        &[
            (0.2, 0.7),
            (0.225701, 0.3),
            (0.398149, 0.398149),
            (0.476501, 0.476501),
            (0.528954, 0.528954),
        ],
    );
}

#[test]
fn smoothing_uses_shared_bounds_whatever_the_motion() {
    let expected = [
        (0.2, 0.3),
        (0.225701, 0.3),
        (0.398149, 0.349074),
        (0.476501, 0.369463),
        (0.528954, 0.385412),
    ];
    assert_close(&replay(preset(Scheme::Smoothing, "walk")), &expected);
    assert_close(&replay(preset(Scheme::Smoothing, "cartwheel")), &expected);
}

#[test]
fn full_smooths_within_motion_bounds() {
    assert_close(
        &replay(preset(Scheme::Full, "run")),
        &[
            (0.2, 0.2),
            (0.225701, 0.20771),
            (0.398149, 0.30293),
            (0.476501, 0.330701),
            (0.528954, 0.350526),
        ],
    );
    assert_close(
        &replay(preset(Scheme::Full, "walk")),
        &[
            (0.2, 0.4),
            (0.225701, 0.4),
            (0.398149, 0.4),
            (0.476501, 0.41224),
            (0.528954, 0.423912),
        ],
    );
}

#[test]
fn initial_alpha_is_alpha0_clipped_into_bounds() {
    let mut config = preset(Scheme::Full, "run");
    config.alpha0 = 0.9;
    assert_eq!(Balancer::new(config).unwrap().alpha(), 0.6);
    assert_eq!(
        Balancer::new(preset(Scheme::Fixed, "run")).unwrap().alpha(),
        0.5
    );
}

#[test]
fn other_motions_need_bounds_for_motion_bound_schemes() {
    let err = BalancerConfig::for_motion(Scheme::Full, "cartwheel").unwrap_err();
    assert!(err.to_string().contains("cartwheel"), "{err}");
    let custom = BalancerConfig::preset(Scheme::Full, Bounds::new(0.25, 0.35));
    let mut balancer = Balancer::new(custom).unwrap();
    let u = balancer
        .update(IterationRewards::new(0.01, 1.0, 1.0, 0.0))
        .unwrap();
    assert_eq!(u.alpha, 0.35);
}

#[test]
fn scheme_names_round_trip_and_unknown_names_list_the_valid_ones() {
    for scheme in Scheme::ALL {
        assert_eq!(scheme.name().parse::<Scheme>().unwrap(), *scheme);
    }
    let err = "adaptive".parse::<Scheme>().unwrap_err().to_string();
    assert!(
        err.contains("adaptive")
            && err.contains("fixed, basic, bounded, phase, smoothing, full, auto")
    );
}

#[test]
fn non_finite_input_is_refused_and_alpha_is_kept() {
    let mut balancer = Balancer::new(preset(Scheme::Full, "jog")).unwrap();
    let good = IterationRewards::new(0.5, 0.5, 0.5, 0.5);
    balancer.update(good).unwrap();
    let before = balancer;
    for bad in [
        with(good, |x| x.task_abs = f32::NAN),
        with(good, |x| x.style_abs = f32::INFINITY),
        with(good, |x| x.style_mean = f32::NEG_INFINITY),
        with(good, |x| x.task_abs = -0.1),
        with(good, |x| x.progress = 1.5),
    ] {
        let err = balancer.update(bad).unwrap_err();
        assert!(!err.to_string().is_empty());
    }
    assert_eq!(balancer.alpha(), before.alpha());
    assert_eq!(balancer.task_ema(), before.task_ema());
    assert_eq!(balancer.style_ema(), before.style_ema());
    assert_eq!(balancer.updates(), 1);
    assert_eq!(balancer.skipped(), 5);
    // The next good sample continues from the state before the refusals.
    let mut reference = before;
    assert_eq!(balancer.update(good), reference.update(good));
}

#[test]
fn every_bad_field_is_named() {
    let base = preset(Scheme::Full, "walk");
    let cases: Vec<(&str, BalancerConfig)> = vec![
        ("temperature", with(base, |x| x.temperature = 0.0)),
        ("temperature", with(base, |x| x.temperature = f32::NAN)),
        ("beta", with(base, |x| x.beta = 1.0)),
        ("beta", with(base, |x| x.beta = -0.1)),
        ("epsilon", with(base, |x| x.epsilon = -1.0)),
        (
            "bounds.min",
            with(base, |x| x.bounds = Bounds::new(-0.1, 0.5)),
        ),
        (
            "bounds.max",
            with(base, |x| x.bounds = Bounds::new(0.1, 1.5)),
        ),
        ("bounds", with(base, |x| x.bounds = Bounds::new(0.7, 0.3))),
        ("gamma_min", with(base, |x| x.gamma_min = 0.6)),
        ("gamma_max", with(base, |x| x.gamma_max = f32::INFINITY)),
        ("alpha0", with(base, |x| x.alpha0 = 2.0)),
        ("fixed_alpha", with(base, |x| x.fixed_alpha = Some(-0.5))),
        ("warmup_fraction", with(base, |x| x.warmup_fraction = 1.1)),
        ("warmup_alpha", with(base, |x| x.warmup_alpha = f32::NAN)),
    ];
    let auto = preset(Scheme::Auto, "walk");
    let cases = cases.into_iter().chain([
        (
            "calibration_fraction",
            with(auto, |x| x.calibration_fraction = -0.1),
        ),
        (
            "calibration_sigmas",
            with(auto, |x| x.calibration_sigmas = f32::NAN),
        ),
        ("half_width_max", with(auto, |x| x.half_width_max = 0.6)),
        ("half_width_min", with(auto, |x| x.half_width_min = 0.3)),
    ]);
    for (field, config) in cases {
        let err = Balancer::new(config).unwrap_err();
        assert_eq!(err.field(), field, "{err}");
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn smoothing_never_rounds_alpha_out_of_the_bounds() {
    // Found by the bounds property: the blend of 0.4 and 0.4 computed as 0.39999998.
    let mut balancer = Balancer::new(preset(Scheme::Full, "walk")).unwrap();
    let at = |task_abs| IterationRewards::new(task_abs, 0.0, 0.0, 0.0);
    for task_abs in [8.545553, 0.0, 0.0] {
        let alpha = balancer.update(at(task_abs)).unwrap().alpha;
        assert!((0.4..=0.8).contains(&alpha), "α = {alpha}");
    }
}

/// Rewards whose magnitudes put the T = 2 softmax at `alpha_raw` exactly, once the EMAs have
/// seen nothing else: √m_s / (√m_s + √m_t) = alpha_raw with √m_s + √m_t = 1.
fn rewards_for(alpha_raw: f32, progress: f32) -> IterationRewards {
    let (style, task) = (alpha_raw * alpha_raw, (1.0 - alpha_raw) * (1.0 - alpha_raw));
    IterationRewards::new(task, style, 0.0, progress)
}

#[test]
fn auto_holds_alpha0_while_calibrating_then_clips_to_a_band_around_what_it_saw() {
    let mut balancer = Balancer::new(preset(Scheme::Auto, "run")).unwrap();
    // 100 iterations at α_raw = 0.3: the band is 0.3 ± 0.1 (σ = 0, so the narrowest half-width).
    for k in 0..10 {
        let u = balancer.update(rewards_for(0.3, k as f32 / 100.0)).unwrap();
        assert_eq!(
            u.alpha, 0.5,
            "iteration {k}: held at alpha0 while calibrating"
        );
        assert!(!balancer.bounds_chosen());
    }
    balancer.update(rewards_for(0.3, 0.1)).unwrap();
    let band = balancer.bounds();
    assert!(
        (band.min - 0.2).abs() < 1e-5 && (band.max - 0.4).abs() < 1e-5,
        "{band}"
    );
    // The style magnitude then grows (α_raw → 0.8): α climbs to the band's top and stops.
    let mut alpha = 0.0;
    for k in 11..100 {
        alpha = balancer
            .update(rewards_for(0.8, k as f32 / 100.0))
            .unwrap()
            .alpha;
        assert!(band.contains(alpha), "iteration {k}: α = {alpha}");
    }
    assert!((alpha - band.max).abs() < 1e-3, "α = {alpha}");
    assert_eq!(balancer.bounds(), band, "chosen once");
}

#[test]
fn auto_widens_its_band_with_the_fluctuations_it_saw() {
    let mut balancer = Balancer::new(preset(Scheme::Auto, "walk")).unwrap();
    let mut seen = Vec::new();
    for k in 0..100 {
        // The magnitudes switch every 10 iterations; the EMAs make α_raw sweep between them.
        let target = if (k / 10) % 2 == 0 { 0.35 } else { 0.75 };
        let progress = k as f32 / 1000.0;
        let u = balancer.update(rewards_for(target, progress)).unwrap();
        if progress >= 0.05 {
            seen.push(f64::from(u.alpha_raw));
        }
    }
    balancer.update(rewards_for(0.55, 0.1)).unwrap();
    let n = seen.len() as f64;
    let mean = seen.iter().sum::<f64>() / n;
    let sd = (seen.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let half = (3.0 * sd).clamp(0.1, 0.2);
    assert!(half > 0.1, "the swings must widen the band: σ = {sd}");
    let band = balancer.bounds();
    assert!(
        (f64::from(band.min) - (mean - half)).abs() < 1e-4
            && (f64::from(band.max) - (mean + half)).abs() < 1e-4,
        "{band}, expected {mean} ± {half}"
    );
}

#[test]
fn auto_keeps_its_band_inside_the_outer_bounds() {
    let mut config = preset(Scheme::Auto, "walk");
    config.bounds = Bounds::new(0.1, 0.9);
    let mut balancer = Balancer::new(config).unwrap();
    for k in 0..=10 {
        balancer
            .update(rewards_for(0.05, k as f32 / 100.0))
            .unwrap();
    }
    let band = balancer.bounds();
    assert!(
        (band.min - 0.1).abs() < 1e-6 && (band.max - 0.3).abs() < 1e-5,
        "shifted up, width kept: {band}"
    );
}

/// `value` with one change: configs and rewards cannot be written as literals outside the crate.
fn with<T: Copy>(mut value: T, change: impl FnOnce(&mut T)) -> T {
    change(&mut value);
    value
}
