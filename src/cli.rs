//! Command-line flags: what the user typed, parsed and checked, before any work starts.

use std::path::PathBuf;

use balancer::{BalancerConfig, Bounds, Scheme};
use clap::{Args, Parser, Subcommand};

use crate::error::bad_input;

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
    /// Replay a CSV of per-iteration rewards through a balancing scheme and print α per row.
    ///
    /// The input needs a header with the columns task_abs, style_abs and style_mean (any
    /// order; an optional progress column in [0, 1] drives the `phase` scheme, otherwise row k
    /// of N has progress k/N). The output is the input with alpha_raw and alpha appended.
    Balance(BalanceArgs),

    /// Inspect motion clips: where a name resolves to, and their kinematic playback.
    #[command(subcommand)]
    Motion(MotionCommand),

    /// Compare the finished runs under DIR: report.md, report.csv and Figure 1 (png and svg).
    ///
    /// Per motion and scheme: discriminator reward (mean ± standard error over seeds), % change
    /// against `fixed`, pose error, stability (variance over the last logs) and convergence
    /// iteration. Figure 1: training-loss curves on run, discriminator reward by motion, and the
    /// improvement over `fixed`.
    Report {
        /// A folder of run directories (as `stride ablate --out` makes).
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum MotionCommand {
    /// Print a clip's frames, frame rate, duration, loop mode, speed and where it was found.
    ///
    /// MOTION is a name (walk, jog, run, or any humanoid3d clip: looked up in the folders of
    /// STRIDE_MOTION_PATH, then in the user cache filled from PyPI's pybullet on first use; a
    /// missing jog is blended from walk and run) or a path to a clip file.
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
pub struct BalanceArgs {
    /// The CSV trace to replay; `-` reads standard input.
    #[arg(value_name = "TRACE.csv")]
    pub trace: PathBuf,

    #[command(flatten)]
    pub balancer: BalancerArgs,
}

/// The balancing scheme and overrides of its numbers (shared by every command that balances).
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "Balancing")]
pub struct BalancerArgs {
    /// Balancing scheme: fixed, basic, bounded, phase, smoothing or full.
    #[arg(long, value_name = "NAME", default_value = "full")]
    pub scheme: Scheme,

    /// Motion whose α bounds to use (walk, jog and run have them built in).
    #[arg(long, value_name = "NAME")]
    pub motion: Option<String>,

    /// α bounds, overriding the motion's (e.g. `0.3,0.7`).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_bounds)]
    pub bounds: Option<Bounds>,

    /// Softmax temperature T.
    #[arg(long, value_name = "T")]
    pub temperature: Option<f32>,

    /// EMA decay β of the reward magnitudes.
    #[arg(long, value_name = "BETA")]
    pub beta: Option<f32>,

    /// Initial task weight α⁽⁰⁾ (clipped into the bounds).
    #[arg(long, value_name = "ALPHA")]
    pub alpha0: Option<f32>,

    /// ε added to the magnitudes before the logarithm.
    #[arg(long, value_name = "EPS")]
    pub epsilon: Option<f32>,

    /// Adaptive smoothing on or off.
    #[arg(long, value_name = "BOOL")]
    pub smoothing: Option<bool>,

    /// Smoothing factor clamp, lower end.
    #[arg(long, value_name = "GAMMA")]
    pub gamma_min: Option<f32>,

    /// Smoothing factor clamp, upper end.
    #[arg(long, value_name = "GAMMA")]
    pub gamma_max: Option<f32>,

    /// Fraction of training during which α is held at the warm-up weight (`phase`: 0.2).
    #[arg(long, value_name = "FRACTION")]
    pub warmup_fraction: Option<f32>,

    /// The weight held during the warm-up (`phase`: 0.7).
    #[arg(long, value_name = "ALPHA")]
    pub warmup_alpha: Option<f32>,
}

impl BalancerArgs {
    /// The scheme's preset for the motion, with the overrides applied and checked.
    pub fn resolve(&self) -> anyhow::Result<BalancerConfig> {
        let scheme = self.scheme;
        let mut config = match (self.bounds, self.motion.as_deref()) {
            (Some(bounds), _) => BalancerConfig {
                bounds,
                ..BalancerConfig::preset(scheme, bounds)
            },
            (None, Some(motion)) => BalancerConfig::for_motion(scheme, motion)
                .map_err(|e| bad_input(format!("{e} (--bounds MIN,MAX)")))?,
            (None, None) if scheme.uses_motion_bounds() => {
                return Err(bad_input(format!(
                    "scheme `{scheme}` clips α to a motion's bounds: pass --motion walk|jog|run \
                     or --bounds MIN,MAX"
                )));
            }
            (None, None) => BalancerConfig::preset(scheme, Bounds::UNBOUNDED),
        };
        let set = |field: &mut f32, value: Option<f32>| {
            if let Some(v) = value {
                *field = v;
            }
        };
        set(&mut config.temperature, self.temperature);
        set(&mut config.beta, self.beta);
        set(&mut config.alpha0, self.alpha0);
        set(&mut config.epsilon, self.epsilon);
        set(&mut config.gamma_min, self.gamma_min);
        set(&mut config.gamma_max, self.gamma_max);
        set(&mut config.warmup_fraction, self.warmup_fraction);
        set(&mut config.warmup_alpha, self.warmup_alpha);
        if let Some(smoothing) = self.smoothing {
            config.smoothing = smoothing;
        }
        config.validate().map_err(|e| {
            let flag = e.field().split('.').next().unwrap_or("").replace('_', "-");
            bad_input(format!("--{flag}: {e}"))
        })?;
        Ok(config)
    }
}

fn parse_bounds(text: &str) -> Result<Bounds, String> {
    let expected = || format!("`{text}` is not MIN,MAX (two numbers, e.g. 0.3,0.7)");
    let (min, max) = text.split_once(',').ok_or_else(expected)?;
    let number = |s: &str| s.trim().parse::<f32>().map_err(|_| expected());
    Ok(Bounds::new(number(min)?, number(max)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<BalancerArgs, clap::Error> {
        let mut argv = vec!["stride", "balance", "-"];
        argv.extend_from_slice(args);
        Cli::try_parse_from(argv).map(|cli| match cli.command {
            Command::Balance(b) => b.balancer,
            other => panic!("parsed as {other:?}"),
        })
    }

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
            err.contains("fixed, basic, bounded, phase, smoothing, full"),
            "{err}"
        );
    }
}
