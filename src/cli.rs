//! Command-line flags: what the user typed, parsed and checked, before any work starts.

use std::path::PathBuf;

use balancer::{BalancerConfig, Scheme};
use clap::{Args, Parser, Subcommand};

use crate::config::BalancerOverrides;

/// Trains a simulated humanoid to imitate motion clips with AMP and PPO, balancing the task and
/// style rewards with bounded dynamic loss balancing.
#[derive(Debug, Parser)]
#[command(name = "stride", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train the humanoid to imitate a motion.
    ///
    /// The run directory (--out, default runs/<motion>-<scheme>-<seed>-<time>) receives the
    /// resolved config.toml, metrics.csv (one row per log), checkpoint.ckpt and summary.json.
    /// Ctrl-C stops after the current iteration and writes a checkpoint; --resume continues.
    Train(TrainArgs),

    /// Evaluate a trained policy with the mean action, from the clip's start or (--phase
    /// random) from random clip times, one episode per environment.
    ///
    /// Prints and writes (eval.json, or eval-random.json, in the run directory) falls, pose
    /// error, distance against the clip's, speed against the clip's, sideways drift, the
    /// rewards and the episode length, and the first episode's trajectory.csv
    /// (trajectory-random.csv): time, qpos, reference qpos.
    Eval(EvalArgs),

    /// Write a trained policy as ONNX with its contract: policy.onnx (raw observation in,
    /// mean action out, the normaliser inside) and policy.json (every observation and action
    /// number, the PD gains and limits, the rates, the clips and configuration, the file's
    /// sha256). `stride eval --policy policy.onnx` runs it from those files alone.
    Export(ExportArgs),

    /// Run the paper's grid: every motion × scheme × seed, each a `stride train` in
    /// OUT/<motion>-<scheme>-<seed>. Complete runs are skipped and stopped ones resumed, so
    /// running the same command again continues a stopped ablation. `--slurm` submits the
    /// grid as a Slurm job array instead; `--status OUT` says where every cell stands.
    /// Compare with `report`.
    Ablate(AblateArgs),

    /// Replay a CSV of per-iteration rewards through a balancing scheme and print α per row.
    ///
    /// The input needs a header with the columns task_abs, style_abs and style_mean (any
    /// order; an optional progress column in [0, 1] drives the `phase` scheme, otherwise row k
    /// of N has progress k/N). The output is the input with alpha_raw and alpha appended.
    Balance(BalanceArgs),

    /// Inspect motion clips: where a name resolves to, and their kinematic playback.
    #[command(subcommand)]
    Motion(MotionCommand),

    /// Compare the finished runs under DIR (or several DIRs, into --out): report.md,
    /// report.csv, Figure 1 and α over training (alpha.png), each as png and svg.
    ///
    /// Per motion, scheme and swept setting: discriminator reward (mean ± standard error over
    /// seeds), % change against `fixed`, pose error, falls, the evaluation's pose error,
    /// time-warped position error and falls, α, stability and convergence; the paper's
    /// claims judged; each swept value against its reference, and Section 6.3's claims.
    /// Figure 1: training-loss curves on run, discriminator reward by motion, and the
    /// improvement over `fixed`.
    Report {
        /// Folders of run directories (as `stride ablate --out` makes); several are reported
        /// together.
        #[arg(value_name = "DIR", required = true)]
        dirs: Vec<PathBuf>,

        /// Where the report goes (default: the one folder given; needed for several).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },

    /// Draw a policy beside its reference (a run directory or checkpoint), or a clip's
    /// playback, with MuJoCo's renderer: an animated GIF, a PNG filmstrip or an MP4.
    ///
    /// Offscreen through EGL (Mesa's software rasteriser where there is no GPU): on Debian,
    /// apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgles2.
    Render(RenderArgs),

    /// Draw learning curves over samples — episode length, falls, pose error, task and style
    /// reward, α — of one or several runs, overlaid (each point the mean of 20 logs).
    ///
    /// Writes a PNG and the SVG beside it: --out, or RUN_DIR/curves.png for one run (which
    /// `train` also keeps up to date at each checkpoint), or ./curves.png for several.
    Plot {
        /// Run directories (each with a metrics.csv).
        #[arg(value_name = "RUN_DIR", required = true)]
        dirs: Vec<PathBuf>,
        /// The PNG to write (the .svg goes beside it).
        #[arg(long, value_name = "FILE.png")]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
pub enum MotionCommand {
    /// Print a clip's frames, frame rate, duration, loop mode, speed and where it was found.
    ///
    /// MOTION is a name (walk, jog, run, or any humanoid3d clip: looked up in the folders of
    /// STRIDE_MOTION_PATH, then among the clips shipped with stride (DeepMimic's jog), then in
    /// the user cache filled from PyPI's pybullet on first use) or a path to a clip file.
    Info {
        /// A motion name or a clip file's path.
        #[arg(value_name = "NAME|PATH")]
        motion: String,
    },
    /// Write the kinematic playback of a clip as CSV: time, MuJoCo qpos (named columns) and
    /// the height of the lowest foot point.
    Play(PlayArgs),
}

#[derive(Debug, Args)]
pub struct PlayArgs {
    /// A motion name or a clip file's path.
    #[arg(value_name = "NAME|PATH")]
    pub motion: String,

    /// The CSV file to write.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,

    /// Samples per second.
    #[arg(long, default_value_t = 30.0, value_name = "HZ")]
    pub fps: f64,

    /// Seconds to play (default: one cycle); looping clips carry on past their end.
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The motion: walk, jog, run, any humanoid3d clip name, or a clip file's path.
    #[arg(long, value_name = "NAME|PATH")]
    pub motion: Option<String>,

    /// Balancing scheme: fixed, basic, bounded, phase, smoothing, full or auto.
    #[arg(long, value_name = "NAME")]
    pub scheme: Option<Scheme>,

    /// A TOML configuration (see configs/): the defaults, then this file, then the flags.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,

    /// Seed of everything random in the run.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,

    /// Train for this many PPO iterations.
    #[arg(long, value_name = "N", conflicts_with = "samples")]
    pub iterations: Option<u64>,

    /// Train for this many environment steps.
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,

    /// Worker threads (0: every core).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// The run directory to create.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Continue the run in DIR from its checkpoint (with --iterations/--samples: to a new
    /// budget).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,

    /// Plain progress lines instead of a progress bar.
    #[arg(long)]
    pub quiet: bool,

    /// Write no TensorBoard event files (`run.tensorboard = false`).
    #[arg(long)]
    pub no_tensorboard: bool,

    /// Steer: the reference turns to commanded headings drawn during training, and the policy
    /// sees the command (`steer.enabled = true`; the `[steer]` section sets the rest).
    #[arg(long)]
    pub steer: bool,

    /// Start from the networks and normalisers of another run (a run directory or checkpoint)
    /// of the same network sizes, e.g. an imitation run for a steered one (the command's
    /// inputs start with zero weights); optimisers, replay buffer and balancer start fresh.
    /// An exported policy (`FILE.onnx` with its contract, or `pretrained`: the one shipped
    /// for --motion) gives the policy and its normaliser (and the value function if it was
    /// exported with it); the rest starts fresh.
    #[arg(long, value_name = "RUN|FILE.onnx|pretrained")]
    pub init: Option<PathBuf>,

    /// Set a configuration key (repeatable), as in a config file: `balancer.beta=0.85`,
    /// `train.style_reward=log`, `balancer.bounds={min=0.2,max=0.8}`. Applied after
    /// --config and before the other flags.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,

    #[command(flatten)]
    pub overrides: BalancerOverrides,
}

impl TrainArgs {
    /// The budget the flags ask for, if any.
    pub fn budget(&self) -> anyhow::Result<Option<amp::Budget>> {
        let budget = match (self.iterations, self.samples) {
            (Some(n), _) => Some(amp::Budget::Iterations(n)),
            (None, Some(n)) => Some(amp::Budget::Samples(n)),
            (None, None) => None,
        };
        if matches!(
            budget,
            Some(amp::Budget::Iterations(0) | amp::Budget::Samples(0))
        ) {
            return Err(crate::error::bad_input(
                "--iterations/--samples must be at least 1",
            ));
        }
        Ok(budget)
    }
}

#[derive(Debug, Args)]
pub struct AblateArgs {
    /// Motions, comma-separated.
    #[arg(long, default_value = "walk,jog,run", value_name = "LIST")]
    pub motions: String,

    /// Schemes, comma-separated.
    #[arg(
        long,
        default_value = "fixed,basic,bounded,phase,smoothing,auto",
        value_name = "LIST"
    )]
    pub schemes: String,

    /// Seeds per motion and scheme (seeds 0 to N−1).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub seeds: u64,

    /// Runs at a time; the cores are shared among them.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub jobs: usize,

    /// Threads per run (default: the cores divided among the jobs).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// A TOML configuration for every run.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,

    /// Sweep a configuration key across the grid (repeatable; keys are crossed):
    /// `balancer.beta=0.85,0.9,0.95`, `balancer.bounds={min=0.2,max=0.6},{min=0.2,max=0.8}`.
    #[arg(long = "set", value_name = "KEY=V1,V2,…")]
    pub set: Vec<String>,

    /// Every cell trains steered (`train --steer`) and is also evaluated steered
    /// (`eval-steer.json`: `eval --steer`, 10 episodes of 20 s, the commands of seed 0).
    #[arg(long)]
    pub steer: bool,

    /// Start every cell from another run's networks (`train --init`): a run directory,
    /// checkpoint or exported policy in which `{motion}`, `{scheme}` and `{seed}` stand for
    /// the cell's, e.g. `runs/imitation/{motion}-full-{seed}` for a steered grid that starts
    /// each seed from its own imitation run, or `pretrained`. Every cell's path must exist.
    #[arg(long, value_name = "TEMPLATE")]
    pub init: Option<String>,

    /// Iterations per run (overrides the configuration's budget).
    #[arg(long, value_name = "N", conflicts_with = "samples")]
    pub iterations: Option<u64>,

    /// Environment steps per run (overrides the configuration's budget).
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,

    /// The folder of the grid's run directories.
    #[arg(long, value_name = "DIR", required_unless_present = "status")]
    pub out: Option<PathBuf>,

    /// Say how many cells of the grid in DIR are done, running, queued, stopped or failed,
    /// and list those not done.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "slurm"])]
    pub status: Option<PathBuf>,

    /// Submit the grid to Slurm as a job array (a task per unfinished cell, each resumable)
    /// instead of running it here.
    #[arg(long)]
    pub slurm: bool,

    /// Slurm partition of the job array.
    #[arg(long, value_name = "P", requires = "slurm")]
    pub partition: Option<String>,

    /// Slurm time limit of each task (`HH:MM:SS`, `D-HH:MM`, …).
    #[arg(long, value_name = "T", requires = "slurm")]
    pub time: Option<String>,

    /// CPUs of each Slurm task (and the threads of its run).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "slurm")]
    pub cpus_per_task: usize,

    /// Write OUT/ablate.sbatch without submitting it.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,

    /// Run one cell of the grid recorded in OUT, by index (what each Slurm task runs).
    #[arg(long, value_name = "I", hide = true, conflicts_with = "slurm")]
    pub task_index: Option<usize>,
}

