//! `stride ablate`: the grid of motions × schemes × seeds, each run a `stride train` child
//! process in `OUT/<motion>-<scheme>-<seed>`. Complete runs are skipped and stopped ones
//! resumed, so an interrupted ablation picks up where it was. A finished cell is then
//! evaluated ([`EVALUATIONS`]: `stride eval` from the clip's start and from random phases),
//! and a complete cell that lacks an evaluation gets it on the next `ablate`.
//!
//! `--set KEY=V1,V2,…` (repeatable) crosses the grid with the values of configuration keys
//! ([`crate::settings`]): a cell's folder then names its values (`run-full-0-beta_0.85`), and
//! its run is given `--set KEY=VALUE`.
//!
//! The grid is recorded in `OUT/grid.json`, so that `--status`, `report` and Slurm's array
//! tasks (`--slurm`, see [`crate::slurm`]) all know which cells it has. A cell whose run failed
//! leaves `OUT/<cell>.failed` with the reason, removed when the cell is tried again.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use anyhow::Context;
use balancer::Scheme;
use serde::{Deserialize, Serialize};

use crate::cli::AblateArgs;
use crate::error::bad_input;
use crate::output::write_atomically;
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, RunSummary, SUMMARY_FILE};
use crate::slurm;

/// The grid's record in its folder.
pub const GRID_FILE: &str = "grid.json";
/// A run that wrote its metrics or checkpoint this recently counts as running when no
/// scheduler can say (a log is written every few seconds at the default configuration).
const ACTIVE_WITHIN: Duration = Duration::from_secs(600);
/// The most cells a grid may have.
pub const MAX_CELLS: u64 = 10_000;

/// What the grid is: its cells and what every run is given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub motions: Vec<String>,
    pub schemes: Vec<String>,
    pub seeds: u64,
    /// An absolute path, so that array tasks started elsewhere find it.
    pub config: Option<PathBuf>,
    pub iterations: Option<u64>,
    pub samples: Option<u64>,
    /// Configuration keys swept across the grid (`--set`), crossed with each other.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub settings: Vec<Sweep>,
    /// Every cell trains steered (`--steer`) and gets the steered evaluation too.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub steer: bool,
    /// What every cell starts from (`train --init`): a path template ([`Cell::init`]),
    /// absolute, or `pretrained`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

/// The placeholders an `--init` template may hold, each replaced by the cell's value.
const INIT_PLACEHOLDERS: [&str; 3] = ["{motion}", "{scheme}", "{seed}"];

/// One `--set KEY=V1,V2,…`: a key and its values, each as TOML text.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    pub key: String,
    pub values: Vec<String>,
}

/// One cell of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub motion: String,
    pub scheme: String,
    pub seed: u64,
    /// The swept keys' values in this cell, in the grid's order.
    pub settings: Vec<Setting>,
}

/// A swept key's value in one cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub key: String,
    /// The value as TOML text, as the cell's run is given it.
    pub value: String,
    /// The key and value as the cell's folder name has them (`beta_0.85`).
    pub label: String,
}

impl Cell {
    /// The grid's `--init` template with this cell's motion, scheme and seed put in.
    pub fn init(&self, template: &str) -> String {
        template
            .replace("{motion}", &self.motion)
            .replace("{scheme}", &self.scheme)
            .replace("{seed}", &self.seed.to_string())
    }

    pub fn name(&self) -> String {
        let mut name = format!("{}-{}-{}", self.motion, self.scheme, self.seed);
        for setting in &self.settings {
            name.push('-');
            name.push_str(&setting.label);
        }
        name
    }
}

