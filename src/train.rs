//! `stride train`: one training run, from its configuration to a complete run directory —
//! `config.toml`, `metrics.csv`, `checkpoint.ckpt` and `summary.json`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use amp::tensorboard::EventLog;
use amp::{Budget, HumanoidTask, IterationMetrics, Trainer};
use anyhow::Context;
use balancer::{Bounds, Scheme};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;

use crate::best::Keeper;
use crate::cli::TrainArgs;
use crate::config::{OTHER_MOTION_BOUNDS, RunConfig};
use crate::error::bad_input;
use crate::motion::resolve_motions;
use crate::output::{self, write_atomically};
use crate::plot;
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, RunSummary, TENSORBOARD_DIR};
use crate::run_lock::{self, RunLock};

/// Set by Ctrl-C: the run stops after the current iteration and writes a checkpoint.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The exit code of a run stopped by Ctrl-C (128 + SIGINT, as shells report it).
pub const INTERRUPTED_EXIT: u8 = 130;

/// What a finished `stride train` reports to its caller.
pub enum Outcome {
    Complete,
    Interrupted,
}

pub fn run(args: &TrainArgs) -> anyhow::Result<Outcome> {
    match &args.resume {
        Some(dir) => resume(dir, args),
        None => start(args),
    }
}

/// A new run's configuration before its motion is read.
struct Configured {
    config: RunConfig,
    /// The scheme was chosen (by a flag, a key or the file) rather than left at its default.
    scheme_chosen: bool,
    /// So was the budget; if not, the motion's clips choose it ([`crate::config::default_budget`]).
    budget_chosen: bool,
}

/// The configuration of a new run: defaults, then `--config`, then `--set`, then flags.
fn configure(args: &TrainArgs) -> anyhow::Result<Configured> {
    let (config, file_sets_scheme, file_sets_budget) = match &args.config {
        Some(path) => (
            RunConfig::from_file(path)?,
            RunConfig::file_sets(path, "run", "scheme")?,
            RunConfig::file_sets(path, "train", "budget")?,
        ),
        None => (RunConfig::default(), false, false),
    };
    let assignments = crate::settings::parse_all(&args.set)?;
    let mut config = crate::settings::apply(&config, &assignments)?;
    let sets = |key: &str| assignments.iter().any(|a| a.key == key);
    let flag_budget = args.budget()?;
    let budget_chosen = file_sets_budget || sets("train.budget") || flag_budget.is_some();
    let scheme_chosen = file_sets_scheme || sets("run.scheme") || args.scheme.is_some();
    if let Some(motion) = &args.motion {
        config.run.motion = motion.clone();
    }
    // A clip or dataset file is recorded by its absolute path, so that `--resume`, `eval` and
    // Slurm's tasks find it from any working directory.
    if Path::new(&config.run.motion).is_file()
        && let Ok(absolute) = std::path::absolute(&config.run.motion)
    {
        config.run.motion = absolute.display().to_string();
    }
    if let Some(scheme) = args.scheme {
        config.run.scheme = scheme;
    }
    if let Some(seed) = args.seed {
        config.run.seed = seed;
    }
    if let Some(threads) = args.threads {
        config.run.threads = threads;
    }
    if args.no_tensorboard {
        config.run.tensorboard = false;
    }
    if args.steer {
        config.steer.enabled = true;
    }
    if let Some(budget) = flag_budget {
        config.train.budget = budget;
    }
    config.balancer = config.balancer.then(args.overrides);
    Ok(Configured {
        config,
        scheme_chosen,
        budget_chosen,
    })
}

