//! Evaluation: episodes with the mean action (no exploration noise), scored with the same
//! style reward and environment metrics as training, and, for environments that report root
//! positions ([`VecEnv::root_positions`]), by how far each episode travelled and how far it
//! strayed sideways from the reference's path ([`RootPath`], [`PathFigures`]), and for those
//! that report joint positions ([`VecEnv::joint_positions`]), by the time-warped position
//! error ([`crate::time_warp`]).

use crate::disc::style_reward;
use crate::env::{Done, JointPositions, ReferenceMotion, RootPositions, StepBuffers, VecEnv};
use crate::nets::InferenceMlp;
use crate::trainer::{Dims, TrainError, Trainer};

/// The outcome of [`Trainer::evaluate`]. Per-step means are over the steps of the counted
/// episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalReport {
    /// Episodes counted: an equal share from each environment (its first ones), so that
    /// short episodes are not favoured.
    pub episodes: usize,
    /// Mean style (discriminator) reward per step.
    pub disc_reward: f64,
    /// Mean task reward per step.
    pub task_reward: f64,
    /// Mean episode length in steps.
    pub episode_length: f64,
    /// Episodes that ended in failure.
    pub falls: usize,
    /// What ended the failed episodes ([`VecEnv::failure_cause`]) and how many each, most
    /// first (ties by name); empty when the environment does not tell.
    pub fall_causes: Vec<(String, usize)>,
    /// Environment metrics (e.g. `pose_error`), per-step means, under the environment's names.
    pub extra: Vec<(String, f64)>,
    /// Frames of the first episode of environment 0 ([`VecEnv::trajectory_frame`]), from the
    /// reset up to (not including) the state after its last step; empty when the environment
    /// records none.
    pub trajectory: Vec<Vec<f32>>,
    /// Whether the step limit stopped evaluation before `episodes` episodes finished.
    pub truncated: bool,
    /// The counted episodes' root paths, in the order they finished; empty when the
    /// environment reports no root positions. [`EvalReport::path_figures`] sums them up.
    pub paths: Vec<RootPath>,
    /// The counted episodes' time-warped position errors (metres), in the order they
    /// finished, from the reset to the last step before the episode ended; empty when the
    /// environment reports no joint positions.
    pub time_warped_errors: Vec<f64>,
    /// The counted episodes, in the order they finished: where in the clip each started, how
    /// long it lasted, whether it fell. [`falls_by_start_phase`] tallies them.
    pub episode_ends: Vec<EpisodeEnd>,
}

/// One counted episode of an [`EvalReport`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeEnd {
    /// [`VecEnv::start_phase`] at its reset; `None` where the environment plays no clip.
    pub start_phase: Option<f64>,
    /// Steps it lasted.
    pub steps: u64,
    /// Whether it ended in failure.
    pub fell: bool,
    /// What ended it, where it fell and the environment says ([`VecEnv::failure_cause`]).
    pub cause: Option<String>,
}

/// `(falls, episodes)` of `ends` in each of `bins` equal ranges of the start phase, in order:
/// from random starts, which parts of the clip a policy cannot be started in. Episodes
/// without a start phase are left out; a phase of 1 (a clip's end) counts in the last range.
pub fn falls_by_start_phase(ends: &[EpisodeEnd], bins: usize) -> Vec<(usize, usize)> {
    let mut tally = vec![(0, 0); bins];
    if bins == 0 {
        return tally;
    }
    for end in ends {
        let Some(phase) = end.start_phase.filter(|p| p.is_finite()) else {
            continue;
        };
        let bin = &mut tally[((phase * bins as f64) as usize).min(bins - 1)];
        bin.0 += usize::from(end.fell);
        bin.1 += 1;
    }
    tally
}

impl EvalReport {
    /// Distance, speed and drift over [`EvalReport::paths`]; `None` without paths.
    pub fn path_figures(&self) -> Option<PathFigures> {
        PathFigures::of(&self.paths)
    }

    /// The environment metric `name` of [`EvalReport::extra`] (e.g. `pose_error`); `None` where
    /// the environment reports none by that name.
    pub fn extra_metric(&self, name: &str) -> Option<f64> {
        self.extra.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// The mean of [`EvalReport::time_warped_errors`] (metres); `None` without any.
    pub fn time_warped_error(&self) -> Option<f64> {
        mean(self.time_warped_errors.iter().copied())
    }
}

/// One episode's joint positions so far: the character's frames and the reference's.
#[derive(Default)]
struct JointTrack {
    character: Vec<Vec<[f64; 3]>>,
    reference: Vec<Vec<[f64; 3]>>,
}

impl JointTrack {
    fn push(&mut self, positions: Option<JointPositions>) {
        if let Some(p) = positions {
            self.character.push(p.character);
            self.reference.push(p.reference);
        }
    }

