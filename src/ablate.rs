//! `stride ablate`: the grid of motions × schemes × seeds, each run a `stride train` child
//! process in `OUT/<motion>-<scheme>-<seed>`. Complete runs are skipped and stopped ones
//! resumed, so an interrupted ablation picks up where it was.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use balancer::Scheme;

use crate::cli::AblateArgs;
use crate::error::bad_input;
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, RunSummary, SUMMARY_FILE};

/// One cell of the grid.
#[derive(Clone, Debug)]
struct Cell {
    motion: String,
    scheme: Scheme,
    seed: u64,
}

impl Cell {
    fn name(&self) -> String {
        format!("{}-{}-{}", self.motion, self.scheme, self.seed)
    }
}

/// What to do with a cell's folder.
enum Plan {
    Skip,
    Start,
    Resume,
}

pub fn run(args: &AblateArgs) -> anyhow::Result<bool> {
    let motions: Vec<String> = split_list(&args.motions);
    let schemes = split_list(&args.schemes)
        .iter()
        .map(|s| {
            s.parse::<Scheme>()
                .map_err(|e| bad_input(format!("--schemes: {e}")))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if motions.is_empty() || schemes.is_empty() || args.seeds == 0 || args.jobs == 0 {
        return Err(bad_input(
            "--motions, --schemes, --seeds and --jobs must each name at least one",
        ));
    }
    if let Some(config) = &args.config {
        // Checked once here rather than failing in every child.
        crate::config::RunConfig::from_file(config)?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut cells = Vec::new();
    for motion in &motions {
        for &scheme in &schemes {
            for seed in 0..args.seeds {
                cells.push(Cell {
                    motion: motion.clone(),
                    scheme,
                    seed,
                });
            }
        }
    }
    let mut queue = VecDeque::new();
    let mut skipped = 0;
    for cell in cells {
        let dir = args.out.join(cell.name());
        match plan(&dir)? {
            Plan::Skip => skipped += 1,
            plan => queue.push_back((cell, plan)),
        }
    }
    let total = queue.len();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = args.threads.unwrap_or((cores / args.jobs).max(1));
    eprintln!(
        "stride: ablation in {}: {} runs to do, {skipped} already complete; {} at a time, {threads} thread(s) each",
        args.out.display(),
        total,
        args.jobs
    );

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // Children get the same Ctrl-C and checkpoint themselves; here no new run starts.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let queue = Arc::new(Mutex::new(queue));
    let failed = Arc::new(Mutex::new(Vec::new()));
    let exe = std::env::current_exe().context("finding the stride executable")?;
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(total.max(1)) {
            let (queue, failed, stop, exe) = (
                Arc::clone(&queue),
                Arc::clone(&failed),
                Arc::clone(&stop),
                &exe,
            );
            scope.spawn(move || {
                loop {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    let Some((cell, plan)) =
                        queue.lock().map(|mut q| q.pop_front()).unwrap_or(None)
                    else {
                        break;
                    };
                    let name = cell.name();
                    if let Err(e) = run_cell(exe, args, &cell, &plan, threads) {
                        eprintln!("[{name}] failed: {e:#}");
                        if let Ok(mut f) = failed.lock() {
                            f.push(name);
                        }
                    }
                }
            });
        }
    });
    let failed = failed.lock().map(|f| f.clone()).unwrap_or_default();
    if stop.load(Ordering::SeqCst) {
        eprintln!("stride: ablation stopped; run the same command again to continue it");
        return Ok(false);
    }
    if !failed.is_empty() {
        return Err(anyhow::anyhow!(
            "{} of {total} runs failed: {}",
            failed.len(),
            failed.join(", ")
        ));
    }
    eprintln!(
        "stride: ablation complete in {}; compare with: stride report {}",
        args.out.display(),
        args.out.display()
    );
    Ok(true)
}

fn split_list(text: &str) -> Vec<String> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect()
}

/// Whether a cell's folder is done, resumable, or to be (re)started.
fn plan(dir: &Path) -> anyhow::Result<Plan> {
    if RunSummary::read_if_complete(dir)?.is_some() {
        return Ok(Plan::Skip);
    }
    if dir.join(CONFIG_FILE).is_file() && dir.join(CHECKPOINT_FILE).is_file() {
        return Ok(Plan::Resume);
    }
    if dir.is_dir() {
        // A run that stopped before its first checkpoint: only its own files are removed.
        for file in [CONFIG_FILE, METRICS_FILE, SUMMARY_FILE] {
            let path = dir.join(file);
            if path.is_file() {
                std::fs::remove_file(&path)
                    .with_context(|| format!("cannot remove {}", path.display()))?;
            }
        }
    }
    Ok(Plan::Start)
}

/// Runs one cell as a child `stride train`, its output prefixed with the cell's name.
fn run_cell(
    exe: &PathBuf,
    args: &AblateArgs,
    cell: &Cell,
    plan: &Plan,
    threads: usize,
) -> anyhow::Result<()> {
    let dir = args.out.join(cell.name());
    let mut command = Command::new(exe);
    command
        .arg("train")
        .arg("--quiet")
        .arg("--threads")
        .arg(threads.to_string());
    match plan {
        Plan::Resume => {
            command.arg("--resume").arg(&dir);
        }
        _ => {
            command
                .args(["--motion", &cell.motion, "--scheme", cell.scheme.name()])
                .args(["--seed", &cell.seed.to_string()])
                .arg("--out")
                .arg(&dir);
            if let Some(config) = &args.config {
                command.arg("--config").arg(config);
            }
        }
    }
    if let Some(n) = args.iterations {
        command.args(["--iterations", &n.to_string()]);
    }
    if let Some(n) = args.samples {
        command.args(["--samples", &n.to_string()]);
    }
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting stride train")?;
    let name = cell.name();
    let stderr = child.stderr.take();
    let relay = std::thread::spawn({
        let name = name.clone();
        move || {
            if let Some(stderr) = stderr {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    eprintln!("[{name}] {}", line.trim_start_matches("stride: "));
                }
            }
        }
    });
    if let Some(stdout) = child.stdout.take() {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("[{name}] {line}");
        }
    }
    let _ = relay.join();
    let status = child.wait().context("waiting for stride train")?;
    match status.code() {
        Some(0) => Ok(()),
        Some(code) if code == i32::from(crate::train::INTERRUPTED_EXIT) => Ok(()),
        _ => Err(anyhow::anyhow!("stride train exited with {status}")),
    }
}