fn start(args: &TrainArgs) -> anyhow::Result<Outcome> {
    let Configured {
        mut config,
        scheme_chosen,
        budget_chosen,
    } = configure(args)?;
    let motion = resolve_motions(&config.run.motion)?;
    if !budget_chosen {
        let set = &motion.set;
        let root = crate::config::RootExcursion::of((0..set.len()).map(|i| &**set.clip(i)));
        config.train.budget = crate::config::default_budget(&motion.name, root);
        if let Some(acrobatics) = root.acrobatics() {
            eprintln!(
                "stride: `{}` {acrobatics}: training for {}, as for every clip that turns its \
                 root over or round (--samples sets another budget)",
                motion.name,
                describe(config.train.budget)
            );
        }
    }
    if let (Some(bounds), None) = (motion.bounds, config.balancer.bounds) {
        // Written to config.toml with the rest, so a resumed run keeps them.
        config.balancer.bounds = Some(bounds);
        eprintln!("stride: α's bounds {bounds} from {}", config.run.motion);
    }
    if !scheme_chosen
        && config.balancer.bounds.is_none()
        && Bounds::for_motion(&motion.name).is_none()
    {
        // Bounds tuned for walk, jog and run say nothing of another clip: let it find its own.
        config.run.scheme = Scheme::Auto;
        eprintln!(
            "stride: motion `{}` has no tuned bounds; scheme auto chooses α's bounds from the \
             run's first 10 % (--scheme full --bounds MIN,MAX fixes them instead)",
            motion.name
        );
    }
    let dir = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-{}-{}-{}",
            motion.name,
            config.run.scheme,
            config.run.seed,
            utc_stamp()
        ))
    });
    // Read before anything is written: a run that cannot start from it leaves nothing behind.
    let init = args
        .init
        .as_deref()
        .map(|path| InitFrom::read(path, &motion.name, &config))
        .transpose()?;
    prepare_new_dir(&dir)?;
    // Held until training ends: a second writer of this folder is refused.
    let _lock = RunLock::acquire(&dir)?;
    if dir.join(CONFIG_FILE).is_file() {
        // Another writer started and finished a run here while this one checked the folder.
        return Err(already_a_run(&dir));
    }
    let setup = Setup::new(config, motion.name.clone(), motion.set, args.quiet)?;
    let mut trainer = setup.new_trainer()?;
    if let Some(init) = &init {
        init.warm_start(&mut trainer)?;
    }
    write_atomically(&dir.join(CONFIG_FILE), setup.config.to_toml().as_bytes())?;
    eprintln!(
        "stride: training {} ({}) with scheme {} for {}, seed {}, into {}",
        motion.name,
        motion.origin,
        setup.config.run.scheme,
        describe(setup.config.train.budget),
        setup.config.run.seed,
        dir.display()
    );
    let events = setup
        .config
        .run
        .tensorboard
        .then(|| EventLog::create(&dir.join(TENSORBOARD_DIR), &setup.config.to_toml()))
        .transpose()?;
    let metrics = MetricsLog::create(&dir.join(METRICS_FILE), events)?;
    let keeper = Keeper::new(setup.config.run.evaluate_every, &dir, Vec::new(), None, 0);
    setup.train(trainer, &dir, metrics, keeper)
}

/// What `--init` starts a run from.
enum InitFrom {
    /// Another run's checkpoint: every network and normaliser.
    Run(Box<crate::eval::Loaded>),
    /// An exported policy: its network and normaliser, and the value function's if exported.
    Exported {
        policy: amp::ExportedNetwork,
        value: Option<amp::ExportedNetwork>,
        samples: u64,
        name: String,
    },
}

impl InitFrom {
    /// `path`: a run directory or checkpoint, an exported `.onnx` file, or `pretrained` (the
    /// policy shipped for `motion`). An exported policy must act as `config` does (the same
    /// action offset and torque limit), or its actions would mean something else here.
    fn read(path: &Path, motion: &str, config: &RunConfig) -> anyhow::Result<InitFrom> {
        let exported = if path == Path::new(crate::pretrained::PRETRAINED) {
            crate::pretrained::load(motion)
                .map_err(|e| bad_input(format!("--init {}: {e:#}", path.display())))?
                .0
        } else if path.extension().is_some_and(|e| e == "onnx") {
            crate::export::ExportedPolicy::load(path)?
        } else {
            return Ok(InitFrom::Run(Box::new(crate::eval::load_networks(path)?)));
        };
        let contract = &exported.contract;
        let action = &contract.action;
        let refuse = |what: &str, theirs: serde_json::Value, ours: serde_json::Value| {
            // As the configuration file spells them.
            let word = |v: &serde_json::Value| v.as_str().unwrap_or_default().to_owned();
            bad_input(format!(
                "--init {}: the policy was trained with {what} = {}, this run has {}; its \
                 actions would mean something else here",
                path.display(),
                word(&theirs),
                word(&ours)
            ))
        };
        if action.offset != config.env.action_offset {
            let (theirs, ours) = (json!(action.offset), json!(config.env.action_offset));
            return Err(refuse("env.action_offset", theirs, ours));
        }
        if action.torque_limit != config.env.torque_limit {
            let (theirs, ours) = (json!(action.torque_limit), json!(config.env.torque_limit));
            return Err(refuse("env.torque_limit", theirs, ours));
        }
        let (policy, value) = exported.networks()?;
        Ok(InitFrom::Exported {
            policy,
            value,
            samples: contract.samples,
            name: path.display().to_string(),
        })
    }

    /// Puts the networks into `trainer` and says so.
    fn warm_start(&self, trainer: &mut Trainer<HumanoidTask>) -> anyhow::Result<()> {
        let (name, result, what) = match self {
            InitFrom::Run(loaded) => (
                loaded.checkpoint.display().to_string(),
                trainer.warm_start(&loaded.trainer),
                format!("iteration {}", loaded.trainer.iterations_done()),
            ),
            InitFrom::Exported {
                policy,
                value,
                samples,
                name,
            } => (
                name.clone(),
                trainer.warm_start_exported(policy, value.as_ref(), *samples),
                format!(
                    "an exported policy of {samples} samples; {} start fresh",
                    if value.is_some() {
                        "its value function too, the discriminator and the optimisers"
                    } else {
                        "the value function, the discriminator and the optimisers"
                    }
                ),
            ),
        };
        result.map_err(|e| {
            bad_input(format!(
                "--init {name}: its networks do not fit this run: {e}"
            ))
        })?;
        eprintln!("stride: starting from the networks of {name} ({what})");
        Ok(())
    }
}

