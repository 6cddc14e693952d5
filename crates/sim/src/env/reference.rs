//! Reference AMP observations: discriminator samples drawn from a clip, or from a set of clips
//! by weight.

use std::sync::Arc;

use rand::{Rng, RngExt};

use crate::clip::Clip;
use crate::humanoid::Humanoid;
use crate::motion_set::MotionSet;

use super::features::{self, ClipScratch, Data, HeadingAxis, Snapshot};
use super::{AMP_FRAME_DIM, AMP_OBS_DIM, EnvError, check_layout};

/// Draws reference AMP observations from a clip through the environment's own feature code:
/// it sets a MuJoCo state to the clip's pose and velocity, runs the kinematics and reads the
/// same AMP frame an [`super::Env`] reads from its simulated character.
///
/// A sample is the frame at time `t` followed by the frame at `t + frame_dt` (the policy step,
/// 1/30 s), with `t` uniform in `[0, duration − frame_dt)`: both frames lie inside one cycle,
/// so no sample straddles the cut between a looping clip's last and first frames (which
/// differ in DeepMimic's clips). The root is not lifted: the reference is the clip as it is.
/// Of a set of clips, each sample's clip is drawn by weight first.
pub struct ReferenceSampler {
    humanoid: Arc<Humanoid>,
    motions: Arc<MotionSet>,
    /// The clip of `motions` that [`ReferenceSampler::write_frame`] and
    /// [`ReferenceSampler::write_sample`] read.
    clip_index: usize,
    frame_dt: f64,
    data: Data,
    scratch: ClipScratch,
    /// With steering's style turning: samples turn at a yaw rate drawn within ± this (rad/s).
    turning: Option<f64>,
    /// Turning samples lean into their turns ([`super::SteerConfig::bank`]).
    bank: bool,
    /// The axis the samples' heading frames are read off, as the environment's are.
    heading_axis: HeadingAxis,
}

impl std::fmt::Debug for ReferenceSampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReferenceSampler")
            .field("clip", &self.motions.clip(self.clip_index).source())
            .field("frame_dt", &self.frame_dt)
            .finish_non_exhaustive()
    }
}

impl ReferenceSampler {
    /// A sampler of `clip` whose pairs are `frame_dt` seconds apart (use
    /// [`super::Env::policy_dt`], 1/30 s by default).
    pub fn new(
        humanoid: Arc<Humanoid>,
        clip: Arc<Clip>,
        frame_dt: f64,
    ) -> Result<ReferenceSampler, EnvError> {
        ReferenceSampler::with_motions(humanoid, MotionSet::of_clip(clip), frame_dt)
    }

    /// A sampler of a set of clips, each sample's clip drawn by weight.
    pub fn with_motions(
        humanoid: Arc<Humanoid>,
        motions: Arc<MotionSet>,
        frame_dt: f64,
    ) -> Result<ReferenceSampler, EnvError> {
        check_layout(&humanoid)?;
        if !(frame_dt.is_finite() && frame_dt > 0.0) {
            return Err(EnvError::Config {
                field: "frame_dt",
                message: format!("is {frame_dt}, expected a positive number of seconds"),
            });
        }
        Ok(ReferenceSampler {
            data: humanoid.new_data(),
            scratch: ClipScratch::new(&humanoid),
            humanoid,
            clip_index: 0,
            motions,
            frame_dt,
            turning: None,
            bank: false,
            heading_axis: HeadingAxis::Forward,
        })
    }

    /// Reads the samples' heading frames off `axis` ([`super::EnvConfig::heading_axis`]):
    /// the discriminator's samples of the clip must be written as the policy's are.
    pub fn set_heading_axis(&mut self, axis: HeadingAxis) {
        self.heading_axis = axis;
    }

    /// The clip single samples are read from (clip 0 of the set until
    /// [`ReferenceSampler::select_clip`]).
    pub fn clip(&self) -> &Arc<Clip> {
        self.motions.clip(self.clip_index)
    }

    /// Makes clip `index` of the set the one [`ReferenceSampler::write_frame`],
    /// [`ReferenceSampler::write_sample`] and [`ReferenceSampler::max_start_time`] use.
    ///
    /// # Panics
    ///
    /// If `index` is outside the set.
    pub fn select_clip(&mut self, index: usize) {
        assert!(
            index < self.motions.len(),
            "clip {index} of a set of {}",
            self.motions.len()
        );
        self.clip_index = index;
    }

    /// Seconds between the two frames of a sample.
    pub fn frame_dt(&self) -> f64 {
        self.frame_dt
    }

    /// The latest start time of a sample: `duration − frame_dt`, or 0 for a clip shorter than
    /// one step (all its samples then start at 0).
    pub fn max_start_time(&self) -> f64 {
        (self.motions.clip(self.clip_index).duration() - self.frame_dt).max(0.0)
    }

