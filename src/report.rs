//! `stride report DIR…`: the paper's comparison from folders of finished runs — `report.md`,
//! `report.csv`, Figure 1 (`figure1.png`, `figure1.svg`) and α over training (`alpha.png`,
//! `alpha.svg`). One folder gets the report itself; several (grids of different motions or
//! sweeps) are reported together into `--out`.
//!
//! A run counts when its folder holds a `summary.json` marked complete and a `metrics.csv`.
//! Per run, the final value of a metric is its mean over the last [`FINAL_LOGS`] logs; where
//! the run was evaluated (`eval-random.json`, else `eval.json`), its evaluation's pose error,
//! time-warped position error and falls join them. Per motion, scheme and setting, runs
//! (seeds) are summarised as mean ± standard error. Each of the paper's claims is then judged
//! held, not held or inconclusive ([`crate::paper`]); a grid that `ablate` recorded and that
//! is not finished is reported with the cells it still lacks.
//!
//! A swept key (`ablate --set`) at the value a run would have without it (its default, or
//! the scheme's preset) is no setting at all: such a run joins the plain runs of its motion
//! and scheme, and every other value is compared with them, by the same rule as a scheme
//! with `fixed`.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ablate::{CellState, Grid};
use crate::config::RunConfig;
use crate::error::bad_input;
use crate::output::{DrawResult, write_atomically, write_png_atomically, write_svg_atomically};
use crate::paper::{self, Verdict};
use crate::run_dir::{CONFIG_FILE, METRICS_FILE, Metrics, RunSummary};
use crate::steer_report::{SteeredEstimates, SteeredEval};

/// Logs averaged for a run's final value, and over which its stability (variance) is measured.
pub const FINAL_LOGS: usize = 10;
/// The metrics column of Figure 1's training-loss panel.
pub const LOSS_COLUMN: &str = "disc_loss";
/// The motion whose loss curves Figure 1 shows, as the paper's does; a report without it
/// shows its first motion's.
const LOSS_MOTION: &str = "run";

/// A swept key's value in a run, where it is not the value the run would have without it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct RunSetting {
    pub key: String,
    /// The value's place in the sweep's list, which orders the report's rows.
    pub index: usize,
    /// The value as TOML text.
    pub value: String,
    /// As the cell's folder names it (`beta_0.85`).
    pub label: String,
}

/// What an evaluation of a run measured (`eval-random.json`, else `eval.json`).
#[derive(Debug, Clone, Copy)]
pub struct EvalFigures {
    pub pose_error: f64,
    /// Metres; NaN where the evaluation did not measure it.
    pub time_warped_error: f64,
    /// Episodes that fell, as a fraction of those evaluated.
    pub fall_rate: f64,
}

/// One finished run, reduced to the numbers the report needs.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub motion: String,
    pub scheme: String,
    pub seed: u64,
    /// Swept keys away from their reference value, in the grid's order.
    pub settings: Vec<RunSetting>,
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
    /// (iteration, α, α_raw) of every log; empty when not logged.
    pub alpha_curve: Vec<(f64, f64, f64)>,
    /// α and the softmax's α_raw over the last logs.
    pub alpha_final: f64,
    pub alpha_raw_final: f64,
    /// Mean |α_k − α_(k−1)| over the logs: how smoothly α moves.
    pub alpha_step: f64,
    /// Mean |α − (1 − α)| over the logs: how far apart the two weights are.
    pub weight_gap: f64,
    pub eval: Option<EvalFigures>,
    /// Its steered evaluation (`eval-steer.json`), if it has one.
    pub steered: Option<SteeredEval>,
    /// Its steered evaluations during training, over its last third
    /// ([`crate::steer_report::training_tail`]), if it made any there.
    pub steered_training: Option<SteeredEval>,
}

impl RunResult {
    /// The settings as one label (empty for none).
    pub fn setting_label(&self) -> String {
        setting_label(&self.settings)
    }
}

