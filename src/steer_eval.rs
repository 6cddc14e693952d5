//! `stride eval --steer`: a steered policy's episodes of 20 s under commands drawn from
//! `--seed` (training's rule) or a `--headings` schedule, scored by how well the character
//! goes where it is told. The heading error is the mean |commanded − travelled direction|
//! over the steps from 1 s after each command change, the travelled direction being the root's
//! horizontal displacement over the last half second; the speed compares that displacement's
//! length with the reference root's over the same steps (the clip's speed along its turned
//! path). The turned reference is scored by the same measure over the same steps: it turns at a
//! bounded rate and its root sways with the stride, so its own error is the floor of what a
//! character that follows it exactly would score. Each command of each episode is a row of
//! `eval-steer.json`.

use std::collections::VecDeque;
use std::path::Path;

use amp::{HumanoidTask, StepBuffers, TrainError};
use serde::Serialize;

use crate::cli::SteerArgs;
use crate::error::bad_input;
use crate::train::Setup;

/// Seconds of a steered evaluation episode (DeepMimic's episode length).
pub const STEER_EPISODE_SECONDS: f64 = 20.0;
/// The heading error counts from this long after a command change.
const SETTLE_SECONDS: f64 = 1.0;
/// The travelled direction is the displacement over this long.
const WINDOW_SECONDS: f64 = 0.5;
/// Target of the mean heading error, degrees.
pub const HEADING_TARGET_DEG: f64 = 10.0;

/// One entry of `--headings`: from `time` seconds into the episode, the command `degrees`
/// (relative to the clip's own direction of travel).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Heading {
    pub time: f64,
    pub degrees: f64,
}

/// Parses `--headings "0:0,4:90,8:-45"` (seconds:degrees, times increasing from 0); the error
/// names the entry.
pub fn parse_headings(text: &str) -> anyhow::Result<Vec<Heading>> {
    let mut out: Vec<Heading> = Vec::new();
    for (k, entry) in text.split(',').map(str::trim).enumerate() {
        let bad = |why: String| bad_input(format!("--headings: entry {} `{entry}`: {why}", k + 1));
        let (time, degrees) = entry
            .split_once(':')
            .ok_or_else(|| bad("expected SECONDS:DEGREES, e.g. `4:90`".into()))?;
        let number = |s: &str, what: &str| -> anyhow::Result<f64> {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("`{}` is not a finite number of {what}", s.trim())))
        };
        let time = number(time, "seconds")?;
        let degrees = number(degrees, "degrees")?;
        if time < 0.0 {
            return Err(bad("a time before the episode's start".into()));
        }
        if let Some(last) = out.last()
            && time <= last.time
        {
            return Err(bad(format!(
                "times must increase; the entry before is at {} s",
                last.time
            )));
        }
        out.push(Heading { time, degrees });
    }
    Ok(out)
}

/// The command of `schedule` at `time` (degrees): the last entry at or before it, 0 before
/// the first.
fn scheduled(schedule: &[Heading], time: f64) -> f64 {
    schedule
        .iter()
        .take_while(|h| h.time <= time + 1e-9)
        .last()
        .map_or(0.0, |h| h.degrees)
}

/// Makes `task` (the evaluation environments of `setup`, the run of `policy`) steered:
/// episodes of [`STEER_EPISODE_SECONDS`] under the commands of `args.headings` or, without a
/// schedule, drawn from `seed` as training draws them. Returns the probe that follows them;
/// refuses a bad schedule (naming the entry) and a run that was not trained with --steer.
pub fn steered(
    task: &mut HumanoidTask,
    setup: &Setup,
    args: &SteerArgs,
    seed: u64,
    policy: &Path,
) -> anyhow::Result<SteerProbe> {
    let schedule = args.headings.as_deref().map(parse_headings).transpose()?;
    if !setup.config.steer.enabled {
        return Err(bad_input(format!(
            "--steer: {} was not trained with --steer; its policy has no command to follow",
            policy.display()
        )));
    }
    let external = schedule.is_some();
    task.reconfigure(
        |config| sim::EnvConfig {
            episode_seconds: STEER_EPISODE_SECONDS,
            steer: config.steer.map(|steer| sim::SteerConfig {
                commands: if external {
                    sim::Commands::External
                } else {
                    sim::Commands::Random
                },
                ..steer
            }),
            ..config
        },
        seed,
    )
    .map_err(|e| anyhow::anyhow!("env: {e}"))?;
    let source = args
        .headings
        .clone()
        .unwrap_or_else(|| format!("seed {seed}"));
    Ok(SteerProbe::new(task, schedule, source))
}