impl AblateArgs {
    /// What `--slurm` asks of sbatch.
    pub fn slurm_options(&self) -> crate::slurm::SlurmOptions {
        crate::slurm::SlurmOptions {
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task,
            dry_run: self.dry_run,
        }
    }
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A run directory, or a checkpoint file inside one.
    #[arg(value_name = "RUN_DIR|CHECKPOINT")]
    pub run: PathBuf,

    /// The ONNX file to write (default: RUN_DIR/policy.onnx); the contract goes beside it
    /// with the extension .json.
    #[arg(long, value_name = "FILE.onnx")]
    pub out: Option<PathBuf>,

    /// Also output the value function, as a second output `value`.
    #[arg(long)]
    pub with_value: bool,

    /// Also write the discriminator, to NAME-disc.onnx beside the policy (input `amp_obs`,
    /// output `logit`); `eval --policy` then reports the discriminator reward.
    #[arg(long)]
    pub with_disc: bool,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A run directory, or a checkpoint file inside one.
    #[arg(value_name = "RUN_DIR|CHECKPOINT", required_unless_present = "policy")]
    pub run: Option<PathBuf>,

    /// Evaluate an exported policy instead (`stride export`'s FILE.onnx, its FILE.json
    /// contract beside it), run by tract; writes FILE-eval.json beside it. `pretrained`: the
    /// policy shipped with stride for --motion (walk, jog or run; default jog), writing
    /// pretrained-MOTION-eval.json in the working folder.
    #[arg(long, value_name = "FILE.onnx|pretrained", conflicts_with = "run")]
    pub policy: Option<PathBuf>,