fn resume(dir: &Path, args: &TrainArgs) -> anyhow::Result<Outcome> {
    for (given, flag) in [
        (args.config.is_some(), "--config"),
        (args.motion.is_some(), "--motion"),
        (args.scheme.is_some(), "--scheme"),
        (args.seed.is_some(), "--seed"),
        (args.out.is_some(), "--out"),
        (args.overrides != Default::default(), "the balancing flags"),
        (args.steer, "--steer"),
        (args.init.is_some(), "--init"),
    ] {
        if given {
            return Err(bad_input(format!(
                "--resume continues {} as it was configured; {flag} cannot change it",
                dir.display()
            )));
        }
    }
    let config_path = dir.join(CONFIG_FILE);
    let checkpoint = dir.join(CHECKPOINT_FILE);
    if !config_path.is_file() || !checkpoint.is_file() {
        return Err(bad_input(format!(
            "{} is not a stride run to resume (it needs {CONFIG_FILE} and {CHECKPOINT_FILE})",
            dir.display()
        )));
    }
    // Held until training ends; taken before anything is read, so that what is read is no
    // other writer's half-done work.
    let _lock = RunLock::acquire(dir)?;
    remove_stray_temporaries(dir)?;
    let mut config = RunConfig::from_run_file(&config_path)?;
    if let Some(threads) = args.threads {
        config.run.threads = threads;
    }
    let assignments = crate::settings::parse_all(&args.set)?;
    if let Some(other) = assignments
        .iter()
        .find(|a| !RESUMABLE_KEYS.contains(&a.key.as_str()))
    {
        return Err(bad_input(format!(
            "--resume continues {} as it was configured; --set {} cannot change it (a resumed \
             run can take new learning rates only: {})",
            dir.display(),
            other.key,
            RESUMABLE_KEYS.join(", ")
        )));
    }
    let rates_changed = !assignments.is_empty();
    let config = crate::settings::apply(&config, &assignments)?;
    let motion = resolve_motions(&config.run.motion)?;
    let setup = Setup::new(config, motion.name.clone(), motion.set, args.quiet)?;
    let mut trainer = Trainer::load_checkpoint(&checkpoint, setup.task(false)?)
        .map_err(|e| bad_input(e.to_string()))?;
    if rates_changed {
        let train = &setup.config.train;
        trainer
            .set_learning_rates(train.actor_lr, train.critic_lr, train.disc_lr)
            .map_err(|e| bad_input(format!("--set: {e}")))?;
        // The run's record says what it trains with from here on.
        let mut updated = setup.config.clone();
        updated.train.budget = trainer.config().budget;
        write_atomically(&config_path, updated.to_toml().as_bytes())?;
    }
    if let Some(budget) = args.budget()? {
        trainer
            .set_budget(budget)
            .map_err(|e| bad_input(format!("--iterations/--samples: {e}")))?;
        let mut updated = setup.config.clone();
        updated.train.budget = budget;
        write_atomically(&config_path, updated.to_toml().as_bytes())?;
    }
    let done = trainer.iterations_done();
    // A logging choice, not the run's learning: --no-tensorboard may turn it off on a resume.
    let events = (setup.config.run.tensorboard && !args.no_tensorboard)
        .then(|| {
            // As recorded, a new budget or learning rates included.
            let config = std::fs::read_to_string(&config_path)
                .with_context(|| format!("cannot read {}", config_path.display()))?;
            let samples = trainer.samples_done();
            Ok::<_, anyhow::Error>(EventLog::resume(
                &dir.join(TENSORBOARD_DIR),
                samples,
                &config,
            )?)
        })
        .transpose()?;
    let metrics = MetricsLog::truncate(&dir.join(METRICS_FILE), done, events)?;
    let earlier = RunSummary::read(&dir.join(crate::run_dir::SUMMARY_FILE)).ok();
    let keeper = Keeper::new(
        setup.config.run.evaluate_every,
        dir,
        earlier
            .as_ref()
            .map_or_else(Vec::new, |old| old.evaluations.clone()),
        earlier.as_ref().and_then(|old| old.best.clone()),
        done,
    );
    if trainer.is_done() {
        eprintln!(
            "stride: {} is complete ({done} iterations); pass --iterations or --samples to train further",
            dir.display()
        );
        let mut summary = summary_of(&setup, &trainer, &keeper, metrics.last.clone(), true);
        // The run is as it was: its check stands.
        summary.final_check = earlier.and_then(|old| old.final_check);
        summary.write(dir)?;
        return Ok(Outcome::Complete);
    }
    eprintln!(
        "stride: resuming {} at iteration {done} ({})",
        dir.display(),
        describe(trainer.config().budget)
    );
    setup.train(trainer, dir, metrics, keeper)
}

/// Redraws the run's curves.png: a picture, so a failure is reported and training goes on.
fn redraw_curves(dir: &Path) {
    if let Err(e) = plot::draw(&[dir.to_owned()], &dir.join(plot::CURVES_FILE)) {
        eprintln!(
            "stride: could not draw the curves: {}",
            crate::error::said_once(&e)
        );
    }
}

