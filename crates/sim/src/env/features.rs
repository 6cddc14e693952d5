//! Reading features out of a MuJoCo state, and writing a clip's state into one.
//!
//! Everything the environment observes or rewards goes through these functions, for the
//! simulated character and for the reference alike: set `qpos`/`qvel`, run
//! [`update_kinematics`], take a [`Snapshot`], write the observation or AMP frame. That is what
//! makes reference AMP samples comparable with the policy's.

use std::f64::consts::TAU;
use std::sync::Arc;

use mujoco_rs::prelude::*;

use crate::clip::{Clip, LoopMode};
use crate::humanoid::Humanoid;
use crate::joint::JointKind;
use crate::math::{self, Quat, Vec3};

use super::{AMP_FRAME_DIM, NUM_BODIES, OBS_DIM};

/// The MuJoCo state type the environment uses (the model shared behind an [`Arc`]).
pub type Data = MjData<Arc<MjModel>>;

/// Width (seconds) of the central difference that turns clip poses into velocities: one
/// policy step at 30 Hz, which spans two frames of a 30 Hz clip and so smooths the piecewise
/// linear interpolation between frames.
pub const CLIP_VELOCITY_WINDOW: f64 = 1.0 / 30.0;

/// How far below a cycle's end a velocity window stops, so that `Clip::pose_at` still returns
/// this cycle's last frame and not the next cycle's first (the two differ: the wrap is a cut).
const CYCLE_END_MARGIN: f64 = 1e-9;

/// Runs the pipeline stages that positions and velocities of bodies need: forward kinematics,
/// the com-based frames, body velocities (`cvel`) and subtree velocities (`subtree_linvel`).
/// No collision detection: contacts in `data` are left as they were.
pub fn update_kinematics(data: &mut Data) {
    data.kinematics();
    data.com_pos();
    data.com_vel();
    data.subtree_vel();
}

/// Which axis of the root's rotation its heading (the yaw that observations, AMP frames and
/// the end-effector reward are taken in) is read off. A root whose forward axis points
/// straight up or down has no forward heading: passing through there, as a backflip's does
/// twice a cycle, the forward heading turns half round within a frame, and with it every
/// body's place in the observation. A flip about the root's own left axis leaves that axis
/// level, and its heading with it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum HeadingAxis {
    /// The rotated x axis, the way the root faces (DeepMimic's and AMP's).
    #[default]
    Forward,
    /// The rotated y axis, the root's left, turned back by 90°.
    Lateral,
}

impl HeadingAxis {
    /// The heading (yaw about world z, rad) of `rot` by this axis.
    pub fn heading(self, rot: Quat) -> f64 {
        match self {
            HeadingAxis::Forward => rot.heading(),
            HeadingAxis::Lateral => rot.lateral_heading(),
        }
    }
}

/// The largest change of the root's heading by `axis` over `step` seconds of `clip` (read
/// every `step` from its start), radians in [0, π]: a few degrees for locomotion, most of a
/// half turn where the axis passes straight up or down (a backflip's forward axis twice a
/// cycle). `stride motion info` prints it for both axes at the policy's step.
pub fn largest_heading_step(clip: &Clip, axis: HeadingAxis, step: f64) -> f64 {
    let steps = (clip.duration() / step).floor() as usize;
    let headings: Vec<f64> = (0..=steps)
        .map(|i| axis.heading(clip.pose_at(i as f64 * step).root_rot))
        .collect();
    headings
        .windows(2)
        .map(|pair| math::wrap_angle(pair[1] - pair[0]).abs())
        .fold(0.0, f64::max)
}