    /// With --policy: the motion to run it on (default: the one it was trained on).
    #[arg(long, value_name = "NAME|PATH", requires = "policy")]
    pub motion: Option<String>,

    /// Episodes to evaluate.
    #[arg(long, default_value_t = 10, value_name = "K")]
    pub episodes: usize,

    /// Steps each environment may take at most (default: the episode time limit).
    #[arg(long, value_name = "N")]
    pub max_steps: Option<usize>,

    #[command(flatten)]
    pub episodes_from: EpisodeStart,

    /// Also draw the first episode beside its reference: eval.gif next to eval.json.
    #[arg(long)]
    pub render: bool,

    /// For a run trained on a dataset: evaluate each of its clips in turn as `--clip NAME`
    /// does (writing each clip's files), then print the falls of all of them and the mean
    /// over the clips of their pose (and, steered, heading) errors.
    #[arg(long, conflicts_with_all = ["clip", "policy"])]
    pub every_clip: bool,

    /// The reference's flights in these episodes (default: the run's `env.flight`): `clip`
    /// judges a run trained on physical flights against the clip's own; the files' names
    /// then end in `-flight-clip` (`-flight-physical` the other way round).
    #[arg(long, value_name = "clip|physical", value_parser = ["clip", "physical"])]
    pub flight: Option<String>,