/// Removes the temporary files (`.NAME.tmp-PID`) that a process killed mid-write left in a
/// run directory. A live process's own are left alone where the system says which processes
/// live (`/proc`); its files are the run's, and two processes on one run are not supported.
fn remove_stray_temporaries(dir: &Path) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list the run directory {}", dir.display()))?;
    let proc = Path::new("/proc");
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = output::temporary_owner(&name) else {
            continue;
        };
        let alive =
            pid == std::process::id() || (proc.is_dir() && proc.join(pid.to_string()).exists());
        if !alive {
            std::fs::remove_file(entry.path()).with_context(|| {
                format!(
                    "cannot remove the stray temporary file {}",
                    entry.path().display()
                )
            })?;
            eprintln!(
                "stride: removed {} (left by an interrupted write)",
                entry.path().display()
            );
        }
    }
    Ok(())
}

/// Runs `work` on a thread of rayon's global pool (`rayon::scope` runs its body on a worker of
/// the pool, unlike `rayon::in_place_scope`). burn's kernels and the environments' steps then
/// start on the pool instead of being handed to it, and back, from this thread every time: one
/// training thread saves two wake-ups per environment step and per kernel.
pub fn on_global_pool<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| work())
}

/// `motions` with each clip's flights made physical (`env.flight = "physical"`), saying what
/// changed.
fn physical_flights(humanoid: &sim::Humanoid, motions: &sim::MotionSet) -> sim::MotionSet {
    motions.map_clips(|name, clip| {
        let (kept, flights) =
            sim::flight::physical_flight(humanoid, clip, sim::flight::FLIGHT_HEIGHT);
        for f in &flights {
            eprintln!(
                "stride: `{name}` flies over {:.2}–{:.2} s; the reference keeps {:.1} kg·m²/s of \
                 angular momentum there (the clip's {:.1} at take-off, up to {:.2}× that in the \
                 air), its root up to {:.0}° from the clip's",
                f.start,
                f.end,
                f.momentum,
                f.momentum_at_take_off,
                f.largest_momentum_ratio,
                f.largest_difference.to_degrees()
            );
        }
        kept
    })
}

/// The bits every run needs, resolved once.
pub struct Setup {
    pub config: RunConfig,
    pub motion: String,
    pub motions: Arc<sim::MotionSet>,
    pub humanoid: Arc<sim::Humanoid>,
    quiet: bool,
}

impl Setup {
    pub fn new(
        mut config: RunConfig,
        motion: String,
        motions: sim::MotionSet,
        quiet: bool,
    ) -> anyhow::Result<Setup> {
        if config.balancer.bounds.is_none()
            && config.run.scheme.uses_motion_bounds()
            && Bounds::for_motion(&motion).is_none()
        {
            // Written to config.toml with the rest, so a resumed run keeps them.
            config.balancer.bounds = Some(OTHER_MOTION_BOUNDS);
            eprintln!(
                "stride: motion `{motion}` has no tuned bounds; α stays in {OTHER_MOTION_BOUNDS} \
                 (set balancer.bounds or --bounds to change them)"
            );
        }
        let balancer = config
            .balancer
            .resolve(config.run.scheme, Some(&motion), false)?;
        config.train.scheme = config.run.scheme;
        config.train.motion = motion.clone();
        config.train.balancer = Some(balancer);
        let threads = match config.run.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        config.run.threads = threads;
        // burn's kernels run on rayon's global pool; it can be sized once per process.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global();
        let humanoid = sim::Humanoid::new().context("loading the humanoid model")?;
        let humanoid = Arc::new(humanoid.with_joint_limits(config.env.joint_limits));
        let motions = match config.env.flight {
            sim::flight::ReferenceFlight::Clip => motions,
            sim::flight::ReferenceFlight::Physical => physical_flights(&humanoid, &motions),
        };
        Ok(Setup {
            config,
            motion,
            motions: Arc::new(motions),
            humanoid,
            quiet,
        })
    }

    /// This setup with the reference's flights as `flight` says (`eval --flight`).
    pub fn with_flight(&self, flight: sim::flight::ReferenceFlight) -> anyhow::Result<Setup> {
        let mut config = self.config.clone();
        config.env.flight = flight;
        let motion = resolve_motions(&config.run.motion)?;
        Setup::new(config, self.motion.clone(), motion.set, self.quiet)
    }

    /// The environments of this run (evaluation: episodes from the clip's start).
    pub fn task(&self, evaluation: bool) -> anyhow::Result<HumanoidTask> {
        self.task_of(evaluation, self.config.run.num_envs)
    }

    /// `num_envs` environments of this run's clips.
    pub fn task_of(&self, evaluation: bool, num_envs: usize) -> anyhow::Result<HumanoidTask> {
        let config = sim::env::VecEnvConfig {
            env: self.config.env_config(evaluation),
            num_envs,
            seed: self.config.run.seed,
            // The global pool, sized to the run's threads in `Setup::new`: stepping on the
            // pool the trainer's kernels use saves two thread hand-offs per step.
            threads: 0,
        };
        HumanoidTask::with_motions(
            Arc::clone(&self.humanoid),
            Arc::clone(&self.motions),
            config,
        )
        .map_err(|e| bad_input(format!("env: {e}")))
    }

