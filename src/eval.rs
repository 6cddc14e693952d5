//! `stride eval`: a trained policy's episodes with the mean action, scored with the metrics of
//! training and by the figures motion imitation is judged by (falls, pose error, distance
//! against the clip's, sideways drift); writes `eval.json` and the first episode's
//! `trajectory.csv` (`eval-random.json` and `trajectory-random.csv` for random starts).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use amp::{HumanoidTask, Trainer};
use serde::Serialize;

use crate::cli::{EvalArgs, SteerArgs};
use crate::config::RunConfig;
use crate::error::bad_input;
use crate::motion::{qpos_columns, resolve_motions};
use crate::output::write_atomically;
use crate::render::{Format, Frames};
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, FallCause, FinalCheck, SUMMARY_FILE};
use crate::steer_eval::{STEER_EPISODE_SECONDS, SteerFigures, SteerProbe};
use crate::train::{Setup, on_global_pool};

/// Where evaluation episodes start (`--phase`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// At the clip's start, every episode the same way.
    Start,
    /// At uniformly random clip times (reference state initialisation, as in training): how
    /// the policy does from the states it learnt from, not only from the first frame.
    Random,
}

impl Phase {
    /// Ends the output files' stems, so that a random-start evaluation does not overwrite
    /// the clip-start one.
    fn suffix(self) -> &'static str {
        match self {
            Phase::Start => "",
            Phase::Random => "-random",
        }
    }

    /// How episodes start, for messages.
    fn describe(self, seed: u64) -> String {
        match self {
            Phase::Start => "from the clip's start".into(),
            Phase::Random => format!("from random clip times (seed {seed})"),
        }
    }
}

/// Root speed within this fraction of the clip's is the target (printed with the ratio).
const SPEED_TOLERANCE: f64 = 0.1;
/// Sideways drift per 10 m travelled below this (metres) is the target.
const DRIFT_TARGET_PER_10M: f64 = 1.0;

/// `eval.json` (`eval-random.json` for `--phase random`).
#[derive(Debug, Serialize)]
struct EvalFile {
    checkpoint: String,
    iterations: u64,
    /// Where episodes started.
    phase: Phase,
    /// The clip evaluated (of a dataset: the one `--clip` picked).
    clip: String,
    /// The seed of the random start times; `null` for `start`, which draws none.
    seed: Option<u64>,
    episodes: usize,
    /// `null` for an exported policy without its discriminator.
    disc_reward: Option<f64>,
    task_reward: f64,
    pose_error: Option<f64>,
    /// The AMP paper's time-warped position error (metres): the mean distance of the joints
    /// from the reference's, relative to the root, after dynamic time warping aligns the
    /// episode with the clip (`amp::time_warp`); a mean over episodes.
    time_warped_error_m: Option<f64>,
    episode_length: f64,
    episode_seconds: f64,
    /// Episodes that ended in failure, out of `episodes`.
    falls: usize,
    /// What ended them: the body that touched the floor, or `unstable`; most first.
    fall_causes: Vec<FallCause>,
    /// Whether the step limit ended evaluation before all episodes finished.
    truncated: bool,
    /// Mean horizontal displacement of the character's root per episode (metres).
    distance_m: Option<f64>,
    /// Mean horizontal displacement of the reference root over the same episode times.
    clip_distance_m: Option<f64>,
    /// `distance_m / clip_distance_m`: the character's speed against the clip's.
    speed_ratio: Option<f64>,
    /// Mean absolute offset of the character's final root position from the reference's
    /// path, perpendicular to the reference's direction of travel (metres).
    sideways_drift_m: Option<f64>,
    /// `sideways_drift_m / distance_m × 10`: drift per 10 m travelled.
    drift_per_10m: Option<f64>,
    /// Each counted episode's path, in the order they finished: the means above hide whether
    /// one episode strayed far or all strayed a little.
    paths: Vec<EpisodePath>,
    /// Each counted episode, in the order they finished: where in the clip it started, how
    /// long it lasted, whether it fell. From random starts these tell which parts of the clip
    /// the policy cannot be started in (printed as `falls by start`).
    episode_starts: Vec<EpisodeStart>,
    /// `--steer`'s figures: the heading error and speed under the commands, per command.
    #[serde(skip_serializing_if = "Option::is_none")]
    steer: Option<SteerFigures>,
}

/// One episode's start and end in `eval.json`.
#[derive(Debug, Serialize)]
struct EpisodeStart {
    /// The clip phase (0 to 1) at its reset; `null` where none was reported.
    phase: Option<f64>,
    seconds: f64,
    fell: bool,
    /// The body that touched the floor, `strayed` or `unstable`; `null` if it did not fall.
    fall_cause: Option<String>,
}

/// Ranges of the start phase that `falls by start` counts falls in.
const START_PHASE_BINS: usize = 10;

/// `falls by start`'s lines: falls of episodes in each tenth of the clip's phase, five to a
/// line after the label.
fn falls_by_start_lines(ends: &[amp::EpisodeEnd]) -> String {
    let width = 1.0 / START_PHASE_BINS as f64;
    let cells: Vec<String> = amp::falls_by_start_phase(ends, START_PHASE_BINS)
        .iter()
        .enumerate()
        .map(|(k, (falls, episodes))| {
            format!(
                "{:.1}–{:.1} {falls}/{episodes}",
                k as f64 * width,
                (k + 1) as f64 * width
            )
        })
        .collect();
    let mut out = String::new();
    for (row, line) in cells.chunks(5).enumerate() {
        let label = if row == 0 { "falls by start" } else { "" };
        let _ = writeln!(out, "{label:<16}{}", line.join("   "));
    }
    out
}