    /// The episode's time-warped position error.
    fn error(&self) -> Option<f64> {
        crate::time_warp::time_warped_error(&self.character, &self.reference)
    }
}

/// Below this (metres) a displacement counts as none: a reference that did not move gives
/// "sideways" no direction, and ratios over it would only magnify rounding.
const MIN_TRAVEL: f64 = 1e-6;

/// One episode's way across the floor: where the simulated and the reference root were
/// (horizontal x, y in metres) at its start and at its end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RootPath {
    /// The simulated root after the reset.
    pub start: [f64; 2],
    /// The reference root after the reset (where the simulated one starts too, for the
    /// humanoid).
    pub reference_start: [f64; 2],
    /// The simulated root after the episode's last step.
    pub end: [f64; 2],
    /// The reference root at the same motion time as `end`.
    pub reference_end: [f64; 2],
}

impl RootPath {
    /// How far the simulated root got: its horizontal displacement over the episode. A
    /// straight line from start to end, so swaying from side to side is not progress, and
    /// it compares directly with [`RootPath::clip_distance`].
    pub fn distance(&self) -> f64 {
        length(sub(self.end, self.start))
    }

    /// How far the clip's root got over the same episode time (horizontal displacement).
    pub fn clip_distance(&self) -> f64 {
        length(sub(self.reference_end, self.reference_start))
    }

    /// The end's signed distance (metres) from the reference's path, perpendicular to the
    /// reference's direction of travel over the episode — the line from `reference_start`
    /// through `reference_end` — positive to the left of that direction. Being ahead or
    /// behind along the path is not drift. `None` when the reference did not move, so there
    /// is no direction to be sideways of.
    pub fn sideways_offset(&self) -> Option<f64> {
        let travel = sub(self.reference_end, self.reference_start);
        sim::math::left_of_line(travel, self.reference_start, self.end)
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn length(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// The mean of `values`; `None` for none.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, count) = values.fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
    (count > 0).then(|| sum / count as f64)
}

/// Means over episodes' [`RootPath`]s: the figures motion imitation is judged by besides
/// falls and pose error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathFigures {
    /// Mean [`RootPath::distance`] per episode (m).
    pub distance: f64,
    /// Mean [`RootPath::clip_distance`] per episode (m).
    pub clip_distance: f64,
    /// Mean of the absolute [`RootPath::sideways_offset`]s (m), over the episodes where the
    /// reference moved; `None` where it moved in none.
    pub sideways_drift: Option<f64>,
}

impl PathFigures {
    /// The figures of `paths`; `None` for no paths. Paths with a non-finite position (a
    /// simulation that diverged, which ends its episode as a failure) are left out: they
    /// went nowhere measurable, and one would turn every mean into NaN.
    pub fn of(paths: &[RootPath]) -> Option<PathFigures> {
        let finite = || {
            paths.iter().filter(|p| {
                [p.start, p.reference_start, p.end, p.reference_end]
                    .iter()
                    .flatten()
                    .all(|v| v.is_finite())
            })
        };
        Some(PathFigures {
            distance: mean(finite().map(RootPath::distance))?,
            clip_distance: mean(finite().map(RootPath::clip_distance))?,
            sideways_drift: mean(finite().filter_map(RootPath::sideways_offset).map(f64::abs)),
        })
    }

    /// The character's speed against the clip's: distance over clip distance (both cover the
    /// same episode times, so it is a ratio of mean speeds). `None` when the clip did not
    /// move.
    pub fn speed_ratio(&self) -> Option<f64> {
        (self.clip_distance > MIN_TRAVEL).then(|| self.distance / self.clip_distance)
    }

