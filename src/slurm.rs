//! `stride ablate --slurm`: the grid as one Slurm job array, a task per unfinished cell.
//!
//! Each task runs `stride ablate --out OUT --task-index I`, which trains its cell exactly as a
//! local ablation would (starting it, or resuming it from its checkpoint), so a requeued or
//! preempted task continues where it stopped: Slurm's SIGTERM makes the run checkpoint at the
//! end of its iteration. The script is `OUT/ablate.sbatch`, the job's id `OUT/slurm-job`, and
//! each task's output `OUT/slurm/<job>_<task>.out`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use anyhow::Context;

use crate::ablate::{CellState, GRID_FILE, Grid};
use crate::error::bad_input;
use crate::output::write_atomically;

/// The job script, beside the grid.
pub const SCRIPT_FILE: &str = "ablate.sbatch";
/// The id of the last job submitted for the grid.
pub const JOB_FILE: &str = "slurm-job";

/// What `sbatch` is asked for.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    pub partition: Option<String>,
    /// Slurm's time format (`HH:MM:SS`, `D-HH:MM`, …): each task's limit.
    pub time: Option<String>,
    pub cpus_per_task: usize,
    /// Write the script and stop.
    pub dry_run: bool,
}

/// A task as the scheduler reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskState {
    Running,
    Queued,
}

