//! `stride report DIR`: the paper's comparison from a folder of finished runs — `report.md`,
//! `report.csv` and Figure 1 (`figure1.png`, `figure1.svg`).
//!
//! A run counts when its folder holds a `summary.json` marked complete and a `metrics.csv`.
//! Per run, the final value of a metric is its mean over the last [`FINAL_LOGS`] logs; per
//! motion and scheme, runs (seeds) are summarised as mean ± standard error. Each of the
//! paper's claims is then judged held, not held or inconclusive ([`crate::paper`]); a grid that
//! `ablate` recorded and that is not finished is reported with the cells it still lacks.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ablate::{CellState, Grid};
use crate::error::bad_input;
use crate::output::{DrawResult, write_atomically, write_png_atomically, write_svg_atomically};
use crate::paper::{self, Verdict};
use crate::run_dir::{METRICS_FILE, Metrics, RunSummary};

/// Logs averaged for a run's final value, and over which its stability (variance) is measured.
pub const FINAL_LOGS: usize = 10;
/// The metrics column of Figure 1's training-loss panel.
pub const LOSS_COLUMN: &str = "disc_loss";
/// The motion whose loss curves Figure 1 shows.
const LOSS_MOTION: &str = "run";

/// One finished run, reduced to the numbers the report needs.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub motion: String,
    pub scheme: String,
    pub seed: u64,
    /// Mean discriminator reward over the last logs.
    pub disc_reward: f64,
    /// Mean pose error over the last logs (radians).
    pub pose_error: f64,
    /// Variance of the discriminator reward over the last logs.
    pub stability_variance: f64,
    /// Mean falls per iteration over the last logs (NaN when not logged).
    pub falls: f64,
    /// The bounds α was clipped to at the end, when the summary records them.
    pub alpha_bounds: Option<[f32; 2]>,
    /// First logged iteration from which the discriminator reward (averaged over the last
    /// [`FINAL_LOGS`] logs) stays within 10 % of its final value.
    pub convergence_iteration: f64,
    /// (iteration, loss) of every log, for the loss panel.
    pub loss_curve: Vec<(f64, f64)>,
}

/// Mean and standard error of the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub mean: f64,
    pub se: f64,
}

impl Estimate {
    pub fn of(values: &[f64]) -> Estimate {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let se = if values.len() > 1 {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (var / n).sqrt()
        } else {
            0.0
        };
        Estimate { mean, se }
    }
}

/// One row of the comparison: a motion and a scheme over its seeds.
#[derive(Debug, Clone)]
pub struct Row {
    pub motion: String,
    pub scheme: String,
    pub seeds: usize,
    pub disc_reward: Estimate,
    /// % change of the mean discriminator reward against `fixed` on the same motion.
    pub change_vs_fixed: Option<f64>,
    /// Its standard error (%): both rows' standard errors combined, over `fixed`'s mean.
    pub change_se: Option<f64>,
    /// Whether this row and `fixed` each have at least 2 seeds, so standard errors exist.
    pub enough_seeds: bool,
    pub pose_error: Estimate,
    pub falls: Estimate,
    /// Mean over seeds of the final α bounds (`auto` chooses its own), when recorded.
    pub alpha_bounds: Option<(f64, f64)>,
    pub stability_variance: f64,
    pub convergence_iteration: f64,
}

pub fn run(dir: &Path) -> anyhow::Result<()> {
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "{} is not a folder of runs",
            dir.display()
        )));
    }
    let runs = collect_runs(dir)?;
    let missing = match Grid::read(dir)? {
        Some(grid) => crate::ablate::cell_states(dir, &grid)?
            .into_iter()
            .filter(|(_, state)| *state != CellState::Done)
            .map(|(cell, state)| (cell.name(), state))
            .collect(),
        None => Vec::new(),
    };
    if runs.is_empty() {
        return Err(bad_input(format!(
            "{} holds no finished runs (folders with a complete summary.json and metrics.csv){}",
            dir.display(),
            if missing.is_empty() {
                String::new()
            } else {
                format!("; its grid has {} cells still to finish", missing.len())
            }
        )));
    }
    let rows = compare(&runs);
    let text = markdown(&rows, &runs, &missing);
    write_atomically(&dir.join("report.md"), text.as_bytes())?;
    write_atomically(&dir.join("report.csv"), csv_table(&rows).as_bytes())?;
    draw_figure(dir, &rows, &runs)?;
    crate::output::print(&format!("{text}\n"))?;
    eprintln!(
        "stride: {} runs → {}, {}, {}, {}",
        runs.len(),
        dir.join("report.md").display(),
        dir.join("report.csv").display(),
        dir.join("figure1.png").display(),
        dir.join("figure1.svg").display()
    );
    Ok(())
}