    /// Sideways drift per 10 m travelled: `sideways_drift / distance × 10`. `None` without a
    /// drift or when the character did not move.
    pub fn drift_per_10m(&self) -> Option<f64> {
        let drift = self.sideways_drift?;
        (self.distance > MIN_TRAVEL).then(|| drift / self.distance * 10.0)
    }
}

/// Where an episode started: the simulated and the reference root after a reset.
type Start = ([f64; 2], [f64; 2]);

fn start_of(positions: RootPositions) -> Start {
    (positions.root, positions.reference)
}

#[derive(Clone, Default)]
struct Running {
    steps: u64,
    style: f64,
    task: f64,
    extra: Vec<f64>,
}

impl<E: VecEnv + ReferenceMotion + Send> Trainer<E> {
    /// Runs `env` (which may be the training environment's twin with other settings, e.g. no
    /// random starts) with the mean action until `episodes` episodes have finished or each
    /// environment has taken `max_steps` steps. Environment `e` contributes its first
    /// `episodes / n` episodes (one more for the first `episodes % n`), whatever their
    /// length. Learning state is not touched: the normalisers are read, not updated.
    ///
    /// # Errors
    ///
    /// `env` has other observation, action or AMP sizes than the training environment, or
    /// fails.
    pub fn evaluate<V: VecEnv>(
        &self,
        env: &mut V,
        episodes: usize,
        max_steps: usize,
    ) -> Result<EvalReport, TrainError> {
        self.evaluate_observed(env, episodes, max_steps, |_, _| Ok(()))
    }