/// One command of one episode in `eval-steer.json`.
#[derive(Clone, Debug, Serialize)]
pub struct CommandRow {
    /// The episode (the environment it ran in).
    pub episode: usize,
    /// When the command was given, seconds into the episode.
    pub start_s: f64,
    /// The command, degrees from the clip's own direction of travel.
    pub command_deg: f64,
    /// The mean heading error from 1 s after the command to the next (degrees); `null` when
    /// the command held for less than that.
    pub heading_error_deg: Option<f64>,
    /// The turned reference's own heading error over the same steps (degrees).
    pub reference_heading_error_deg: Option<f64>,
    /// The character's speed against the reference's over the same steps.
    pub speed_ratio: Option<f64>,
}

/// The steering figures of an evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct SteerFigures {
    /// Where the commands came from: `seed N` or the schedule as given.
    pub commands: String,
    /// Mean heading error over every counted step (degrees).
    pub heading_error_deg: Option<f64>,
    /// The turned reference's own mean heading error over the same steps (degrees): the
    /// floor of the measure (its turns' lag and its stride's sway).
    pub reference_heading_error_deg: Option<f64>,
    /// The character's speed against the reference's, over the counted steps.
    pub speed_ratio: Option<f64>,
    /// Each command of each counted episode.
    pub rows: Vec<CommandRow>,
}

#[derive(Default)]
struct Sums {
    error: f64,
    reference_error: f64,
    steps: u64,
    travelled: f64,
    reference: f64,
}

impl Sums {
    fn add(&mut self, other: &Sums) {
        self.error += other.error;
        self.reference_error += other.reference_error;
        self.steps += other.steps;
        self.travelled += other.travelled;
        self.reference += other.reference;
    }

    fn heading_error(&self) -> Option<f64> {
        (self.steps > 0).then(|| self.error / self.steps as f64)
    }

    fn reference_heading_error(&self) -> Option<f64> {
        (self.steps > 0).then(|| self.reference_error / self.steps as f64)
    }

    fn speed_ratio(&self) -> Option<f64> {
        (self.reference > 1e-9).then(|| self.travelled / self.reference)
    }
}

/// One environment's episode so far.
struct Track {
    /// Policy steps into the episode; `None` before the call after the reset.
    steps: Option<u64>,
    /// The command now (radians) and when it came (step).
    command: f64,
    since: u64,
    /// The root's and the reference root's (x, y) over the last window.
    roots: VecDeque<([f64; 2], [f64; 2])>,
    /// The current command's sums.
    current: Sums,
    /// Whether this environment's first episode is over (only it counts).
    finished: bool,
}

/// Follows a steered evaluation step by step (its `after_step`), setting a schedule's
/// commands and measuring the heading.
pub struct SteerProbe {
    schedule: Option<Vec<Heading>>,
    dt: f64,
    tracks: Vec<Track>,
    rows: Vec<CommandRow>,
    total: Sums,
    source: String,
    /// Environment 0's commanded direction of travel (world yaw, rad) at each frame of its
    /// first episode: the reset's, then each step's, as the evaluation's trajectory records.
    directions: Vec<f64>,
}