    pub fn new_trainer(&self) -> anyhow::Result<Trainer<HumanoidTask>> {
        Trainer::new(
            self.config.train.clone(),
            self.task(false)?,
            self.config.run.seed,
        )
        .map_err(|e| bad_input(e.to_string()))
    }

    /// Trains to the budget or to Ctrl-C, logging and checkpointing on the way.
    fn train(
        &self,
        mut trainer: Trainer<HumanoidTask>,
        dir: &Path,
        mut metrics: MetricsLog,
        mut keeper: Keeper,
    ) -> anyhow::Result<Outcome> {
        let _ = ctrlc::set_handler(|| {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                // A second Ctrl-C: stop now.
                std::process::exit(i32::from(INTERRUPTED_EXIT));
            }
            eprintln!("\nstride: stopping after this iteration (Ctrl-C again to abort)");
        });
        write_summary(self, &trainer, &keeper, dir, metrics.last.clone(), false)?;
        let progress = Progress::new(&trainer, self.quiet);
        let checkpoint = dir.join(CHECKPOINT_FILE);
        let mut failure = None;
        let started = Instant::now();
        let mut bounds_chosen = trainer.balancer().bounds_chosen();
        let mut writer = CheckpointWriter::default();
        let (log_every, checkpoint_every) =
            (self.config.run.log_every, self.config.run.checkpoint_every);
        // The iteration of the last checkpoint on disk (a resumed run starts from one), and of
        // the one being written.
        let mut saved = checkpoint.is_file().then(|| trainer.iterations_done());
        let mut being_written = None;
        let trained = on_global_pool(|| {
            trainer.train(|trainer, m| {
                let iteration = trainer.iterations_done();
                let last = trainer.is_done();
                if !bounds_chosen && trainer.balancer().bounds_chosen() {
                    bounds_chosen = true;
                    let bounds = trainer.balancer().bounds();
                    eprintln!(
                        "stride: α's bounds chosen at iteration {iteration}: [{:.3}, {:.3}]",
                        bounds.min, bounds.max
                    );
                }
                if iteration % log_every == 0 || last {
                    if let Err(e) = metrics.append(m) {
                        failure = Some(e);
                        return false;
                    }
                    progress.log(trainer, m);
                }
                progress.tick(trainer, m);
                if iteration % checkpoint_every == 0 && !last {
                    let written = trainer
                        .checkpoint()
                        .and_then(|taken| writer.start(taken, &checkpoint));
                    if let Err(e) = written {
                        failure = Some(e.into());
                        return false;
                    }
                    // The one before it is on disk: `start` waited for it.
                    saved = being_written.or(saved);
                    being_written = Some(iteration);
                    redraw_curves(dir);
                }
                if keeper.due(iteration, last) {
                    let last_logged = metrics.last.clone();
                    if let Err(e) = self.keep_best(&mut keeper, trainer, dir, last_logged) {
                        failure = Some(e);
                        return false;
                    }
                }
                !INTERRUPTED.load(Ordering::SeqCst)
            })
        });
        // The last periodic checkpoint is on disk before anything else happens.
        let written = writer.finish();
        if written.is_ok() {
            saved = being_written.or(saved);
        }
        if let Err(e) = trained {
            progress.finish();
            return Err(self.stopped(&trainer, &keeper, dir, metrics.last.clone(), &e, saved));
        }
        progress.finish();
        if let Some(e) = failure {
            return Err(e);
        }
        written.context("writing a checkpoint")?;
        trainer
            .save_checkpoint(&checkpoint)
            .context("writing the final checkpoint")?;
        redraw_curves(dir);
        let complete = trainer.is_done();
        let elapsed = started.elapsed().as_secs_f64();
        if complete {
            // A failed check leaves the run complete, without it.
            let check = crate::eval::final_check(self, &trainer)
                .inspect_err(|e| eprintln!("stride: warning: {e:#}"))
                .ok();
            let mut summary = summary_of(self, &trainer, &keeper, metrics.last.clone(), true);
            summary.final_check = check;
            summary.write(dir)?;
            eprintln!(
                "stride: done: {} iterations, {} samples in {elapsed:.0} s; results in {}",
                trainer.iterations_done(),
                trainer.samples_done(),
                dir.display()
            );
            if let Some(check) = &summary.final_check {
                eprintln!(
                    "stride: {}",
                    crate::eval::final_check_line(check, dir, trainer.samples_done())
                );
            }
            if let Some(line) = keeper.closing_line(trainer.iterations_done()) {
                eprintln!("stride: {line}");
            }
            Ok(Outcome::Complete)
        } else {
            write_summary(self, &trainer, &keeper, dir, metrics.last.clone(), false)?;
            eprintln!(
                "stride: stopped at iteration {}; checkpoint written. Continue with: stride train --resume {}",
                trainer.iterations_done(),
                dir.display()
            );
            Ok(Outcome::Interrupted)
        }
    }

    /// Evaluates the policy as it stands ([`crate::best`]) and records it in summary.json. An
    /// evaluation that fails is reported and training goes on; a best policy that cannot be
    /// written stops it, as a checkpoint that cannot be written does.
    fn keep_best(
        &self,
        keeper: &mut Keeper,
        trainer: &Trainer<HumanoidTask>,
        dir: &Path,
        last_logged: Option<Vec<(String, f64)>>,
    ) -> anyhow::Result<()> {
        let evaluation = match crate::best::evaluate(self, trainer) {
            Ok(evaluation) => evaluation,
            Err(e) => {
                eprintln!("stride: warning: {e:#}; training goes on");
                return Ok(());
            }
        };
        let (when, figures) = (evaluation.when(), evaluation.figures());
        let better = keeper.record(evaluation, trainer)?;
        // Said with --quiet too, which only trades the progress bar for lines.
        let kept = if better { "; kept in best.ckpt" } else { "" };
        eprintln!("stride: evaluated {when}: {figures}{kept}");
        write_summary(self, trainer, keeper, dir, last_logged, false)
    }

    /// Training stopped on `error` (the networks diverged, or the environment returned a
    /// non-finite value): nothing of the trainer's state is saved, `summary.json` says why,
    /// and the error says which checkpoint is left and what to try.
    fn stopped(
        &self,
        trainer: &Trainer<HumanoidTask>,
        keeper: &Keeper,
        dir: &Path,
        last: Option<Vec<(String, f64)>>,
        error: &amp::TrainError,
        saved: Option<u64>,
    ) -> anyhow::Error {
        let mut summary = summary_of(self, trainer, keeper, last, false);
        summary.stopped = Some(error.to_string());
        if let Err(e) = summary.write(dir) {
            eprintln!("stride: {}", crate::error::said_once(&e));
        }
        let checkpoint = dir.join(CHECKPOINT_FILE);
        let kept = match saved {
            Some(iteration) => format!(
                "{} is the last good checkpoint (iteration {iteration}); nothing after it was saved",
                checkpoint.display()
            ),
            None => format!(
                "No checkpoint was written before it (the first comes at iteration {})",
                self.config.run.checkpoint_every
            ),
        };
        let hint = match (error, saved) {
            (amp::TrainError::Diverged { .. } | amp::TrainError::NonFinite { .. }, Some(_)) => {
                format!(
                    ". Continue from it with lower learning rates: stride train --resume {} \
                     --set train.actor_lr=… (also train.critic_lr, train.disc_lr), or start \
                     again with a lower train.max_grad_norm",
                    dir.display()
                )
            }
            (amp::TrainError::Diverged { .. } | amp::TrainError::NonFinite { .. }, None) => {
                ". Start again with lower learning rates (--set train.actor_lr=…, \
                 train.critic_lr, train.disc_lr) or a lower train.max_grad_norm"
                    .to_owned()
            }
            _ => String::new(),
        };
        anyhow::anyhow!("{error}. {kept}{hint}")
    }
}