fn setting_label(settings: &[RunSetting]) -> String {
    settings
        .iter()
        .map(|s| s.label.as_str())
        .collect::<Vec<_>>()
        .join(" ")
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

/// One row of the comparison: a motion, a scheme and a setting over its seeds.
#[derive(Debug, Clone)]
pub struct Row {
    pub motion: String,
    pub scheme: String,
    pub settings: Vec<RunSetting>,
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
    pub alpha_final: Estimate,
    pub alpha_raw_final: Estimate,
    pub alpha_step: Estimate,
    pub weight_gap: Estimate,
    /// Over the seeds that were evaluated; `None` when none was.
    pub eval: Option<EvalEstimates>,
    /// Over the seeds evaluated with `eval --steer`; `None` when none was.
    pub steered: Option<SteeredEstimates>,
    /// Over the seeds whose training made steered evaluations in its last third.
    pub steered_training: Option<SteeredEstimates>,
}

/// [`EvalFigures`] over seeds.
#[derive(Debug, Clone, Copy)]
pub struct EvalEstimates {
    pub seeds: usize,
    pub pose_error: Estimate,
    pub time_warped_error: Estimate,
    pub fall_rate: Estimate,
}

impl Row {
    pub fn setting_label(&self) -> String {
        setting_label(&self.settings)
    }
}

/// `stride report DIRS… [--out OUT]`: one folder is reported into itself; several need `out`.
pub fn run(dirs: &[std::path::PathBuf], out: Option<&Path>) -> anyhow::Result<()> {
    let out = match (dirs, out) {
        (_, Some(out)) => out.to_path_buf(),
        ([one], None) => one.clone(),
        _ => {
            return Err(bad_input(
                "several folders are reported together into one: say where with --out DIR",
            ));
        }
    };
    let mut runs = Vec::new();
    let mut missing = Vec::new();
    for dir in dirs {
        if !dir.is_dir() {
            return Err(bad_input(format!(
                "{} is not a folder of runs",
                dir.display()
            )));
        }
        let found = collect_runs(dir)?;
        let lacking: Vec<(String, CellState)> = match Grid::read(dir)? {
            Some(grid) => crate::ablate::cell_states(dir, &grid)?
                .into_iter()
                .filter(|(_, state)| *state != CellState::Done)
                .map(|(cell, state)| (cell.name(), state))
                .collect(),
            None => Vec::new(),
        };
        if found.is_empty() && dirs.len() == 1 {
            return Err(bad_input(format!(
                "{} holds no finished runs (folders with a complete summary.json and metrics.csv){}",
                dir.display(),
                if lacking.is_empty() {
                    String::new()
                } else {
                    format!("; its grid has {} cells still to finish", lacking.len())
                }
            )));
        }
        runs.extend(found);
        missing.extend(lacking);
    }
    if runs.is_empty() {
        return Err(bad_input(format!(
            "none of the {} folders holds a finished run",
            dirs.len()
        )));
    }
    sort_runs(&mut runs);
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let rows = compare(&runs);
    let text = markdown(&rows, &runs, &missing);
    write_atomically(&out.join("report.md"), text.as_bytes())?;
    write_atomically(&out.join("report.csv"), csv_table(&rows).as_bytes())?;
    draw_figure(&out, &rows, &runs)?;
    draw_alpha_figure(&out, &runs)?;
    crate::output::print(&format!("{text}\n"))?;
    eprintln!(
        "stride: {} runs → {}, {}, {}, {} and {}",
        runs.len(),
        out.join("report.md").display(),
        out.join("report.csv").display(),
        out.join("figure1.png").display(),
        out.join("figure1.svg").display(),
        out.join("alpha.png").display()
    );
    Ok(())
}

/// Every finished run in `dir` and its subfolders (two levels deep), sorted by motion, scheme,
/// setting and seed. Unfinished runs are skipped; a damaged finished one is an error.
pub fn collect_runs(dir: &Path) -> anyhow::Result<Vec<RunResult>> {
    let mut found = Vec::new();
    let mut folders = vec![(dir.to_path_buf(), 0)];
    // The grid each run's parent folder records, read once per folder.
    let mut grids: BTreeMap<std::path::PathBuf, Option<Grid>> = BTreeMap::new();
    while let Some((folder, depth)) = folders.pop() {
        if let Some(summary) = RunSummary::read_if_complete(&folder)? {
            let parent = folder.parent().unwrap_or(Path::new(".")).to_path_buf();
            if !grids.contains_key(&parent) {
                grids.insert(parent.clone(), Grid::read(&parent)?);
            }
            let settings = match &grids[&parent] {
                Some(grid) => run_settings(&folder, grid, &summary)?,
                None => Vec::new(),
            };
            let mut result = reduce(&folder, summary)?;
            result.settings = settings;
            found.push(result);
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
    sort_runs(&mut found);
    Ok(found)
}

fn sort_runs(runs: &mut [RunResult]) {
    runs.sort_by(|a, b| {
        (&a.motion, scheme_rank(&a.scheme), &a.settings, a.seed).cmp(&(
            &b.motion,
            scheme_rank(&b.scheme),
            &b.settings,
            b.seed,
        ))
    });
}

/// The swept keys of the grid cell in `folder` that are away from their reference: the value
/// the run's configuration would give the key without the sweep.
fn run_settings(
    folder: &Path,
    grid: &Grid,
    summary: &RunSummary,
) -> anyhow::Result<Vec<RunSetting>> {
    if grid.settings.is_empty() {
        return Ok(Vec::new());
    }
    let name = folder.file_name().map(|n| n.to_string_lossy().into_owned());
    let Some(cell) = grid.cells().into_iter().find(|c| Some(c.name()) == name) else {
        return Ok(Vec::new());
    };
    let config = RunConfig::from_run_file(&folder.join(CONFIG_FILE))?;
    let scheme: balancer::Scheme = summary
        .scheme
        .parse()
        .map_err(|e| bad_input(format!("{}: {e}", folder.display())))?;
    let mut settings = Vec::new();
    for setting in cell.settings {
        let value = crate::settings::parse_value(&setting.value);
        let default =
            crate::settings::default_value(&config, scheme, &summary.motion, &setting.key);
        if default.is_some_and(|d| crate::settings::same_value(&d, &value)) {
            continue;
        }
        let index = grid
            .settings
            .iter()
            .find(|s| s.key == setting.key)
            .and_then(|s| s.values.iter().position(|v| *v == setting.value))
            .unwrap_or(0);
        settings.push(RunSetting {
            key: setting.key,
            index,
            value: setting.value,
            label: setting.label,
        });
    }
    Ok(settings)
}

/// The run's evaluation, from random phases if it has one, else from the clip's start.
fn read_eval(dir: &Path) -> anyhow::Result<Option<EvalFigures>> {
    for name in ["eval-random.json", "eval.json"] {
        let path = dir.join(name);
        if !path.is_file() {
            continue;
        }
        let eval = EvalJson::read(&path)?;
        return Ok(Some(EvalFigures {
            pose_error: eval.pose_error,
            time_warped_error: eval.number("time_warped_error_m").unwrap_or(f64::NAN),
            fall_rate: eval.fall_rate,
        }));
    }
    Ok(None)
}

/// An evaluation file (`stride eval`'s JSON) with the figures every evaluation has.
pub struct EvalJson {
    pub value: serde_json::Value,
    pub pose_error: f64,
    /// Episodes that fell, as a fraction of those evaluated (NaN for none).
    pub fall_rate: f64,
}

impl EvalJson {
    /// Reads `path`; a file that is not an evaluation is an error naming it.
    pub fn read(path: &Path) -> anyhow::Result<EvalJson> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| bad_input(format!("{}: not an evaluation: {e}", path.display())))?;
        let number = |key: &str| value.get(key).and_then(serde_json::Value::as_f64);
        let (Some(pose), Some(falls), Some(episodes)) =
            (number("pose_error"), number("falls"), number("episodes"))
        else {
            return Err(bad_input(format!(
                "{}: an evaluation needs pose_error, falls and episodes",
                path.display()
            )));
        };
        Ok(EvalJson {
            pose_error: pose,
            fall_rate: if episodes > 0.0 {
                falls / episodes
            } else {
                f64::NAN
            },
            value,
        })
    }

    /// A top-level number of the file.
    pub fn number(&self, key: &str) -> Option<f64> {
        self.value.get(key).and_then(serde_json::Value::as_f64)
    }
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
    let metrics = Metrics::read_run(dir)?;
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
    let alpha = metrics.column("alpha").unwrap_or_default();
    let alpha_raw = metrics
        .column("alpha_raw")
        .unwrap_or_else(|_| alpha.clone());
    let alpha_curve: Vec<(f64, f64, f64)> = (0..alpha.len().min(alpha_raw.len()))
        .map(|k| (iterations[k], alpha[k], alpha_raw[k]))
        .collect();
    let mean_or_nan = |values: &[f64]| {
        if values.is_empty() {
            f64::NAN
        } else {
            Estimate::of(values).mean
        }
    };
    let steps: Vec<f64> = alpha.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let gaps: Vec<f64> = alpha.iter().map(|a| (2.0 * a - 1.0).abs()).collect();
    let steered_training = crate::steer_report::training_tail(&summary, &metrics);
    Ok(RunResult {
        motion: summary.motion,
        scheme: summary.scheme,
        seed: summary.seed,
        settings: Vec::new(),
        alpha_curve,
        alpha_final: mean_or_nan(&last(&alpha)),
        alpha_raw_final: mean_or_nan(&last(&alpha_raw)),
        alpha_step: mean_or_nan(&steps),
        weight_gap: mean_or_nan(&gaps),
        eval: read_eval(dir)?,
        steered: crate::steer_report::read(dir)?,
        steered_training,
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

/// Groups runs by motion, scheme and setting, in report order.
pub fn compare(runs: &[RunResult]) -> Vec<Row> {
    type Key = (usize, String, usize, String, Vec<RunSetting>);
    let mut groups: BTreeMap<Key, Vec<&RunResult>> = BTreeMap::new();
    for r in runs {
        let key = (
            motion_rank(&r.motion),
            r.motion.clone(),
            scheme_rank(&r.scheme),
            r.scheme.clone(),
            r.settings.clone(),
        );
        groups.entry(key).or_default().push(r);
    }
    let mut rows: Vec<Row> = groups
        .into_iter()
        .map(|((_, motion, _, scheme, settings), runs)| {
            let pick = |f: fn(&RunResult) -> f64| runs.iter().map(|r| f(r)).collect::<Vec<f64>>();
            let bounds: Vec<[f32; 2]> = runs.iter().filter_map(|r| r.alpha_bounds).collect();
            let alpha_bounds = (bounds.len() == runs.len()).then(|| {
                let n = bounds.len() as f64;
                let sum = |i: usize| bounds.iter().map(|b| f64::from(b[i])).sum::<f64>() / n;
                (sum(0), sum(1))
            });
            let evaluated: Vec<EvalFigures> = runs.iter().filter_map(|r| r.eval).collect();
            let eval = (!evaluated.is_empty()).then(|| {
                let of = |f: fn(&EvalFigures) -> f64| {
                    Estimate::of(&evaluated.iter().map(f).collect::<Vec<f64>>())
                };
                EvalEstimates {
                    seeds: evaluated.len(),
                    pose_error: of(|e| e.pose_error),
                    time_warped_error: of(|e| e.time_warped_error),
                    fall_rate: of(|e| e.fall_rate),
                }
            });
            Row {
                motion,
                scheme,
                settings,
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
                alpha_final: Estimate::of(&pick(|r| r.alpha_final)),
                alpha_raw_final: Estimate::of(&pick(|r| r.alpha_raw_final)),
                alpha_step: Estimate::of(&pick(|r| r.alpha_step)),
                weight_gap: Estimate::of(&pick(|r| r.weight_gap)),
                eval,
                steered: crate::steer_report::estimates(
                    &runs.iter().filter_map(|r| r.steered).collect::<Vec<_>>(),
                ),
                steered_training: crate::steer_report::estimates(
                    &runs
                        .iter()
                        .filter_map(|r| r.steered_training)
                        .collect::<Vec<_>>(),
                ),
            }
        })
        .collect();
    // `fixed` with the same settings is each scheme's baseline.
    let baselines: BTreeMap<(String, Vec<RunSetting>), (Estimate, usize)> = rows
        .iter()
        .filter(|r| r.scheme == "fixed")
        .map(|r| {
            (
                (r.motion.clone(), r.settings.clone()),
                (r.disc_reward, r.seeds),
            )
        })
        .collect();
    for row in rows.iter_mut().filter(|r| r.scheme != "fixed") {
        let Some(&(base, base_seeds)) = baselines
            .get(&(row.motion.clone(), row.settings.clone()))
            .filter(|(b, _)| b.mean.abs() > f64::EPSILON)
        else {
            continue;
        };
        let change = relative_change(row.disc_reward, base);
        row.change_vs_fixed = Some(change.mean);
        row.change_se = Some(change.se);
        row.enough_seeds = row.seeds >= 2 && base_seeds >= 2;
    }
    rows
}

/// `value`'s change against `base` in % of `base`, with both standard errors combined.
fn relative_change(value: Estimate, base: Estimate) -> Estimate {
    let scale = 100.0 / base.mean.abs();
    Estimate {
        mean: (value.mean - base.mean) * scale,
        se: value.se.hypot(base.se) * scale,
    }
}

/// A row with a swept key away from its reference, against the row that has it there.
#[derive(Debug, Clone)]
pub struct SettingComparison<'a> {
    pub row: &'a Row,
    pub reference: &'a Row,
    /// The setting that differs.
    pub setting: &'a RunSetting,
    /// Whether both rows have at least 2 seeds.
    pub enough_seeds: bool,
}

impl SettingComparison<'_> {
    /// The change of a row figure against the reference row's, in %.
    pub fn change(&self, figure: fn(&Row) -> Estimate) -> Estimate {
        relative_change(figure(self.row), figure(self.reference))
    }
}

/// Every row with a setting, against the row of the same motion and scheme without it
/// (other settings equal).
pub fn setting_comparisons(rows: &[Row]) -> Vec<SettingComparison<'_>> {
    let mut comparisons = Vec::new();
    for row in rows {
        for (k, setting) in row.settings.iter().enumerate() {
            let mut others = row.settings.clone();
            others.remove(k);
            if let Some(reference) = rows
                .iter()
                .find(|r| r.motion == row.motion && r.scheme == row.scheme && r.settings == others)
            {
                comparisons.push(SettingComparison {
                    row,
                    reference,
                    setting,
                    enough_seeds: row.seeds >= 2 && reference.seeds >= 2,
                });
            }
        }
    }
    comparisons
}

/// The paper's claim on a row and the grid's verdict on it. Rows with a setting are not the
/// paper's schemes as it ran them, so they carry no claim.
pub fn verdict(row: &Row) -> Option<(f64, Verdict)> {
    if !row.settings.is_empty() {
        return None;
    }
    let claimed = paper::claimed_change(&row.scheme, &row.motion)?;
    let verdict = match (row.change_vs_fixed, row.change_se) {
        (Some(change), Some(se)) => paper::judge(claimed, change, se, row.enough_seeds),
        _ => Verdict::Inconclusive,
    };
    Some((claimed, verdict))
}

/// `mean ± se` with `digits` decimals, or `–` where the mean is not a number.
pub fn estimate_text(e: Estimate, digits: usize) -> String {
    if e.mean.is_finite() {
        format!("{:.digits$} ± {:.digits$}", e.mean, e.se)
    } else {
        "–".to_owned()
    }
}

/// The scheme column: the scheme, then its settings.
fn scheme_text(r: &Row) -> String {
    if r.settings.is_empty() {
        r.scheme.clone()
    } else {
        format!("{} {}", r.scheme, r.setting_label())
    }
}

fn markdown(rows: &[Row], runs: &[RunResult], missing: &[(String, CellState)]) -> String {
    let mut md = String::from("# stride report\n\n");
    md.push_str(&format!(
        "{} runs. Final values are means over each run's last {FINAL_LOGS} logs; ± is the \
         standard error over seeds. Falls are episodes ended by a fall per iteration. The \
         evaluation's columns come from `stride eval` (20 episodes from random phases where \
         the run has them, else 10 from the clip's start; mean action): its pose error, the \
         time-warped position error (metres; the AMP paper's measure: the joints' distance \
         from the reference's, relative to the root, after dynamic time warping) and the \
         share of episodes that fell. α and α_raw (the softmax's output before the bounds \
         and smoothing) are over the last logs. Stability is the variance of the \
         discriminator reward over those logs; convergence is the first logged iteration \
         from which its mean over the last {FINAL_LOGS} logs stays within 10 % of the final \
         value. α bounds are those in force at the end (`auto` chooses its own).\n\n",
        runs.len()
    ));
    md.push_str("| motion | scheme | seeds | disc reward | vs fixed | pose error (rad) | falls | eval pose (rad) | time-warped (m) | eval falls | α / α_raw | stability (var) | convergence (iter) | α bounds |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let eval = |f: fn(&EvalEstimates) -> Estimate, digits: usize| {
            r.eval
                .map_or("–".to_owned(), |e| estimate_text(f(&e), digits))
        };
        md.push_str(&format!(
            "| {} | {} | {} | {:.3} ± {:.3} | {} | {:.3} ± {:.3} | {} | {} | {} | {} | {} | {:.2e} | {:.0} | {} |\n",
            r.motion,
            scheme_text(r),
            r.seeds,
            r.disc_reward.mean,
            r.disc_reward.se,
            change_text(r),
            r.pose_error.mean,
            r.pose_error.se,
            estimate_text(r.falls, 2),
            eval(|e| e.pose_error, 3),
            eval(|e| e.time_warped_error, 3),
            eval(|e| e.fall_rate, 2),
            if r.alpha_final.mean.is_finite() {
                format!("{:.2} / {:.2}", r.alpha_final.mean, r.alpha_raw_final.mean)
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
    md.push_str(&settings_section(rows));
    md.push_str(&crate::steer_report::section(rows));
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

/// A change in %, with its standard error where both sides have seeds for one.
fn change_estimate_text(change: Estimate, enough_seeds: bool) -> String {
    if !change.mean.is_finite() {
        "–".to_owned()
    } else if enough_seeds {
        format!("{:+.1} ± {:.1} %", change.mean, change.se)
    } else {
        format!("{:+.1} %", change.mean)
    }
}

/// The paper's claims, each with the grid's number beside it and the verdict.
fn claims_section(rows: &[Row]) -> String {
    let mut md = String::from("\n## The paper's claims\n\n");
    md.push_str(paper::RULE);
    md.push_str("\n\n| motion | scheme | paper | this grid | verdict |\n|---|---|---|---|---|\n");
    let mut judged = 0;
    for r in rows
        .iter()
        .filter(|r| r.scheme == "fixed" && r.settings.is_empty())
    {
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

/// A §6.3 claim's comparison in the report, if its two settings were run.
fn setting_claim<'a>(
    claim: &paper::SettingClaim,
    comparisons: &'a [SettingComparison<'a>],
) -> Option<&'a SettingComparison<'a>> {
    let other = crate::settings::parse_value(claim.other);
    let reference = crate::settings::parse_value(claim.reference);
    comparisons.iter().find(|c| {
        c.row.motion == paper::SECTION_6_3_MOTION
            && c.row.scheme == paper::SECTION_6_3_SCHEME
            && c.setting.key == claim.key
            && c.row.settings.len() == 1
            && crate::settings::same_value(&crate::settings::parse_value(&c.setting.value), &other)
            // The reference row holds the paper's value (no setting: the default).
            && c.reference.settings.is_empty()
            && claim_reference_is_default(claim, &reference)
    })
}

/// Whether the paper's value of a §6.3 key is stride's default for it on the §6.3 motion and
/// scheme, so that the runs without the setting hold it.
fn claim_reference_is_default(claim: &paper::SettingClaim, reference: &toml::Value) -> bool {
    let Ok(scheme) = paper::SECTION_6_3_SCHEME.parse::<balancer::Scheme>() else {
        return false;
    };
    crate::settings::effective_value(
        &RunConfig::default(),
        scheme,
        paper::SECTION_6_3_MOTION,
        claim.key,
    )
    .is_some_and(|v| crate::settings::same_value(&v, reference))
}

fn measure_of(measure: paper::Measure) -> fn(&Row) -> Estimate {
    match measure {
        paper::Measure::DiscReward => |r| r.disc_reward,
        paper::Measure::AlphaStep => |r| r.alpha_step,
        paper::Measure::WeightGap => |r| r.weight_gap,
    }
}

/// Every swept value against its reference, then Section 6.3's claims judged on them.
fn settings_section(rows: &[Row]) -> String {
    let comparisons = setting_comparisons(rows);
    if comparisons.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n## Settings against their reference\n\nEach swept value against the runs of the \
         same motion and scheme at the key's reference, the value it has without the sweep. \
         α step is the mean of |α_k − α_(k−1)| over iterations; weight gap the mean of \
         |α − (1 − α)|.\n\n| motion | scheme | setting | seeds | disc reward | vs reference | \
         pose error (rad) | falls | time-warped (m) | α step | weight gap |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in &comparisons {
        let (row, reference) = (c.row, c.reference);
        let eval_tw = |r: &Row| {
            r.eval
                .map_or("–".to_owned(), |e| estimate_text(e.time_warped_error, 3))
        };
        md.push_str(&format!(
            "| {} | {} | {} (reference: {}) | {} / {} | {} / {} | {} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} |\n",
            row.motion,
            row.scheme,
            c.setting.label,
            if reference.settings.is_empty() {
                "default".to_owned()
            } else {
                reference.setting_label()
            },
            row.seeds,
            reference.seeds,
            estimate_text(row.disc_reward, 3),
            estimate_text(reference.disc_reward, 3),
            change_estimate_text(c.change(|r| r.disc_reward), c.enough_seeds),
            estimate_text(row.pose_error, 3),
            estimate_text(reference.pose_error, 3),
            estimate_text(row.falls, 2),
            estimate_text(reference.falls, 2),
            eval_tw(row),
            eval_tw(reference),
            estimate_text(row.alpha_step, 4),
            estimate_text(reference.alpha_step, 4),
            estimate_text(row.weight_gap, 3),
            estimate_text(reference.weight_gap, 3),
        ));
    }
    md.push_str("\n(each cell: the setting / its reference)\n");
    md.push_str("\n## Section 6.3's claims\n\n");
    md.push_str(paper::SETTING_RULE);
    md.push_str("\n\n| claim | measure | this report | verdict |\n|---|---|---|---|\n");
    let mut judged = 0;
    for claim in paper::SECTION_6_3 {
        let Some(c) = setting_claim(claim, &comparisons) else {
            continue;
        };
        judged += 1;
        let change = c.change(measure_of(claim.measure));
        let verdict = paper::judge_setting(claim, change.mean, change.se, c.enough_seeds);
        md.push_str(&format!(
            "| {} | {} of {} against {} | {} | **{}** |\n",
            claim.claim,
            match claim.measure {
                paper::Measure::DiscReward => "disc reward",
                paper::Measure::AlphaStep => "α step",
                paper::Measure::WeightGap => "weight gap",
            },
            claim.other,
            claim.reference,
            change_estimate_text(change, c.enough_seeds),
            verdict.label()
        ));
    }
    md.push_str(&format!(
        "\n{judged} of Section 6.3's {} claims are in this report; the others need their \
         setting on {} with scheme `{}` beside runs at the paper's value.\n",
        paper::SECTION_6_3.len(),
        paper::SECTION_6_3_MOTION,
        paper::SECTION_6_3_SCHEME
    ));
    md
}

fn csv_table(rows: &[Row]) -> String {
    let mut csv = String::from(
        "motion,scheme,seeds,disc_reward_mean,disc_reward_se,change_vs_fixed_pct,pose_error_mean,pose_error_se,stability_variance,convergence_iteration,change_se_pct,falls_mean,falls_se,alpha_bounds_min,alpha_bounds_max,setting,alpha_mean,alpha_raw_mean,alpha_step_mean,weight_gap_mean,eval_seeds,eval_pose_error_mean,eval_pose_error_se,time_warped_error_mean,time_warped_error_se,eval_fall_rate_mean,eval_fall_rate_se,",
    );
    // The steered columns before the verdict's, which stays last.
    csv.push_str(crate::steer_report::CSV_COLUMNS);
    csv.push_str(",paper_change_pct,verdict\n");
    for r in rows {
        let number = |v: Option<f64>| {
            v.filter(|v| v.is_finite())
                .map_or(String::new(), |v| v.to_string())
        };
        let claim = verdict(r);
        let eval = |f: fn(&EvalEstimates) -> f64| number(r.eval.as_ref().map(f));
        let fields = [
            r.motion.clone(),
            r.scheme.clone(),
            r.seeds.to_string(),
            r.disc_reward.mean.to_string(),
            r.disc_reward.se.to_string(),
            r.change_vs_fixed.map_or(String::new(), |c| c.to_string()),
            r.pose_error.mean.to_string(),
            r.pose_error.se.to_string(),
            r.stability_variance.to_string(),
            r.convergence_iteration.to_string(),
            number(r.change_se.filter(|_| r.enough_seeds)),
            number(Some(r.falls.mean)),
            number(Some(r.falls.se)),
            number(r.alpha_bounds.map(|b| b.0)),
            number(r.alpha_bounds.map(|b| b.1)),
            r.setting_label(),
            number(Some(r.alpha_final.mean)),
            number(Some(r.alpha_raw_final.mean)),
            number(Some(r.alpha_step.mean)),
            number(Some(r.weight_gap.mean)),
            r.eval.map_or(String::new(), |e| e.seeds.to_string()),
            eval(|e| e.pose_error.mean),
            eval(|e| e.pose_error.se),
            eval(|e| e.time_warped_error.mean),
            eval(|e| e.time_warped_error.se),
            eval(|e| e.fall_rate.mean),
            eval(|e| e.fall_rate.se),
        ];
        csv.push_str(&fields.join(","));
        csv.push(',');
        csv.push_str(&crate::steer_report::csv_fields(r).join(","));
        csv.push(',');
        csv.push_str(&number(claim.map(|c| c.0)));
        csv.push(',');
        csv.push_str(claim.map_or("", |c| c.1.label()));
        csv.push('\n');
    }
    csv
}

const FIGURE_SIZE: (u32, u32) = (1500, 460);

/// Figure 1 shows the schemes as the paper ran them: the rows without a setting, or, in a
/// report of sweeps alone, every row named by its setting.
fn draw_figure(dir: &Path, rows: &[Row], runs: &[RunResult]) -> anyhow::Result<()> {
    let plain = rows.iter().any(|r| r.settings.is_empty());
    let rows: Vec<Row> = rows
        .iter()
        .filter(|r| !plain || r.settings.is_empty())
        .map(|r| Row {
            scheme: scheme_text(r),
            settings: Vec::new(),
            ..r.clone()
        })
        .collect();
    let runs: Vec<RunResult> = runs
        .iter()
        .filter(|r| !plain || r.settings.is_empty())
        .map(|r| RunResult {
            scheme: series_name(r),
            settings: Vec::new(),
            ..r.clone()
        })
        .collect();
    write_png_atomically(&dir.join("figure1.png"), FIGURE_SIZE, |root| {
        draw_panels(&root, &rows, &runs)
    })?;
    write_svg_atomically(&dir.join("figure1.svg"), FIGURE_SIZE, |root| {
        draw_panels(&root, &rows, &runs)
    })
}

/// A run's line or bar in the figures: its scheme, then its settings.
fn series_name(r: &RunResult) -> String {
    if r.settings.is_empty() {
        r.scheme.clone()
    } else {
        format!("{} {}", r.scheme, r.setting_label())
    }
}

/// Each of the paper's schemes has its colour; any other series (a scheme with a setting)
/// takes the next of [`OTHER_COLORS`] by its place in the sorted names.
fn scheme_color(scheme: &str) -> RGBColor {
    match scheme_rank(scheme) {
        0 => RGBColor(90, 90, 90),
        1 => RGBColor(31, 119, 180),
        2 => RGBColor(255, 127, 14),
        3 => RGBColor(44, 160, 44),
        4 => RGBColor(214, 39, 40),
        5 => RGBColor(148, 103, 189),
        6 => RGBColor(23, 190, 207),
        _ => {
            // A stable colour from the name, so every figure gives a series the same one.
            let hash = scheme.bytes().fold(0usize, |h, b| {
                h.wrapping_mul(31).wrapping_add(usize::from(b))
            });
            OTHER_COLORS[hash % OTHER_COLORS.len()]
        }
    }
}

const OTHER_COLORS: [RGBColor; 6] = [
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
    RGBColor(0, 128, 128),
];

const ALPHA_FIGURE_HEIGHT: u32 = 420;
const ALPHA_PANEL_WIDTH: u32 = 520;

/// α (thick) and the softmax's α_raw (thin) over training, mean over seeds, a panel per
/// motion and a line per scheme and setting: where the bounds bind, the two part.
fn draw_alpha_figure(dir: &Path, runs: &[RunResult]) -> anyhow::Result<()> {
    let mut motions: Vec<String> = runs.iter().map(|r| r.motion.clone()).collect();
    motions.sort_by_key(|m| (motion_rank(m), m.clone()));
    motions.dedup();
    let size = (
        ALPHA_PANEL_WIDTH * motions.len().max(1) as u32,
        ALPHA_FIGURE_HEIGHT,
    );
    write_png_atomically(&dir.join("alpha.png"), size, |root| {
        draw_alpha_panels(&root, &motions, runs)
    })?;
    write_svg_atomically(&dir.join("alpha.svg"), size, |root| {
        draw_alpha_panels(&root, &motions, runs)
    })
}

/// Per series, (iteration, mean α, mean α_raw) over its seeds at each logged iteration.
type AlphaLines = Vec<(String, Vec<(f64, f64, f64)>)>;

fn alpha_lines(motion: &str, runs: &[RunResult]) -> AlphaLines {
    // (α, α_raw) of every seed at each logged iteration, per series.
    type Logged = BTreeMap<i64, Vec<(f64, f64)>>;
    let mut curves: BTreeMap<(usize, String), Logged> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.motion == motion) {
        let curve = curves
            .entry((scheme_rank(&r.scheme), series_name(r)))
            .or_default();
        for &(it, alpha, raw) in &r.alpha_curve {
            curve.entry(it as i64).or_default().push((alpha, raw));
        }
    }
    curves
        .into_iter()
        .map(|((_, name), curve)| {
            let line = curve
                .into_iter()
                .map(|(it, values)| {
                    let n = values.len() as f64;
                    let alpha = values.iter().map(|v| v.0).sum::<f64>() / n;
                    let raw = values.iter().map(|v| v.1).sum::<f64>() / n;
                    (it as f64, alpha, raw)
                })
                .collect();
            (name, line)
        })
        .collect()
}

fn draw_alpha_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    motions: &[String],
    runs: &[RunResult],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, motions.len().max(1)));
    for (panel, motion) in panels.iter().zip(motions) {
        let lines = alpha_lines(motion, runs);
        let points = lines.iter().flat_map(|(_, l)| l.iter());
        let (x_max, lo, hi) = points.fold(
            (1.0f64, f64::INFINITY, f64::NEG_INFINITY),
            |(x, lo, hi), &(it, a, r)| (x.max(it), lo.min(a).min(r), hi.max(a).max(r)),
        );
        let (lo, hi) = if lo.is_finite() {
            pad(lo.min(0.4), hi.max(0.6))
        } else {
            (0.0, 1.0)
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("α (thick) and α_raw (thin) on {motion}"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(0.0..x_max, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("task weight")
            .draw()?;
        for (name, line) in lines {
            let color = scheme_color(&name);
            chart.draw_series(LineSeries::new(
                line.iter().map(|&(it, _, raw)| (it, raw)),
                color.mix(0.6).stroke_width(1),
            ))?;
            chart
                .draw_series(LineSeries::new(
                    line.iter().map(|&(it, alpha, _)| (it, alpha)),
                    color.stroke_width(3),
                ))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
    }
    Ok(())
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

/// (a) Training-loss curves on `run` (else the first motion), one line per scheme (mean over
/// seeds at each log).
fn draw_loss_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[RunResult],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let mut curves: BTreeMap<(usize, String), BTreeMap<i64, Vec<f64>>> = BTreeMap::new();
    let motion = if runs.iter().any(|r| r.motion == LOSS_MOTION) {
        LOSS_MOTION.to_owned()
    } else {
        runs.iter()
            .map(|r| r.motion.clone())
            .min_by_key(|m| (motion_rank(m), m.clone()))
            .unwrap_or_else(|| LOSS_MOTION.to_owned())
    };
    for r in runs.iter().filter(|r| r.motion == motion) {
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
        .caption(format!("(a) {LOSS_COLUMN} on {motion}"), ("sans-serif", 22))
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