    /// [`Trainer::evaluate`] with `after_step` seeing the reset and each step as
    /// [`evaluate_with`] gives them (a steering evaluation's commands and heading).
    ///
    /// # Errors
    ///
    /// Those of [`Trainer::evaluate`], and those of `after_step`.
    pub fn evaluate_observed<V: VecEnv>(
        &self,
        env: &mut V,
        episodes: usize,
        max_steps: usize,
        after_step: impl FnMut(&mut V, &mut StepBuffers) -> Result<(), TrainError>,
    ) -> Result<EvalReport, TrainError> {
        let dims = Dims::of(env);
        for (what, got, expected) in [
            ("obs_dim", dims.obs_dim, self.dims.obs_dim),
            ("action_dim", dims.action_dim, self.dims.action_dim),
            ("amp_obs_dim", dims.amp_obs_dim, self.dims.amp_obs_dim),
        ] {
            if got != expected {
                return Err(TrainError::Shape {
                    what,
                    expected: expected.to_string(),
                    got: got.to_string(),
                });
            }
        }
        let actor = InferenceMlp::new(&self.learners.actor.mean);
        let disc = InferenceMlp::new(&self.learners.disc);
        let (obs_norm, amp_norm) = (&self.learners.obs_norm, &self.learners.amp_norm);
        let form = self.config.style_reward;
        evaluate_with(
            env,
            episodes,
            max_steps,
            |obs, rows| Ok(actor.forward_host(&obs_norm.normalize(obs), rows)),
            Some(|amp: &[f32], rows| {
                let logits = disc.forward_host(&amp_norm.normalize(amp), rows);
                Ok(style_reward(&logits, form))
            }),
            after_step,
        )
    }
}

/// What [`evaluate_with`] asks of a policy: the actions (`[rows, action_dim]`) for raw
/// observations (`[rows, obs_dim]`), or why there are none.
pub type PolicyResult = Result<Vec<f32>, TrainError>;

/// [`Trainer::evaluate`]'s episodes with any policy: `act` gives the actions for raw
/// observations, and `style` (when there is a discriminator) the style rewards of raw AMP
/// observations; without one the report's `disc_reward` is NaN. An exported policy run by
/// another runtime is scored by exactly the loop the trainer's own networks are.
/// `after_step` is called once after the first reset (no episode done yet) and then after
/// every step, with the environments (those whose episode ended already reset) and the
/// step's buffers, whose `obs` the policy acts on next: a steering evaluation sets its
/// commands there and measures the heading.
///
/// # Errors
///
/// The environment fails, or `act`, `style` or `after_step` does, or `act` or `style`
/// returns other than one number per action (or one per environment).
pub fn evaluate_with<V: VecEnv>(
    env: &mut V,
    episodes: usize,
    max_steps: usize,
    mut act: impl FnMut(&[f32], usize) -> PolicyResult,
    mut style: Option<impl FnMut(&[f32], usize) -> PolicyResult>,
    mut after_step: impl FnMut(&mut V, &mut StepBuffers) -> Result<(), TrainError>,
) -> Result<EvalReport, TrainError> {
    let dims = Dims::of(env);
    let n = dims.num_envs;
    let n_extra = dims.extra_metrics.len();
    let mut obs = vec![0.0f32; n * dims.obs_dim];
    env.reset(&mut obs)?;
    let mut buffers = StepBuffers::new(env);
    buffers.obs.copy_from_slice(&obs);
    after_step(env, &mut buffers)?;
    obs.copy_from_slice(&buffers.obs);
    let mut running = vec![
        Running {
            extra: vec![0.0; n_extra],
            ..Running::default()
        };
        n
    ];
    let mut report = EvalReport {
        extra: dims
            .extra_metrics
            .iter()
            .map(|n| (n.clone(), 0.0))
            .collect(),
        ..EvalReport::default()
    };
    // Each environment's current episode start; the end comes from the terminal
    // positions, since the environment has already reset when `done` is read.
    let mut starts: Vec<Option<Start>> = (0..n)
        .map(|e| env.root_positions(e).map(start_of))
        .collect();
    let mut tracks: Vec<JointTrack> = (0..n)
        .map(|e| {
            let mut track = JointTrack::default();
            track.push(env.joint_positions(e));
            track
        })
        .collect();
    let mut start_phases: Vec<Option<f64>> = (0..n).map(|e| env.start_phase(e)).collect();
    let mut recording = true;
    if let Some(frame) = env.trajectory_frame(0) {
        report.trajectory.push(frame);
    }
    let (mut steps_counted, mut length_sum) = (0u64, 0u64);
    // Each environment owes a fixed share of the episodes. Counting whichever episodes
    // finish first instead would favour short ones: falls end before time-outs do.
    let mut owed: Vec<usize> = (0..n)
        .map(|e| episodes / n + usize::from(e < episodes % n))
        .collect();
    let mut step = 0;
    while report.episodes < episodes && step < max_steps {
        step += 1;
        let actions = act(&obs, n)?;
        check_len("policy actions", actions.len(), n * dims.action_dim)?;
        env.step(&actions, &mut buffers)?;
        let style = match style.as_mut() {
            Some(style) => {
                let rewards = style(&buffers.amp_obs, n)?;
                check_len("style rewards", rewards.len(), n)?;
                rewards
            }
            None => vec![f32::NAN; n],
        };
        for e in 0..n {
            let r = &mut running[e];
            r.steps += 1;
            r.style += f64::from(style[e]);
            r.task += f64::from(buffers.task_reward[e]);
            for (k, s) in r.extra.iter_mut().enumerate() {
                *s += f64::from(buffers.extra[e * n_extra + k]);
            }
            let done = buffers.done[e];
            if e == 0 && recording {
                if done.is_done() {
                    recording = false;
                } else if let Some(frame) = env.trajectory_frame(0) {
                    report.trajectory.push(frame);
                }
            }
            if !done.is_done() {
                tracks[e].push(env.joint_positions(e));
            }
            if done.is_done() {
                // The environment has reset: its joints are the next episode's first.
                let ended = std::mem::take(&mut tracks[e]);
                tracks[e].push(env.joint_positions(e));
                if owed[e] > 0 {
                    report.time_warped_errors.extend(ended.error());
                    owed[e] -= 1;
                    report.episodes += 1;
                    let fell = done == Done::Failure;
                    let cause = fell.then(|| env.failure_cause(e)).flatten();
                    if fell {
                        report.falls += 1;
                        if let Some(cause) = &cause {
                            count_cause(&mut report.fall_causes, cause.clone());
                        }
                    }
                    report.episode_ends.push(EpisodeEnd {
                        start_phase: start_phases[e],
                        steps: r.steps,
                        fell,
                        cause,
                    });
                    steps_counted += r.steps;
                    length_sum += r.steps;
                    report.disc_reward += r.style;
                    report.task_reward += r.task;
                    for (k, s) in r.extra.iter().enumerate() {
                        report.extra[k].1 += s;
                    }
                    if let (Some((start, reference_start)), Some(now)) =
                        (starts[e], env.root_positions(e))
                    {
                        report.paths.push(RootPath {
                            start,
                            reference_start,
                            end: now.terminal_root,
                            reference_end: now.terminal_reference,
                        });
                    }
                }
                starts[e] = env.root_positions(e).map(start_of);
                start_phases[e] = env.start_phase(e);
                *r = Running {
                    extra: vec![0.0; n_extra],
                    ..Running::default()
                };
            }
        }
        after_step(env, &mut buffers)?;
        obs.copy_from_slice(&buffers.obs);
    }
    report.truncated = report.episodes < episodes;
    report
        .fall_causes
        .sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    if steps_counted > 0 {
        let s = steps_counted as f64;
        report.disc_reward /= s;
        report.task_reward /= s;
        for (_, v) in &mut report.extra {
            *v /= s;
        }
        report.episode_length = length_sum as f64 / report.episodes as f64;
    }
    Ok(report)
}

/// One more episode ended by `cause`.
fn count_cause(causes: &mut Vec<(String, usize)>, cause: String) {
    match causes.iter_mut().find(|(c, _)| *c == cause) {
        Some((_, count)) => *count += 1,
        None => causes.push((cause, 1)),
    }
}

/// A policy's or discriminator's output of the wrong length is refused, not indexed past.
fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), TrainError> {
    if got == expected {
        Ok(())
    } else {
        Err(TrainError::Shape {
            what,
            expected: expected.to_string(),
            got: got.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path whose reference goes from `reference_start` to `reference_end`, the character
    /// starting where the reference does and ending at `end`.
    fn path(reference_start: [f64; 2], reference_end: [f64; 2], end: [f64; 2]) -> RootPath {
        RootPath {
            start: reference_start,
            reference_start,
            end,
            reference_end,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn a_straight_path_along_the_reference_has_no_drift() {
        // Behind the reference on its line: slower, not sideways.
        let p = path([1.0, 2.0], [4.0, 6.0], [2.5, 4.0]);
        assert!(close(p.distance(), 2.5));
        assert!(close(p.clip_distance(), 5.0));
        assert!(close(p.sideways_offset().unwrap(), 0.0));
        let f = PathFigures::of(&[p]).unwrap();
        assert!(close(f.speed_ratio().unwrap(), 0.5));
        assert!(close(f.sideways_drift.unwrap(), 0.0));
        assert!(close(f.drift_per_10m().unwrap(), 0.0));
    }

    #[test]
    fn a_lateral_offset_is_the_drift_with_its_side() {
        // The reference walks 10 m along +x; the character ends 0.3 m to its left, 1 m short.
        let left = path([0.0, 0.0], [10.0, 0.0], [9.0, 0.3]);
        assert!(close(left.sideways_offset().unwrap(), 0.3));
        // Along −y from (2, 1): facing −y, left is +x, so ending at x = 1.5 is 0.5 m right.
        let right = path([2.0, 1.0], [2.0, -7.0], [1.5, -7.0]);
        assert!(close(right.sideways_offset().unwrap(), -0.5));
        // A diagonal: 45° travel, ending (−1, 1)/√2 off the line is 1 m to the left.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let diagonal = path([0.0, 0.0], [3.0, 3.0], [3.0 - h, 3.0 + h]);
        assert!(close(diagonal.sideways_offset().unwrap(), 1.0));

        let f = PathFigures::of(&[left, right]).unwrap();
        assert!(close(f.sideways_drift.unwrap(), 0.4), "mean of |offsets|");
        let distance = ((81.0f64 + 0.09).sqrt() + 0.5f64.hypot(8.0)) / 2.0;
        assert!(close(f.distance, distance));
        assert!(close(f.clip_distance, 9.0));
        assert!(close(f.drift_per_10m().unwrap(), 0.4 / distance * 10.0));
    }

    #[test]
    fn a_diverged_episode_is_left_out() {
        let good = path([0.0, 0.0], [2.0, 0.0], [1.0, -0.2]);
        let diverged = path([0.0, 0.0], [2.0, 0.0], [f64::NAN, 0.0]);
        let f = PathFigures::of(&[good, diverged]).unwrap();
        assert_eq!(f, PathFigures::of(&[good]).unwrap());
        assert!(close(f.sideways_drift.unwrap(), 0.2));
        assert_eq!(PathFigures::of(&[diverged]), None);
    }

    #[test]
    fn a_reference_that_stays_put_gives_no_direction() {
        let still = path([1.0, 1.0], [1.0, 1.0], [1.2, 1.0]);
        assert_eq!(still.sideways_offset(), None);
        let f = PathFigures::of(&[still]).unwrap();
        assert_eq!((f.sideways_drift, f.speed_ratio()), (None, None));
        assert!(close(f.distance, 0.2));
        assert_eq!(PathFigures::of(&[]), None);
    }

    #[test]
    fn falls_are_tallied_by_the_range_of_their_start_phase() {
        let end = |start_phase, fell| EpisodeEnd {
            start_phase,
            steps: 10,
            fell,
            cause: None,
        };
        let ends = [
            end(Some(0.05), true),
            end(Some(0.2), false),
            end(Some(0.55), true),
            end(Some(0.74), false),
            end(Some(1.0), true),
            end(None, true),
            end(Some(f64::NAN), true),
        ];
        assert_eq!(
            falls_by_start_phase(&ends, 4),
            vec![(1, 2), (0, 0), (1, 2), (1, 1)]
        );
        assert_eq!(falls_by_start_phase(&ends, 1), vec![(3, 5)]);
        assert!(falls_by_start_phase(&ends, 0).is_empty());
    }
}