/// Every finished run in `dir` and its subfolders (two levels deep), sorted by motion, scheme
/// and seed. Unfinished runs are skipped; a damaged finished one is an error.
pub fn collect_runs(dir: &Path) -> anyhow::Result<Vec<RunResult>> {
    let mut found = Vec::new();
    let mut folders = vec![(dir.to_path_buf(), 0)];
    while let Some((folder, depth)) = folders.pop() {
        if let Some(summary) = RunSummary::read_if_complete(&folder)? {
            found.push(reduce(&folder, summary)?);
            continue;
        }
        if depth < 2 {
            let entries = std::fs::read_dir(&folder)
                .with_context(|| format!("cannot list {}", folder.display()))?;
            for entry in entries.filter_map(Result::ok) {
                if entry.path().is_dir() {
                    folders.push((entry.path(), depth + 1));
                }
            }
        }
    }
    found.sort_by(|a, b| {
        (&a.motion, scheme_rank(&a.scheme), a.seed).cmp(&(
            &b.motion,
            scheme_rank(&b.scheme),
            b.seed,
        ))
    });
    Ok(found)
}

/// The paper's order of motions (walk, jog, run), then any other by name.
fn motion_rank(name: &str) -> usize {
    ["walk", "jog", "run"]
        .iter()
        .position(|m| *m == name)
        .unwrap_or(3)
}

fn scheme_rank(name: &str) -> usize {
    balancer::Scheme::ALL
        .iter()
        .position(|s| s.name() == name)
        .unwrap_or(usize::MAX)
}

fn reduce(dir: &Path, summary: RunSummary) -> anyhow::Result<RunResult> {
    let metrics = Metrics::read(&dir.join(METRICS_FILE))?;
    let disc = metrics.column("disc_reward")?;
    let pose = metrics.column("pose_error")?;
    let iterations = metrics.column("iteration")?;
    if disc.is_empty() {
        return Err(bad_input(format!(
            "{}: no logged rows",
            dir.join(METRICS_FILE).display()
        )));
    }
    let last = |values: &[f64]| values[values.len().saturating_sub(FINAL_LOGS)..].to_vec();
    let final_disc = Estimate::of(&last(&disc)).mean;
    let tail = last(&disc);
    let variance = tail.iter().map(|v| (v - final_disc).powi(2)).sum::<f64>() / tail.len() as f64;
    let convergence = settling_iteration(&disc, &iterations, final_disc);
    let falls = metrics
        .column("falls")
        .map_or(f64::NAN, |f| Estimate::of(&last(&f)).mean);
    let loss_curve = match metrics.column(LOSS_COLUMN) {
        Ok(loss) => iterations.iter().copied().zip(loss).collect(),
        Err(_) => Vec::new(),
    };
    Ok(RunResult {
        motion: summary.motion,
        scheme: summary.scheme,
        seed: summary.seed,
        disc_reward: final_disc,
        pose_error: Estimate::of(&last(&pose)).mean,
        stability_variance: variance,
        falls,
        alpha_bounds: summary.alpha_bounds,
        convergence_iteration: convergence,
        loss_curve,
    })
}