/// Writes periodic checkpoints on a thread of their own, one at a time, so that training goes
/// on while the file reaches the disk (most of a default run's is its 84 MB replay buffer). A
/// failed write is reported when the next one starts or at [`CheckpointWriter::finish`].
#[derive(Default)]
struct CheckpointWriter {
    pending: Option<std::thread::JoinHandle<Result<(), amp::CheckpointError>>>,
}

impl CheckpointWriter {
    /// Waits for the previous write, then starts writing `checkpoint` to `path`.
    fn start(
        &mut self,
        checkpoint: amp::Checkpoint,
        path: &Path,
    ) -> Result<(), amp::CheckpointError> {
        self.finish()?;
        let path = path.to_owned();
        self.pending = Some(std::thread::spawn(move || checkpoint.write(path)));
        Ok(())
    }

    /// Waits for the write in progress, if any, and returns how it went.
    fn finish(&mut self) -> Result<(), amp::CheckpointError> {
        match self.pending.take() {
            Some(write) => write
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            None => Ok(()),
        }
    }
}

fn write_summary(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    keeper: &Keeper,
    dir: &Path,
    last: Option<Vec<(String, f64)>>,
    complete: bool,
) -> anyhow::Result<()> {
    summary_of(setup, trainer, keeper, last, complete).write(dir)
}

fn summary_of(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    keeper: &Keeper,
    last: Option<Vec<(String, f64)>>,
    complete: bool,
) -> RunSummary {
    RunSummary {
        motion: setup.motion.clone(),
        scheme: setup.config.run.scheme.name().to_owned(),
        seed: setup.config.run.seed,
        complete,
        iterations: trainer.iterations_done(),
        samples: trainer.samples_done(),
        alpha_bounds: {
            let bounds = trainer.balancer().bounds();
            Some([bounds.min, bounds.max])
        },
        // JSON has no NaN (e.g. a return before any episode ended): such values are left out.
        final_metrics: last
            .unwrap_or_default()
            .into_iter()
            .filter(|(_, v)| v.is_finite())
            .collect(),
        stopped: None,
        final_check: None,
        evaluations: keeper.evaluations().to_vec(),
        best: keeper.best().cloned(),
    }
}