impl SteerProbe {
    /// A probe of `task`'s steered environments: commands from `schedule`, or the
    /// environments' own draws when `None` (`source` says which).
    pub fn new(task: &HumanoidTask, schedule: Option<Vec<Heading>>, source: String) -> Self {
        let tracks = (0..task.envs().num_envs())
            .map(|_| Track {
                steps: None,
                command: f64::NAN,
                since: 0,
                roots: VecDeque::new(),
                current: Sums::default(),
                finished: false,
            })
            .collect();
        SteerProbe {
            schedule,
            dt: task.envs().envs()[0].policy_dt(),
            tracks,
            rows: Vec::new(),
            total: Sums::default(),
            source,
            directions: Vec::new(),
        }
    }

    /// Sets environment `e`'s scheduled command for step `step`, if there is a schedule.
    fn set_scheduled(&self, task: &mut HumanoidTask, e: usize, step: u64) -> anyhow::Result<()> {
        if let Some(schedule) = &self.schedule {
            let degrees = scheduled(schedule, step as f64 * self.dt);
            task.set_command(e, degrees.to_radians())
                .map_err(|e| anyhow::anyhow!("steer: {e}"))?;
        }
        Ok(())
    }

    /// What `evaluate_with` calls after the reset and after each step.
    pub fn after_step(
        &mut self,
        task: &mut HumanoidTask,
        buffers: &mut StepBuffers,
    ) -> Result<(), TrainError> {
        let window = (WINDOW_SECONDS / self.dt).round() as usize;
        let settle = (SETTLE_SECONDS / self.dt).round() as u64;
        let obs_dim = task.envs().obs_dim();
        for e in 0..self.tracks.len() {
            if self.tracks[e].finished {
                continue;
            }
            if buffers.done[e].is_done() {
                self.close_command(e);
                self.tracks[e].finished = true;
                continue;
            }
            let step = self.tracks[e].steps.map_or(0, |s| s + 1);
            self.tracks[e].steps = Some(step);
            if self.schedule.is_some() {
                self.set_scheduled(task, e, step)
                    .map_err(|err| TrainError::Inference(err.to_string()))?;
                // The policy acts next on the observation with the new command.
                let env = &task.envs().envs()[e];
                buffers.obs[e * obs_dim..(e + 1) * obs_dim].copy_from_slice(env.observation());
            }
            let env = &task.envs().envs()[e];
            let Some(steering) = env.steering() else {
                continue;
            };
            let (command, commanded) = (steering.command(), steering.commanded_direction());
            if e == 0 {
                self.directions.push(commanded);
            }
            if self.tracks[e].command.is_nan() {
                self.tracks[e].command = command;
            } else if command != self.tracks[e].command {
                self.close_command(e);
                let track = &mut self.tracks[e];
                track.command = command;
                track.since = step;
            }
            let track = &mut self.tracks[e];
            track.roots.push_back(roots(env));
            if track.roots.len() > window + 1 {
                track.roots.pop_front();
            }
            if step >= track.since + settle && track.roots.len() == window + 1 {
                let (first, first_ref) = track.roots[0];
                let (now, now_ref) = track.roots[window];
                track.current.error += heading_error_deg(first, now, commanded);
                track.current.reference_error += heading_error_deg(first_ref, now_ref, commanded);
                track.current.steps += 1;
                track.current.travelled += (now[0] - first[0]).hypot(now[1] - first[1]);
                track.current.reference +=
                    (now_ref[0] - first_ref[0]).hypot(now_ref[1] - first_ref[1]);
            }
        }
        Ok(())
    }

    /// Ends environment `e`'s current command: its row, its sums into the total.
    fn close_command(&mut self, e: usize) {
        let track = &mut self.tracks[e];
        let sums = std::mem::take(&mut track.current);
        self.rows.push(CommandRow {
            episode: e,
            start_s: track.since as f64 * self.dt,
            command_deg: track.command.to_degrees(),
            heading_error_deg: sums.heading_error(),
            reference_heading_error_deg: sums.reference_heading_error(),
            speed_ratio: sums.speed_ratio(),
        });
        self.total.add(&sums);
    }