impl Grid {
    fn from_args(args: &AblateArgs) -> anyhow::Result<Grid> {
        let motions = split_list(&args.motions);
        // Cell folders are named after motions: a name, not a path.
        if let Some(bad) = motions.iter().find(|m| {
            !m.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        }) {
            return Err(bad_input(format!(
                "--motions: `{bad}` is not a motion name (letters, digits, `_` and `-`): the \
                 grid's folders are named after its motions. Put a clip of your own in a \
                 STRIDE_MOTION_PATH folder to use it by name; a dataset trains with `stride \
                 train --motion FILE.toml`"
            )));
        }
        let schemes = split_list(&args.schemes);
        for s in &schemes {
            s.parse::<Scheme>()
                .map_err(|e| bad_input(format!("--schemes: {e}")))?;
        }
        if motions.is_empty() || schemes.is_empty() || args.seeds == 0 || args.jobs == 0 {
            return Err(bad_input(
                "--motions, --schemes, --seeds and --jobs must each name at least one",
            ));
        }
        let config = match &args.config {
            Some(config) => {
                // Checked once here rather than failing in every child.
                crate::config::RunConfig::from_file(config)?;
                Some(
                    std::path::absolute(config)
                        .with_context(|| format!("cannot resolve the path {}", config.display()))?,
                )
            }
            None => None,
        };
        let mut settings: Vec<Sweep> = Vec::new();
        for text in &args.set {
            let (key, values) = crate::settings::parse_sweep(text)?;
            if settings.iter().any(|s| s.key == key) {
                return Err(bad_input(format!("--set {key} is given twice")));
            }
            settings.push(Sweep {
                key,
                values: values.iter().map(toml::Value::to_string).collect(),
            });
        }
        let grid = Grid {
            motions,
            schemes,
            seeds: args.seeds,
            config,
            iterations: args.iterations,
            samples: args.samples,
            settings,
            steer: args.steer,
            init: args.init.as_deref().map(init_template).transpose()?,
        };
        grid.check_size().map_err(bad_input)?;
        grid.check_settings()?;
        grid.check_init(args.out.as_deref())?;
        Ok(grid)
    }

    /// Every `--init` path a cell still to train in `out` starts from exists: checked before
    /// anything runs, so that a grid does not stop at its first cell whose imitation run is
    /// missing. A complete cell needs its path no more (it may have been cleaned away).
    fn check_init(&self, out: Option<&Path>) -> anyhow::Result<()> {
        let Some(template) = &self.init else {
            return Ok(());
        };
        if template == crate::pretrained::PRETRAINED {
            return Ok(());
        }
        let missing: Vec<String> = self
            .cells()
            .iter()
            .filter(|cell| {
                out.is_none_or(|out| {
                    !matches!(
                        RunSummary::read_if_complete(&out.join(cell.name())),
                        Ok(Some(_))
                    )
                })
            })
            .map(|cell| cell.init(template))
            .filter(|path| !Path::new(path).exists())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        match missing.as_slice() {
            [] => Ok(()),
            [first, rest @ ..] => Err(bad_input(format!(
                "--init {template}: {first} does not exist{}",
                if rest.is_empty() {
                    String::new()
                } else {
                    format!(" (nor {} other cells' paths)", rest.len())
                }
            ))),
        }
    }

    /// Every combination of the swept values applies to the grid's configuration and
    /// resolves a balancer for each scheme and motion, and no two cells share a folder:
    /// checked before anything runs.
    fn check_settings(&self) -> anyhow::Result<()> {
        if self.settings.is_empty() {
            return Ok(());
        }
        let base = match &self.config {
            Some(path) => crate::config::RunConfig::from_file(path)?,
            None => crate::config::RunConfig::default(),
        };
        let schemes: Vec<Scheme> = self.schemes.iter().filter_map(|s| s.parse().ok()).collect();
        for combination in self.combinations() {
            let assignments = combination
                .iter()
                .map(|s| crate::settings::Assignment::parse(&format!("{}={}", s.key, s.value)))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let config = crate::settings::apply(&base, &assignments)?;
            crate::settings::check_balancer(&config, &schemes, &self.motions).map_err(|e| {
                let given: Vec<String> = combination
                    .iter()
                    .map(|s| format!("{}={}", s.key, s.value))
                    .collect();
                bad_input(format!(
                    "--set {}: {}",
                    given.join(" "),
                    crate::error::said_once(&e)
                ))
            })?;
        }
        let mut names = std::collections::BTreeSet::new();
        for cell in self.cells() {
            if !names.insert(cell.name()) {
                return Err(bad_input(format!(
                    "--set: two cells would share the folder {}: give values that differ in \
                     their letters and digits",
                    cell.name()
                )));
            }
        }
        Ok(())
    }