/// The first logged iteration from which the discriminator reward, averaged over the last
/// [`FINAL_LOGS`] logs, stays within [`SETTLED`] of its final value: how long a curve takes to
/// settle whether it climbs or (as AMP's style reward usually does) falls.
fn settling_iteration(values: &[f64], iterations: &[f64], final_value: f64) -> f64 {
    let mut smoothed = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= FINAL_LOGS {
            sum -= values[i - FINAL_LOGS];
        }
        smoothed.push(sum / (i + 1).min(FINAL_LOGS) as f64);
    }
    let band = SETTLED * final_value.abs();
    let first_settled = smoothed
        .iter()
        .rposition(|v| (v - final_value).abs() > band)
        .map_or(0, |i| i + 1);
    iterations.get(first_settled).copied().unwrap_or(f64::NAN)
}

/// A curve has settled within this fraction of its final value.
const SETTLED: f64 = 0.1;

/// Groups runs by motion and scheme, in report order.
pub fn compare(runs: &[RunResult]) -> Vec<Row> {
    type Key = (usize, String, usize, String);
    let mut groups: BTreeMap<Key, Vec<&RunResult>> = BTreeMap::new();
    for r in runs {
        let key = (
            motion_rank(&r.motion),
            r.motion.clone(),
            scheme_rank(&r.scheme),
            r.scheme.clone(),
        );
        groups.entry(key).or_default().push(r);
    }
    let mut rows: Vec<Row> = groups
        .into_iter()
        .map(|((_, motion, _, scheme), runs)| {
            let pick = |f: fn(&RunResult) -> f64| runs.iter().map(|r| f(r)).collect::<Vec<f64>>();
            let bounds: Vec<[f32; 2]> = runs.iter().filter_map(|r| r.alpha_bounds).collect();
            let alpha_bounds = (bounds.len() == runs.len()).then(|| {
                let n = bounds.len() as f64;
                let sum = |i: usize| bounds.iter().map(|b| f64::from(b[i])).sum::<f64>() / n;
                (sum(0), sum(1))
            });
            Row {
                motion,
                scheme,
                seeds: runs.len(),
                disc_reward: Estimate::of(&pick(|r| r.disc_reward)),
                change_vs_fixed: None,
                change_se: None,
                enough_seeds: false,
                pose_error: Estimate::of(&pick(|r| r.pose_error)),
                falls: Estimate::of(&pick(|r| r.falls)),
                alpha_bounds,
                stability_variance: Estimate::of(&pick(|r| r.stability_variance)).mean,
                convergence_iteration: Estimate::of(&pick(|r| r.convergence_iteration)).mean,
            }
        })
        .collect();
    let baselines: BTreeMap<String, (Estimate, usize)> = rows
        .iter()
        .filter(|r| r.scheme == "fixed")
        .map(|r| (r.motion.clone(), (r.disc_reward, r.seeds)))
        .collect();
    for row in rows.iter_mut().filter(|r| r.scheme != "fixed") {
        let Some(&(base, base_seeds)) = baselines
            .get(&row.motion)
            .filter(|(b, _)| b.mean.abs() > f64::EPSILON)
        else {
            continue;
        };
        let scale = 100.0 / base.mean.abs();
        row.change_vs_fixed = Some((row.disc_reward.mean - base.mean) * scale);
        row.change_se = Some(row.disc_reward.se.hypot(base.se) * scale);
        row.enough_seeds = row.seeds >= 2 && base_seeds >= 2;
    }
    rows
}

/// The paper's claim on a row and the grid's verdict on it.
pub fn verdict(row: &Row) -> Option<(f64, Verdict)> {
    let claimed = paper::claimed_change(&row.scheme, &row.motion)?;
    let verdict = match (row.change_vs_fixed, row.change_se) {
        (Some(change), Some(se)) => paper::judge(claimed, change, se, row.enough_seeds),
        _ => Verdict::Inconclusive,
    };
    Some((claimed, verdict))
}

