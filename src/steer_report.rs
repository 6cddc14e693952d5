//! The steered part of `stride report`: for runs evaluated with `eval --steer`
//! (`eval-steer.json`, which `ablate --steer` writes per cell), the heading error, falls, pose
//! error and discriminator reward under commands, over seeds, and each scheme's difference
//! from `fixed` on the same motion and settings with its standard error, flagged where it is
//! beyond twice that: whether balancing changes anything when following the turned path and
//! looking like the clip disagree. A final evaluation is 10 episodes of one policy; the same
//! comparison is also made on the steered evaluations training itself made over the last
//! third of each run ([`crate::best`]: 20 episodes under the same commands every 200
//! iterations or so, many times more episodes of policies close to the last).

use std::path::Path;

use crate::report::{Estimate, EvalJson, Row, estimate_text};
use crate::run_dir::{Metrics, RunSummary};

/// The steered evaluation's file in a run directory.
pub const STEERED_EVAL_FILE: &str = "eval-steer.json";

/// What one run's steered evaluation measured.
#[derive(Debug, Clone, Copy)]
pub struct SteeredEval {
    /// Mean heading error from 1 s after each command change (degrees).
    pub heading_error: f64,
    /// Episodes that fell, as a fraction of those evaluated.
    pub fall_rate: f64,
    pub pose_error: f64,
    /// NaN where the evaluation had no discriminator.
    pub disc_reward: f64,
    /// Over training's last third ([`training_tail`]): the correlation of the logged α with
    /// the logged heading error, whether α moves with how far the character is from its
    /// commands; NaN for a final evaluation and where α does not move (`fixed`).
    pub alpha_heading_correlation: f64,
}

/// [`SteeredEval`] over seeds.
#[derive(Debug, Clone, Copy)]
pub struct SteeredEstimates {
    pub seeds: usize,
    pub heading_error: Estimate,
    pub fall_rate: Estimate,
    pub pose_error: Estimate,
    pub disc_reward: Estimate,
    pub alpha_heading_correlation: Estimate,
}