/// The quantities of one state that observations, AMP frames and rewards are built from.
/// Valid after [`update_kinematics`] (or `forward` followed by `subtree_vel`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    /// Root position in the world.
    pub root_pos: Vec3,
    /// Root rotation in the world.
    pub root_rot: Quat,
    /// The inverse of the root's heading (yaw about world z, by the [`HeadingAxis`] it was
    /// read with): world → heading frame.
    pub heading_inv: Quat,
    /// Root linear velocity in the world (`qvel[0..3]`).
    pub root_linvel: Vec3,
    /// Root angular velocity in the world (`qvel[3..6]` is in the root frame).
    pub root_angvel: Vec3,
    /// Each joint's rotation relative to its parent, in [`Joint::ALL`] order.
    pub joints: [Quat; 12],
    /// End effectors (right ankle, left ankle, right wrist, left wrist) in the world.
    pub end_effectors: [Vec3; 4],
    /// Centre of mass of the character in the world.
    pub com_pos: Vec3,
    /// Velocity of the centre of mass in the world.
    pub com_vel: Vec3,
}

impl Default for Snapshot {
    fn default() -> Self {
        Snapshot {
            root_pos: [0.0; 3],
            root_rot: Quat::IDENTITY,
            heading_inv: Quat::IDENTITY,
            root_linvel: [0.0; 3],
            root_angvel: [0.0; 3],
            joints: [Quat::IDENTITY; 12],
            end_effectors: [[0.0; 3]; 4],
            com_pos: [0.0; 3],
            com_vel: [0.0; 3],
        }
    }
}

impl Snapshot {
    /// Reads the snapshot of `data` (after [`update_kinematics`]), its heading frame by `axis`.
    pub fn read(humanoid: &Humanoid, data: &Data, axis: HeadingAxis) -> Snapshot {
        let qpos = data.qpos();
        let qvel = data.qvel();
        let root_rot = Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]).normalized();
        let heading_inv = heading_inverse(root_rot, axis);
        let mut joints = [Quat::IDENTITY; 12];
        for index in humanoid.joints() {
            let hinges = &qpos[index.qpos.clone()];
            joints[index.joint as usize] = match index.joint.kind() {
                JointKind::Spherical => Quat::from_euler_xyz([hinges[0], hinges[1], hinges[2]]),
                JointKind::Revolute => Quat::from_axis_angle(crate::clip::REVOLUTE_AXIS, hinges[0]),
            };
        }
        let xpos = data.xpos();
        let ee = humanoid.end_effector_bodies();
        let root = humanoid.root_body();
        Snapshot {
            root_pos: [qpos[0], qpos[1], qpos[2]],
            root_rot,
            heading_inv,
            root_linvel: [qvel[0], qvel[1], qvel[2]],
            root_angvel: root_rot.rotate([qvel[3], qvel[4], qvel[5]]),
            joints,
            end_effectors: [xpos[ee[0]], xpos[ee[1]], xpos[ee[2]], xpos[ee[3]]],
            com_pos: data.subtree_com()[root],
            com_vel: data.subtree_linvel()[root],
        }
    }

    /// `v` (a world vector) in the heading frame.
    pub fn in_heading_frame(&self, v: Vec3) -> Vec3 {
        self.heading_inv.rotate(v)
    }

    /// End effector `i` relative to the root, in the heading frame.
    pub fn end_effector_local(&self, i: usize) -> Vec3 {
        self.in_heading_frame(math::sub(self.end_effectors[i], self.root_pos))
    }
}

/// Where each body other than the root is (its origin, the joint it hangs from), relative to
/// the root and in the root's heading frame, in metres, in [`NUM_BODIES`]' order: the joint
/// positions that the time-warped position error compares. Appends `NUM_BODIES − 1` points.
/// The heading is always the forward one, so that the metric does not change with the
/// observation's [`HeadingAxis`].
pub fn write_local_body_positions(humanoid: &Humanoid, data: &Data, out: &mut Vec<Vec3>) {
    let qpos = data.qpos();
    let root_pos = [qpos[0], qpos[1], qpos[2]];
    let heading_inv = heading_inverse(
        Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]).normalized(),
        HeadingAxis::Forward,
    );
    let root = humanoid.root_body();
    let xpos = data.xpos();
    out.extend(
        (root + 1..root + NUM_BODIES)
            .map(|body| heading_inv.rotate(math::sub(xpos[body], root_pos))),
    );
}