    /// Makes every sample turn: its root's yaw rate gains a rate drawn uniformly within
    /// ±`max_yaw_rate` (rad/s), the same for both of its frames, as a steered reference's path
    /// turns ([`super::SteerConfig::style_turning`]); `None`: the clip as it is. With `bank`
    /// each sample also leans into its turn as a banked reference does
    /// (`lean_into_turn`, along the clip's own direction of travel).
    pub fn set_turning(&mut self, max_yaw_rate: Option<f64>, bank: bool) {
        self.turning = max_yaw_rate.filter(|r| *r > 0.0);
        self.bank = bank;
    }

    /// Writes the AMP frame of the clip at `time` into `out` ([`AMP_FRAME_DIM`]).
    pub fn write_frame(&mut self, time: f64, out: &mut [f32]) {
        self.write_turning_frame(time, 0.0, out);
    }

    /// [`ReferenceSampler::write_frame`] with the root turning `yaw_rate` (rad/s) faster.
    fn write_turning_frame(&mut self, time: f64, yaw_rate: f64, out: &mut [f32]) {
        features::set_clip_state(
            &self.humanoid,
            self.motions.clip(self.clip_index),
            time,
            &mut self.scratch,
            &mut self.data,
        );
        if yaw_rate != 0.0 {
            if self.bank {
                let clip = self.motions.clip(self.clip_index);
                let direction = super::steer::clip_direction(clip);
                super::steer::lean_into_turn(&mut self.data, direction, clip.speed(), yaw_rate);
            }
            super::steer::add_yaw_rate(&mut self.data, yaw_rate);
        }
        features::update_kinematics(&mut self.data);
        let snap = Snapshot::read(&self.humanoid, &self.data, self.heading_axis);
        features::write_amp_frame(&self.humanoid, &self.data, &snap, out);
    }

    /// Writes the sample starting at `time` (frames at `time` and `time + frame_dt`) into
    /// `out` ([`AMP_OBS_DIM`]). For a pair within one cycle keep `time` in
    /// `[0, max_start_time()]`, as [`ReferenceSampler::sample_into`] does.
    pub fn write_sample(&mut self, time: f64, out: &mut [f32]) {
        self.write_turning_sample(time, 0.0, out);
    }

    /// [`ReferenceSampler::write_sample`] with the root turning `yaw_rate` (rad/s) faster in
    /// both frames: a sample of the clip played along a path that turns at that rate.
    pub fn write_turning_sample(&mut self, time: f64, yaw_rate: f64, out: &mut [f32]) {
        let (first, second) = out[..AMP_OBS_DIM].split_at_mut(AMP_FRAME_DIM);
        self.write_turning_frame(time, yaw_rate, first);
        self.write_turning_frame(time + self.frame_dt, yaw_rate, second);
    }

    /// Fills `out` (a multiple of [`AMP_OBS_DIM`] long, row-major `[batch, AMP_OBS_DIM]`) with
    /// samples at random times (of clips drawn by weight, for a set of several).
    pub fn sample_into<R: Rng + ?Sized>(&mut self, rng: &mut R, out: &mut [f32]) {
        let several = self.motions.len() > 1;
        for row in out.chunks_exact_mut(AMP_OBS_DIM) {
            if several {
                let index = self.motions.draw(rng);
                self.select_clip(index);
            }
            let latest = self.max_start_time();
            let time = if latest > 0.0 {
                rng.random_range(0.0..latest)
            } else {
                0.0
            };
            let yaw_rate = self.turning.map_or(0.0, |max| rng.random_range(-max..=max));
            self.write_turning_sample(time, yaw_rate, row);
        }
    }

    /// `batch` samples at random times, row-major `[batch, AMP_OBS_DIM]`.
    pub fn sample<R: Rng + ?Sized>(&mut self, rng: &mut R, batch: usize) -> Vec<f32> {
        let mut out = vec![0.0; batch * AMP_OBS_DIM];
        self.sample_into(rng, &mut out);
        out
    }
}

/// `batch` reference AMP observations of `clip` (row-major `[batch, AMP_OBS_DIM]`), frames
/// one policy step (1/30 s) apart. A convenience over [`ReferenceSampler`], which a trainer
/// should keep instead to reuse its MuJoCo state.
pub fn reference_amp_obs<R: Rng + ?Sized>(
    humanoid: Arc<Humanoid>,
    clip: Arc<Clip>,
    rng: &mut R,
    batch: usize,
) -> Result<Vec<f32>, EnvError> {
    let frame_dt = super::EnvConfig::default().policy_dt(&humanoid);
    let mut sampler = ReferenceSampler::new(humanoid, clip, frame_dt)?;
    Ok(sampler.sample(rng, batch))
}