/// The keys `--set` may change on `--resume`: the learning rates, which a run that diverged
/// needs lowered to go on from its last good checkpoint.
const RESUMABLE_KEYS: [&str; 3] = ["train.actor_lr", "train.critic_lr", "train.disc_lr"];

fn already_a_run(dir: &Path) -> anyhow::Error {
    bad_input(format!(
        "{} already holds a run; continue it with --resume {} or choose another --out",
        dir.display(),
        dir.display()
    ))
}

/// Checks that `dir` can take a new run (absent, or empty but for a writer's lock and
/// temporary files) and creates it. Writes nothing into a folder it refuses.
fn prepare_new_dir(dir: &Path) -> anyhow::Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(bad_input(format!(
                "--out {} exists and is not a folder",
                dir.display()
            )));
        }
        if run_lock::is_held(dir) {
            // Says who: another stride is starting or training a run here.
            return RunLock::acquire(dir).map(drop);
        }
        if dir.join(CONFIG_FILE).is_file() {
            return Err(already_a_run(dir));
        }
        let mut entries = std::fs::read_dir(dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(Result::ok)
            .filter(|entry| {
                let name = entry.file_name().to_string_lossy().into_owned();
                name != run_lock::LOCK_FILE && output::temporary_owner(&name).is_none()
            });
        if entries.next().is_some() {
            return Err(bad_input(format!(
                "--out {} exists, is not empty and is not a stride run; refusing to write into it",
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))
}

/// `metrics.csv`: a header, then one row per log, flushed as it is written; and the same rows
/// as TensorBoard events when the run writes them.
struct MetricsLog {
    file: std::fs::File,
    events: Option<EventLog>,
    columns: Option<Vec<String>>,
    /// The last row written, by column.
    last: Option<Vec<(String, f64)>>,
}

impl MetricsLog {
    fn create(path: &Path, events: Option<EventLog>) -> anyhow::Result<MetricsLog> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        Ok(MetricsLog {
            file,
            events,
            columns: None,
            last: None,
        })
    }

    /// Keeps the rows up to `iteration` (later ones came after the checkpoint and are made
    /// again), rewriting the file atomically, and appends from there.
    fn truncate(
        path: &Path,
        iteration: u64,
        events: Option<EventLog>,
    ) -> anyhow::Result<MetricsLog> {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut lines = text.lines();
        let header = lines.next().filter(|h| h.starts_with("iteration,"));
        let mut kept = String::new();
        let mut last = None;
        let columns: Option<Vec<String>> =
            header.map(|h| h.split(',').map(str::to_owned).collect());
        if let (Some(header), Some(columns)) = (header, &columns) {
            kept.push_str(header);
            kept.push('\n');
            for line in lines {
                let values: Vec<f64> = line.split(',').filter_map(|v| v.parse().ok()).collect();
                if values.len() != columns.len() || values[0] > iteration as f64 {
                    break;
                }
                kept.push_str(line);
                kept.push('\n');
                last = Some(columns.iter().cloned().zip(values).collect());
            }
        }
        write_atomically(path, kept.as_bytes())?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(MetricsLog {
            file,
            events,
            columns,
            last,
        })
    }

    fn append(&mut self, metrics: &IterationMetrics) -> anyhow::Result<()> {
        let named = metrics.named_values();
        let mut text = String::new();
        let columns = self.columns.get_or_insert_with(|| {
            let names: Vec<String> = named.iter().map(|(n, _)| n.clone()).collect();
            text.push_str(&names.join(","));
            text.push('\n');
            names
        });
        // A resumed run keeps its file's columns: one saved before a column existed goes on
        // without it, so that every row has the header's length.
        let row: Vec<String> = columns
            .iter()
            .map(|column| {
                let value = named.iter().find(|(n, _)| n == column).map(|(_, v)| *v);
                format_value(value.unwrap_or(f64::NAN))
            })
            .collect();
        text.push_str(&row.join(","));
        text.push('\n');
        self.file
            .write_all(text.as_bytes())
            .context("writing metrics.csv")?;
        self.file.flush().context("writing metrics.csv")?;
        if let Some(events) = &mut self.events {
            events.append(metrics)?;
        }
        self.last = Some(named);
        Ok(())
    }
}

fn format_value(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v:.6}")
    }
}

/// A progress bar on a terminal; plain lines otherwise or with `--quiet`.
struct Progress {
    bar: Option<ProgressBar>,
    budget: Budget,
}

impl Progress {
    fn new(trainer: &Trainer<HumanoidTask>, quiet: bool) -> Progress {
        let budget = trainer.config().budget;
        let bar = (!quiet && std::io::stdout().is_terminal()).then(|| {
            let (length, position, unit) = match budget {
                Budget::Iterations(n) => (n, trainer.iterations_done(), "it"),
                Budget::Samples(n) => (n, trainer.samples_done(), "samples"),
            };
            let bar = ProgressBar::with_draw_target(Some(length), ProgressDrawTarget::stdout());
            bar.set_style(
                ProgressStyle::with_template(&format!(
                    "{{bar:30}} {{pos}}/{{len}} {unit}  ETA {{eta}}  {{msg}}"
                ))
                .expect("a valid progress template"),
            );
            bar.set_position(position);
            bar
        });
        Progress { bar, budget }
    }