fn markdown(rows: &[Row], runs: &[RunResult], missing: &[(String, CellState)]) -> String {
    let mut md = String::from("# stride report\n\n");
    md.push_str(&format!(
        "{} runs. Final values are means over each run's last {FINAL_LOGS} logs; ± is the \
         standard error over seeds. Falls are episodes ended by a fall per iteration. \
         Stability is the variance of the discriminator reward over those logs; convergence is \
         the first logged iteration from which its mean over the last {FINAL_LOGS} logs stays \
         within 10 % of the final value. α bounds are those in force at \
         the end (`auto` chooses its own).\n\n",
        runs.len()
    ));
    md.push_str("| motion | scheme | seeds | disc reward | vs fixed | pose error (rad) | falls | stability (var) | convergence (iter) | α bounds |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.3} ± {:.3} | {} | {:.3} ± {:.3} | {} | {:.2e} | {:.0} | {} |\n",
            r.motion,
            r.scheme,
            r.seeds,
            r.disc_reward.mean,
            r.disc_reward.se,
            change_text(r),
            r.pose_error.mean,
            r.pose_error.se,
            if r.falls.mean.is_finite() {
                format!("{:.2} ± {:.2}", r.falls.mean, r.falls.se)
            } else {
                "–".to_owned()
            },
            r.stability_variance,
            r.convergence_iteration,
            r.alpha_bounds
                .filter(|&(lo, hi)| (lo, hi) != (0.0, 1.0))
                .map_or("–".to_owned(), |(lo, hi)| format!("[{lo:.2}, {hi:.2}]"))
        ));
    }
    md.push_str(&claims_section(rows));
    if !missing.is_empty() {
        md.push_str(&format!(
            "\n## Not finished\n\n{} cells of the grid are not done, so rows above may lack \
             seeds or be absent: {}.\n",
            missing.len(),
            missing
                .iter()
                .map(|(name, state)| format!("{name} ({})", state.label()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    md
}

fn change_text(r: &Row) -> String {
    match (r.change_vs_fixed, r.change_se) {
        (Some(c), Some(se)) if r.enough_seeds => format!("{c:+.1} ± {se:.1} %"),
        (Some(c), _) => format!("{c:+.1} %"),
        _ => "–".to_owned(),
    }
}

/// The paper's claims, each with the grid's number beside it and the verdict.
fn claims_section(rows: &[Row]) -> String {
    let mut md = String::from("\n## The paper's claims\n\n");
    md.push_str(paper::RULE);
    md.push_str("\n\n| motion | scheme | paper | this grid | verdict |\n|---|---|---|---|---|\n");
    let mut judged = 0;
    for r in rows.iter().filter(|r| r.scheme == "fixed") {
        if let Some(paper) = paper::baseline(&r.motion) {
            md.push_str(&format!(
                "| {} | fixed | disc reward {paper:.2} | {:.3} ± {:.3} | (baseline) |\n",
                r.motion, r.disc_reward.mean, r.disc_reward.se
            ));
        }
    }
    for r in rows {
        if let Some((claimed, verdict)) = verdict(r) {
            judged += 1;
            md.push_str(&format!(
                "| {} | {} | {claimed:+.1} % | {} | **{}** |\n",
                r.motion,
                r.scheme,
                change_text(r),
                verdict.label()
            ));
        }
    }
    let total = paper::CHANGE_VS_FIXED.len();
    md.push_str(&format!(
        "\n{judged} of the paper's {total} claims are in this grid; the others need their motion, \
         scheme and `fixed` run.\n"
    ));
    md
}

fn csv_table(rows: &[Row]) -> String {
    let mut csv = String::from(
        "motion,scheme,seeds,disc_reward_mean,disc_reward_se,change_vs_fixed_pct,pose_error_mean,pose_error_se,stability_variance,convergence_iteration,change_se_pct,falls_mean,falls_se,alpha_bounds_min,alpha_bounds_max,paper_change_pct,verdict\n",
    );
    for r in rows {
        let number = |v: Option<f64>| {
            v.filter(|v| v.is_finite())
                .map_or(String::new(), |v| v.to_string())
        };
        let claim = verdict(r);
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.motion,
            r.scheme,
            r.seeds,
            r.disc_reward.mean,
            r.disc_reward.se,
            r.change_vs_fixed.map_or(String::new(), |c| c.to_string()),
            r.pose_error.mean,
            r.pose_error.se,
            r.stability_variance,
            r.convergence_iteration,
            number(r.change_se.filter(|_| r.enough_seeds)),
            number(Some(r.falls.mean)),
            number(Some(r.falls.se)),
            number(r.alpha_bounds.map(|b| b.0)),
            number(r.alpha_bounds.map(|b| b.1)),
            number(claim.map(|c| c.0)),
            claim.map_or("", |c| c.1.label()),
        ));
    }
    csv
}

const FIGURE_SIZE: (u32, u32) = (1500, 460);

fn draw_figure(dir: &Path, rows: &[Row], runs: &[RunResult]) -> anyhow::Result<()> {
    write_png_atomically(&dir.join("figure1.png"), FIGURE_SIZE, |root| {
        draw_panels(&root, rows, runs)
    })?;
    write_svg_atomically(&dir.join("figure1.svg"), FIGURE_SIZE, |root| {
        draw_panels(&root, rows, runs)
    })
}

fn scheme_color(scheme: &str) -> RGBColor {
    match scheme_rank(scheme) {
        0 => RGBColor(90, 90, 90),
        1 => RGBColor(31, 119, 180),
        2 => RGBColor(255, 127, 14),
        3 => RGBColor(44, 160, 44),
        4 => RGBColor(214, 39, 40),
        5 => RGBColor(148, 103, 189),
        _ => RGBColor(140, 86, 75),
    }
}

fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Row],
    runs: &[RunResult],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    draw_loss_panel(&panels[0], runs)?;
    draw_bar_panel(&panels[1], rows, &REWARD_PANEL)?;
    draw_bar_panel(&panels[2], rows, &CHANGE_PANEL)?;
    Ok(())
}