/// One episode's figures in `eval.json`.
#[derive(Debug, Serialize)]
struct EpisodePath {
    /// Horizontal displacement of the character's root (metres).
    distance_m: f64,
    /// Horizontal displacement of the reference root over the same time.
    clip_distance_m: f64,
    /// Signed offset of the final root from the reference's path, positive to the left of
    /// its direction of travel; `null` where the reference did not move.
    sideways_offset_m: Option<f64>,
    /// The episode's time-warped position error (metres).
    time_warped_error_m: Option<f64>,
}

impl EpisodePath {
    fn new(path: &amp::RootPath, time_warped_error_m: Option<f64>) -> Self {
        EpisodePath {
            distance_m: path.distance(),
            clip_distance_m: path.clip_distance(),
            sideways_offset_m: path.sideways_offset(),
            time_warped_error_m,
        }
    }
}

/// Environments stepped together at most; more episodes than this run in rounds.
const MAX_EVAL_ENVS: usize = 256;

/// `stride eval`: scores the checkpoint, prints the figures and writes them to the run
/// directory.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if args.episodes == 0 {
        return Err(bad_input("--episodes must be at least 1"));
    }
    if args.every_clip {
        return run_every_clip(args);
    }
    let clip_asked = args.episodes_from.clip.as_deref();
    let subject = match (&args.run, &args.policy) {
        (_, Some(policy)) if policy.as_os_str() == crate::pretrained::PRETRAINED => {
            let motion = args
                .motion
                .as_deref()
                .unwrap_or(crate::pretrained::DEFAULT_MOTION);
            Subject::load(RolloutSource::Pretrained(motion), None, clip_asked)?
        }
        (_, Some(policy)) => Subject::load(
            RolloutSource::Exported(policy),
            args.motion.as_deref(),
            clip_asked,
        )?,
        (Some(run), None) => Subject::run(load(run, clip_asked)?),
        (None, None) => return Err(bad_input("give a run directory or --policy FILE.onnx")),
    };
    evaluate_subject(args, subject).map(drop)
}

/// `eval --every-clip`: each clip of the run's set evaluated as `--clip NAME` evaluates it,
/// then one line of them all.
fn run_every_clip(args: &EvalArgs) -> anyhow::Result<()> {
    let Some(run) = &args.run else {
        return Err(bad_input(
            "--every-clip evaluates a run directory's clips: give RUN_DIR",
        ));
    };
    let names = load_networks(run)?.setup.motions.names().to_vec();
    let mut results = Vec::with_capacity(names.len());
    for name in &names {
        results.push(evaluate_subject(
            args,
            Subject::run(load(run, Some(name))?),
        )?);
    }
    let episodes: usize = results.iter().map(|r| r.episodes).sum();
    let falls: usize = results.iter().map(|r| r.falls).sum();
    let pose = mean_of_finite(results.iter().filter_map(|r| r.pose_error));
    let heading = mean_of_finite(
        results
            .iter()
            .filter_map(|r| r.steer.as_ref().and_then(|s| s.heading_error_deg)),
    );
    let mut line = format!(
        "every clip      {falls} of {episodes} episodes of its {} clips fell; pose error {}",
        names.len(),
        pose.map_or("–".into(), |p| format!("{p:.4} rad"))
    );
    if args.steering.steer {
        let heading = heading.map_or("–".into(), |h| format!("{h:.1}°"));
        let _ = write!(line, ", heading error {heading}");
    }
    line.push_str(" (means over the clips)\n");
    crate::output::print(&line)
}