    #[command(flatten)]
    pub steering: SteerArgs,
}

/// Commands for a policy trained with --steer (`eval` and `render`).
#[derive(Debug, Args)]
pub struct SteerArgs {
    /// For a run trained with --steer: episodes of 20 s under commands drawn from --seed as
    /// training draws them (or --headings); eval scores the heading error and writes
    /// eval-steer.json, render draws the command as an arrow on the floor.
    #[arg(long)]
    pub steer: bool,

    /// With --steer: the commands as `SECONDS:DEGREES,…` (e.g. `0:0,4:90,8:-45`; degrees
    /// from the clip's own direction of travel, times increasing) instead of random ones;
    /// eval writes eval-steer-schedule.json.
    #[arg(long, value_name = "SCHEDULE", requires = "steer")]
    pub headings: Option<String>,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// A run directory or checkpoint (its policy, run as `eval` runs it), an exported
    /// FILE.onnx, or a clip's name or path (its kinematic playback); with `--policy
    /// pretrained`, the motion whose shipped policy to draw (walk, jog or run).
    #[arg(
        value_name = "RUN_DIR|CHECKPOINT|FILE.onnx|CLIP",
        required_unless_present = "policy"
    )]
    pub source: Option<String>,

    /// An exported policy (`stride export`'s FILE.onnx with its contract), run by tract;
    /// `pretrained`: the policy shipped with stride for the motion given (default jog).
    #[arg(long, value_name = "FILE.onnx|pretrained")]
    pub policy: Option<PathBuf>,

    /// The picture to write: .gif (animated, looping), .png (a filmstrip of --frames frames
    /// side by side) or .mp4 (needs ffmpeg). Default: RUN_DIR/render.gif, or CLIP.gif.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Seconds of simulated time, at 30 frames per second.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub seconds: f64,

    /// Where the camera looks from; it follows the root.
    #[arg(long, value_enum, default_value_t = Camera::Track)]
    pub camera: Camera,

    /// Picture size in pixels.
    #[arg(long, default_value = "640x360", value_name = "WxH")]
    pub size: String,

    /// Leave out the reference's translucent ghost beside the character.
    #[arg(long)]
    pub no_ghost: bool,

    /// Frames of a .png filmstrip, evenly spread over the seconds.
    #[arg(long, default_value_t = 6, value_name = "N")]
    pub frames: usize,

    #[command(flatten)]
    pub episodes_from: EpisodeStart,

    #[command(flatten)]
    pub steering: SteerArgs,
}

/// Where a policy's evaluation episodes start (`eval` and `render`).
#[derive(Debug, Args)]
pub struct EpisodeStart {
    /// Where episodes start: `start` (the clip's start; eval writes eval.json and
    /// trajectory.csv) or `random` (random clip times seeded by --seed; eval-random.json and
    /// trajectory-random.csv).
    #[arg(long, value_enum, default_value_t = crate::eval::Phase::Start, value_name = "PHASE")]
    pub phase: crate::eval::Phase,

    /// Seed of the random start times of `--phase random` (environment i draws from its own
    /// stream of this seed, so an evaluation repeats exactly).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub seed: u64,

