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
    fn every_claim_has_a_baseline() {
        for (scheme, motion, _) in CHANGE_VS_FIXED {
            assert!(baseline(motion).is_some(), "{scheme} on {motion}");
            assert!(claimed_change(scheme, motion).is_some());
        }
        assert_eq!(claimed_change("full", "run"), None);
    }
}