/// Evaluates `subject` as `args` say: writes its files, prints its figures, returns them.
fn evaluate_subject(args: &EvalArgs, mut subject: Subject) -> anyhow::Result<EvalFile> {
    let flight_suffix = match args.flight.as_deref() {
        Some(asked) => {
            let flight = match asked {
                "physical" => sim::flight::ReferenceFlight::Physical,
                _ => sim::flight::ReferenceFlight::Clip,
            };
            if flight != subject.setup.config.env.flight {
                subject.setup = subject.setup.with_flight(flight)?;
            }
            format!("-flight-{asked}")
        }
        None => String::new(),
    };
    let setup = &subject.setup;
    let clip = &subject.clip;
    // One episode per environment where it can be (each environment owes the evaluation an
    // equal share of the episodes).
    let num_envs = args.episodes.min(MAX_EVAL_ENVS);
    let mut env = eval_task(
        setup,
        num_envs,
        args.episodes_from.phase,
        args.episodes_from.seed,
        clip.index,
    )?;
    let mut probe = if args.steering.steer {
        Some(crate::steer_eval::steered(
            &mut env,
            setup,
            &args.steering,
            args.episodes_from.seed,
            &subject.source,
        )?)
    } else {
        None
    };
    let episode_seconds = if probe.is_some() {
        STEER_EPISODE_SECONDS
    } else {
        setup.config.env.episode_seconds
    };
    let policy_hz = 30.0;
    let rounds = args.episodes.div_ceil(num_envs);
    let max_steps = args
        .max_steps
        .unwrap_or(rounds * ((episode_seconds * policy_hz).ceil() as usize + 1));
    eprintln!(
        "stride: evaluating {} (iteration {}) on {} for {} episodes {}",
        subject.source.display(),
        subject.iterations,
        clip.describe(&subject.motion_name),
        args.episodes,
        args.episodes_from.phase.describe(args.episodes_from.seed)
    );
    let report = match &mut probe {
        Some(probe) => subject.evaluate(&mut env, args.episodes, max_steps, |task, buffers| {
            probe.after_step(task, buffers)
        })?,
        None => subject.evaluate(&mut env, args.episodes, max_steps, |_, _| Ok(()))?,
    };
    let commands = probe.as_ref().map(|p| p.directions().to_vec());
    let steer = probe.map(SteerProbe::finish);
    let pose_error = report.extra_metric("pose_error");
    let paths = report.path_figures();
    let result = EvalFile {
        checkpoint: subject.source.display().to_string(),
        iterations: subject.iterations,
        phase: args.episodes_from.phase,
        clip: setup.motions.name(clip.index).to_owned(),
        seed: (args.episodes_from.phase == Phase::Random).then_some(args.episodes_from.seed),
        episodes: report.episodes,
        disc_reward: report.disc_reward.is_finite().then_some(report.disc_reward),
        task_reward: report.task_reward,
        pose_error,
        time_warped_error_m: report.time_warped_error(),
        episode_length: report.episode_length,
        episode_seconds: report.episode_length / policy_hz,
        falls: report.falls,
        fall_causes: FallCause::from_counts(&report.fall_causes),
        truncated: report.truncated,
        distance_m: paths.map(|p| p.distance),
        clip_distance_m: paths.map(|p| p.clip_distance),
        speed_ratio: paths.and_then(|p| p.speed_ratio()),
        sideways_drift_m: paths.and_then(|p| p.sideways_drift),
        drift_per_10m: paths.and_then(|p| p.drift_per_10m()),
        paths: report
            .paths
            .iter()
            .enumerate()
            .map(|(k, path)| EpisodePath::new(path, report.time_warped_errors.get(k).copied()))
            .collect(),
        episode_starts: report
            .episode_ends
            .iter()
            .map(|end| EpisodeStart {
                phase: end.start_phase,
                seconds: end.steps as f64 / policy_hz,
                fell: end.fell,
                fall_cause: end.cause.clone(),
            })
            .collect(),
        steer,
    };
    // Short of the episodes asked for, say so: the means cover fewer episodes than expected.
    let shortfall = if result.truncated {
        format!(
            " (of {} asked: the step limit came first, see --max-steps)",
            args.episodes
        )
    } else {
        String::new()
    };
    // Printed after the files are written, so that a closed stdout cannot lose them.
    let mut summary = String::new();
    let _ = writeln!(
        summary,
        "episodes        {} {}{shortfall}",
        result.episodes,
        args.episodes_from.phase.describe(args.episodes_from.seed)
    );
    let _ = writeln!(
        summary,
        "falls           {} of {}{}",
        result.falls,
        result.episodes,
        FallCause::parenthesised(&result.fall_causes)
    );
    if args.episodes_from.phase == Phase::Random {
        summary.push_str(&falls_by_start_lines(&report.episode_ends));
    }
    let _ = writeln!(
        summary,
        "disc reward     {}",
        show(result.disc_reward, |d| format!("{d:.4}"))
    );
    let _ = writeln!(summary, "task reward     {:.4}", result.task_reward);
    let _ = writeln!(
        summary,
        "pose error      {}",
        pose_error.map_or("–".into(), |p| format!("{p:.4} rad"))
    );
    let _ = writeln!(
        summary,
        "time-warped     {} (joint positions after time warping)",
        show(result.time_warped_error_m, |e| format!("{e:.4} m"))
    );
    let _ = writeln!(
        summary,
        "episode length  {:.1} steps ({:.2} s)",
        result.episode_length, result.episode_seconds
    );
    let _ = writeln!(
        summary,
        "distance        {} per episode (clip {})",
        show(result.distance_m, |d| format!("{d:.2} m")),
        show(result.clip_distance_m, |d| format!("{d:.2} m"))
    );
    let _ = writeln!(
        summary,
        "speed vs clip   {} ({})",
        show(result.speed_ratio, |r| format!("{r:.3}")),
        speed_target()
    );
    let _ = writeln!(
        summary,
        "sideways drift  {} ({} per 10 m; target under {DRIFT_TARGET_PER_10M} m)",
        show(result.sideways_drift_m, |d| format!("{d:.2} m")),
        show(result.drift_per_10m, |d| format!("{d:.2} m"))
    );
    if let Some(steer) = &result.steer {
        let _ = writeln!(
            summary,
            "heading error   {} after 1 s (target ≤ {}°; the turned reference's own: {}; \
             commands: {})",
            show(steer.heading_error_deg, |d| format!("{d:.1}°")),
            crate::steer_eval::HEADING_TARGET_DEG,
            show(steer.reference_heading_error_deg, |d| format!("{d:.1}°")),
            steer.commands
        );
        let _ = writeln!(
            summary,
            "steered speed   {} of the reference's ({})",
            show(steer.speed_ratio, |r| format!("{r:.3}")),
            speed_target()
        );
    }
    let json = serde_json::to_string_pretty(&result)?;
    // A schedule's figures are not those of the seeded commands `report` reads: their own file.
    let steer_suffix = match (args.steering.steer, &args.steering.headings) {
        (false, _) => "",
        (true, None) => "-steer",
        (true, Some(_)) => "-steer-schedule",
    };
    let suffix = format!(
        "{}{steer_suffix}{flight_suffix}{}",
        args.episodes_from.phase.suffix(),
        clip.suffix
    );
    let (dir, prefix) = (&subject.out_dir, &subject.file_prefix);
    let (eval_path, trajectory_path) = (
        dir.join(format!("{prefix}eval{suffix}.json")),
        dir.join(format!("{prefix}trajectory{suffix}.csv")),
    );
    write_atomically(&eval_path, format!("{json}\n").as_bytes())?;
    write_atomically(
        &trajectory_path,
        trajectory_csv(setup, &report.trajectory).as_bytes(),
    )?;
    eprintln!(
        "stride: wrote {} and {}",
        eval_path.display(),
        trajectory_path.display()
    );
    if args.render {
        let gif_path = dir.join(format!("{prefix}eval{suffix}.gif"));
        let mut frames = Frames::from_trajectory(&report.trajectory, setup.humanoid.nq());
        frames.commands = commands;
        let (width, height) = EVAL_RENDER_SIZE;
        let bytes = crate::render::draw(
            &setup.humanoid,
            &frames,
            width,
            height,
            sim::render::CameraView::Track,
            true,
            Format::Gif,
            0,
        )?;
        write_atomically(&gif_path, &bytes)?;
        eprintln!("stride: wrote {}", gif_path.display());
    }
    crate::output::print(&summary)?;
    point_to_the_best(&subject);
    Ok(result)
}