    /// Every combination of the swept values, the last key's changing fastest; one empty
    /// combination without `--set`.
    fn combinations(&self) -> Vec<Vec<Setting>> {
        let labels: Vec<String> = self
            .settings
            .iter()
            .map(|sweep| {
                // A key by its last part (`beta`) unless another swept key ends the same way.
                let last = sweep.key.rsplit('.').next().unwrap_or(&sweep.key);
                let shared = self
                    .settings
                    .iter()
                    .filter(|other| other.key.rsplit('.').next() == Some(last))
                    .count()
                    > 1;
                if shared {
                    sweep.key.replace('.', "_")
                } else {
                    last.to_owned()
                }
            })
            .collect();
        let mut combinations = vec![Vec::new()];
        for (sweep, key_label) in self.settings.iter().zip(&labels) {
            let mut next = Vec::new();
            for done in &combinations {
                for value in &sweep.values {
                    let parsed = crate::settings::value_label(&crate::settings::parse_value(value));
                    let mut combination: Vec<Setting> = done.clone();
                    combination.push(Setting {
                        key: sweep.key.clone(),
                        value: value.clone(),
                        label: format!("{key_label}_{parsed}"),
                    });
                    next.push(combination);
                }
            }
            combinations = next;
        }
        combinations
    }

    /// The grid recorded in `out`, if any.
    pub fn read(out: &Path) -> anyhow::Result<Option<Grid>> {
        let path = out.join(GRID_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Grid::parse(&text, &path.display().to_string()).map(Some)
    }

    /// A grid record's text; errors start with `source`.
    pub fn parse(text: &str, source: &str) -> anyhow::Result<Grid> {
        let grid: Grid = serde_json::from_str(text)
            .map_err(|e| bad_input(format!("{source}: not a grid record: {e}")))?;
        // Cell names become folder names: a scheme must be one stride knows.
        for scheme in &grid.schemes {
            scheme
                .parse::<Scheme>()
                .map_err(|e| bad_input(format!("{source}: {e}")))?;
        }
        grid.check_size()
            .map_err(|e| bad_input(format!("{source}: {e}")))?;
        Ok(grid)
    }

    /// Refuses a grid of more than [`MAX_CELLS`] cells (before anything lists them).
    fn check_size(&self) -> Result<(), String> {
        let mut cells = (self.motions.len() as u64)
            .checked_mul(self.schemes.len() as u64)
            .and_then(|n| n.checked_mul(self.seeds));
        for sweep in &self.settings {
            cells = cells.and_then(|n| n.checked_mul(sweep.values.len() as u64));
        }
        match cells {
            Some(n) if n <= MAX_CELLS => Ok(()),
            _ => Err(format!(
                "{} motions × {} schemes × {} seeds{} is more than {MAX_CELLS} cells",
                self.motions.len(),
                self.schemes.len(),
                self.seeds,
                self.settings
                    .iter()
                    .map(|s| format!(" × {} values of {}", s.values.len(), s.key))
                    .collect::<String>()
            )),
        }
    }

    pub fn write(&self, out: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_string_pretty(self).context("serialising the grid")?;
        write_atomically(&out.join(GRID_FILE), format!("{json}\n").as_bytes())
    }

    /// Every cell, motion by motion, scheme by scheme, seed by seed, then setting by setting:
    /// the array task index of a cell is its place here.
    pub fn cells(&self) -> Vec<Cell> {
        let combinations = self.combinations();
        let mut cells = Vec::new();
        for motion in &self.motions {
            for scheme in &self.schemes {
                for seed in 0..self.seeds {
                    for settings in &combinations {
                        cells.push(Cell {
                            motion: motion.clone(),
                            scheme: scheme.clone(),
                            seed,
                            settings: settings.clone(),
                        });
                    }
                }
            }
        }
        cells
    }
}

/// Where a cell stands.
#[derive(Clone, Debug, PartialEq)]
pub enum CellState {
    Done,
    Running,
    /// Waiting in the scheduler's queue.
    Queued,
    /// Has a checkpoint and is not running: the next `ablate` resumes it.
    Stopped,
    Failed(String),
    NotStarted,
}

impl CellState {
    pub fn label(&self) -> &'static str {
        match self {
            CellState::Done => "done",
            CellState::Running => "running",
            CellState::Queued => "queued",
            CellState::Stopped => "stopped",
            CellState::Failed(_) => "failed",
            CellState::NotStarted => "not started",
        }
    }
}