    fn tick(&self, trainer: &Trainer<HumanoidTask>, m: &IterationMetrics) {
        if let Some(bar) = &self.bar {
            bar.set_position(match self.budget {
                Budget::Iterations(_) => trainer.iterations_done(),
                Budget::Samples(_) => trainer.samples_done(),
            });
            bar.set_message(status(m));
        }
    }

    fn log(&self, trainer: &Trainer<HumanoidTask>, m: &IterationMetrics) {
        if self.bar.is_none() {
            let total = match self.budget {
                Budget::Iterations(n) => format!("{}/{n}", trainer.iterations_done()),
                Budget::Samples(n) => format!(
                    "{} ({}/{n} samples)",
                    trainer.iterations_done(),
                    trainer.samples_done()
                ),
            };
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "iteration {total}  {}", status(m));
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

fn status(m: &IterationMetrics) -> String {
    let pose = m.get("pose_error").unwrap_or(f64::NAN);
    format!(
        "{:.0} samples/s  α {:.3}  disc {:.3}  pose {pose:.3} rad  task {:.3}  ep {:.0}",
        m.samples_per_s, m.alpha, m.disc_reward, m.task_reward, m.episode_length
    )
}

fn describe(budget: Budget) -> String {
    match budget {
        Budget::Iterations(n) => format!("{n} iterations"),
        Budget::Samples(n) => format!("{n} samples"),
    }
}

/// The current UTC time as `YYYYmmdd-HHMMSS`, for default run names.
pub(crate) fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stamp_is_a_date_and_time() {
        let stamp = utc_stamp();
        assert_eq!(stamp.len(), 15);
        assert!(
            stamp.starts_with("20") && stamp.as_bytes()[8] == b'-',
            "{stamp}"
        );
    }

    fn configured(argv: &[&str]) -> Configured {
        use clap::Parser as _;
        let cli = crate::cli::Cli::try_parse_from(argv).unwrap();
        match cli.command {
            crate::cli::Command::Train(args) => configure(&args).unwrap(),
            _ => panic!("not parsed as `train`"),
        }
    }

    #[test]
    fn a_budget_is_chosen_by_a_flag_a_key_or_the_file_and_else_left_to_the_motion() {
        use amp::Budget;
        let chosen = |argv: &[&str]| {
            let c = configured(argv);
            c.budget_chosen.then_some(c.config.train.budget)
        };
        assert_eq!(chosen(&["stride", "train", "--motion", "walk"]), None);
        assert_eq!(
            chosen(&["stride", "train", "--motion", "walk", "--iterations", "7"]),
            Some(Budget::Iterations(7))
        );
        assert_eq!(
            chosen(&["stride", "train", "--set", "train.budget={samples=99}"]),
            Some(Budget::Samples(99))
        );
        let dir = std::env::temp_dir().join(format!("stride-budget-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("budget.toml");
        std::fs::write(&file, "[train]\nbudget = { samples = 12345 }\n").unwrap();
        let file = file.to_str().unwrap();
        assert_eq!(
            chosen(&["stride", "train", "--motion", "walk", "--config", file]),
            Some(Budget::Samples(12345))
        );
        // A file that sets other things leaves the budget to the motion.
        std::fs::write(dir.join("other.toml"), "[run]\nseed = 3\n").unwrap();
        let other = dir.join("other.toml");
        assert_eq!(
            chosen(&["stride", "train", "--config", other.to_str().unwrap()]),
            None
        );
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_resumed_log_keeps_its_files_columns() {
        let dir = std::env::temp_dir().join(format!("stride-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(METRICS_FILE);
        let metrics = |iteration: u64, extra: &[(&str, f64)]| IterationMetrics {
            iteration,
            extra: extra.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            ..IterationMetrics::default()
        };
        let mut log = MetricsLog::create(&path, None).unwrap();
        log.append(&metrics(1, &[("pose_error", 0.25)])).unwrap();
        log.append(&metrics(2, &[("pose_error", 0.5)])).unwrap();
        drop(log);
        // Resumed from iteration 1 by a build that reports one more metric.
        let mut log = MetricsLog::truncate(&path, 1, None).unwrap();
        let more = [("pose_error", 0.75), ("heading_error_deg", 12.0)];
        log.append(&metrics(2, &more)).unwrap();
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        let width = lines[0].split(',').count();
        assert!(
            lines.iter().all(|l| l.split(',').count() == width),
            "{text}"
        );
        assert!(!lines[0].contains("heading_error_deg"), "{text}");
        assert!(
            lines[1].ends_with(",0.250000") && lines[2].ends_with(",0.750000"),
            "{text}"
        );
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn values_are_written_compactly() {
        assert_eq!(format_value(12.0), "12");
        assert_eq!(format_value(0.5), "0.500000");
    }
}