/// Where a run's last policy was evaluated and its evaluations during training found a better
/// one (`best.ckpt`), says so.
fn point_to_the_best(subject: &Subject) {
    if !matches!(subject.policy, SubjectPolicy::Run(_))
        || subject.source.file_name() != Some(CHECKPOINT_FILE.as_ref())
    {
        return;
    }
    let summary = crate::run_dir::RunSummary::read(&subject.out_dir.join(SUMMARY_FILE));
    if let Some(best) = summary.ok().and_then(|s| s.best)
        && best.iteration != subject.iterations
    {
        eprintln!(
            "stride: the evaluations during training scored {} better ({}): `{}`",
            best.when(),
            best.figures(),
            best.eval_command(&subject.out_dir.join(crate::best::BEST_FILE))
        );
    }
}

/// Episodes of the check that ends a complete training run.
pub const FINAL_CHECK_EPISODES: usize = 5;

/// The check that ends a complete training run: [`FINAL_CHECK_EPISODES`] episodes of the
/// final policy from the clip's start (from each clip's, of a dataset), mean action, as `eval`
/// runs them, so that a run says itself whether its policy stands.
pub fn final_check(setup: &Setup, trainer: &Trainer<HumanoidTask>) -> anyhow::Result<FinalCheck> {
    let (tally, policy_dt) =
        episodes_on_every_clip(setup, trainer, FINAL_CHECK_EPISODES, Phase::Start, 0)
            .map_err(|e| anyhow::anyhow!("the final check: {e}"))?;
    Ok(FinalCheck {
        clips: tally.clips,
        episodes: tally.episodes,
        falls: tally.falls,
        fall_causes: FallCause::from_counts(&tally.fall_causes),
        episode_seconds: tally.episode_length * policy_dt,
        pose_error: tally.pose_error.unwrap_or(f64::NAN),
    })
}

/// Episodes run on each clip of a run's set in turn, summed: a dataset's policy is judged on
/// every clip it trained on, not on its first (a single clip's figures are its own).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClipTally {
    /// Clips the episodes ran on.
    pub clips: usize,
    pub episodes: usize,
    pub falls: usize,
    /// What ended the falls and how many each, most first (ties by name).
    pub fall_causes: Vec<(String, usize)>,
    /// Mean episode length in steps, over every episode.
    pub episode_length: f64,
    /// Mean over the clips of each clip's mean pose error (radians); `None` where no clip
    /// reports a finite one.
    pub pose_error: Option<f64>,
}

impl ClipTally {
    /// The tally of one report per clip.
    pub fn of(reports: &[amp::EvalReport]) -> ClipTally {
        let episodes = reports.iter().map(|r| r.episodes).sum();
        let mut causes: std::collections::BTreeMap<String, usize> = Default::default();
        for (cause, n) in reports.iter().flat_map(|r| &r.fall_causes) {
            *causes.entry(cause.clone()).or_default() += n;
        }
        let mut fall_causes: Vec<(String, usize)> = causes.into_iter().collect();
        // Most first; the map's order breaks ties by name, and the sort is stable.
        fall_causes.sort_by_key(|(_, n)| std::cmp::Reverse(*n));
        let steps: f64 = reports
            .iter()
            .map(|r| r.episode_length * r.episodes as f64)
            .sum();
        ClipTally {
            clips: reports.len(),
            episodes,
            falls: reports.iter().map(|r| r.falls).sum(),
            fall_causes,
            episode_length: if episodes > 0 {
                steps / episodes as f64
            } else {
                0.0
            },
            pose_error: mean_of_finite(reports.iter().filter_map(|r| r.extra_metric("pose_error"))),
        }
    }
}