/// The state of every cell of `grid` in `out`, asking Slurm about the grid's job when it has
/// one.
pub fn cell_states(out: &Path, grid: &Grid) -> anyhow::Result<Vec<(Cell, CellState)>> {
    let scheduler = slurm::task_states(out);
    grid.cells()
        .into_iter()
        .enumerate()
        .map(|(index, cell)| {
            let state = cell_state(out, &cell, scheduler.as_ref().and_then(|s| s.get(&index)))?;
            Ok((cell, state))
        })
        .collect()
}

fn cell_state(
    out: &Path,
    cell: &Cell,
    scheduled: Option<&slurm::TaskState>,
) -> anyhow::Result<CellState> {
    let dir = out.join(cell.name());
    if RunSummary::read_if_complete(&dir)?.is_some() {
        return Ok(CellState::Done);
    }
    match scheduled {
        Some(slurm::TaskState::Running) => return Ok(CellState::Running),
        Some(slurm::TaskState::Queued) => return Ok(CellState::Queued),
        None => {}
    }
    if crate::run_lock::is_held(&dir) {
        return Ok(CellState::Running);
    }
    if let Ok(reason) = std::fs::read_to_string(failure_marker(out, cell)) {
        return Ok(CellState::Failed(reason.trim().to_owned()));
    }
    let recently = |file: &str| {
        std::fs::metadata(dir.join(file))
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| SystemTime::now().duration_since(t).ok())
            .is_some_and(|age| age < ACTIVE_WITHIN)
    };
    let checkpointed = dir.join(CHECKPOINT_FILE).is_file();
    Ok(if recently(METRICS_FILE) || recently(CHECKPOINT_FILE) {
        CellState::Running
    } else if checkpointed {
        CellState::Stopped
    } else {
        CellState::NotStarted
    })
}

fn failure_marker(out: &Path, cell: &Cell) -> PathBuf {
    out.join(format!("{}.failed", cell.name()))
}

/// Runs (or with `--slurm` submits, or with `--status` describes) the ablation. `false` when
/// it was stopped before the end.
pub fn run(args: &AblateArgs) -> anyhow::Result<bool> {
    if let Some(dir) = &args.status {
        print_status(dir)?;
        return Ok(true);
    }
    let out = args
        .out
        .as_deref()
        .context("--out is required without --status")?;
    if let Some(index) = args.task_index {
        return run_task(out, index, args.threads);
    }
    let grid = Grid::from_args(args)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    if args.slurm {
        return slurm::submit(out, &grid, &args.slurm_options()).map(|()| true);
    }
    grid.write(out)?;
    run_locally(out, &grid, args)
}

