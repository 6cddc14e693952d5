//! Keeping a run's best policy. A long run's last policy is not always its best: an acrobatic
//! clip can stand from its start at 18M samples and fall from it at 24M. Every
//! `run.evaluate_every` iterations, and at the end, training stops for a short evaluation of
//! the policy as it stands, as `stride eval` runs one (mean action): one episode from the
//! clip's start, which is the same every time, and [`RANDOM_EPISODES`] from random clip times
//! drawn from a seed of its own ([`SEED`], never `eval`'s default), the same starts at every
//! evaluation so that two checkpoints are compared on the same episodes. Each evaluation goes
//! into `summary.json`; the checkpoint is copied to `best.ckpt` whenever one scores better than
//! every earlier one of the run: not falling from the start first, then fewer falls from the
//! random starts, then a lower pose error. A steered run's evaluation adds
//! [`STEERED_EPISODES`] episodes as `stride eval --steer` runs them (20 s under commands drawn
//! from [`SEED`]), and for it steering comes first: fewer of those fall, then a lower heading
//! error, then the rest as above. A dataset's policy runs these episodes on each of its clips
//! and is judged on their sum. `stride eval RUN/best.ckpt` then judges the kept policy on
//! `eval`'s own seeds, which the choice never saw. The evaluation reads the trainer and steps
//! environments of its own, so training's numbers are the same bits with it or without.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use amp::{HumanoidTask, Trainer};
use serde::{Deserialize, Serialize};

use crate::eval::{Phase, episodes_on_every_clip};
use crate::train::Setup;

/// The file the best policy's checkpoint is kept in, beside `checkpoint.ckpt`.
pub const BEST_FILE: &str = "best.ckpt";
/// Episodes from random clip times in each evaluation.
pub const RANDOM_EPISODES: usize = 20;
/// Steered episodes in each evaluation of a steered run: twice `stride eval --steer`'s 10,
/// since the heading error of 10 episodes under one seed's commands reads 0.6–0.8° apart from
/// another seed's, about the margin between two policies it chooses from.
pub const STEERED_EPISODES: usize = 20;
/// The seed of those episodes' start times and commands (`stride eval` uses 0 by default).
pub const SEED: u64 = 1_000_003;

/// One evaluation during training, as `summary.json` records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub iteration: u64,
    pub samples: u64,
    /// The clips evaluated: every clip of a dataset, each with the episodes below (so a
    /// dataset's `random_episodes` is [`RANDOM_EPISODES`] times its clips); absent, and 1,
    /// in summaries written before datasets were judged on all their clips.
    #[serde(default = "crate::run_dir::one_clip")]
    pub clips: usize,
    /// Whether the episode from the clip's start fell (of a dataset: any clip's).
    pub start_fell: bool,
    /// Falls among the episodes from random clip times, of `random_episodes`.
    pub random_falls: usize,
    pub random_episodes: usize,
    /// Mean pose error of the episodes from random clip times (radians; of a dataset, the
    /// mean of its clips'); `null` where the environment reports none.
    pub pose_error: Option<f64>,
    /// A steered run's steered episodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steered: Option<SteeredEvaluation>,
}

/// The steered episodes of an evaluation (a run trained with `--steer`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteeredEvaluation {
    pub falls: usize,
    pub episodes: usize,
    /// Mean heading error from 1 s after each command change (degrees), as `eval --steer`
    /// measures it; `null` where every episode fell before a command settled.
    pub heading_error_deg: Option<f64>,
    /// Mean pose error against the turned reference (radians).
    pub pose_error: Option<f64>,
}

