//! Clip flights made physical. In the air nothing but gravity acts on a body, so its angular
//! momentum about its centre of mass stays what it was at take-off; a motion-capture clip
//! retargeted to the humanoid need not keep it (the backflip's grows to 1.65 times its
//! take-off value through the tuck), and then no policy can follow its reference through the
//! air. [`physical_flight`] finds a clip's flights (every body above a height, the clip's
//! state sampled every [`STEP`] seconds) and re-integrates the root's orientation through each
//! so that the humanoid, taking the clip's joint angles at the clip's times, keeps its
//! take-off angular momentum: the root's angular velocity is `I⁻¹(L₀ − h)`, `I` the whole
//! body's inertia about its centre of mass and `h` the joints' own share of the momentum, both
//! from MuJoCo. The momentum kept is the one nearest the clip's take-off value with which the
//! root lands as the clip's does (Newton's method on the landing orientation), so that the
//! reference lands as the clip does and only its take-off asks for another push; the root is
//! moved so that the centre of mass follows the clip's path.

use std::sync::Arc;

use mujoco_rs::prelude::*;

use crate::clip::{Clip, Pose};
use crate::env::{ClipScratch, write_clip_state};
use crate::humanoid::Humanoid;
use crate::math::{self, Quat, Vec3};

/// What the reference does in the air.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ReferenceFlight {
    /// What the clip does.
    #[default]
    Clip,
    /// What a body that took off as the clip does would do ([`physical_flight`]).
    Physical,
}

/// A flight is where every body is higher than this above the floor (metres).
pub const FLIGHT_HEIGHT: f64 = 0.1;

/// The spacing of the flight's new frames and of the search for flights, seconds.
pub const STEP: f64 = 1.0 / 240.0;
/// Integration steps per [`STEP`].
const SUBSTEPS: usize = 4;
/// The joints' rates are the clip's over this window (seconds): the momentum a body keeps is
/// that of the clip's poses as they move, not of rates smoothed over the environment's
/// velocity window.
const RATE_WINDOW: f64 = STEP / SUBSTEPS as f64 / 4.0;
/// A flight shorter than this is a skip, left as it is.
const SHORTEST_FLIGHT: f64 = 0.05;
/// Newton's method on the landing orientation: at most this many steps, to this (radians).
const NEWTON_ITERATIONS: usize = 20;
const LANDING_TOLERANCE: f64 = 1e-7;

/// One flight of a clip and what making it physical changed.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    /// Take-off and landing, seconds into the clip.
    pub start: f64,
    pub end: f64,
    /// The clip's angular momentum about the centre of mass at take-off (kg·m²/s).
    pub momentum_at_take_off: f64,
    /// The angular momentum the flight keeps instead, and how far it is from the clip's
    /// (the length of the difference).
    pub momentum: f64,
    pub momentum_change: f64,
    /// The largest ratio of the clip's momentum in the air to its take-off value.
    pub largest_momentum_ratio: f64,
    /// The orientation spread over the flight so that it lands as the clip does (radians).
    pub landing_correction: f64,
    /// The largest angle between the new root orientation and the clip's (radians).
    pub largest_difference: f64,
}

/// The humanoid posed as a clip, and the momentum figures MuJoCo gives for it.
struct Probe<'a> {
    humanoid: &'a Humanoid,
    clip: &'a Clip,
    data: MjData<Arc<MjModel>>,
    scratch: ClipScratch,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

impl<'a> Probe<'a> {
    fn new(humanoid: &'a Humanoid, clip: &'a Clip) -> Self {
        Probe {
            humanoid,
            clip,
            data: humanoid.new_data(),
            scratch: ClipScratch::new(humanoid),
            qpos: vec![0.0; humanoid.nq()],
            qvel: vec![0.0; humanoid.nv()],
        }
    }

    /// Loads the clip's state at `time` into `qpos`/`qvel`.
    fn clip_state(&mut self, time: f64) {
        let (humanoid, clip) = (self.humanoid, self.clip);
        write_clip_state(
            humanoid,
            clip,
            time,
            RATE_WINDOW,
            &mut self.scratch,
            &mut self.qpos,
            &mut self.qvel,
        );
    }

    /// The angular momentum about the centre of mass (world frame) and the centre of mass of
    /// the state in `qpos`/`qvel`.
    fn momentum(&mut self) -> (Vec3, Vec3) {
        self.data.qpos_mut().copy_from_slice(&self.qpos);
        self.data.qvel_mut().copy_from_slice(&self.qvel);
        self.data.fwd_position();
        self.data.fwd_velocity();
        self.data.subtree_vel();
        let root = self.humanoid.root_body();
        (
            self.data.subtree_angmom()[root],
            self.data.subtree_com()[root],
        )
    }

