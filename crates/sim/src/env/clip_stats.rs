//! Training's figures split by clip of a set: how many of each clip's episodes ended and fell,
//! how long they lasted, and its steps' mean pose and heading errors. A [`super::VecEnv`]
//! counts every step of every environment under the clip of the episode that took it (before
//! the automatic reset, so an episode's end counts for the clip it imitated), and
//! [`super::VecEnv::take_clip_stats`] hands over the sums since the last call. A dataset's
//! batch-wide figures hide which clip's episodes end; these say it. They are not part of a
//! snapshot: a resumed run counts from its first iteration on.

use super::{Done, StepOutcome};

/// One clip's steps and episode ends over a stretch of training.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClipStats {
    /// Policy steps taken in episodes of the clip.
    pub steps: u64,
    /// Episodes of the clip that ended (a fall, a time limit or the clip's end).
    pub episodes: u64,
    /// Of those, the falls ([`Done::Failure`]).
    pub falls: u64,
    /// The ended episodes' policy steps, summed.
    pub episode_steps: u64,
    /// The steps' pose errors (rad), summed.
    pub pose_error_sum: f64,
    /// The steps' heading errors (degrees, 0 unless steered), summed.
    pub heading_error_sum: f64,
}

impl ClipStats {
    /// Counts one step's `outcome`; `episode_steps` is the episode's length so far, this step
    /// included (counted as an ended episode's length when the step ended it).
    pub fn record(&mut self, outcome: &StepOutcome, episode_steps: u64) {
        self.steps += 1;
        self.pose_error_sum += f64::from(outcome.pose_error);
        self.heading_error_sum += f64::from(outcome.heading_error_deg);
        if outcome.done.is_done() {
            self.episodes += 1;
            self.episode_steps += episode_steps;
            self.falls += u64::from(outcome.done == Done::Failure);
        }
    }

    /// Adds another stretch's counts.
    pub fn add(&mut self, other: &ClipStats) {
        self.steps += other.steps;
        self.episodes += other.episodes;
        self.falls += other.falls;
        self.episode_steps += other.episode_steps;
        self.pose_error_sum += other.pose_error_sum;
        self.heading_error_sum += other.heading_error_sum;
    }

    /// The ended episodes' mean length (policy steps); NaN when none ended.
    pub fn mean_episode_length(&self) -> f64 {
        ratio(self.episode_steps as f64, self.episodes)
    }

    /// The steps' mean pose error (rad); NaN without steps.
    pub fn mean_pose_error(&self) -> f64 {
        ratio(self.pose_error_sum, self.steps)
    }

    /// The steps' mean heading error (degrees); NaN without steps.
    pub fn mean_heading_error_deg(&self) -> f64 {
        ratio(self.heading_error_sum, self.steps)
    }
}

fn ratio(sum: f64, count: u64) -> f64 {
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::RewardTerms;

    fn outcome(done: Done, pose_error: f32, heading_error_deg: f32) -> StepOutcome {
        StepOutcome {
            reward: 0.5,
            done,
            pose_error,
            heading_error_deg,
            terms: RewardTerms::default(),
        }
    }

    #[test]
    fn episodes_falls_and_means_are_counted_by_the_steps_outcomes() {
        let mut stats = ClipStats::default();
        assert!(stats.mean_episode_length().is_nan());
        assert!(stats.mean_pose_error().is_nan());
        stats.record(&outcome(Done::No, 0.1, 10.0), 1);
        stats.record(&outcome(Done::Failure, 0.3, 20.0), 2);
        stats.record(&outcome(Done::TimeLimit, 0.2, 30.0), 6);
        assert_eq!((stats.steps, stats.episodes, stats.falls), (3, 2, 1));
        assert_eq!(stats.mean_episode_length(), 4.0);
        assert!((stats.mean_pose_error() - 0.2).abs() < 1e-6);
        assert!((stats.mean_heading_error_deg() - 20.0).abs() < 1e-9);

        let mut sum = ClipStats::default();
        sum.add(&stats);
        sum.add(&stats);
        assert_eq!((sum.steps, sum.episodes, sum.falls), (6, 4, 2));
        assert_eq!(sum.mean_episode_length(), 4.0);
    }
}
