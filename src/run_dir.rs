//! The files of a run directory that other commands read: `summary.json` (what the run was,
//! whether it finished, its final numbers) and `metrics.csv` (one row per log).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::error::bad_input;
use crate::output::write_atomically;

pub const SUMMARY_FILE: &str = "summary.json";
pub const METRICS_FILE: &str = "metrics.csv";
/// A run's metrics compressed, as archived results keep them (read where `metrics.csv` is
/// absent).
pub const METRICS_ARCHIVE: &str = "metrics.csv.gz";
pub const CONFIG_FILE: &str = "config.toml";
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
/// The folder of a run's TensorBoard event files.
pub const TENSORBOARD_DIR: &str = "tb";

/// `summary.json`: written when a run starts (incomplete) and again when it ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub motion: String,
    pub scheme: String,
    pub seed: u64,
    /// Whether the run reached its budget.
    pub complete: bool,
    pub iterations: u64,
    pub samples: u64,
    /// The bounds α was clipped to at the end (`auto` chooses its own during training); absent
    /// from summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_bounds: Option<[f32; 2]>,
    /// The last log's metrics, by column name.
    #[serde(default)]
    pub final_metrics: BTreeMap<String, f64>,
    /// Why training stopped before its budget, when it could not go on (the networks
    /// diverged, the environment returned a non-finite value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
    /// The short evaluation of the final policy that ends a complete run
    /// ([`crate::eval::final_check`]); absent before it was made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_check: Option<FinalCheck>,
    /// The evaluations during training ([`crate::best`]), in order; absent before any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub evaluations: Vec<crate::best::Evaluation>,
    /// The best of them, whose policy `best.ckpt` holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<crate::best::Evaluation>,
}

/// A few episodes of the final policy from the clip's start (from each clip's, of a dataset),
/// mean action: whether it stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinalCheck {
    /// The clips the episodes ran on; absent, and 1, in summaries written before a dataset's
    /// check ran on all its clips.
    #[serde(default = "one_clip")]
    pub clips: usize,
    /// Episodes, over all the clips.
    pub episodes: usize,
    pub falls: usize,
    /// What ended the falls, most first; absent from summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fall_causes: Vec<FallCause>,
    /// Mean seconds an episode lasted.
    pub episode_seconds: f64,
    /// Mean pose error (radians).
    pub pose_error: f64,
}

/// The clips of a summary's figures written before they recorded it.
pub fn one_clip() -> usize {
    1
}

/// What ended some failed episodes: the body that touched the floor (`right_knee`), `strayed`
/// (the root left the reference, training only) or `unstable` (the simulation broke down).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FallCause {
    pub cause: String,
    pub episodes: usize,
}

impl FallCause {
    /// `amp`'s counts, most first, as recorded.
    pub fn from_counts(counts: &[(String, usize)]) -> Vec<FallCause> {
        counts
            .iter()
            .map(|(cause, episodes)| FallCause {
                cause: cause.clone(),
                episodes: *episodes,
            })
            .collect()
    }

    /// ` (right_knee 3, chest 2)` for printing after a count of falls; empty for none.
    pub fn parenthesised(causes: &[FallCause]) -> String {
        if causes.is_empty() {
            return String::new();
        }
        let list: Vec<String> = causes
            .iter()
            .map(|c| format!("{} {}", c.cause, c.episodes))
            .collect();
        format!(" ({})", list.join(", "))
    }
}