/// The rotation that takes world vectors into the heading frame of `rot`: the inverse of the
/// yaw about world z that points the x axis where `rot` points it (projected on the floor),
/// or the y axis, by `axis`.
pub fn heading_inverse(rot: Quat, axis: HeadingAxis) -> Quat {
    Quat::from_axis_angle([0.0, 0.0, 1.0], -axis.heading(rot))
}

fn push3(out: &mut [f32], at: &mut usize, v: Vec3) {
    out[*at] = v[0] as f32;
    out[*at + 1] = v[1] as f32;
    out[*at + 2] = v[2] as f32;
    *at += 3;
}

fn push_tangent_normal(out: &mut [f32], at: &mut usize, q: Quat) {
    let (tangent, normal) = q.tangent_normal();
    push3(out, at, tangent);
    push3(out, at, normal);
}

/// Writes one AMP frame ([`AMP_FRAME_DIM`] numbers; the layout is documented on the constant).
pub fn write_amp_frame(humanoid: &Humanoid, data: &Data, snap: &Snapshot, out: &mut [f32]) {
    debug_assert_eq!(out.len(), AMP_FRAME_DIM);
    let mut at = 0;
    out[at] = snap.root_pos[2] as f32;
    at += 1;
    push_tangent_normal(out, &mut at, snap.heading_inv * snap.root_rot);
    push3(out, &mut at, snap.in_heading_frame(snap.root_linvel));
    push3(out, &mut at, snap.in_heading_frame(snap.root_angvel));
    let qpos = data.qpos();
    for index in humanoid.joints() {
        match index.joint.kind() {
            JointKind::Spherical => {
                push_tangent_normal(out, &mut at, snap.joints[index.joint as usize]);
            }
            JointKind::Revolute => {
                out[at] = qpos[index.qpos.start] as f32;
                at += 1;
            }
        }
    }
    for &v in &data.qvel()[humanoid.root_qvel().end..] {
        out[at] = v as f32;
        at += 1;
    }
    for i in 0..4 {
        push3(out, &mut at, snap.end_effector_local(i));
    }
    debug_assert_eq!(at, AMP_FRAME_DIM);
}

/// Writes the policy observation ([`OBS_DIM`] numbers; layout on the constant) of the state
/// `snap` was read from, with the reference character's root `reference` at the same motion
/// time, for clip phase `phase` in [0, 1).
pub fn write_policy_obs(
    humanoid: &Humanoid,
    data: &Data,
    snap: &Snapshot,
    reference: &Snapshot,
    phase: f64,
    out: &mut [f32],
) {
    debug_assert_eq!(out.len(), OBS_DIM);
    let root = humanoid.root_body();
    let first = root;
    let bodies = first..first + NUM_BODIES;
    let xpos = data.xpos();
    let xquat = data.xquat();
    let cvel = data.cvel();
    // `cvel` is the spatial velocity (angular, linear) with its linear part taken at the
    // centre of mass of the whole character (every body's tree root is `root`).
    let com = data.subtree_com()[root];
    let mut at = 0;
    out[at] = snap.root_pos[2] as f32;
    at += 1;
    for body in bodies.clone().skip(1) {
        push3(
            out,
            &mut at,
            snap.in_heading_frame(math::sub(xpos[body], snap.root_pos)),
        );
    }
    for body in bodies.clone() {
        let q = Quat::from_array(xquat[body]);
        push_tangent_normal(out, &mut at, snap.heading_inv * q);
    }
    for body in bodies.clone() {
        let v = cvel[body];
        let omega = [v[0], v[1], v[2]];
        let linear = math::add(
            [v[3], v[4], v[5]],
            math::cross(omega, math::sub(xpos[body], com)),
        );
        push3(out, &mut at, snap.in_heading_frame(linear));
    }
    for body in bodies {
        let v = cvel[body];
        push3(out, &mut at, snap.in_heading_frame([v[0], v[1], v[2]]));
    }
    // Where the reference root is and which way it faces, seen from the character's heading
    // frame: everything else is heading-invariant, so without these a policy cannot tell
    // that it has turned away from the clip's line.
    let offset = snap.in_heading_frame(math::sub(reference.root_pos, snap.root_pos));
    out[at] = offset[0] as f32;
    out[at + 1] = offset[1] as f32;
    let facing = snap.in_heading_frame(reference.heading_inv.conjugate().rotate([1.0, 0.0, 0.0]));
    out[at + 2] = facing[0] as f32;
    out[at + 3] = facing[1] as f32;
    at += 4;
    let angle = TAU * phase;
    out[at] = angle.sin() as f32;
    out[at + 1] = angle.cos() as f32;
    at += 2;
    debug_assert_eq!(at, OBS_DIM);
}