/// The mean of the finite values among `values`; `None` where there are none.
fn mean_of_finite(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, count) = values
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
    (count > 0).then(|| sum / count as f64)
}

/// [`episodes_of`] on each clip of the run's set in turn, `episodes` each, summed; with the
/// policy's step in seconds.
pub fn episodes_on_every_clip(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    episodes: usize,
    phase: Phase,
    seed: u64,
) -> anyhow::Result<(ClipTally, f64)> {
    let mut reports = Vec::with_capacity(setup.motions.len());
    let mut policy_dt = 0.0;
    for clip in 0..setup.motions.len() {
        let (report, dt) = episodes_of(setup, trainer, episodes, phase, seed, clip)?;
        reports.push(report);
        policy_dt = dt;
    }
    Ok((ClipTally::of(&reports), policy_dt))
}

/// `episodes` episodes of the trainer's policy on clip `clip` of its set, at most one episode
/// time limit long, one environment each, starting as `phase` and `seed` say, mean action;
/// with the policy's step in seconds.
fn episodes_of(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    episodes: usize,
    phase: Phase,
    seed: u64,
    clip: usize,
) -> anyhow::Result<(amp::EvalReport, f64)> {
    let mut env = eval_task(setup, episodes, phase, seed, clip)?;
    let policy_dt = env.envs().envs()[0].policy_dt();
    let seconds = setup.config.env.episode_seconds;
    let report = episodes_in(trainer, &mut env, episodes, seconds, |_, _| Ok(()))?;
    Ok((report, policy_dt))
}