fn run_locally(out: &Path, grid: &Grid, args: &AblateArgs) -> anyhow::Result<bool> {
    let mut queue = VecDeque::new();
    let mut skipped = 0;
    for cell in grid.cells() {
        if crate::run_lock::is_held(&out.join(cell.name())) {
            // Another process trains it (an earlier ablate, a Slurm task): it is left to that.
            eprintln!(
                "[{}] is being written by another process; left to it",
                cell.name()
            );
            skipped += 1;
            continue;
        }
        match plan(&out.join(cell.name()))? {
            Plan::Complete => {
                skipped += 1;
                if !grid.evaluated(&out.join(cell.name())) {
                    queue.push_back((cell, Plan::Complete));
                }
            }
            plan => queue.push_back((cell, plan)),
        }
    }
    let total = queue.len();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = args.threads.unwrap_or((cores / args.jobs).max(1));
    let to_evaluate = queue
        .iter()
        .filter(|(_, p)| matches!(p, Plan::Complete))
        .count();
    eprintln!(
        "stride: ablation in {}: {} runs to do, {skipped} already complete{}; {} at a time, {threads} thread(s) each",
        out.display(),
        total - to_evaluate,
        if to_evaluate > 0 {
            format!(" ({to_evaluate} of them to evaluate)")
        } else {
            String::new()
        },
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
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(total.max(1)) {
            let (queue, failed, stop) =
                (Arc::clone(&queue), Arc::clone(&failed), Arc::clone(&stop));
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
                    if let Err(e) = run_cell(out, grid, &cell, &plan, threads) {
                        eprintln!("[{}] failed: {}", cell.name(), crate::error::said_once(&e));
                        if let Ok(mut f) = failed.lock() {
                            f.push(cell.name());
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
        out.display(),
        out.display()
    );
    Ok(true)
}

/// One cell of the grid recorded in `out`, by its array index: what a Slurm array task runs.
fn run_task(out: &Path, index: usize, threads: Option<usize>) -> anyhow::Result<bool> {
    let grid = Grid::read(out)?.ok_or_else(|| {
        bad_input(format!(
            "{} has no {GRID_FILE}: run `stride ablate --slurm` to set up the grid",
            out.display()
        ))
    })?;
    let cells = grid.cells();
    let cell = cells.get(index).ok_or_else(|| {
        bad_input(format!(
            "--task-index {index}: the grid in {} has {} cells (0 to {})",
            out.display(),
            cells.len(),
            cells.len().saturating_sub(1)
        ))
    })?;
    // Slurm gives the task its CPUs; threads follow them unless set.
    let threads = threads
        .or_else(|| std::env::var("SLURM_CPUS_PER_TASK").ok()?.parse().ok())
        .unwrap_or(1);
    let plan = plan(&out.join(cell.name()))?;
    if matches!(plan, Plan::Complete) && grid.evaluated(&out.join(cell.name())) {
        eprintln!("[{}] already complete", cell.name());
        return Ok(true);
    }
    run_cell(out, &grid, cell, &plan, threads)
}

/// An `--init` template as the grid records it: `pretrained`, or a path made absolute (so
/// that array tasks started elsewhere find it) whose only `{…}` are [`INIT_PLACEHOLDERS`].
fn init_template(text: &str) -> anyhow::Result<String> {
    if text == crate::pretrained::PRETRAINED {
        return Ok(text.to_owned());
    }
    let mut rest = text.to_owned();
    for placeholder in INIT_PLACEHOLDERS {
        rest = rest.replace(placeholder, "");
    }
    if let Some(start) = rest.find('{') {
        let end = rest[start..]
            .find('}')
            .map_or(rest.len(), |e| start + e + 1);
        return Err(bad_input(format!(
            "--init {text}: `{}` is not a placeholder (the cell's {})",
            &rest[start..end],
            INIT_PLACEHOLDERS.join(", ")
        )));
    }
    let absolute =
        std::path::absolute(text).with_context(|| format!("cannot resolve the path {text}"))?;
    absolute
        .to_str()
        .map(str::to_owned)
        .ok_or_else(|| bad_input(format!("--init {text}: the path is not UTF-8")))
}

fn split_list(text: &str) -> Vec<String> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect()
}

/// What to do with a cell's folder.
enum Plan {
    /// Trained to its budget: at most its evaluations are left.
    Complete,
    Start,
    Resume,
}

/// Whether a cell's folder is done, resumable, or to be (re)started.
fn plan(dir: &Path) -> anyhow::Result<Plan> {
    if RunSummary::read_if_complete(dir)?.is_some() {
        return Ok(Plan::Complete);
    }
    if dir.join(CONFIG_FILE).is_file() && dir.join(CHECKPOINT_FILE).is_file() {
        return Ok(Plan::Resume);
    }
    if dir.is_dir() {
        // A run that stopped before its first checkpoint: only its own files are removed, and
        // only while no writer holds the folder (one that does is named, and nothing goes).
        let _lock = crate::run_lock::RunLock::acquire(dir)?;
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

/// Runs one cell as a child `stride train`, its output prefixed with the cell's name. `false`
/// when the child was stopped (Ctrl-C, or the scheduler's SIGTERM) with its checkpoint
/// written. A failure is recorded beside the cell's folder.
fn run_cell(
    out: &Path,
    grid: &Grid,
    cell: &Cell,
    plan: &Plan,
    threads: usize,
) -> anyhow::Result<bool> {
    let marker = failure_marker(out, cell);
    let _ = std::fs::remove_file(&marker);
    let result = run_child(out, grid, cell, plan, threads);
    if let Err(e) = &result {
        let _ = write_atomically(
            &marker,
            format!("{}\n", crate::error::said_once(e)).as_bytes(),
        );
    }
    result
}

/// The evaluations a finished cell gets: `eval.json` (the clip's start) and
/// `eval-random.json` (random phases), each `stride eval`'s arguments after the run folder.
pub const EVALUATIONS: [(&str, &[&str]); 2] = [
    ("eval.json", &[]),
    (
        "eval-random.json",
        &["--phase", "random", "--episodes", "20"],
    ),
];

/// A steered grid's cells also get `eval-steer.json`: 10 episodes of 20 s under the commands
/// of seed 0.
pub const STEERED_EVALUATION: (&str, &[&str]) = ("eval-steer.json", &["--steer"]);

impl Grid {
    /// The evaluations each of the grid's finished cells gets.
    pub fn evaluations(&self) -> Vec<(&'static str, &'static [&'static str])> {
        let mut all = EVALUATIONS.to_vec();
        if self.steer {
            all.push(STEERED_EVALUATION);
        }
        all
    }

    /// Whether the cell in `dir` has every one of the grid's evaluations.
    fn evaluated(&self, dir: &Path) -> bool {
        self.evaluations()
            .iter()
            .all(|(file, _)| dir.join(file).is_file())
    }
}

/// Trains the cell (unless it is complete), then evaluates it where it lacks an evaluation.
fn run_child(
    out: &Path,
    grid: &Grid,
    cell: &Cell,
    plan: &Plan,
    threads: usize,
) -> anyhow::Result<bool> {
    let dir = out.join(cell.name());
    if !matches!(plan, Plan::Complete) && !train_child(out, grid, cell, plan, threads)? {
        return Ok(false);
    }
    let exe = std::env::current_exe().context("finding the stride executable")?;
    for (file, args) in grid.evaluations() {
        if dir.join(file).is_file() {
            continue;
        }
        let mut command = Command::new(&exe);
        command
            .arg("eval")
            .arg(&dir)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let output = command.output().context("starting stride eval")?;
        if !output.status.success() {
            return Err(anyhow::anyhow!(
                "stride eval {}{} exited with {}: {}",
                dir.display(),
                args.iter().map(|a| format!(" {a}")).collect::<String>(),
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            ));
        }
        eprintln!("[{}] evaluated: {file}", cell.name());
    }
    Ok(true)
}

fn train_child(
    out: &Path,
    grid: &Grid,
    cell: &Cell,
    plan: &Plan,
    threads: usize,
) -> anyhow::Result<bool> {
    let dir = out.join(cell.name());
    let exe = std::env::current_exe().context("finding the stride executable")?;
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
                .args(["--motion", &cell.motion, "--scheme", &cell.scheme])
                .args(["--seed", &cell.seed.to_string()])
                .arg("--out")
                .arg(&dir);
            if let Some(config) = &grid.config {
                command.arg("--config").arg(config);
            }
            for setting in &cell.settings {
                command
                    .arg("--set")
                    .arg(format!("{}={}", setting.key, setting.value));
            }
            if grid.steer {
                command.arg("--steer");
            }
            if let Some(template) = &grid.init {
                command.arg("--init").arg(cell.init(template));
            }
        }
    }
    if let Some(n) = grid.iterations {
        command.args(["--iterations", &n.to_string()]);
    }
    if let Some(n) = grid.samples {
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
            // A closed stdout must not stop the run: its lines are then dropped.
            let _ = writeln!(std::io::stdout().lock(), "[{name}] {line}");
        }
    }
    let _ = relay.join();
    let status = child.wait().context("waiting for stride train")?;
    match status.code() {
        Some(0) => Ok(true),
        Some(code) if code == i32::from(crate::train::INTERRUPTED_EXIT) => Ok(false),
        _ => Err(anyhow::anyhow!("stride train exited with {status}")),
    }
}

/// `--status DIR`: how many cells are in each state, and which are not done.
fn print_status(dir: &Path) -> anyhow::Result<()> {
    let grid = Grid::read(dir)?.ok_or_else(|| {
        bad_input(format!(
            "{} holds no {GRID_FILE}: not a folder `stride ablate --out` made",
            dir.display()
        ))
    })?;
    let states = cell_states(dir, &grid)?;
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for (_, state) in &states {
        *counts.entry(state.label()).or_default() += 1;
    }
    let order = [
        "done",
        "running",
        "queued",
        "stopped",
        "failed",
        "not started",
    ];
    let summary: Vec<String> = order
        .iter()
        .filter_map(|label| counts.get(label).map(|n| format!("{n} {label}")))
        .collect();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{}: {} cells: {}",
        dir.display(),
        states.len(),
        summary.join(", ")
    );
    for (cell, state) in &states {
        match state {
            CellState::Done => {}
            CellState::Failed(reason) => {
                let _ = writeln!(text, "  {}  failed: {reason}", cell.name());
            }
            other => {
                let _ = writeln!(text, "  {}  {}", cell.name(), other.label());
            }
        }
    }
    crate::output::print(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_whose_folder_a_writer_holds_is_running_and_left_alone() {
        let out = std::env::temp_dir().join(format!("stride-ablate-lock-{}", std::process::id()));
        let cell = Cell {
            motion: "walk".into(),
            scheme: "full".into(),
            seed: 0,
            settings: Vec::new(),
        };
        let dir = out.join(cell.name());
        std::fs::create_dir_all(&dir).unwrap();
        // A run that has not reached its first checkpoint, written by another process.
        std::fs::write(dir.join(CONFIG_FILE), "[run]\n").unwrap();
        let lock = crate::run_lock::RunLock::acquire(&dir).unwrap();
        assert_eq!(cell_state(&out, &cell, None).unwrap(), CellState::Running);
        let err = plan(&dir).err().expect("refused").to_string();
        assert!(err.contains("is being written by another stride"), "{err}");
        assert!(dir.join(CONFIG_FILE).is_file(), "the writer's files stay");
        drop(lock);
        assert!(matches!(plan(&dir).unwrap(), Plan::Start));
        assert!(!dir.join(CONFIG_FILE).exists());
        std::fs::remove_dir_all(out).unwrap();
    }

    #[test]
    fn an_init_template_takes_the_cells_values_and_names_an_unknown_placeholder() {
        let cell = Cell {
            motion: "run".into(),
            scheme: "auto".into(),
            seed: 2,
            settings: Vec::new(),
        };
        let template = init_template("runs/{motion}-{scheme}-{seed}/x{seed}").unwrap();
        assert!(Path::new(&template).is_absolute(), "{template}");
        let path = cell.init(&template);
        assert!(path.ends_with("runs/run-auto-2/x2"), "{path}");
        assert_eq!(init_template("pretrained").unwrap(), "pretrained");
        let err = init_template("runs/{motion}-{cell}")
            .unwrap_err()
            .to_string();
        assert!(err.contains("`{cell}` is not a placeholder"), "{err}");
        let err = init_template("runs/{motion}-{seed")
            .unwrap_err()
            .to_string();
        assert!(err.contains("`{seed` is not a placeholder"), "{err}");
    }

    #[test]
    fn fuzz_grid_records_never_panic_and_name_the_file() {
        let grid: &[u8] = br#"{"motions": ["walk", "run"], "schemes": ["fixed", "auto"], "seeds": 3, "config": "/tmp/c.toml", "iterations": null, "samples": 3000000}"#;
        crate::fuzz::survive("grid", 7, &[grid], &[], |bytes| {
            match Grid::parse(&String::from_utf8_lossy(bytes), "fuzz.json") {
                // A huge grid is a record, not an allocation: cells are listed only on use.
                Ok(g) => {
                    assert!(g.schemes.iter().all(|s| s.parse::<Scheme>().is_ok()));
                    assert!(g.cells().len() as u64 <= MAX_CELLS);
                }
                Err(e) => assert!(e.to_string().starts_with("fuzz.json: "), "{e}"),
            }
        });
    }
}