    /// Whether every body of the state in `qpos` is higher than `height`.
    fn airborne(&mut self, height: f64) -> bool {
        self.data.qpos_mut().copy_from_slice(&self.qpos);
        self.data.fwd_position();
        self.humanoid.lowest_point(&self.data) > height
    }

    /// The root's angular velocity (its own frame, as `qvel` holds it) that gives the clip's
    /// state at `time`, turned to `root_rot`, the angular momentum `target`.
    fn angular_velocity_for(&mut self, time: f64, root_rot: Quat, target: Vec3) -> Vec3 {
        self.clip_state(time);
        self.qpos[3..7].copy_from_slice(&root_rot.to_array());
        let w = self.humanoid.root_qvel().start + 3;
        self.qvel[w..w + 3].fill(0.0);
        let (joints_share, _) = self.momentum();
        let mut inertia = [[0.0; 3]; 3];
        for (axis, column) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            .iter()
            .enumerate()
        {
            self.qvel[w..w + 3].copy_from_slice(column);
            let (momentum, _) = self.momentum();
            for row in 0..3 {
                inertia[row][axis] = momentum[row] - joints_share[row];
            }
        }
        solve3(inertia, math::sub(target, joints_share))
    }
}

/// The clip's flights: where every body is above `height` for at least 0.05 s,
/// within one cycle.
pub fn flights(humanoid: &Humanoid, clip: &Clip, height: f64) -> Vec<(f64, f64)> {
    let mut probe = Probe::new(humanoid, clip);
    let mut found = Vec::new();
    let mut start = None;
    let steps = (clip.duration() / STEP).floor() as usize;
    for i in 0..=steps {
        let t = i as f64 * STEP;
        probe.clip_state(t);
        match (probe.airborne(height), start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                if t - s >= SHORTEST_FLIGHT {
                    found.push((s, t));
                }
                start = None;
            }
            _ => {}
        }
    }
    found
}

/// `clip` with each of its flights (every body above `height`) made physical (see the
/// module's header), and what each flight was and what changed. A clip that never flies comes
/// back as it is.
pub fn physical_flight(humanoid: &Humanoid, clip: &Clip, height: f64) -> (Clip, Vec<Flight>) {
    let spans = flights(humanoid, clip, height);
    if spans.is_empty() {
        return (clip.clone(), Vec::new());
    }
    let mut probe = Probe::new(humanoid, clip);
    let mut frames: Vec<(f64, Pose)> = Vec::new();
    let mut report = Vec::new();
    let (times, poses) = (clip.frame_times(), clip.frames());
    let mut spans = spans.into_iter().peekable();
    let mut k = 0;
    while k < times.len() {
        match spans.next_if(|&(start, _)| times[k] >= start) {
            Some((start, end)) => {
                let (flown, flight) = fly(&mut probe, start, end);
                frames.extend(flown);
                report.push(flight);
                // The clip's own frames resume after the landing.
                while k < times.len() && times[k] <= end + 1e-12 {
                    k += 1;
                }
            }
            None => {
                frames.push((times[k], poses[k]));
                k += 1;
            }
        }
    }
    let (times, poses) = frames.into_iter().unzip();
    (
        clip.with_frames(times, poses, "its flights kept physical"),
        report,
    )
}