/// The run's steered evaluation, if it has one; a damaged file is an error naming it.
pub fn read(dir: &Path) -> anyhow::Result<Option<SteeredEval>> {
    let path = dir.join(STEERED_EVAL_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let eval = EvalJson::read(&path)?;
    let heading = eval
        .value
        .get("steer")
        .and_then(|s| s.get("heading_error_deg"))
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(f64::NAN);
    Ok(Some(SteeredEval {
        heading_error: heading,
        fall_rate: eval.fall_rate,
        pose_error: eval.pose_error,
        disc_reward: eval.number("disc_reward").unwrap_or(f64::NAN),
        alpha_heading_correlation: f64::NAN,
    }))
}

/// The share of a run's samples, at its end, whose evaluations during training
/// [`training_tail`] averages.
pub const TRAINING_TAIL: f64 = 1.0 / 3.0;

/// The mean of the steered evaluations training made over the last [`TRAINING_TAIL`] of the
/// run's samples (no discriminator reward: those evaluations do not record it), and the
/// correlation of α with the heading error over the logs of `metrics` in that stretch;
/// `None` where it made no evaluation there.
pub fn training_tail(summary: &RunSummary, metrics: &Metrics) -> Option<SteeredEval> {
    let from = summary.samples as f64 * (1.0 - TRAINING_TAIL);
    let tail: Vec<_> = summary
        .evaluations
        .iter()
        .filter(|e| e.samples as f64 > from)
        .filter_map(|e| e.steered.as_ref())
        .filter(|s| s.episodes > 0)
        .collect();
    if tail.is_empty() {
        return None;
    }
    // NaN where no evaluation measured it.
    let mean = |values: Vec<f64>| Estimate::of(&values).mean;
    Some(SteeredEval {
        heading_error: mean(tail.iter().filter_map(|s| s.heading_error_deg).collect()),
        fall_rate: mean(
            tail.iter()
                .map(|s| s.falls as f64 / s.episodes as f64)
                .collect(),
        ),
        pose_error: mean(tail.iter().filter_map(|s| s.pose_error).collect()),
        disc_reward: f64::NAN,
        alpha_heading_correlation: logged_correlation(metrics, from),
    })
}

/// The correlation of the logged α and heading error over the logs after `from` samples;
/// NaN where a column is missing or either is constant there.
fn logged_correlation(metrics: &Metrics, from: f64) -> f64 {
    let (Ok(samples), Ok(alpha), Ok(heading)) = (
        metrics.column("samples"),
        metrics.column("alpha"),
        metrics.column("heading_error_deg"),
    ) else {
        return f64::NAN;
    };
    let pairs: Vec<(f64, f64)> = samples
        .iter()
        .zip(alpha.iter().zip(&heading))
        .filter(|(s, (a, h))| **s > from && a.is_finite() && h.is_finite())
        .map(|(_, (a, h))| (*a, *h))
        .collect();
    correlation(&pairs)
}

/// Pearson's correlation of the pairs; NaN for fewer than two or where either is constant.
fn correlation(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len() as f64;
    if pairs.len() < 2 {
        return f64::NAN;
    }
    let (mx, my) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx).powi(2);
        syy += (y - my).powi(2);
    }
    // A fixed α is constant to within its f32 rounding.
    if sxx <= 1e-12 * n || syy <= 1e-12 * n {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

/// Over the runs of one row that have a steered evaluation; `None` when none has.
pub fn estimates(evaluated: &[SteeredEval]) -> Option<SteeredEstimates> {
    (!evaluated.is_empty()).then(|| {
        let of = |f: fn(&SteeredEval) -> f64| {
            Estimate::of(&evaluated.iter().map(f).collect::<Vec<f64>>())
        };
        SteeredEstimates {
            seeds: evaluated.len(),
            heading_error: of(|e| e.heading_error),
            fall_rate: of(|e| e.fall_rate),
            pose_error: of(|e| e.pose_error),
            disc_reward: of(|e| e.disc_reward),
            alpha_heading_correlation: of(|e| e.alpha_heading_correlation),
        }
    })
}

/// One measure of the section: its column name, how to read it, its digits.
type Measure = (&'static str, fn(&SteeredEstimates) -> Estimate, usize);

/// The final evaluation's four measures, in the section's order.
const MEASURES: [Measure; 4] = [
    ("heading error (°)", |e| e.heading_error, 1),
    ("falls (share)", |e| e.fall_rate, 2),
    ("pose error (rad)", |e| e.pose_error, 3),
    ("disc reward", |e| e.disc_reward, 3),
];

/// Training's evaluations' measures: the first three, then α's correlation with the heading
/// error.
const TRAINING_MEASURES: [Measure; 4] = [
    MEASURES[0],
    MEASURES[1],
    MEASURES[2],
    ("corr(α, heading error)", |e| e.alpha_heading_correlation, 2),
];

/// `a − b` with both standard errors combined, and whether it is beyond twice that (only
/// where both have at least two seeds).
fn difference(a: Estimate, b: Estimate, enough_seeds: bool) -> (Estimate, bool) {
    let d = Estimate {
        mean: a.mean - b.mean,
        se: a.se.hypot(b.se),
    };
    (d, enough_seeds && d.mean.abs() > 2.0 * d.se)
}

/// The report's steered section; empty when no row has a steered evaluation.
pub fn section(rows: &[Row]) -> String {
    let mut md = String::new();
    if rows.iter().any(|r| r.steered.is_some()) {
        md.push_str(
            "\n## Steered evaluation\n\n`stride eval --steer` of each run (10 episodes of 20 s, \
             commands of up to ±90° every 2–6 s drawn from seed 0): the heading error from 1 s \
             after each command change, the share of episodes that fell, the pose error against \
             the turned reference and the discriminator reward; ± is the standard error over \
             seeds. Each scheme's column Δ is its difference from `fixed` on the same motion and \
             settings, ± both standard errors combined; **bold** where it is beyond twice that.\n\n",
        );
        md.push_str(&table(rows, |r| r.steered, &MEASURES));
    }
    if rows.iter().any(|r| r.steered_training.is_some()) {
        md.push_str(
            "\n### Steered evaluations during training, over each run's last third\n\n\
             The steered episodes training evaluated its policy on (`summary.json`'s \
             `evaluations`: 20 episodes of 20 s under the same commands each time), averaged \
             per run over those after two thirds of its samples, then over seeds as above; \
             and the correlation of α with training's heading error over the same stretch's \
             logs (– where α is fixed): whether α moves with the turns.\n\n",
        );
        md.push_str(&table(rows, |r| r.steered_training, &TRAINING_MEASURES));
    }
    md
}

/// A table of `measures` of the rows that have `figures`, each scheme's against `fixed`'s.
fn table(
    rows: &[Row],
    figures: fn(&Row) -> Option<SteeredEstimates>,
    measures: &[Measure],
) -> String {
    let steered: Vec<&Row> = rows.iter().filter(|r| figures(r).is_some()).collect();
    let mut md = String::from("| motion | scheme | seeds | α |");
    for (name, _, _) in measures {
        md.push_str(&format!(" {name} | Δ vs fixed |"));
    }
    md.push_str("\n|---|---|---|---|");
    md.push_str(&"---|---|".repeat(measures.len()));
    md.push('\n');
    for row in &steered {
        let Some(values) = figures(row) else {
            continue;
        };
        let fixed = steered
            .iter()
            .find(|f| f.scheme == "fixed" && f.motion == row.motion && f.settings == row.settings)
            .and_then(|f| figures(f));
        md.push_str(&format!(
            "| {} | {} | {} | {} |",
            row.motion,
            if row.settings.is_empty() {
                row.scheme.clone()
            } else {
                format!("{} ({})", row.scheme, row.setting_label())
            },
            values.seeds,
            if row.alpha_final.mean.is_finite() {
                format!("{:.2}", row.alpha_final.mean)
            } else {
                "–".to_owned()
            }
        ));
        for &(_, measure, digits) in measures {
            let value = measure(&values);
            let delta = match fixed {
                Some(base) if row.scheme != "fixed" && measure(&base).mean.is_finite() => {
                    let enough = values.seeds >= 2 && base.seeds >= 2;
                    let (d, beyond) = difference(value, measure(&base), enough);
                    let text = if enough {
                        format!("{:+.digits$} ± {:.digits$}", d.mean, d.se)
                    } else {
                        format!("{:+.digits$}", d.mean)
                    };
                    if beyond { format!("**{text}**") } else { text }
                }
                _ => "–".to_owned(),
            };
            md.push_str(&format!(" {} | {delta} |", estimate_text(value, digits)));
        }
        md.push('\n');
    }
    md
}

/// The CSV's steered columns' names, after the report's own: the final steered evaluation's,
/// then training's own over its last third.
pub const CSV_COLUMNS: &str = "steer_seeds,steer_heading_error_mean,steer_heading_error_se,steer_fall_rate_mean,steer_fall_rate_se,steer_pose_error_mean,steer_pose_error_se,steer_disc_reward_mean,steer_disc_reward_se,steer_training_seeds,steer_training_heading_error_mean,steer_training_heading_error_se,steer_training_fall_rate_mean,steer_training_fall_rate_se,steer_training_pose_error_mean,steer_training_pose_error_se,steer_training_alpha_heading_correlation_mean,steer_training_alpha_heading_correlation_se";

/// A row's values of [`CSV_COLUMNS`] (empty where it has no such evaluation).
pub fn csv_fields(row: &Row) -> Vec<String> {
    let mut fields = estimate_fields(row.steered, &MEASURES);
    fields.extend(estimate_fields(row.steered_training, &TRAINING_MEASURES));
    fields
}

/// Seeds, then mean and standard error of each of `measures`; empty fields for `None`.
fn estimate_fields(figures: Option<SteeredEstimates>, measures: &[Measure]) -> Vec<String> {
    let Some(s) = figures else {
        return vec![String::new(); 1 + 2 * measures.len()];
    };
    let number = |v: f64| {
        if v.is_finite() {
            v.to_string()
        } else {
            String::new()
        }
    };
    let mut fields = vec![s.seeds.to_string()];
    for (_, measure, _) in measures {
        let e = measure(&s);
        fields.push(number(e.mean));
        fields.push(number(e.se));
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_difference_is_flagged_only_beyond_twice_its_standard_error() {
        let e = |mean, se| Estimate { mean, se };
        let (d, beyond) = difference(e(20.0, 1.0), e(10.0, 1.0), true);
        assert!((d.mean - 10.0).abs() < 1e-12 && (d.se - 2f64.sqrt()).abs() < 1e-12);
        assert!(beyond);
        // 2 ± 1.41: under twice its standard error.
        assert!(!difference(e(12.0, 1.0), e(10.0, 1.0), true).1);
        // One seed on a side: no standard error, never flagged.
        assert!(!difference(e(20.0, 0.0), e(10.0, 0.0), false).1);
    }

    #[test]
    fn alpha_correlates_with_the_heading_error_only_where_both_move() {
        let rising: Vec<(f64, f64)> = (0..10)
            .map(|k| (0.4 + 0.01 * k as f64, 20.0 + k as f64))
            .collect();
        assert!((correlation(&rising) - 1.0).abs() < 1e-12);
        let falling: Vec<(f64, f64)> = rising.iter().map(|&(a, h)| (a, -h)).collect();
        assert!((correlation(&falling) + 1.0).abs() < 1e-12);
        // A fixed α (constant but for f32 rounding) has no correlation to speak of.
        let fixed: Vec<(f64, f64)> = rising
            .iter()
            .map(|&(_, h)| (f64::from(0.5f32), h))
            .collect();
        assert!(correlation(&fixed).is_nan());
        assert!(correlation(&rising[..1]).is_nan());
        // Only the logs after `from` samples count: α rises with the error there, falls before.
        let csv =
            "samples,alpha,heading_error_deg\n1,0.9,10\n2,0.1,20\n3,0.4,20\n4,0.5,21\n5,0.6,23\n";
        let metrics = Metrics::parse(csv.as_bytes(), "metrics.csv".to_owned()).unwrap();
        assert!(logged_correlation(&metrics, 2.5) > 0.9);
        assert!(logged_correlation(&metrics, 0.0) < 0.0);
    }
}
