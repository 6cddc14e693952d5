//! The paper's Section 6 results, the one place they are kept, and the rule by which
//! `stride report` judges each of its claims against a grid's own numbers.

/// The `fixed` baseline's discriminator reward per motion.
pub const BASELINE_DISC_REWARD: &[(&str, f64)] = &[("walk", 1.29), ("jog", 1.23), ("run", 0.64)];

/// The % change of the discriminator reward against `fixed`, per scheme and motion.
pub const CHANGE_VS_FIXED: &[(&str, &str, f64)] = &[
    ("basic", "walk", -5.1),
    ("basic", "jog", -26.2),
    ("basic", "run", 31.2),
    ("bounded", "walk", 1.4),
    ("bounded", "jog", -8.8),
    ("bounded", "run", 82.8),
    ("phase", "walk", -81.6),
    ("phase", "jog", -7.0),
    ("phase", "run", -5.6),
    ("smoothing", "walk", -37.8),
    ("smoothing", "jog", -73.1),
    ("smoothing", "run", 115.9),
];

/// A change smaller than this (in %) is "no material change", both in the paper's claims and
/// in the grid's results.
pub const MATERIAL_CHANGE_PCT: f64 = 10.0;
/// How many standard errors a change must be from zero (or from the material band) to count:
/// about a 95 % two-sided interval.
pub const STANDARD_ERRORS: f64 = 2.0;

/// The rule, as the report states it.
pub const RULE: &str = "A claim is judged by the grid's change of the mean discriminator reward against `fixed` on the same motion, Δ, and its standard error s = √(s_scheme² + s_fixed²) / fixed × 100 (standard errors over seeds). A claimed change of at least 10 % is **held** when Δ has its sign and |Δ| ≥ 2s, and **not held** when Δ has the other sign with |Δ| ≥ 2s or when Δ ± 2s lies within ±10 % (no material change). A claimed change under 10 % (no material change) is **held** when Δ ± 2s lies within ±10 %, and **not held** when |Δ| ≥ 10 % and |Δ| ≥ 2s. Anything else, and any cell with fewer than 2 seeds on either side, is **inconclusive**.";

/// What a §6.3 claim is judged by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measure {
    /// The mean discriminator reward, by [`RULE`].
    DiscReward,
    /// How far α moves from one iteration to the next: the mean of |α_k − α_(k−1)|.
    AlphaStep,
    /// How far apart the two weights are: the mean of |α − (1 − α)| over training.
    WeightGap,
}

/// One of Section 6.3's claims: the paper's value of `key` against `other`, on
/// [`SECTION_6_3_MOTION`] with scheme [`SECTION_6_3_SCHEME`].
#[derive(Clone, Copy, Debug)]
pub struct SettingClaim {
    pub key: &'static str,
    /// The paper's choice (TOML text).
    pub reference: &'static str,
    /// The value it is said to beat (TOML text).
    pub other: &'static str,
    pub measure: Measure,
    /// The sign the claim expects of `other`'s change against `reference`.
    pub expected_sign: f64,
    pub claim: &'static str,
}

/// The motion and scheme the §6.3 sweeps are run and judged on.
pub const SECTION_6_3_MOTION: &str = "run";
pub const SECTION_6_3_SCHEME: &str = "full";

/// Section 6.3's claims on β, T and the bounds, each as a comparison of two settings.
pub const SECTION_6_3: &[SettingClaim] = &[
    SettingClaim {
        key: "balancer.beta",
        reference: "0.9",
        other: "0.95",
        measure: Measure::DiscReward,
        expected_sign: -1.0,
        claim: "β = 0.9 beats 0.95 (\"too slow\")",
    },
    SettingClaim {
        key: "balancer.beta",
        reference: "0.9",
        other: "0.85",
        measure: Measure::DiscReward,
        expected_sign: -1.0,
        claim: "β = 0.9 beats 0.85 (\"unstable\")",
    },
    SettingClaim {
        key: "balancer.temperature",
        reference: "2.0",
        other: "1.0",
        measure: Measure::AlphaStep,
        expected_sign: 1.0,
        claim: "T = 2 moves α more smoothly than T = 1",
    },
    SettingClaim {
        key: "balancer.temperature",
        reference: "2.0",
        other: "4.0",
        measure: Measure::WeightGap,
        expected_sign: -1.0,
        claim: "T = 2 keeps the weights further apart than T = 4",
    },
    SettingClaim {
        key: "balancer.bounds",
        reference: "{ min = 0.2, max = 0.6 }",
        other: "{ min = 0.2, max = 0.8 }",
        measure: Measure::DiscReward,
        expected_sign: -1.0,
        claim: "run's own bounds [0.2, 0.6] beat a fixed wide range [0.2, 0.8]",
    },
];

/// How a §6.3 claim is judged, as the report states it.
pub const SETTING_RULE: &str = "Each of Section 6.3's claims compares the paper's value of a key with another on run, scheme `full`, by Δ: the other value's change against the paper's (%), with its standard error s as above. A claim on the discriminator reward (\"beats\") is judged by the rule above as a claimed material change of the expected sign. A claim on α's smoothness (the mean of |α_k − α_(k−1)| over iterations) or on the weights' differentiation (the mean of |α − (1 − α)|) is **held** when Δ has the expected sign and |Δ| ≥ 2s, **not held** when it has the other sign (or is 0) and |Δ| ≥ 2s, and **inconclusive** otherwise or with fewer than 2 seeds on either side.";