impl Evaluation {
    /// How `self` ranks against `other`: `Less` is better.
    fn rank(&self, other: &Evaluation) -> Ordering {
        let pose = |e: &Evaluation| e.pose_error.unwrap_or(f64::INFINITY);
        // Unmeasured ranks after measured; evaluations without steered episodes tie here.
        let steered = |e: &Evaluation| {
            e.steered
                .as_ref()
                .map(|s| (s.falls, s.heading_error_deg.unwrap_or(f64::INFINITY)))
        };
        let steering = match (steered(self), steered(other)) {
            (Some((falls, heading)), Some((other_falls, other_heading))) => falls
                .cmp(&other_falls)
                .then(heading.total_cmp(&other_heading)),
            _ => Ordering::Equal,
        };
        steering
            .then(self.start_fell.cmp(&other.start_fell))
            .then(self.random_falls.cmp(&other.random_falls))
            .then(pose(self).total_cmp(&pose(other)))
    }

    /// `iteration 17578 (18000128 samples)`.
    pub fn when(&self) -> String {
        format!("iteration {} ({} samples)", self.iteration, self.samples)
    }

    /// `from the start stood, 1 of 20 from random times fell, pose error 0.146 rad`, after
    /// `steered 0 of 10 fell, heading error 12.1°, pose error 0.101 rad; ` for a steered run.
    pub fn figures(&self) -> String {
        let rad = |p: Option<f64>| p.map_or("–".to_owned(), |p| format!("{p:.3} rad"));
        let steered = self.steered.as_ref().map_or(String::new(), |s| {
            format!(
                "steered {} of {} fell, heading error {}, pose error {}; ",
                s.falls,
                s.episodes,
                s.heading_error_deg
                    .map_or("–".to_owned(), |d| format!("{d:.1}°")),
                rad(s.pose_error)
            )
        });
        format!(
            "{steered}from the start {}, {} of {} from random times fell, pose error {}",
            if self.start_fell { "fell" } else { "stood" },
            self.random_falls,
            self.random_episodes,
            rad(self.pose_error)
        )
    }

    /// How `stride eval` repeats this evaluation's first episodes on `checkpoint`.
    pub fn eval_command(&self, checkpoint: &Path) -> String {
        let steer = if self.steered.is_some() {
            " --steer"
        } else {
            ""
        };
        format!("stride eval {}{steer}", checkpoint.display())
    }
}

/// A run's evaluations so far and which is the best.
pub struct Keeper {
    /// Iterations between evaluations; 0 never evaluates.
    every: u64,
    path: PathBuf,
    evaluations: Vec<Evaluation>,
    /// The evaluation whose checkpoint `best.ckpt` holds.
    best: Option<Evaluation>,
}

impl Keeper {
    /// The keeper of the run in `dir`, holding its `earlier` evaluations up to iteration `done`
    /// (a resumed run repeats what came after its checkpoint) and, while `best.ckpt` is there,
    /// the `earlier_best` it holds, which may be one of those that came after.
    pub fn new(
        every: u64,
        dir: &Path,
        earlier: Vec<Evaluation>,
        earlier_best: Option<Evaluation>,
        done: u64,
    ) -> Keeper {
        let path = dir.join(BEST_FILE);
        Keeper {
            every,
            best: earlier_best.filter(|_| path.is_file()),
            path,
            evaluations: earlier
                .into_iter()
                .filter(|e| e.iteration <= done)
                .collect(),
        }
    }

    /// Whether the policy after `iteration` is to be evaluated (`last`: training's final one).
    pub fn due(&self, iteration: u64, last: bool) -> bool {
        self.every > 0
            && (iteration.is_multiple_of(self.every) || last)
            && self
                .evaluations
                .last()
                .is_none_or(|e| e.iteration < iteration)
    }

    /// Records `evaluation` of the trainer's policy as it stands, writing its checkpoint to
    /// `best.ckpt` first when it is the best so far. Returns whether it was.
    ///
    /// # Errors
    ///
    /// `best.ckpt` could not be written; nothing is recorded.
    pub fn record(
        &mut self,
        evaluation: Evaluation,
        trainer: &Trainer<HumanoidTask>,
    ) -> anyhow::Result<bool> {
        let better = self.beats_the_best(&evaluation);
        if better {
            // The error names the file.
            trainer
                .save_checkpoint(&self.path)
                .map_err(|e| anyhow::anyhow!("writing the best policy: {e}"))?;
            // Once its checkpoint is on disk, so that `best` names what best.ckpt holds.
            self.best = Some(evaluation.clone());
        }
        self.evaluations.push(evaluation);
        Ok(better)
    }