    /// For a run trained on a dataset: the clip to run, by its name in the dataset (default:
    /// the first). eval writes eval-NAME.json and trajectory-NAME.csv.
    #[arg(long, value_name = "NAME")]
    pub clip: Option<String>,
}

/// `--camera`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Camera {
    /// From behind and to the right, a little above.
    Track,
    /// From the character's right side.
    Side,
    /// From in front.
    Front,
    /// From high above, looking steeply down: the way to see a steered turn.
    Above,
}

impl Camera {
    pub fn view(self) -> sim::render::CameraView {
        match self {
            Camera::Track => sim::render::CameraView::Track,
            Camera::Side => sim::render::CameraView::Side,
            Camera::Front => sim::render::CameraView::Front,
            Camera::Above => sim::render::CameraView::Above,
        }
    }
}

#[derive(Debug, Args)]
pub struct BalanceArgs {
    /// The CSV trace to replay; `-` reads standard input.
    #[arg(value_name = "TRACE.csv")]
    pub trace: PathBuf,

    #[command(flatten)]
    pub balancer: BalancerArgs,
}

/// The balancing scheme and overrides of its numbers, for `stride balance`.
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Balancing")]
pub struct BalancerArgs {
    /// Balancing scheme: fixed, basic, bounded, phase, smoothing, full or auto.
    #[arg(long, value_name = "NAME", default_value = "full")]
    pub scheme: Scheme,

    /// Motion whose α bounds to use (walk, jog and run have them built in; any other motion
    /// gets [0.3, 0.7]).
    #[arg(long, value_name = "NAME")]
    pub motion: Option<String>,

    #[command(flatten)]
    pub overrides: BalancerOverrides,
}

impl BalancerArgs {
    /// The scheme's preset for the motion, with the overrides applied and checked.
    pub fn resolve(&self) -> anyhow::Result<BalancerConfig> {
        self.overrides
            .resolve(self.scheme, self.motion.as_deref(), true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<BalancerArgs, clap::Error> {
        let mut argv = vec!["stride", "balance", "-"];
        argv.extend_from_slice(args);
        Cli::try_parse_from(argv).map(|cli| match cli.command {
            Command::Balance(b) => b.balancer,
            _ => panic!("not parsed as `balance`"),
        })
    }

    use crate::config::parse_bounds;
    use balancer::Bounds;

    #[test]
    fn bounds_parse_as_two_numbers() {
        assert_eq!(parse_bounds("0.3,0.7"), Ok(Bounds::new(0.3, 0.7)));
        assert_eq!(parse_bounds(" 0.2 , 0.6 "), Ok(Bounds::new(0.2, 0.6)));
        assert!(parse_bounds("0.3").is_err());
        assert!(parse_bounds("a,b").unwrap_err().contains("a,b"));
    }

    #[test]
    fn motion_bound_schemes_need_a_motion_or_bounds() {
        let err = parse(&["--scheme", "bounded"])
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(err.to_string().contains("--motion"), "{err}");
        assert!(parse(&["--scheme", "basic"]).unwrap().resolve().is_ok());
        let custom = parse(&["--scheme", "full", "--bounds", "0.1,0.2"]).unwrap();
        assert_eq!(custom.resolve().unwrap().bounds, Bounds::new(0.1, 0.2));
    }

    #[test]
    fn overrides_replace_preset_numbers() {
        let args = parse(&[
            "--motion",
            "run",
            "--temperature",
            "3",
            "--smoothing",
            "false",
        ])
        .unwrap();
        let config = args.resolve().unwrap();
        assert_eq!(config.temperature, 3.0);
        assert!(!config.smoothing);
        assert_eq!(config.bounds, Bounds::new(0.2, 0.6));
    }

    #[test]
    fn invalid_overrides_name_the_flag() {
        let err = parse(&["--motion", "walk", "--beta", "1.5"])
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(err.to_string().starts_with("--beta: beta is 1.5"), "{err}");
        let err = parse(&["--bounds", "0.8,0.2"])
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(err.to_string().starts_with("--bounds:"), "{err}");
    }

    #[test]
    fn unknown_schemes_list_the_valid_ones() {
        let err = parse(&["--scheme", "magic"]).unwrap_err().to_string();
        assert!(
            err.contains("fixed, basic, bounded, phase, smoothing, full, auto"),
            "{err}"
        );
    }
}