    /// Environment 0's commanded direction (world yaw, rad) at each frame of its first
    /// episode's trajectory.
    pub fn directions(&self) -> &[f64] {
        &self.directions
    }

    /// The figures, once the evaluation is over (episodes still running are closed).
    pub fn finish(mut self) -> SteerFigures {
        for e in 0..self.tracks.len() {
            if !self.tracks[e].finished {
                self.close_command(e);
            }
        }
        self.rows.sort_by(|a, b| {
            (a.episode, a.start_s)
                .partial_cmp(&(b.episode, b.start_s))
                .expect("finite")
        });
        SteerFigures {
            commands: self.source,
            heading_error_deg: self.total.heading_error(),
            reference_heading_error_deg: self.total.reference_heading_error(),
            speed_ratio: self.total.speed_ratio(),
            rows: self.rows,
        }
    }
}

/// |commanded − travelled| in degrees (0 to 180), the travelled direction being that of the
/// displacement from `first` to `now`.
fn heading_error_deg(first: [f64; 2], now: [f64; 2], commanded: f64) -> f64 {
    sim::math::angle_off_deg([now[0] - first[0], now[1] - first[1]], commanded)
}

/// The root's and the reference root's horizontal positions.
fn roots(env: &sim::Env) -> ([f64; 2], [f64; 2]) {
    let (q, r) = (env.data().qpos(), env.reference_data().qpos());
    ([q[0], q[1]], [r[0], r[1]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schedule_reads_in_order() {
        let schedule = parse_headings("0:0, 4:90,8:-45.5").unwrap();
        assert_eq!(
            schedule,
            vec![
                Heading {
                    time: 0.0,
                    degrees: 0.0
                },
                Heading {
                    time: 4.0,
                    degrees: 90.0
                },
                Heading {
                    time: 8.0,
                    degrees: -45.5
                },
            ]
        );
        assert_eq!(scheduled(&schedule, 3.99), 0.0);
        assert_eq!(scheduled(&schedule, 4.0), 90.0);
        assert_eq!(scheduled(&schedule, 100.0), -45.5);
        let late = parse_headings("2:30").unwrap();
        assert_eq!(
            scheduled(&late, 1.0),
            0.0,
            "before the first entry: the clip's way"
        );
    }

    #[test]
    fn the_heading_error_is_the_angle_between_command_and_travel() {
        use std::f64::consts::PI;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // Travelling along +y, commanded +y: none; commanded +x: 90°; commanded −y: 180°.
        assert!(close(
            heading_error_deg([1.0, 1.0], [1.0, 3.0], PI / 2.0),
            0.0
        ));
        assert!(close(heading_error_deg([1.0, 1.0], [1.0, 3.0], 0.0), 90.0));
        assert!(close(
            heading_error_deg([1.0, 1.0], [1.0, 3.0], -PI / 2.0),
            180.0
        ));
        // Across the wrap: travelling at 170°, commanded −170° is 20° away, not 340°.
        let (s, c) = 170f64.to_radians().sin_cos();
        let error = heading_error_deg([0.0, 0.0], [c, s], (-170f64).to_radians());
        assert!(close(error, 20.0), "{error}");
    }

    #[test]
    fn bad_schedules_name_the_entry() {
        for (text, names) in [
            ("0:0,4:x", "entry 2 `4:x`"),
            ("0:0,8:90,4:-45", "entry 3 `4:-45`"),
            ("0:0,0:10", "entry 2 `0:10`"),
            ("0:inf", "entry 1 `0:inf`"),
            ("0:0,nan:5", "entry 2 `nan:5`"),
            ("0:0,4", "entry 2 `4`"),
            ("-1:0", "entry 1 `-1:0`"),
            ("", "entry 1 ``"),
        ] {
            let message = parse_headings(text).unwrap_err().to_string();
            assert!(message.contains(names), "{text}: {message}");
            assert!(message.starts_with("--headings"), "{message}");
        }
    }
}