    fn beats_the_best(&self, evaluation: &Evaluation) -> bool {
        self.best
            .as_ref()
            .is_none_or(|best| evaluation.rank(best) == Ordering::Less)
    }

    pub fn evaluations(&self) -> &[Evaluation] {
        &self.evaluations
    }

    /// The best evaluation (the earliest of equals), whose checkpoint `best.ckpt` holds.
    pub fn best(&self) -> Option<&Evaluation> {
        self.best.as_ref()
    }

    /// The line a complete run ends with when its best policy is not its last: which it is and
    /// how to evaluate it.
    pub fn closing_line(&self, final_iteration: u64) -> Option<String> {
        let best = self.best()?;
        let last = self.evaluations.last()?;
        (best.iteration != final_iteration).then(|| {
            format!(
                "best: of {} evaluations during training, {} scored best ({}; the last: {}); \
                 its policy is kept in {BEST_FILE} (`{}`)",
                self.evaluations.len(),
                best.when(),
                best.figures(),
                last.figures(),
                best.eval_command(&self.path)
            )
        })
    }
}

/// One evaluation of the trainer's policy (see the module's header).
///
/// # Errors
///
/// The environments cannot be made or the policy's episodes fail.
pub fn evaluate(setup: &Setup, trainer: &Trainer<HumanoidTask>) -> anyhow::Result<Evaluation> {
    let (start, _) = episodes_on_every_clip(setup, trainer, 1, Phase::Start, 0)?;
    let (random, _) = episodes_on_every_clip(setup, trainer, RANDOM_EPISODES, Phase::Random, SEED)?;
    let steered = if setup.config.steer.enabled {
        let (tally, heading_error_deg) =
            crate::eval::steered_episodes_on_every_clip(setup, trainer, STEERED_EPISODES, SEED)?;
        Some(SteeredEvaluation {
            falls: tally.falls,
            episodes: tally.episodes,
            heading_error_deg,
            pose_error: tally.pose_error,
        })
    } else {
        None
    };
    Ok(Evaluation {
        iteration: trainer.iterations_done(),
        samples: trainer.samples_done(),
        clips: start.clips,
        start_fell: start.falls > 0,
        random_falls: random.falls,
        random_episodes: random.episodes,
        pose_error: random.pose_error,
        steered,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evaluation(iteration: u64, start_fell: bool, random_falls: usize, pose: f64) -> Evaluation {
        Evaluation {
            iteration,
            samples: iteration * 1024,
            clips: 1,
            start_fell,
            random_falls,
            random_episodes: 20,
            pose_error: Some(pose),
            steered: None,
        }
    }

    /// As [`Keeper::record`] keeps an evaluation, without a trainer to write.
    fn consider(keeper: &mut Keeper, e: Evaluation) {
        if keeper.beats_the_best(&e) {
            keeper.best = Some(e.clone());
        }
        keeper.evaluations.push(e);
    }

    #[test]
    fn the_best_stands_from_the_start_then_falls_least_then_imitates_closest() {
        let dir = Path::new("run");
        let mut keeper = Keeper::new(10, dir, Vec::new(), None, 0);
        for e in [
            evaluation(10, true, 0, 0.10),
            evaluation(20, false, 5, 0.20),
            evaluation(30, false, 2, 0.19),
            evaluation(40, false, 2, 0.15),
            evaluation(50, false, 2, 0.15),
            evaluation(60, false, 6, 0.12),
        ] {
            consider(&mut keeper, e);
        }
        assert_eq!(
            keeper.best().unwrap().iteration,
            40,
            "equals keep the earliest"
        );
        let line = keeper.closing_line(60).unwrap();
        assert!(
            line.contains("of 6 evaluations during training, iteration 40 (40960 samples) scored best (from the start stood, 2 of 20 from random times fell, pose error 0.150 rad;"),
            "{line}"
        );
        assert!(
            line.contains("the last: from the start stood, 6 of 20 from"),
            "{line}"
        );
        assert!(line.contains("stride eval run/best.ckpt"), "{line}");
        consider(&mut keeper, evaluation(70, false, 0, 0.3));
        assert_eq!(keeper.best().unwrap().iteration, 70);
        assert_eq!(keeper.closing_line(70), None, "the last is the best");
        // A missing pose error ranks after any measured one.
        let unmeasured = Evaluation {
            pose_error: None,
            ..evaluation(80, false, 0, 0.0)
        };
        assert_eq!(
            unmeasured.rank(&evaluation(90, false, 0, 0.5)),
            Ordering::Greater
        );
    }

    #[test]
    fn a_steered_run_ranks_its_steering_first() {
        let steered = |falls: usize, heading: Option<f64>, straight: Evaluation| Evaluation {
            steered: Some(SteeredEvaluation {
                falls,
                episodes: 10,
                heading_error_deg: heading,
                pose_error: Some(0.1),
            }),
            ..straight
        };
        let falls_less = steered(1, Some(30.0), evaluation(10, true, 9, 0.3));
        let closer = steered(1, Some(12.0), evaluation(20, true, 9, 0.3));
        let stands_straight = steered(3, Some(5.0), evaluation(30, false, 0, 0.1));
        assert_eq!(falls_less.rank(&stands_straight), Ordering::Less);
        assert_eq!(closer.rank(&falls_less), Ordering::Less);
        // A heading error not measured (every episode fell first) ranks after a measured one.
        let unmeasured = steered(1, None, evaluation(40, false, 0, 0.1));
        assert_eq!(unmeasured.rank(&falls_less), Ordering::Greater);
        // Equal steering falls back on the straight episodes.
        let straighter = steered(1, Some(12.0), evaluation(50, false, 9, 0.3));
        assert_eq!(straighter.rank(&closer), Ordering::Less);
        assert!(
            closer.figures().starts_with(
                "steered 1 of 10 fell, heading error 12.0°, pose error 0.100 rad; from the start fell"
            ),
            "{}",
            closer.figures()
        );
        assert_eq!(
            closer.eval_command(Path::new("run/best.ckpt")),
            "stride eval run/best.ckpt --steer"
        );
    }

    #[test]
    fn a_resumed_keeper_drops_what_came_after_its_checkpoint_and_is_due_on_schedule() {
        let earlier = vec![
            evaluation(100, false, 1, 0.1),
            evaluation(200, false, 0, 0.1),
        ];
        let dir = std::env::temp_dir().join(format!("stride-keeper-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let best = Some(earlier[1].clone());
        // Without best.ckpt there is no best to keep; with it, the one it holds stays the best
        // even where it came after the checkpoint.
        let keeper = Keeper::new(100, &dir, earlier.clone(), best.clone(), 150);
        assert_eq!(keeper.best(), None);
        std::fs::write(dir.join(BEST_FILE), b"").unwrap();
        let keeper = Keeper::new(100, &dir, earlier, best, 150);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(keeper.best().unwrap().iteration, 200);
        assert_eq!(keeper.evaluations().len(), 1);
        assert!(!keeper.due(100, false), "already evaluated");
        assert!(!keeper.due(150, false));
        assert!(keeper.due(150, true), "the end is evaluated");
        assert!(keeper.due(200, false));
        let never = Keeper::new(0, Path::new("run"), Vec::new(), None, 0);
        assert!(!never.due(100, false) && !never.due(7, true));
    }
}