/// [`steered_episodes_of`] on each clip of the run's set in turn, `episodes` each. Returns
/// their tally and the mean over the clips of each clip's heading error (`None` where no
/// clip's command settled before its episodes fell).
pub fn steered_episodes_on_every_clip(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<(ClipTally, Option<f64>)> {
    let mut reports = Vec::with_capacity(setup.motions.len());
    let mut headings = Vec::with_capacity(setup.motions.len());
    for clip in 0..setup.motions.len() {
        let (report, figures) = steered_episodes_of(setup, trainer, episodes, seed, clip)?;
        reports.push(report);
        headings.extend(figures.heading_error_deg);
    }
    Ok((
        ClipTally::of(&reports),
        mean_of_finite(headings.into_iter()),
    ))
}

/// `episodes` steered episodes of a steered run's policy on clip `clip` of its set, as
/// `stride eval --steer --episodes EPISODES --seed SEED [--clip NAME]` runs them: from the
/// clip's start, 20 s under commands drawn from `seed`, mean action; with their steering
/// figures.
fn steered_episodes_of(
    setup: &Setup,
    trainer: &Trainer<HumanoidTask>,
    episodes: usize,
    seed: u64,
    clip: usize,
) -> anyhow::Result<(amp::EvalReport, SteerFigures)> {
    let mut env = eval_task(setup, episodes, Phase::Start, seed, clip)?;
    let commands = SteerArgs {
        steer: true,
        headings: None,
    };
    let mut probe =
        crate::steer_eval::steered(&mut env, setup, &commands, seed, Path::new("the run"))?;
    let report = episodes_in(
        trainer,
        &mut env,
        episodes,
        STEER_EPISODE_SECONDS,
        |task, b| probe.after_step(task, b),
    )?;
    Ok((report, probe.finish()))
}

/// `episodes` episodes in `env` (one environment each), each at most `seconds` long.
fn episodes_in(
    trainer: &Trainer<HumanoidTask>,
    env: &mut HumanoidTask,
    episodes: usize,
    seconds: f64,
    after_step: impl FnMut(&mut HumanoidTask, &mut amp::StepBuffers) -> Result<(), amp::TrainError>
    + Send,
) -> anyhow::Result<amp::EvalReport> {
    let max_steps = (seconds / env.envs().envs()[0].policy_dt()).ceil() as usize + 1;
    on_global_pool(|| trainer.evaluate_observed(env, episodes, max_steps, after_step))
        .map_err(|e| anyhow::anyhow!("evaluation: {e}"))
}

/// The line a complete run ends with: how its check went and, where it fell, what to try.
pub fn final_check_line(check: &FinalCheck, dir: &Path, samples: u64) -> String {
    let from = if check.clips > 1 {
        format!("episodes from the starts of its {} clips", check.clips)
    } else {
        "episodes from the clip's start".to_owned()
    };
    let causes = FallCause::parenthesised(&check.fall_causes);
    let more = format!(
        "train longer, e.g. `stride train --resume {} --samples {}`",
        dir.display(),
        twice_rounded(samples)
    );
    if check.episodes > 0 && check.falls == check.episodes {
        format!(
            "check: all {} {from} fell{causes}, after {:.1} s on average: the policy does not stand yet; {more}",
            check.episodes, check.episode_seconds
        )
    } else if check.falls > 0 {
        format!(
            "check: {} of {} {from} fell{causes} (pose error {:.3} rad); {more}, or see `stride eval {}`",
            check.falls,
            check.episodes,
            check.pose_error,
            dir.display()
        )
    } else {
        format!(
            "check: 0 of {} {from} fell, pose error {:.3} rad (`stride eval {}` for every figure)",
            check.episodes,
            check.pose_error,
            dir.display()
        )
    }
}

/// Twice `samples`, to the nearest 100,000 (at least 100,000): a budget to suggest, where the
/// samples a run has done end on an iteration's batch (6,000,640 for a 6M budget).
fn twice_rounded(samples: u64) -> u64 {
    const STEP: u64 = 100_000;
    (samples.saturating_mul(2).saturating_add(STEP / 2) / STEP).max(1) * STEP
}

/// The size of `eval --render`'s GIF.
const EVAL_RENDER_SIZE: (u32, u32) = (320, 180);

/// A run's checkpoint, loaded with everything evaluating it needs.
pub struct Loaded {
    pub dir: PathBuf,
    pub checkpoint: PathBuf,
    motion_name: String,
    clip: PickedClip,
    pub setup: Setup,
    pub trainer: Trainer<HumanoidTask>,
}

/// What `eval` and `render` run: a run's own networks, or an exported policy through tract,
/// with the environments' setup and where the outputs go.
struct Subject {
    setup: Setup,
    motion_name: String,
    clip: PickedClip,
    /// The checkpoint or ONNX file, for messages and eval.json.
    source: PathBuf,
    iterations: u64,
    /// Outputs go to `out_dir`, their names starting with `file_prefix` (`policy-` beside an
    /// exported `policy.onnx`, so that a run directory's own eval.json is not overwritten).
    out_dir: PathBuf,
    file_prefix: String,
    policy: SubjectPolicy,
}

enum SubjectPolicy {
    Run(Box<Trainer<HumanoidTask>>),
    Exported(Box<crate::export::ExportedPolicy>),
}

impl Subject {
    fn run(loaded: Loaded) -> Subject {
        // Another checkpoint than the run's own (best.ckpt) writes best-eval.json, leaving
        // eval.json to the last policy.
        let file_prefix = match loaded.checkpoint.file_name() {
            Some(name) if name != CHECKPOINT_FILE => format!(
                "{}-",
                loaded
                    .checkpoint
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
            ),
            _ => String::new(),
        };
        Subject {
            iterations: loaded.trainer.iterations_done(),
            setup: loaded.setup,
            motion_name: loaded.motion_name,
            clip: loaded.clip,
            source: loaded.checkpoint,
            out_dir: loaded.dir,
            file_prefix,
            policy: SubjectPolicy::Run(Box::new(loaded.trainer)),
        }
    }

    /// What `source` names: a run as [`Subject::run`] has it, or an exported policy from its
    /// files alone (or a shipped one), the environments from its contract's configuration, on
    /// `motion` (default: the one it trained on).
    fn load(
        source: RolloutSource<'_>,
        motion: Option<&str>,
        clip: Option<&str>,
    ) -> anyhow::Result<Subject> {
        // A shipped policy runs on the motion it was asked for.
        let motion = match source {
            RolloutSource::Pretrained(name) => motion.or(Some(name)),
            _ => motion,
        };
        let (policy, path, out_dir, file_prefix) = match source {
            RolloutSource::Exported(path) => {
                let folder = crate::output::folder_of(path);
                let stem = path.file_stem().unwrap_or_default().to_string_lossy();
                (
                    crate::export::ExportedPolicy::load(path)?,
                    path.to_owned(),
                    folder.to_owned(),
                    format!("{stem}-"),
                )
            }
            RolloutSource::Pretrained(name) => {
                let (policy, path) = crate::pretrained::load(name).map_err(|e| {
                    bad_input(format!("--policy {}: {e:#}", crate::pretrained::PRETRAINED))
                })?;
                (
                    policy,
                    path,
                    PathBuf::from("."),
                    format!("pretrained-{name}-"),
                )
            }
            RolloutSource::Run(path) => return Ok(Subject::run(load(path, clip)?)),
        };
        let contract = &policy.contract;
        let source = format!("{}'s config_toml", path.with_extension("json").display());
        let mut config = RunConfig::from_run_toml(&contract.config_toml, &source)?;
        if let Some(motion) = motion {
            config.run.motion = motion.to_owned();
        }
        let motion = resolve_motions(&config.run.motion)?;
        let clip = pick_clip(&motion.set, clip, &motion.name, true)?;
        let setup = Setup::new(config, motion.name.clone(), motion.set, true)?;
        Ok(Subject {
            setup,
            motion_name: motion.name,
            clip,
            source: path,
            iterations: contract.iterations,
            out_dir,
            file_prefix,
            policy: SubjectPolicy::Exported(Box::new(policy)),
        })
    }

    fn evaluate(
        &self,
        env: &mut HumanoidTask,
        episodes: usize,
        max_steps: usize,
        after_step: impl FnMut(&mut HumanoidTask, &mut amp::StepBuffers) -> Result<(), amp::TrainError>
        + Send,
    ) -> anyhow::Result<amp::EvalReport> {
        let report = match &self.policy {
            SubjectPolicy::Run(trainer) => {
                on_global_pool(|| trainer.evaluate_observed(env, episodes, max_steps, after_step))
            }
            SubjectPolicy::Exported(policy) => amp::evaluate_with(
                env,
                episodes,
                max_steps,
                |obs, rows| policy.actions(obs, rows),
                policy.style(),
                after_step,
            ),
        };
        report.map_err(|e| anyhow::anyhow!("evaluation: {e}"))
    }
}

/// The run that `path` names (a run directory or a checkpoint in one), loaded, with `clip`
/// picked from its motions.
pub fn load(path: &Path, clip: Option<&str>) -> anyhow::Result<Loaded> {
    load_picking(path, clip, true)
}

/// [`load`] for what takes a run's networks and no clip of it (`train --init`, `export`):
/// a dataset's first clip, without saying so.
pub fn load_networks(path: &Path) -> anyhow::Result<Loaded> {
    load_picking(path, None, false)
}

fn load_picking(path: &Path, clip: Option<&str>, announce: bool) -> anyhow::Result<Loaded> {
    let (dir, checkpoint) = locate(path)?;
    let config = RunConfig::from_run_file(&dir.join(CONFIG_FILE))?;
    let motion = resolve_motions(&config.run.motion)?;
    let clip = pick_clip(&motion.set, clip, &motion.name, announce)?;
    let setup = Setup::new(config, motion.name.clone(), motion.set, true)?;
    let trainer = Trainer::load_checkpoint(
        &checkpoint,
        setup.task_of(false, setup.config.run.num_envs)?,
    )
    .map_err(|e| bad_input(e.to_string()))?;
    Ok(Loaded {
        dir,
        checkpoint,
        motion_name: motion.name,
        clip,
        setup,
        trainer,
    })
}

/// One evaluation episode of the run at `path` (mean action), at most `steps` policy steps:
/// its frames, and what was run, for messages. What `stride render` draws.
pub fn rollout(
    source: RolloutSource<'_>,
    steps: usize,
    phase: Phase,
    seed: u64,
    clip: Option<&str>,
    steering: &SteerArgs,
) -> anyhow::Result<(Frames, String)> {
    let subject = Subject::load(source, None, clip)?;
    let mut env = eval_task(&subject.setup, 1, phase, seed, subject.clip.index)?;
    let (report, commands) = if steering.steer {
        let mut probe =
            crate::steer_eval::steered(&mut env, &subject.setup, steering, seed, &subject.source)?;
        let report = subject.evaluate(&mut env, 1, steps, |task, buffers| {
            probe.after_step(task, buffers)
        })?;
        (report, Some(probe.directions().to_vec()))
    } else {
        let report = subject.evaluate(&mut env, 1, steps, |_, _| Ok(()))?;
        (report, None)
    };
    let mut frames = Frames::from_trajectory(&report.trajectory, subject.setup.humanoid.nq());
    frames.commands = commands;
    let ended = if frames.poses.len() + 1 < steps {
        format!(
            ", which fell after {:.1} s",
            frames.poses.len() as f64 / 30.0
        )
    } else {
        String::new()
    };
    let commanded = match (steering.steer, &steering.headings) {
        (false, _) => String::new(),
        (true, Some(text)) => format!(", steered by {text}"),
        (true, None) => format!(", steered by commands of seed {seed}"),
    };
    let what = format!(
        "{} (iteration {}) on {} {}{commanded}{ended}",
        subject.source.display(),
        subject.iterations,
        subject.clip.describe(&subject.motion_name),
        phase.describe(seed)
    );
    Ok((frames, what))
}

/// What [`rollout`] runs: a run directory or checkpoint, an exported `.onnx` policy, or the
/// policy shipped for a motion.
#[derive(Clone, Copy)]
pub enum RolloutSource<'a> {
    Run(&'a Path),
    Exported(&'a Path),
    Pretrained(&'a str),
}

/// The clip an evaluation runs on.
struct PickedClip {
    index: usize,
    /// Ends the output files' stems: `-NAME` for a clip of a dataset, else nothing.
    suffix: String,
    /// Of a dataset, the clip's name, for messages.
    of_dataset: Option<String>,
}

impl PickedClip {
    fn describe(&self, motion: &str) -> String {
        match &self.of_dataset {
            Some(clip) => format!("clip `{clip}` of {motion}"),
            None => motion.to_owned(),
        }
    }
}

/// `--clip NAME` in the run's set of clips: required to be one of a dataset's (clip 0 when not
/// given, said where `announce`), and for one clip only its own name.
fn pick_clip(
    set: &sim::MotionSet,
    asked: Option<&str>,
    motion: &str,
    announce: bool,
) -> anyhow::Result<PickedClip> {
    let names = || set.names().join(", ");
    if set.len() == 1 {
        if let Some(asked) = asked.filter(|a| *a != set.name(0) && *a != motion) {
            return Err(bad_input(format!(
                "--clip {asked}: this run trained on one clip, {motion}"
            )));
        }
        return Ok(PickedClip {
            index: 0,
            suffix: String::new(),
            of_dataset: None,
        });
    }
    let index = match asked {
        Some(name) => set.index_of(name).ok_or_else(|| {
            bad_input(format!(
                "--clip {name}: not a clip of {motion}; its clips are {}",
                names()
            ))
        })?,
        None => {
            if announce {
                eprintln!(
                    "stride: {motion} has {} clips ({}); evaluating the first, `{}` (--clip NAME picks another)",
                    set.len(),
                    names(),
                    set.name(0)
                );
            }
            0
        }
    };
    Ok(PickedClip {
        index,
        suffix: format!("-{}", set.safe_name(index)),
        of_dataset: Some(set.name(index).to_owned()),
    })
}

/// The speed ratio's target, as printed: `target 0.90–1.10`.
fn speed_target() -> String {
    format!(
        "target {:.2}–{:.2}",
        1.0 - SPEED_TOLERANCE,
        1.0 + SPEED_TOLERANCE
    )
}

/// A figure as `format` writes it, or a dash where there is none.
fn show(value: Option<f64>, format: impl Fn(f64) -> String) -> String {
    value.map_or("–".into(), format)
}

/// The evaluation environments: [`Setup::task_of`]'s evaluation task (the run's environment
/// settings, episodes from the clip's start), switched to random starts for
/// [`Phase::Random`]. Going through `task_of` keeps one way of building the run's
/// environments, so evaluation cannot drift from what training configured; only the reset
/// mode and its seed differ.
fn eval_task(
    setup: &Setup,
    num_envs: usize,
    phase: Phase,
    seed: u64,
    clip: usize,
) -> anyhow::Result<HumanoidTask> {
    let mut task = setup.task_of(true, num_envs)?;
    if phase == Phase::Random {
        task.set_reset_mode(sim::ResetMode::ReferenceStateInit, seed)
            .map_err(|e| anyhow::anyhow!("env: {e}"))?;
    }
    task.set_fixed_clip(Some(clip))
        .map_err(|e| anyhow::anyhow!("env: {e}"))?;
    Ok(task)
}

/// The run directory and checkpoint that `path` names (a run directory or a checkpoint file).
fn locate(path: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    let (dir, checkpoint) = if path.is_dir() {
        (path.to_path_buf(), path.join(CHECKPOINT_FILE))
    } else if path.is_file() {
        let dir = crate::output::folder_of(path);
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

#[cfg(test)]
mod final_check_tests {
    use super::*;

    #[test]
    fn the_line_says_whether_the_policy_stands_and_suggests_a_round_budget() {
        let dir = Path::new("runs/cartwheel");
        let fell = FinalCheck {
            clips: 1,
            episodes: 5,
            falls: 5,
            fall_causes: FallCause::from_counts(&[("right_knee".into(), 3), ("chest".into(), 2)]),
            episode_seconds: 5.07,
            pose_error: 0.241,
        };
        let line = final_check_line(&fell, dir, 6_000_640);
        assert!(
            line.contains(
                "all 5 episodes from the clip's start fell (right_knee 3, chest 2), after 5.1 s"
            ),
            "{line}"
        );
        assert!(
            line.contains("--resume runs/cartwheel --samples 12000000`"),
            "{line}"
        );
        let some = FinalCheck {
            falls: 2,
            fall_causes: Vec::new(),
            ..fell.clone()
        };
        let line = final_check_line(&some, dir, 1_600_512);
        assert!(
            line.contains("2 of 5") && line.contains("--samples 3200000"),
            "{line}"
        );
        let none = FinalCheck {
            falls: 0,
            ..some.clone()
        };
        let line = final_check_line(&none, dir, 1_000);
        assert!(
            line.starts_with("check: 0 of 5") && !line.contains("--samples"),
            "{line}"
        );
        let dataset = FinalCheck {
            clips: 3,
            episodes: 15,
            ..none.clone()
        };
        let line = final_check_line(&dataset, dir, 1_000);
        assert!(
            line.starts_with("check: 0 of 15 episodes from the starts of its 3 clips fell"),
            "{line}"
        );
        assert_eq!(twice_rounded(1_000), 100_000);
    }

    fn report(episodes: usize, falls: usize, length: f64, pose: f64) -> amp::EvalReport {
        amp::EvalReport {
            episodes,
            falls,
            episode_length: length,
            fall_causes: vec![("chest".into(), falls)],
            extra: vec![("pose_error".into(), pose)],
            ..Default::default()
        }
    }

    #[test]
    fn a_tally_sums_the_clips_falls_and_averages_their_figures() {
        let mut knees = report(10, 4, 30.0, 0.2);
        knees.fall_causes = vec![("right_knee".into(), 3), ("chest".into(), 1)];
        let tally = ClipTally::of(&[
            report(10, 2, 60.0, 0.1),
            knees,
            report(20, 0, 90.0, f64::NAN),
        ]);
        assert_eq!((tally.clips, tally.episodes, tally.falls), (3, 40, 6));
        assert_eq!(
            tally.fall_causes,
            [("chest".to_owned(), 3), ("right_knee".to_owned(), 3)],
            "most first, ties by name"
        );
        assert!((tally.episode_length - 67.5).abs() < 1e-12, "{tally:?}");
        // The clip without a finite pose error is left out of the mean, not counted as 0.
        assert!(
            (tally.pose_error.unwrap() - 0.15).abs() < 1e-12,
            "{tally:?}"
        );
        assert_eq!(ClipTally::of(&[]).pose_error, None);
    }
}