impl RunSummary {
    /// The summary in `dir` if there is one and it says the run is complete.
    ///
    /// # Errors
    ///
    /// A `summary.json` that cannot be read or parsed (naming the file).
    pub fn read_if_complete(dir: &Path) -> anyhow::Result<Option<RunSummary>> {
        let path = dir.join(SUMMARY_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let summary = RunSummary::read(&path)?;
        Ok(summary.complete.then_some(summary))
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_string_pretty(self).context("serialising the run summary")?;
        write_atomically(&dir.join(SUMMARY_FILE), format!("{json}\n").as_bytes())
    }

    pub fn read(path: &Path) -> anyhow::Result<RunSummary> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// A summary's text; errors start with `source`.
    pub fn parse(text: &str, source: &str) -> anyhow::Result<RunSummary> {
        serde_json::from_str(text)
            .map_err(|e| bad_input(format!("{source}: not a stride run summary: {e}")))
    }
}

/// A `metrics.csv` read back: its header and numeric rows.
#[derive(Debug, Clone)]
pub struct Metrics {
    source: String,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Metrics {
    /// The metrics of the run in `dir`: `metrics.csv`, or where there is none, the gzipped
    /// `metrics.csv.gz` of an archived run.
    pub fn read_run(dir: &Path) -> anyhow::Result<Metrics> {
        let plain = dir.join(METRICS_FILE);
        let archive = dir.join(METRICS_ARCHIVE);
        if plain.is_file() || !archive.is_file() {
            return Self::read(&plain);
        }
        let source = archive.display().to_string();
        let file =
            std::fs::File::open(&archive).with_context(|| format!("cannot read {source}"))?;
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(file), &mut bytes)
            .map_err(|e| bad_input(format!("{source}: not a gzipped metrics.csv: {e}")))?;
        Self::parse(&bytes, source)
    }

    pub fn read(path: &Path) -> anyhow::Result<Metrics> {
        let source = path.display().to_string();
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {source}"))?;
        Self::parse(&bytes, source)
    }

    /// A `metrics.csv`'s bytes; errors start with `source`.
    pub fn parse(bytes: &[u8], source: String) -> anyhow::Result<Metrics> {
        let mut reader = csv::Reader::from_reader(bytes);
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| bad_input(format!("{source}: {e}")))?
            .iter()
            .map(str::to_owned)
            .collect();
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| bad_input(format!("{source}: {e}")))?;
            let line = record.position().map_or(0, |p| p.line());
            let row = record
                .iter()
                .zip(&header)
                .map(|(cell, name)| {
                    cell.trim().parse::<f64>().map_err(|_| {
                        bad_input(format!(
                            "{source}:{line}: column `{name}`: `{cell}` is not a number"
                        ))
                    })
                })
                .collect::<anyhow::Result<Vec<f64>>>()?;
            rows.push(row);
        }
        Ok(Metrics {
            source,
            header,
            rows,
        })
    }

    /// The column names, in file order.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// One column's values, in log order.
    pub fn column(&self, name: &str) -> anyhow::Result<Vec<f64>> {
        let index = self
            .header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad_input(format!("{}: no column `{name}`", self.source)))?;
        Ok(self.rows.iter().map(|r| r[index]).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fuzz_run_summaries_and_metrics_never_panic_and_name_the_file() {
        let summary: &[u8] = br#"{"motion": "run", "scheme": "auto", "seed": 2, "complete": true, "iterations": 5860, "samples": 6000640, "alpha_bounds": [0.41, 0.61], "final_metrics": {"disc_reward": 1.43, "pose_error": 0.137}}"#;
        crate::fuzz::survive("summary", 5, &[summary], &[], |bytes| {
            if let Err(e) = RunSummary::parse(&String::from_utf8_lossy(bytes), "fuzz.json") {
                assert!(e.to_string().starts_with("fuzz.json: "), "{e}");
            }
        });
        let metrics: &[u8] = b"iteration,samples,alpha,disc_reward,pose_error,falls\n1,1024,0.5,1.5,0.3,40\n2,2048,0.52,1.4,0.29,38\n3,3072,0.51,1.3,0.28,37\n";
        crate::fuzz::survive("metrics", 6, &[metrics], &[], |bytes| match Metrics::parse(
            bytes,
            "fuzz.csv".into(),
        ) {
            Ok(m) => {
                for name in ["iteration", "disc_reward", "nonexistent"] {
                    if let Ok(column) = m.column(name) {
                        assert!(column.len() <= bytes.len());
                    }
                }
            }
            Err(e) => assert!(e.to_string().starts_with("fuzz.csv"), "{e}"),
        });
    }
}