/// [`SETTING_RULE`] for `claim`, given Δ ± `se` (both in %).
pub fn judge_setting(claim: &SettingClaim, change: f64, se: f64, enough_seeds: bool) -> Verdict {
    if claim.measure == Measure::DiscReward {
        return judge(
            claim.expected_sign * MATERIAL_CHANGE_PCT,
            change,
            se,
            enough_seeds,
        );
    }
    if !enough_seeds || !change.is_finite() || !se.is_finite() {
        return Verdict::Inconclusive;
    }
    let along = claim.expected_sign * change;
    let margin = STANDARD_ERRORS * se;
    if along > 0.0 && along >= margin {
        Verdict::Held
    } else if along <= 0.0 && -along >= margin {
        Verdict::NotHeld
    } else {
        Verdict::Inconclusive
    }
}

/// What the grid says of one claim.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Held,
    NotHeld,
    Inconclusive,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Held => "held",
            Verdict::NotHeld => "not held",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// The paper's change for `scheme` on `motion`, if it claims one.
pub fn claimed_change(scheme: &str, motion: &str) -> Option<f64> {
    CHANGE_VS_FIXED
        .iter()
        .find(|(s, m, _)| *s == scheme && *m == motion)
        .map(|&(_, _, change)| change)
}

/// The paper's baseline discriminator reward on `motion`.
pub fn baseline(motion: &str) -> Option<f64> {
    BASELINE_DISC_REWARD
        .iter()
        .find(|(m, _)| *m == motion)
        .map(|&(_, value)| value)
}

/// [`RULE`] applied to a claimed change and the grid's change Δ ± `se` (both in %), with
/// `enough_seeds` false when either side has fewer than 2 seeds.
pub fn judge(claimed: f64, change: f64, se: f64, enough_seeds: bool) -> Verdict {
    if !enough_seeds || !change.is_finite() || !se.is_finite() {
        return Verdict::Inconclusive;
    }
    let margin = STANDARD_ERRORS * se;
    let distinct = change.abs() >= margin;
    let within_band =
        change - margin >= -MATERIAL_CHANGE_PCT && change + margin <= MATERIAL_CHANGE_PCT;
    if claimed.abs() >= MATERIAL_CHANGE_PCT {
        if distinct && change.signum() == claimed.signum() {
            Verdict::Held
        } else if (distinct && change.signum() != claimed.signum()) || within_band {
            Verdict::NotHeld
        } else {
            Verdict::Inconclusive
        }
    } else if within_band {
        Verdict::Held
    } else if distinct && change.abs() >= MATERIAL_CHANGE_PCT {
        Verdict::NotHeld
    } else {
        Verdict::Inconclusive
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_claimed_gain_holds_only_when_the_grid_sees_a_clear_one() {
        assert_eq!(judge(82.8, 40.0, 10.0, true), Verdict::Held);
        assert_eq!(judge(82.8, 15.0, 10.0, true), Verdict::Inconclusive);
        assert_eq!(judge(82.8, -30.0, 10.0, true), Verdict::NotHeld);
        assert_eq!(
            judge(82.8, 2.0, 3.0, true),
            Verdict::NotHeld,
            "clearly no material change"
        );
        assert_eq!(judge(-26.2, -30.0, 5.0, true), Verdict::Held);
        assert_eq!(judge(82.8, 40.0, 10.0, false), Verdict::Inconclusive);
    }

    #[test]
    fn a_claimed_non_change_holds_when_the_grid_sees_none() {
        assert_eq!(judge(1.4, 3.0, 2.0, true), Verdict::Held);
        assert_eq!(judge(1.4, 3.0, 5.0, true), Verdict::Inconclusive);
        assert_eq!(judge(1.4, -25.0, 5.0, true), Verdict::NotHeld);
        assert_eq!(judge(-7.0, 12.0, 8.0, true), Verdict::Inconclusive);
    }

    #[test]
    fn setting_claims_follow_their_measure() {
        let [too_slow, _, smooth, apart, bounds] = SECTION_6_3 else {
            panic!("five claims")
        };
        // "Beats" on the disc reward: a material fall of the other value holds.
        assert_eq!(judge_setting(too_slow, -15.0, 2.0, true), Verdict::Held);
        assert_eq!(judge_setting(bounds, 0.5, 1.0, true), Verdict::NotHeld);
        assert_eq!(
            judge_setting(bounds, -8.0, 5.0, true),
            Verdict::Inconclusive
        );
        // T = 1 moves α in larger steps than T = 2: held when clearly so.
        assert_eq!(judge_setting(smooth, 40.0, 10.0, true), Verdict::Held);
        assert_eq!(
            judge_setting(smooth, 10.0, 10.0, true),
            Verdict::Inconclusive
        );
        assert_eq!(judge_setting(smooth, -30.0, 10.0, true), Verdict::NotHeld);
        // Identical runs: no difference at all is not the claimed one.
        assert_eq!(judge_setting(apart, 0.0, 0.0, true), Verdict::NotHeld);
        assert_eq!(judge_setting(apart, -50.0, 5.0, true), Verdict::Held);
        assert_eq!(
            judge_setting(apart, -50.0, 5.0, false),
            Verdict::Inconclusive
        );
    }

    #[test]
    fn every_claim_has_a_baseline() {
        for (scheme, motion, _) in CHANGE_VS_FIXED {
            assert!(baseline(motion).is_some(), "{scheme} on {motion}");
            assert!(claimed_change(scheme, motion).is_some());
        }
        assert_eq!(claimed_change("full", "run"), None);
    }
}