/// (a) Training-loss curves on `run`, one line per scheme (mean over seeds at each log).
fn draw_loss_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[RunResult],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let mut curves: BTreeMap<(usize, String), BTreeMap<i64, Vec<f64>>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.motion == LOSS_MOTION) {
        let curve = curves
            .entry((scheme_rank(&r.scheme), r.scheme.clone()))
            .or_default();
        for &(it, loss) in &r.loss_curve {
            curve.entry(it as i64).or_default().push(loss);
        }
    }
    let points: Vec<(String, Vec<(f64, f64)>)> = curves
        .into_iter()
        .map(|((_, scheme), c)| {
            let line = c
                .into_iter()
                .map(|(it, v)| (it as f64, v.iter().sum::<f64>() / v.len() as f64))
                .collect();
            (scheme, line)
        })
        .collect();
    let all = points.iter().flat_map(|(_, p)| p.iter());
    let (x_max, y_min, y_max) = all.fold(
        (1.0f64, f64::INFINITY, f64::NEG_INFINITY),
        |(x, lo, hi), &(px, py)| (x.max(px), lo.min(py), hi.max(py)),
    );
    let (y_min, y_max) = if y_min.is_finite() {
        pad(y_min, y_max)
    } else {
        (0.0, 1.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("(a) {LOSS_COLUMN} on {LOSS_MOTION}"),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .y_desc(LOSS_COLUMN)
        .draw()?;
    for (scheme, line) in points {
        let color = scheme_color(&scheme);
        chart
            .draw_series(LineSeries::new(line, color.stroke_width(2)))?
            .label(scheme)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    Ok(())
}

fn pad(lo: f64, hi: f64) -> (f64, f64) {
    let span = (hi - lo).abs().max(1e-6);
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// One bar per motion and scheme: a panel's height, and its error bar if any.
struct BarPanel {
    caption: &'static str,
    y_desc: &'static str,
    value: fn(&Row) -> Option<f64>,
    error: Option<fn(&Row) -> f64>,
    with_fixed: bool,
}

/// (b) Mean discriminator reward by motion and scheme, with standard-error bars.
const REWARD_PANEL: BarPanel = BarPanel {
    caption: "(b) discriminator reward",
    y_desc: "mean ± s.e.",
    value: |r| Some(r.disc_reward.mean),
    error: Some(|r| r.disc_reward.se),
    with_fixed: true,
};

/// (c) % change of the discriminator reward against `fixed`, by motion and scheme.
const CHANGE_PANEL: BarPanel = BarPanel {
    caption: "(c) improvement over fixed",
    y_desc: "% change of disc reward",
    value: |r| r.change_vs_fixed,
    error: None,
    with_fixed: false,
};

fn draw_bar_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[Row],
    panel: &BarPanel,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let motions = motions_of(rows);
    let schemes: Vec<String> = schemes_of(rows)
        .into_iter()
        .filter(|s| panel.with_fixed || s != "fixed")
        .collect();
    // (motion index, scheme index, height, error)
    let bars: Vec<(usize, usize, f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            let s = schemes.iter().position(|x| *x == r.scheme)?;
            let m = motions.iter().position(|x| *x == r.motion)?;
            let height = (panel.value)(r)?;
            Some((m, s, height, panel.error.map_or(0.0, |e| e(r))))
        })
        .collect();
    let (lo, hi) = bars
        .iter()
        .fold((0.0f64, 0.0f64), |(lo, hi), &(_, _, h, e)| {
            (lo.min(h - e), hi.max(h + e))
        });
    let (lo, hi) = pad(lo, hi.max(lo + 1e-3));
    // Head room above the bars for the legend.
    let (lo, hi) = (lo.min(0.0), hi + 0.45 * (hi - lo.min(0.0)));
    let width = motions.len() as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(panel.caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..width, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(motions.len() * 2 + 1)
        .x_label_formatter(&|x| {
            // Label the middle of each motion's group only.
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.26 {
                motions.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(panel.y_desc)
        .draw()?;
    if lo < 0.0 {
        chart.draw_series(LineSeries::new(vec![(0.0, 0.0), (width, 0.0)], BLACK))?;
    }
    let slot = 0.8 / schemes.len().max(1) as f64;
    let left = |m: usize, s: usize| m as f64 + 0.1 + s as f64 * slot;
    for (s, scheme) in schemes.iter().enumerate() {
        let color = scheme_color(scheme);
        let mine = || bars.iter().filter(move |b| b.1 == s);
        chart
            .draw_series(mine().map(|&(m, s, h, _)| {
                let x0 = left(m, s);
                Rectangle::new(
                    [(x0, h.min(0.0)), (x0 + slot * 0.9, h.max(0.0))],
                    color.filled(),
                )
            }))?
            .label(scheme.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled()));
        if panel.error.is_some() {
            chart.draw_series(mine().map(|&(m, s, h, e)| {
                let xc = left(m, s) + 0.45 * slot;
                ErrorBar::new_vertical(xc, h - e, h, h + e, BLACK.filled(), 6)
            }))?;
        }
    }
    if !schemes.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
    }
    Ok(())
}

fn motions_of(rows: &[Row]) -> Vec<String> {
    let mut motions: Vec<String> = rows.iter().map(|r| r.motion.clone()).collect();
    motions.dedup();
    motions
}

fn schemes_of(rows: &[Row]) -> Vec<String> {
    let mut schemes: Vec<String> = rows.iter().map(|r| r.scheme.clone()).collect();
    schemes.sort_by_key(|s| (scheme_rank(s), s.clone()));
    schemes.dedup();
    schemes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_falling_curve_settles_where_it_stops_falling() {
        // 1.5 down to 0.5 over 30 logs, then flat at 0.5 for 30 more.
        let values: Vec<f64> = (0..60).map(|k| 1.5 - (k.min(30) as f64) / 30.0).collect();
        let iterations: Vec<f64> = (1..=60).map(f64::from).collect();
        let settled = settling_iteration(&values, &iterations, 0.5);
        // The 10-log mean comes within 10 % of 0.5 about five logs after the fall ends
        // (iteration 35 or 36), not at iteration 1 as "first reaches 90 %" would say.
        assert!((30.0..=40.0).contains(&settled), "{settled}");
        assert_eq!(
            settling_iteration(&[2.0; 5], &[1.0, 2.0, 3.0, 4.0, 5.0], 2.0),
            1.0
        );
    }
}
