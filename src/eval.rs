//! `stride eval`: a trained policy's episodes with the mean action, scored with the metrics of
//! training; writes `eval.json` and the first episode's `trajectory.csv`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use amp::Trainer;
use serde::Serialize;

use crate::cli::EvalArgs;
use crate::config::RunConfig;
use crate::error::bad_input;
use crate::motion::{qpos_columns, resolve};
use crate::output::write_atomically;
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE};
use crate::train::Setup;

/// `eval.json`.
#[derive(Debug, Serialize)]
struct EvalFile {
    checkpoint: String,
    iterations: u64,
    episodes: usize,
    disc_reward: f64,
    task_reward: f64,
    pose_error: Option<f64>,
    episode_length: f64,
    episode_seconds: f64,
    falls: usize,
    /// Whether the step limit ended evaluation before all episodes finished.
    truncated: bool,
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if args.episodes == 0 {
        return Err(bad_input("--episodes must be at least 1"));
    }
    let (dir, checkpoint) = locate(&args.run)?;
    let config = RunConfig::from_file(&dir.join(CONFIG_FILE))?;
    let motion = resolve(&config.run.motion)?;
    let setup = Setup::new(config, motion.name.clone(), motion.clip, true)?;
    let trainer = Trainer::load_checkpoint(
        &checkpoint,
        setup.task_of(false, setup.config.run.num_envs)?,
    )
    .map_err(|e| bad_input(e.to_string()))?;
    let mut env = setup.task_of(true, args.episodes.min(setup.config.run.num_envs))?;
    let policy_hz = 30.0;
    let max_steps = args
        .max_steps
        .unwrap_or((setup.config.env.episode_seconds * policy_hz).ceil() as usize + 1);
    eprintln!(
        "stride: evaluating {} (iteration {}) on {} for {} episodes from the clip's start",
        checkpoint.display(),
        trainer.iterations_done(),
        motion.name,
        args.episodes
    );
    let report = trainer
        .evaluate(&mut env, args.episodes, max_steps)
        .map_err(|e| anyhow::anyhow!("evaluation: {e}"))?;
    let pose_error = report
        .extra
        .iter()
        .find(|(n, _)| n == "pose_error")
        .map(|(_, v)| *v);
    let result = EvalFile {
        checkpoint: checkpoint.display().to_string(),
        iterations: trainer.iterations_done(),
        episodes: report.episodes,
        disc_reward: report.disc_reward,
        task_reward: report.task_reward,
        pose_error,
        episode_length: report.episode_length,
        episode_seconds: report.episode_length / policy_hz,
        falls: report.falls,
        truncated: report.truncated,
    };
    println!("episodes        {}", result.episodes);
    println!("disc reward     {:.4}", result.disc_reward);
    println!("task reward     {:.4}", result.task_reward);
    println!(
        "pose error      {}",
        pose_error.map_or("–".into(), |p| format!("{p:.4} rad"))
    );
    println!(
        "episode length  {:.1} steps ({:.2} s)",
        result.episode_length, result.episode_seconds
    );
    println!("falls           {}", result.falls);
    let json = serde_json::to_string_pretty(&result)?;
    write_atomically(&dir.join("eval.json"), format!("{json}\n").as_bytes())?;
    write_atomically(
        &dir.join("trajectory.csv"),
        trajectory_csv(&setup, &report.trajectory).as_bytes(),
    )?;
    eprintln!(
        "stride: wrote {} and {}",
        dir.join("eval.json").display(),
        dir.join("trajectory.csv").display()
    );
    Ok(())
}

/// The run directory and checkpoint that `path` names (a run directory or a checkpoint file).
fn locate(path: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    let (dir, checkpoint) = if path.is_dir() {
        (path.to_path_buf(), path.join(CHECKPOINT_FILE))
    } else if path.is_file() {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        (dir.to_path_buf(), path.to_path_buf())
    } else {
        return Err(bad_input(format!("{} does not exist", path.display())));
    };
    if !dir.join(CONFIG_FILE).is_file() {
        return Err(bad_input(format!(
            "{} is not a stride run (no {CONFIG_FILE})",
            dir.display()
        )));
    }
    if !checkpoint.is_file() {
        return Err(bad_input(format!(
            "{} holds no checkpoint ({CHECKPOINT_FILE})",
            dir.display()
        )));
    }
    Ok((dir, checkpoint))
}

/// `time`, the simulated `qpos` and the reference `qpos` (columns prefixed `ref_`), per step.
fn trajectory_csv(setup: &Setup, frames: &[Vec<f32>]) -> String {
    let columns = qpos_columns(&setup.humanoid);
    let mut csv = String::from("time");
    for c in &columns {
        let _ = write!(csv, ",{c}");
    }
    for c in &columns {
        let _ = write!(csv, ",ref_{c}");
    }
    csv.push('\n');
    for frame in frames {
        let row: Vec<String> = frame.iter().map(|v| format!("{v:.6}")).collect();
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    csv
}