/// Reusable buffers for [`write_clip_state`] and [`write_clip_qvel`], so that the step loop
/// does not allocate.
#[derive(Clone, Debug)]
pub struct ClipScratch {
    qpos0: Vec<f64>,
    qpos1: Vec<f64>,
    centre: Vec<f64>,
}

impl ClipScratch {
    /// Buffers for `humanoid`'s `qpos`.
    pub fn new(humanoid: &Humanoid) -> Self {
        ClipScratch {
            qpos0: vec![0.0; humanoid.nq()],
            qpos1: vec![0.0; humanoid.nq()],
            centre: vec![0.0; humanoid.nq()],
        }
    }
}

/// The phase of `clip` at motion time `time`: the fraction of the current cycle in [0, 1) for
/// looping clips, the fraction of the clip in [0, 1] (1 at and after the end) for others, and
/// 0 for a clip of no duration.
pub fn clip_phase(clip: &Clip, time: f64) -> f64 {
    let duration = clip.duration();
    if duration <= 0.0 {
        return 0.0;
    }
    match clip.loop_mode() {
        LoopMode::Wrap => (time / duration).rem_euclid(1.0),
        LoopMode::None => (time / duration).clamp(0.0, 1.0),
    }
}

/// Writes the clip's state at `time` as MuJoCo `qpos` and `qvel` of `humanoid`
/// ([`Clip::pose_at`] and [`write_clip_qvel`]). Allocation-free.
pub fn write_clip_state(
    humanoid: &Humanoid,
    clip: &Clip,
    time: f64,
    window: f64,
    scratch: &mut ClipScratch,
    qpos: &mut [f64],
    qvel: &mut [f64],
) {
    write_clip_qvel(humanoid, clip, time, window, scratch, qvel);
    qpos.copy_from_slice(&scratch.centre);
}