/// The frames from take-off to landing, every [`STEP`] or a little less, of a flight that
/// keeps one angular momentum: the one, nearest the clip's at take-off, with which the root
/// lands as the clip's does (found by Newton's method on the landing orientation).
fn fly(probe: &mut Probe, start: f64, end: f64) -> (Vec<(f64, Pose)>, Flight) {
    probe.clip_state(start);
    let (clip_momentum, _) = probe.momentum();
    let steps = ((end - start) / STEP).round().max(1.0) as usize;
    let step = (end - start) / steps as f64;
    let landing = probe.clip.pose_at(end).root_rot;
    // The rotation vector from where the root lands with `momentum` to the clip's landing.
    let miss = |probe: &mut Probe, momentum: Vec3| {
        let turned = turn(probe, start, step, steps, momentum);
        let last = *turned.last().expect("a flight has frames");
        (
            (landing * last.conjugate())
                .normalized()
                .to_rotation_vector(),
            turned,
        )
    };
    let mut momentum = clip_momentum;
    let (mut error, mut turned) = miss(probe, momentum);
    for _ in 0..NEWTON_ITERATIONS {
        if math::norm(error) < LANDING_TOLERANCE {
            break;
        }
        let delta = 1e-3 * math::norm(clip_momentum).max(1.0);
        let mut jacobian = [[0.0; 3]; 3];
        for axis in 0..3 {
            let mut nudged = momentum;
            nudged[axis] += delta;
            let (e, _) = miss(probe, nudged);
            for row in 0..3 {
                jacobian[row][axis] = (e[row] - error[row]) / delta;
            }
        }
        momentum = math::sub(momentum, solve3(jacobian, error));
        (error, turned) = miss(probe, momentum);
    }
    // What is left at landing (nothing, once Newton's method has converged), spread evenly.
    let correction = (landing * turned.last().expect("frames").conjugate()).normalized();
    let identity = Quat::new(1.0, 0.0, 0.0, 0.0);
    let mut frames = Vec::with_capacity(steps + 1);
    let mut largest_difference = 0.0f64;
    let mut largest_ratio = 1.0f64;
    let take_off = math::norm(clip_momentum).max(1e-9);
    for (i, turned) in turned.into_iter().enumerate() {
        let t = start + i as f64 * step;
        let share = i as f64 / steps as f64;
        let root_rot = (identity.slerp(correction, share) * turned).normalized();
        let mut pose = probe.clip.pose_at(t);
        largest_difference = largest_difference.max(root_rot.angle_to(pose.root_rot));
        // The centre of mass where the clip has it.
        probe.clip_state(t);
        let (clip_now, clip_com) = probe.momentum();
        largest_ratio = largest_ratio.max(math::norm(clip_now) / take_off);
        probe.qpos[3..7].copy_from_slice(&root_rot.to_array());
        let (_, com) = probe.momentum();
        pose.root_pos = math::add(pose.root_pos, math::sub(clip_com, com));
        pose.root_rot = root_rot;
        frames.push((t, pose));
    }
    let flight = Flight {
        start,
        end,
        momentum_at_take_off: take_off,
        momentum: math::norm(momentum),
        momentum_change: math::norm(math::sub(momentum, clip_momentum)),
        largest_momentum_ratio: largest_ratio,
        landing_correction: correction.angle(),
        largest_difference,
    };
    (frames, flight)
}

/// The root's orientation at take-off and after each of `steps` steps of `step` seconds of a
/// flight that keeps `momentum` (integrated at the midpoint of each substep).
fn turn(probe: &mut Probe, start: f64, step: f64, steps: usize, momentum: Vec3) -> Vec<Quat> {
    let h = step / SUBSTEPS as f64;
    let mut rotation = probe.clip.pose_at(start).root_rot;
    let mut turned = Vec::with_capacity(steps + 1);
    turned.push(rotation);
    for i in 0..steps {
        for s in 0..SUBSTEPS {
            let t = start + i as f64 * step + s as f64 * h;
            let w = probe.angular_velocity_for(t, rotation, momentum);
            let half = rotation * exp(w, 0.5 * h);
            let w = probe.angular_velocity_for(t + 0.5 * h, half, momentum);
            rotation = (rotation * exp(w, h)).normalized();
        }
        turned.push(rotation);
    }
    turned
}

/// The rotation by angular velocity `w` (the body's own frame) over `dt` seconds.
fn exp(w: Vec3, dt: f64) -> Quat {
    let angle = math::norm(w) * dt;
    if angle < 1e-15 {
        return Quat::new(1.0, 0.0, 0.0, 0.0);
    }
    Quat::from_axis_angle(math::scale(w, 1.0 / math::norm(w)), angle)
}

/// `a⁻¹·b` for a 3×3 `a` (Cramer's rule; the body's inertia is well conditioned).
fn solve3(a: [[f64; 3]; 3], b: Vec3) -> Vec3 {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let mut x = [0.0; 3];
    for (column, value) in x.iter_mut().enumerate() {
        let mut m = a;
        for row in 0..3 {
            m[row][column] = b[row];
        }
        *value = det(m) / d;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_system_is_solved() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = [0.3, -1.2, 2.5];
        let b = [0, 1, 2].map(|r| a[r][0] * x[0] + a[r][1] * x[1] + a[r][2] * x[2]);
        let got = solve3(a, b);
        for k in 0..3 {
            assert!((got[k] - x[k]).abs() < 1e-12, "{got:?}");
        }
    }
}