/// Writes the job script for the grid's unfinished cells and, unless a dry run, submits it.
pub fn submit(out: &Path, grid: &Grid, options: &SlurmOptions) -> anyhow::Result<()> {
    if let Some(busy) = task_states(out).filter(|tasks| !tasks.is_empty()) {
        let job = std::fs::read_to_string(out.join(JOB_FILE)).unwrap_or_default();
        return Err(bad_input(format!(
            "Slurm job {} still has {} task(s) queued or running for {}: wait for it, or `scancel {}`, before submitting again",
            job.trim(),
            busy.len(),
            out.display(),
            job.trim()
        )));
    }
    let out = std::path::absolute(out)
        .with_context(|| format!("cannot resolve the path {}", out.display()))?;
    // The grid is recorded before asking for states: a new grid replaces the old record.
    let previous = Grid::read(&out)?;
    if previous.as_ref().is_some_and(|p| p != grid) {
        eprintln!(
            "stride: {} described another grid; it now describes this one",
            out.join(GRID_FILE).display()
        );
    }
    grid.write(&out)?;
    let states = crate::ablate::cell_states(&out, grid)?;
    // A cell another process is still writing to (a local ablation) is left to it.
    let busy: Vec<String> = states
        .iter()
        .filter(|(_, state)| *state == CellState::Running)
        .map(|(cell, _)| cell.name())
        .collect();
    if !busy.is_empty() {
        eprintln!(
            "stride: not submitting {}, which wrote to its run within the last minutes",
            busy.join(", ")
        );
    }
    let todo: Vec<usize> = states
        .iter()
        .enumerate()
        .filter(|(_, (_, state))| !matches!(state, CellState::Done | CellState::Running))
        .map(|(index, _)| index)
        .collect();
    if todo.is_empty() {
        eprintln!(
            "stride: every cell of {} is complete; compare with: stride report {}",
            out.display(),
            out.display()
        );
        return Ok(());
    }
    std::fs::create_dir_all(out.join("slurm"))
        .with_context(|| format!("cannot create {}", out.join("slurm").display()))?;
    let exe = std::env::current_exe().context("finding the stride executable")?;
    let script = job_script(&exe, &out, &todo, options);
    let script_path = out.join(SCRIPT_FILE);
    write_atomically(&script_path, script.as_bytes())?;
    if options.dry_run {
        eprintln!(
            "stride: wrote {} ({} tasks of {} cells); submit it with: sbatch {}",
            script_path.display(),
            todo.len(),
            states.len(),
            script_path.display()
        );
        return Ok(());
    }
    let output = Command::new("sbatch")
        .arg("--parsable")
        .arg(&script_path)
        .output()
        .map_err(|e| {
            bad_input(format!(
                "cannot run sbatch ({e}): is Slurm installed here? `--dry-run` writes the script only"
            ))
        })?;
    if !output.status.success() {
        return Err(anyhow::anyhow!(
            "sbatch refused {}: {}",
            script_path.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    // `--parsable` prints `id` or `id;cluster`.
    let job = stdout.trim().split(';').next().unwrap_or("").to_owned();
    write_atomically(&out.join(JOB_FILE), format!("{job}\n").as_bytes())?;
    eprintln!(
        "stride: submitted Slurm job {job}: {} tasks of {} cells; follow it with: stride ablate --status {}",
        todo.len(),
        states.len(),
        out.display()
    );
    Ok(())
}

/// The sbatch script: one array task per index in `tasks` (cells of the grid in `out`).
pub fn job_script(exe: &Path, out: &Path, tasks: &[usize], options: &SlurmOptions) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str("# One task per unfinished cell of grid.json; each starts or resumes its run.\n");
    s.push_str("#SBATCH --job-name=stride-ablate\n");
    s.push_str(&format!("#SBATCH --array={}\n", array_ranges(tasks)));
    s.push_str(&format!(
        "#SBATCH --cpus-per-task={}\n",
        options.cpus_per_task
    ));
    if let Some(time) = &options.time {
        s.push_str(&format!("#SBATCH --time={time}\n"));
    }
    if let Some(partition) = &options.partition {
        s.push_str(&format!("#SBATCH --partition={partition}\n"));
    }
    s.push_str(&format!(
        "#SBATCH --output={}/slurm/%A_%a.out\n",
        out.display()
    ));
    // A preempted or requeued task appends to its log and resumes from its checkpoint.
    s.push_str("#SBATCH --requeue\n#SBATCH --open-mode=append\n");
    s.push_str(&format!(
        "exec {} ablate --out {} --task-index \"$SLURM_ARRAY_TASK_ID\" --threads {}\n",
        shell_quote(&exe.to_string_lossy()),
        shell_quote(&out.to_string_lossy()),
        options.cpus_per_task
    ));
    s
}

/// `0-3,5,7-8`: Slurm's array syntax for sorted indices.
fn array_ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let start = indices[i];
        let mut end = start;
        while i + 1 < indices.len() && indices[i + 1] == end + 1 {
            i += 1;
            end += 1;
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

fn shell_quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// The queued and running tasks of the grid's last job, by array index; `None` when the grid
/// has no job or Slurm cannot be asked (then a cell's files tell).
pub fn task_states(out: &Path) -> Option<BTreeMap<usize, TaskState>> {
    let job = std::fs::read_to_string(out.join(JOB_FILE)).ok()?;
    let job = job.trim();
    if job.is_empty() {
        return None;
    }
    // One line per array task: its index and state (finished tasks are no longer listed).
    let output = Command::new("squeue")
        .args(["--noheader", "--array", "--jobs", job, "--format", "%K %T"])
        .output()
        .ok()?;
    if !output.status.success() {
        // squeue refuses a job id it has forgotten: nothing of it is queued.
        return Some(BTreeMap::new());
    }
    Some(parse_squeue(&String::from_utf8_lossy(&output.stdout)))
}

fn parse_squeue(text: &str) -> BTreeMap<usize, TaskState> {
    let mut states = BTreeMap::new();
    for line in text.lines() {
        let mut fields = line.split_whitespace();
        let (Some(index), Some(state)) = (fields.next(), fields.next()) else {
            continue;
        };
        let state = match state {
            "RUNNING" | "COMPLETING" | "CONFIGURING" | "SUSPENDED" | "STOPPED" => {
                TaskState::Running
            }
            "PENDING" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESIZING" => {
                TaskState::Queued
            }
            _ => continue,
        };
        // A pending array is one line with a range (`3-7%2` or `3,5`).
        for index in expand_indices(index) {
            states.insert(index, state);
        }
    }
    states
}

fn expand_indices(text: &str) -> Vec<usize> {
    let text = text.trim_start_matches('[').trim_end_matches(']');
    let text = text.split('%').next().unwrap_or("");
    let mut indices = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    indices.extend(a..=b);
                }
            }
            None => indices.extend(part.parse::<usize>().ok()),
        }
    }
    indices
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_join_runs_of_indices() {
        assert_eq!(array_ranges(&[0, 1, 2, 3, 5, 7, 8]), "0-3,5,7-8");
        assert_eq!(array_ranges(&[4]), "4");
    }

    #[test]
    fn squeue_lines_become_task_states() {
        let text = "3 RUNNING\n[5-7%2] PENDING\n9 COMPLETED\n\n10,12 PENDING\n";
        let states = parse_squeue(text);
        assert_eq!(states.get(&3), Some(&TaskState::Running));
        for i in [5, 6, 7, 10, 12] {
            assert_eq!(states.get(&i), Some(&TaskState::Queued), "task {i}");
        }
        assert_eq!(states.len(), 6, "{states:?}");
    }

    #[test]
    fn the_job_script_names_its_tasks_and_resources() {
        let options = SlurmOptions {
            partition: Some("cpu".into()),
            time: Some("02:00:00".into()),
            cpus_per_task: 2,
            dry_run: true,
        };
        let s = job_script(
            Path::new("/opt/stride"),
            Path::new("/grid it's"),
            &[0, 1, 4],
            &options,
        );
        for line in [
            "#SBATCH --array=0-1,4",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --time=02:00:00",
            "#SBATCH --partition=cpu",
            "#SBATCH --requeue",
            "exec '/opt/stride' ablate --out '/grid it'\\''s' --task-index \"$SLURM_ARRAY_TASK_ID\" --threads 2",
        ] {
            assert!(s.lines().any(|l| l == line), "{line} missing from:\n{s}");
        }
    }
}