/// Writes the clip's MuJoCo `qvel` at `time`: a central difference over `window` seconds like
/// [`Clip::qvel_at`], except that the window is kept inside the cycle that holds `time`
/// (one-sided near its ends). A looping DeepMimic clip's last and first poses differ, and a
/// difference across the wrap would be a velocity the motion never has. Allocation-free.
pub fn write_clip_qvel(
    humanoid: &Humanoid,
    clip: &Clip,
    time: f64,
    window: f64,
    scratch: &mut ClipScratch,
    qvel: &mut [f64],
) {
    // The pose at `time`, whose Euler triples both ends below are written on; it stays in
    // `scratch` for `write_clip_state` and `set_clip_state` to copy as the state's `qpos`.
    clip.write_qpos_at(humanoid, time, &mut scratch.centre);
    qvel.fill(0.0);
    let duration = clip.duration();
    if duration <= 0.0 {
        return;
    }
    let (start, end) = match clip.loop_mode() {
        LoopMode::Wrap => {
            let cycle = (time / duration).floor();
            (
                cycle * duration,
                (cycle + 1.0) * duration - CYCLE_END_MARGIN,
            )
        }
        LoopMode::None => (0.0, duration),
    };
    let t0 = (time - 0.5 * window).clamp(start, end);
    let t1 = (time + 0.5 * window).clamp(start, end);
    let dt = t1 - t0;
    if dt <= 0.0 {
        return;
    }
    let (p0, p1) = (clip.pose_at(t0), clip.pose_at(t1));
    // Both ends on the Euler triples of the pose at `time` (`Pose::write_qpos_near`), so
    // that a hinge's rate is that of the angles `qpos` holds there, also where a hip passes
    // 90° of flexion and its triple changes.
    p0.write_qpos_near(humanoid, &scratch.centre, &mut scratch.qpos0);
    p1.write_qpos_near(humanoid, &scratch.centre, &mut scratch.qpos1);
    let (q0, q1) = (&scratch.qpos0, &scratch.qpos1);
    for k in 0..3 {
        qvel[k] = (q1[k] - q0[k]) / dt;
    }
    let omega_world = math::angular_velocity(p0.root_rot, p1.root_rot, dt);
    let root_now = p0.root_rot.slerp(p1.root_rot, 0.5);
    qvel[3..6].copy_from_slice(&root_now.conjugate().rotate(omega_world));
    // Hinges: qvel index = qpos index − 1 past the free joint.
    for k in humanoid.root_qpos().end..q0.len() {
        qvel[k - 1] = math::wrap_angle(q1[k] - q0[k]) / dt;
    }
}

/// The clip's `qpos` and `qvel` at `time`, as the environment sets them (velocities over
/// [`CLIP_VELOCITY_WINDOW`], kept inside one cycle). Allocates; the environment uses
/// [`write_clip_state`].
pub fn clip_state(humanoid: &Humanoid, clip: &Clip, time: f64) -> (Vec<f64>, Vec<f64>) {
    let mut qpos = vec![0.0; humanoid.nq()];
    let mut qvel = vec![0.0; humanoid.nv()];
    let mut scratch = ClipScratch::new(humanoid);
    write_clip_state(
        humanoid,
        clip,
        time,
        CLIP_VELOCITY_WINDOW,
        &mut scratch,
        &mut qpos,
        &mut qvel,
    );
    (qpos, qvel)
}

/// Sets `data` to the clip's state at `time` (velocities over [`CLIP_VELOCITY_WINDOW`]); no
/// lift and no pipeline call.
pub fn set_clip_state(
    humanoid: &Humanoid,
    clip: &Clip,
    time: f64,
    scratch: &mut ClipScratch,
    data: &mut Data,
) {
    write_clip_qvel(
        humanoid,
        clip,
        time,
        CLIP_VELOCITY_WINDOW,
        scratch,
        data.qvel_mut(),
    );
    data.qpos_mut().copy_from_slice(&scratch.centre);
}

/// Whether every `qpos` and `qvel` entry is finite.
pub fn state_is_finite(data: &Data) -> bool {
    data.qpos().iter().all(|x| x.is_finite()) && data.qvel().iter().all(|x| x.is_finite())
}

/// MuJoCo's count of bad-state warnings (bad qpos, qvel or qacc). MuJoCo answers those by
/// resetting the data to the model's default pose, which would look like a teleport back to
/// standing; the environment treats an increase as a failure.
pub fn instability_warnings(data: &Data) -> i64 {
    let warnings = data.warning();
    [
        MjtWarning::mjWARN_BADQPOS,
        MjtWarning::mjWARN_BADQVEL,
        MjtWarning::mjWARN_BADQACC,
    ]
    .iter()
    .map(|&w| warnings[w as usize].number as i64)
    .sum()
}
