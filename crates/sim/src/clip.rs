//! Motion clips in DeepMimic's format: parsing, conversion to MuJoCo's frame, and sampling.
//!
//! A clip file is JSON with `"Loop": "wrap" | "none"` and `"Frames"`, rows of 44 numbers: the
//! frame's duration, root position (3), root rotation (w, x, y, z), then chest, neck, right
//! hip (quaternions), right knee (angle), right ankle, right shoulder (quaternions), right elbow
//! (angle), and the same for the left side. DeepMimic is Y-up; everything here is converted to
//! MuJoCo's Z-up frame on load (position `(x, y, z)` → `(x, −z, y)`, quaternion
//! `(w, x, y, z)` → `(w, x, −z, y)`; revolute angles stay, about the hinge axis `(0, −1, 0)`).

use std::path::Path;

use serde_json::Value;

use crate::humanoid::{Humanoid, JointIndex};
use crate::joint::{Joint, JointKind};
use crate::math::{self, Quat, Vec3};

/// Numbers in one frame row.
pub const FRAME_WIDTH: usize = 44;

/// How far a clip quaternion's norm may be from 1 before the file is refused; within it the
/// quaternion is normalised, as DeepMimic does when it loads a clip. DeepMimic's own
/// humanoid3d clips hold norms from 0.58 (kick) to 1.12 (backflip); a norm outside 0.5–1.5 is
/// taken for a wrong column or damaged data rather than a loosely written rotation.
pub const QUATERNION_TOLERANCE: f64 = 0.5;

/// Norm deviations below this are rounding in the file, not worth reporting as normalised.
const UNIT_NORM_ROUNDING: f64 = 1e-6;

/// How far a clip's quaternions were from unit length when it was read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct QuaternionRepair {
    /// Quaternions normalised (norm off 1 by more than rounding), of all the clip's.
    pub normalized: usize,
    /// All quaternions read (root and spherical joints, every frame).
    pub total: usize,
    /// The largest `|norm − 1|` seen.
    pub largest_deviation: f64,
}

/// What happens after the last frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopMode {
    /// The clip repeats, the root moving on by the clip's displacement each cycle.
    Wrap,
    /// The clip holds its last frame.
    None,
}

impl LoopMode {
    pub fn name(self) -> &'static str {
        match self {
            LoopMode::Wrap => "wrap",
            LoopMode::None => "none",
        }
    }
}

/// The rotation of one joint relative to its parent body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointRotation {
    /// A spherical joint's rotation.
    Spherical(Quat),
    /// A revolute joint's angle about its hinge axis, in radians.
    Revolute(f64),
}

impl JointRotation {
    /// The rotation as a quaternion (revolute: about MuJoCo `(0, −1, 0)`).
    pub fn quat(self) -> Quat {
        match self {
            JointRotation::Spherical(q) => q,
            JointRotation::Revolute(angle) => Quat::from_axis_angle(REVOLUTE_AXIS, angle),
        }
    }

    fn interpolate(self, other: JointRotation, t: f64) -> JointRotation {
        match (self, other) {
            (JointRotation::Spherical(a), JointRotation::Spherical(b)) => {
                JointRotation::Spherical(a.slerp(b, t))
            }
            (JointRotation::Revolute(a), JointRotation::Revolute(b)) => {
                JointRotation::Revolute(a + t * (b - a))
            }
            // Poses are built from `Joint::ALL`, so kinds always agree.
            _ => unreachable!("joint kinds differ between two poses"),
        }
    }
}

/// The hinge axis of knees and elbows in MuJoCo's frame (DeepMimic's +Z).
pub const REVOLUTE_AXIS: Vec3 = [0.0, -1.0, 0.0];

/// A kinematic pose of the character in MuJoCo's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Root (pelvis) position in the world, metres.
    pub root_pos: Vec3,
    /// Root rotation in the world.
    pub root_rot: Quat,
    /// Each joint's local rotation, in [`Joint::ALL`] order.
    pub joints: [JointRotation; 12],
}

impl Pose {
    /// The rotation of `joint`.
    pub fn joint(&self, joint: Joint) -> JointRotation {
        self.joints[joint as usize]
    }

    /// Linear interpolation of positions and angles, spherical interpolation of rotations.
    pub fn interpolate(&self, other: &Pose, t: f64) -> Pose {
        let mut joints = self.joints;
        for (j, o) in joints.iter_mut().zip(&other.joints) {
            *j = j.interpolate(*o, t);
        }
        Pose {
            root_pos: math::lerp(self.root_pos, other.root_pos, t),
            root_rot: self.root_rot.slerp(other.root_rot, t),
            joints,
        }
    }
}

impl Pose {
    /// Writes this pose as MuJoCo `qpos` of `humanoid` (root position, root quaternion, then
    /// each joint's hinge angles: intrinsic x-y-z Euler angles for spherical joints, the
    /// principal triple of [`Quat::euler_xyz_branches`]).
    ///
    /// A clip's poses are written by [`Clip::write_qpos_at`] instead, on the triples of the
    /// clip's [`EulerTrack`], which may be the other one (a hip flexed past 90°).
    ///
    /// # Panics
    ///
    /// If `qpos` is not `humanoid.nq()` long.
    pub fn write_qpos(&self, humanoid: &Humanoid, qpos: &mut [f64]) {
        self.write_qpos_choosing(humanoid, qpos, |_, _| 0);
    }

    /// Like [`Pose::write_qpos`], but each spherical joint takes the Euler triple nearest to
    /// its angles in `near` (another `qpos` of `humanoid`), so that the difference of two
    /// nearby poses written against the same `near` is a rate of those hinges.
    ///
    /// # Panics
    ///
    /// If `qpos` or `near` is not `humanoid.nq()` long.
    pub fn write_qpos_near(&self, humanoid: &Humanoid, near: &[f64], qpos: &mut [f64]) {
        assert_eq!(near.len(), humanoid.nq(), "near qpos length");
        self.write_qpos_choosing(humanoid, qpos, |index, [principal, other]| {
            let near = &near[index.qpos.clone()];
            usize::from(euler_distance(other, near) < euler_distance(principal, near))
        });
    }

    /// Writes `qpos`, each spherical joint on the Euler triple `choose` picks of its two
    /// ([`Quat::euler_xyz_branches`]: 0 the principal one, 1 the other).
    fn write_qpos_choosing(
        &self,
        humanoid: &Humanoid,
        qpos: &mut [f64],
        choose: impl Fn(&JointIndex, &[Vec3; 2]) -> usize,
    ) {
        assert_eq!(qpos.len(), humanoid.nq(), "qpos length");
        qpos[0..3].copy_from_slice(&self.root_pos);
        qpos[3..7].copy_from_slice(&self.root_rot.to_array());
        for index in humanoid.joints() {
            let slot = &mut qpos[index.qpos.clone()];
            match self.joint(index.joint) {
                JointRotation::Spherical(q) => {
                    let branches = q.euler_xyz_branches();
                    slot.copy_from_slice(&branches[choose(index, &branches)]);
                }
                JointRotation::Revolute(angle) => slot[0] = angle,
            }
        }
    }

    /// This pose as a new `qpos` vector of `humanoid`.
    pub fn to_qpos(&self, humanoid: &Humanoid) -> Vec<f64> {
        let mut qpos = vec![0.0; humanoid.nq()];
        self.write_qpos(humanoid, &mut qpos);
        qpos
    }

    /// The pose held in a `qpos` vector of `humanoid` (the inverse of [`Pose::write_qpos`]).
    pub fn from_qpos(humanoid: &Humanoid, qpos: &[f64]) -> Pose {
        let mut joints = [JointRotation::Revolute(0.0); 12];
        for index in humanoid.joints() {
            let hinges = &qpos[index.qpos.clone()];
            joints[index.joint as usize] = match index.joint.kind() {
                JointKind::Spherical => JointRotation::Spherical(Quat::from_euler_xyz([
                    hinges[0], hinges[1], hinges[2],
                ])),
                JointKind::Revolute => JointRotation::Revolute(hinges[0]),
            };
        }
        Pose {
            root_pos: [qpos[0], qpos[1], qpos[2]],
            root_rot: Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]).normalized(),
            joints,
        }
    }
}

/// A clip file that cannot be used: which file, where in it, and what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{source_name}: {location}{message}")]
pub struct ClipError {
    /// The file (or the name given for text).
    pub source_name: String,
    /// `frames[i][j] (meaning): ` or empty when the problem is the whole file.
    pub location: String,
    pub message: String,
}

/// A motion clip converted to MuJoCo's frame, ready to be sampled at any time.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    source: String,
    loop_mode: LoopMode,
    frames: Vec<Pose>,
    /// Start time of each frame; the last is the clip's duration.
    times: Vec<f64>,
    quaternions: QuaternionRepair,
    /// Which Euler triple each spherical joint takes in each frame, for the hinge ranges of
    /// the humanoid it was last asked for ([`EulerTrack`]).
    euler: EulerCache,
}

impl Clip {
    /// Reads a clip file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Clip, ClipError> {
        let path = path.as_ref();
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ClipError {
            source_name: source.clone(),
            location: String::new(),
            message: format!("cannot read: {e}"),
        })?;
        Clip::from_json_str(&text, &source)
    }

    /// Parses clip text; `source` names it in errors.
    pub fn from_json_str(text: &str, source: &str) -> Result<Clip, ClipError> {
        let fail = |location: String, message: String| ClipError {
            source_name: source.to_owned(),
            location,
            message,
        };
        let whole = |message: String| fail(String::new(), message);
        let json: Value =
            serde_json::from_str(text).map_err(|e| whole(format!("not a JSON clip: {e}")))?;
        let object = json
            .as_object()
            .ok_or_else(|| whole("expected a JSON object with \"Loop\" and \"Frames\"".into()))?;
        let loop_mode = match object.get("Loop") {
            None => LoopMode::None,
            Some(Value::String(s)) if s == "wrap" => LoopMode::Wrap,
            Some(Value::String(s)) if s == "none" => LoopMode::None,
            Some(other) => {
                return Err(whole(format!(
                    "\"Loop\" is {other}, expected \"wrap\" or \"none\""
                )));
            }
        };
        let rows = object
            .get("Frames")
            .ok_or_else(|| whole("no \"Frames\" array".into()))?
            .as_array()
            .ok_or_else(|| whole("\"Frames\" is not an array of frames".into()))?;
        if rows.is_empty() {
            return Err(whole("\"Frames\" holds no frames".into()));
        }

        let mut frames = Vec::with_capacity(rows.len());
        let mut times = Vec::with_capacity(rows.len());
        let mut repair = QuaternionRepair::default();
        let mut time = 0.0;
        for (i, row) in rows.iter().enumerate() {
            let at = |j: usize| format!("frames[{i}][{j}] ({}): ", column_name(j));
            let row = row.as_array().ok_or_else(|| {
                fail(
                    format!("frames[{i}]: "),
                    "is not an array of numbers".into(),
                )
            })?;
            if row.len() != FRAME_WIDTH {
                return Err(fail(
                    format!("frames[{i}]: "),
                    format!("has {} numbers, expected {FRAME_WIDTH}", row.len()),
                ));
            }
            let mut numbers = [0.0; FRAME_WIDTH];
            for (j, value) in row.iter().enumerate() {
                numbers[j] = value
                    .as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| fail(at(j), format!("{value} is not a finite number")))?;
            }
            let duration = numbers[0];
            let is_last = i + 1 == rows.len();
            if duration < 0.0 || (duration == 0.0 && !is_last) {
                return Err(fail(
                    at(0),
                    format!("duration {duration} must be positive (only the last frame may be 0)"),
                ));
            }
            let mut quat_at = |j: usize| -> Result<Quat, ClipError> {
                let q = Quat::new(numbers[j], numbers[j + 1], numbers[j + 2], numbers[j + 3]);
                let norm = q.norm();
                let deviation = (norm - 1.0).abs();
                if deviation > QUATERNION_TOLERANCE {
                    return Err(fail(
                        at(j),
                        format!(
                            "quaternion has norm {norm:.4}, too far from 1 to be a rotation \
                             (norms within {QUATERNION_TOLERANCE} of 1 are normalised)"
                        ),
                    ));
                }
                repair.total += 1;
                if deviation > UNIT_NORM_ROUNDING {
                    repair.normalized += 1;
                }
                repair.largest_deviation = repair.largest_deviation.max(deviation);
                Ok(y_up_to_z_up(q.normalized()))
            };
            let root_pos = [numbers[1], -numbers[3], numbers[2]];
            let root_rot = quat_at(4)?;
            let mut joints = [JointRotation::Revolute(0.0); 12];
            let mut column = 8;
            for (slot, joint) in joints.iter_mut().zip(Joint::ALL) {
                *slot = match joint.kind() {
                    JointKind::Spherical => JointRotation::Spherical(quat_at(column)?),
                    JointKind::Revolute => JointRotation::Revolute(numbers[column]),
                };
                column += joint_width(joint);
            }
            frames.push(Pose {
                root_pos,
                root_rot,
                joints,
            });
            times.push(time);
            time += duration;
        }
        Ok(Clip::assemble(
            source.to_owned(),
            loop_mode,
            frames,
            times,
            repair,
        ))
    }

    /// A clip of `frames` spaced `frame_duration` seconds apart (at least one frame, and a
    /// positive duration when there are several).
    pub fn from_frames(
        source: &str,
        loop_mode: LoopMode,
        frames: Vec<Pose>,
        frame_duration: f64,
    ) -> Result<Clip, ClipError> {
        let whole = |message: &str| ClipError {
            source_name: source.to_owned(),
            location: String::new(),
            message: message.to_owned(),
        };
        if frames.is_empty() {
            return Err(whole("no frames"));
        }
        if frames.len() > 1 && !(frame_duration.is_finite() && frame_duration > 0.0) {
            return Err(whole("frame duration must be positive"));
        }
        let times = (0..frames.len())
            .map(|i| i as f64 * frame_duration)
            .collect();
        Ok(Clip::assemble(
            source.to_owned(),
            loop_mode,
            frames,
            times,
            QuaternionRepair::default(),
        ))
    }

    /// This clip with other frames at `times` (increasing from 0, the last its duration), its
    /// source followed by `(what)`.
    pub(crate) fn with_frames(&self, times: Vec<f64>, frames: Vec<Pose>, what: &str) -> Clip {
        debug_assert_eq!(times.len(), frames.len());
        debug_assert!(times.windows(2).all(|w| w[0] < w[1]));
        Clip::assemble(
            format!("{} ({what})", self.source),
            self.loop_mode,
            frames,
            times,
            self.quaternions,
        )
    }

    fn assemble(
        source: String,
        loop_mode: LoopMode,
        frames: Vec<Pose>,
        times: Vec<f64>,
        quaternions: QuaternionRepair,
    ) -> Clip {
        Clip {
            source,
            loop_mode,
            frames,
            times,
            quaternions,
            euler: EulerCache::default(),
        }
    }

    /// How far the file's quaternions were from unit length (all zero for a clip built from
    /// poses).
    pub fn quaternion_repair(&self) -> QuaternionRepair {
        self.quaternions
    }

    /// Where the clip came from (a path, or the name it was given).
    pub fn source(&self) -> &str {
        &self.source
    }

    pub fn loop_mode(&self) -> LoopMode {
        self.loop_mode
    }

    /// The frames as poses in MuJoCo's frame.
    pub fn frames(&self) -> &[Pose] {
        &self.frames
    }

    /// Start time of each frame, seconds.
    pub fn frame_times(&self) -> &[f64] {
        &self.times
    }

    /// Length of one cycle, seconds (the time of the last frame).
    pub fn duration(&self) -> f64 {
        *self.times.last().unwrap_or(&0.0)
    }

    /// Frames per second, from the frame count and the duration.
    pub fn fps(&self) -> f64 {
        if self.duration() > 0.0 {
            (self.frames.len() - 1) as f64 / self.duration()
        } else {
            0.0
        }
    }

    /// Horizontal root displacement of one cycle (zero for clips that do not loop).
    pub fn cycle_offset(&self) -> Vec3 {
        if self.loop_mode == LoopMode::None {
            return [0.0; 3];
        }
        let (first, last) = (
            self.frames[0].root_pos,
            self.frames[self.frames.len() - 1].root_pos,
        );
        [last[0] - first[0], last[1] - first[1], 0.0]
    }

    /// Mean horizontal root speed over the clip, m/s.
    pub fn speed(&self) -> f64 {
        let (first, last) = (
            self.frames[0].root_pos,
            self.frames[self.frames.len() - 1].root_pos,
        );
        let d = math::sub(last, first);
        if self.duration() > 0.0 {
            (d[0] * d[0] + d[1] * d[1]).sqrt() / self.duration()
        } else {
            0.0
        }
    }

    /// The largest angle, radians in [0, π], between the root's up axis and the world's over
    /// the clip's frames: under a right angle for a clip that stays on its feet, past it for
    /// one that turns over (cartwheel, flip, roll).
    pub fn largest_root_tilt(&self) -> f64 {
        self.frames
            .iter()
            .map(|pose| {
                let up = pose.root_rot.rotate([0.0, 0.0, 1.0]);
                up[2].clamp(-1.0, 1.0).acos()
            })
            .fold(0.0, f64::max)
    }

    /// The farthest the root turns from its first frame's orientation, radians: the
    /// frame-to-frame rotations summed as rotation vectors (world frame), so a spin or a flip
    /// that comes round to where it started counts a full turn (2π), not none. Locomotion sways
    /// through a few tens of degrees; a spin kick, a spin or a flip turns a full circle.
    pub fn largest_root_turn(&self) -> f64 {
        let mut turned = [0.0; 3];
        let mut largest = 0.0f64;
        for pair in self.frames.windows(2) {
            let step = (pair[1].root_rot * pair[0].root_rot.conjugate()).to_rotation_vector();
            turned = math::add(turned, step);
            largest = largest.max(math::norm(turned));
        }
        largest
    }

    /// The pose at `time` seconds: looping clips repeat with the root carried on by
    /// [`Clip::cycle_offset`] per cycle; others hold their first and last frames.
    pub fn pose_at(&self, time: f64) -> Pose {
        self.sample(time).0
    }

    /// Writes the clip's MuJoCo `qpos` of `humanoid` at `time`: [`Clip::pose_at`], each
    /// spherical joint on the Euler triple its frames take on the clip's [`EulerTrack`] for
    /// `humanoid`'s hinge ranges (a hip flexed past 90° on the triple within them; between two
    /// frames on different triples, the one that fits the ranges better). Allocation-free once
    /// the track is computed (on the first call for a humanoid).
    ///
    /// # Panics
    ///
    /// If `qpos` is not `humanoid.nq()` long.
    pub fn write_qpos_at(&self, humanoid: &Humanoid, time: f64, qpos: &mut [f64]) {
        let (pose, [before, after]) = self.sample(time);
        self.with_euler_track(humanoid, |track| {
            let (before, after) = (track.other[before], track.other[after]);
            pose.write_qpos_choosing(humanoid, qpos, |index, [principal, other]| {
                let bit = 1 << index.joint as usize;
                if before & bit == after & bit {
                    usize::from(before & bit != 0)
                } else {
                    // Between two frames on different triples the change comes where the
                    // other one starts to fit the ranges better (where the motion passes ±π/2).
                    usize::from(
                        range_excess(humanoid, index, other)
                            < range_excess(humanoid, index, principal),
                    )
                }
            });
        });
    }

    /// The clip's [`EulerTrack`] for `humanoid`'s hinge ranges.
    pub fn euler_track(&self, humanoid: &Humanoid) -> EulerTrack {
        self.with_euler_track(humanoid, EulerTrack::clone)
    }

    /// Calls `f` with the clip's track for `humanoid`: the cached one, computed on first use,
    /// or for a humanoid of other hinge ranges than the cached track's, one computed anew.
    fn with_euler_track<R>(&self, humanoid: &Humanoid, f: impl FnOnce(&EulerTrack) -> R) -> R {
        let cached = self
            .euler
            .0
            .get_or_init(|| EulerTrack::new(humanoid, &self.frames));
        if cached.fits(humanoid) {
            f(cached)
        } else {
            f(&EulerTrack::new(humanoid, &self.frames))
        }
    }

    /// The pose at `time` and the frames it lies between (equal at the ends of a clip that
    /// does not loop, and for a clip of one frame).
    fn sample(&self, time: f64) -> (Pose, [usize; 2]) {
        let duration = self.duration();
        let (cycle, local) = match self.loop_mode {
            _ if duration <= 0.0 => (0.0, 0.0),
            LoopMode::Wrap => {
                let cycle = (time / duration).floor();
                (cycle, (time - cycle * duration).clamp(0.0, duration))
            }
            LoopMode::None => (0.0, time.clamp(0.0, duration)),
        };
        // The frame whose interval holds `local`.
        let i = self
            .times
            .partition_point(|&t| t <= local)
            .saturating_sub(1)
            .min(self.frames.len().saturating_sub(2));
        let (mut pose, between) = if self.frames.len() == 1 {
            (self.frames[0], [0, 0])
        } else {
            let span = self.times[i + 1] - self.times[i];
            let t = ((local - self.times[i]) / span).clamp(0.0, 1.0);
            let between = if t == 0.0 {
                [i, i]
            } else if t == 1.0 {
                [i + 1, i + 1]
            } else {
                [i, i + 1]
            };
            (self.frames[i].interpolate(&self.frames[i + 1], t), between)
        };
        pose.root_pos = math::add(pose.root_pos, math::scale(self.cycle_offset(), cycle));
        (pose, between)
    }

    /// MuJoCo `qvel` of `humanoid` at `time`, by central differences over `step` seconds
    /// (one-sided at the ends of a clip that does not loop): the root's linear velocity in the
    /// world, its angular velocity in the root's own frame (MuJoCo's free-joint convention),
    /// then each hinge's angular rate.
    pub fn qvel_at(&self, humanoid: &Humanoid, time: f64, step: f64) -> Vec<f64> {
        let (mut t0, mut t1) = (time - 0.5 * step, time + 0.5 * step);
        if self.loop_mode == LoopMode::None {
            t0 = t0.clamp(0.0, self.duration());
            t1 = t1.clamp(0.0, self.duration());
        }
        let dt = t1 - t0;
        let mut qvel = vec![0.0; humanoid.nv()];
        if dt <= 0.0 {
            return qvel;
        }
        let (p0, p1) = (self.pose_at(t0), self.pose_at(t1));
        // Both ends on the Euler triples of the pose at `time`, so that a hinge's rate is that
        // of the angles `qpos` holds there.
        let mut centre = vec![0.0; humanoid.nq()];
        self.write_qpos_at(humanoid, time, &mut centre);
        let (mut q0, mut q1) = (vec![0.0; humanoid.nq()], vec![0.0; humanoid.nq()]);
        p0.write_qpos_near(humanoid, &centre, &mut q0);
        p1.write_qpos_near(humanoid, &centre, &mut q1);
        for k in 0..3 {
            qvel[k] = (q1[k] - q0[k]) / dt;
        }
        let omega_world = math::angular_velocity(p0.root_rot, p1.root_rot, dt);
        let root_now = p0.root_rot.slerp(p1.root_rot, 0.5);
        qvel[3..6].copy_from_slice(&root_now.conjugate().rotate(omega_world));
        // Hinges: qvel index = qpos index − 1 past the free joint.
        for k in 7..q0.len() {
            qvel[k - 1] = math::wrap_angle(q1[k] - q0[k]) / dt;
        }
        qvel
    }
}

/// How far (radians, summed over its hinges) the angles `hinges` of joint `index` lie outside
/// the hinges' ranges: 0 within them.
pub fn range_excess(humanoid: &Humanoid, index: &JointIndex, hinges: &[f64]) -> f64 {
    humanoid.actuators()[index.actuators.clone()]
        .iter()
        .map(|hinge| {
            let angle = hinges[hinge.qpos - index.qpos.start];
            (hinge.range[0] - angle).max(0.0) + (angle - hinge.range[1]).max(0.0)
        })
        .sum()
}

/// How near a spherical joint's middle hinge must be to ±π/2 for its Euler triple to change:
/// the bend between the two triples, `2·(π/2 − |b|)` radians of the middle hinge, at most this
/// (`b` within about 14° of ±90°). Between the two triples the first and last hinges differ by π;
/// near `b = ±π/2` they turn about nearly one axis, so the limb barely moves, while far from it
/// a change of triple would swing the limb through a half turn between two frames.
pub const EULER_SWITCH_BEND: f64 = 0.5;

/// Range excess (radians, summed over the frames) a change of triple must save to be made,
/// so that a joint does not flick between triples for a frame or two.
pub const EULER_SWITCH_SAVING: f64 = 1.0;

/// Which of its two x-y-z Euler triples ([`Quat::euler_xyz_branches`]) each spherical joint
/// takes in each frame of a clip, for one humanoid's hinge ranges: per joint, the sequence
/// that leaves the ranges least over the clip ([`range_excess`] summed over the frames), where
/// the triple may change only between frames whose middle angle is near ±π/2
/// ([`EULER_SWITCH_BEND`]) and each change costs [`EULER_SWITCH_SAVING`]. A hip flexing past
/// 90° into a tuck (a backflip, a get-up) takes the triple within its ranges there, where the
/// principal one has its first and last angles near ±π; a joint the clip turns out of range on
/// both triples far from ±π/2 (a cartwheel's spread hip) keeps its triple, and its angles
/// move on without jumping.
#[derive(Clone, Debug, PartialEq)]
pub struct EulerTrack {
    /// The hinge ranges it was computed for, in actuator order.
    ranges: Vec<[f64; 2]>,
    /// Per frame, bit `j` set when joint `Joint::ALL[j]` takes the other triple.
    other: Vec<u16>,
}

impl EulerTrack {
    /// The track of `frames` for `humanoid`'s ranges, by dynamic programming over the frames
    /// (two states per joint: principal or other triple).
    pub fn new(humanoid: &Humanoid, frames: &[Pose]) -> EulerTrack {
        let mut other = vec![0u16; frames.len()];
        let spherical = humanoid
            .joints()
            .iter()
            .filter(|index| index.joint.kind() == JointKind::Spherical && !frames.is_empty());
        for index in spherical {
            let branches: Vec<[Vec3; 2]> = frames
                .iter()
                .map(|pose| pose.joint(index.joint).quat().euler_xyz_branches())
                .collect();
            let excess = |k: usize, s: usize| range_excess(humanoid, index, &branches[k][s]);
            // The least bend between frames k − 1 and k, where the motion passes nearest
            // ±π/2 (sampled along the interpolation; the frames alone may straddle it).
            let segment_bend = |k: usize| {
                let (a, b) = (
                    frames[k - 1].joint(index.joint).quat(),
                    frames[k].joint(index.joint).quat(),
                );
                (0..=SEGMENT_SAMPLES)
                    .map(|i| euler_bend(a.slerp(b, i as f64 / SEGMENT_SAMPLES as f64)))
                    .fold(f64::INFINITY, f64::min)
            };
            // cost[s]: the least total excess of frames 0..=k ending on triple s; came[k][s]:
            // the triple frame k − 1 took on that path.
            let mut cost = [excess(0, 0), excess(0, 1)];
            let mut came = vec![[0usize, 1]; frames.len()];
            for (k, came) in came.iter_mut().enumerate().skip(1) {
                let may_switch = segment_bend(k) <= EULER_SWITCH_BEND;
                let mut next = [0.0; 2];
                for s in 0..2 {
                    let switched = cost[1 - s] + EULER_SWITCH_SAVING;
                    let (best, from) = if may_switch && switched < cost[s] {
                        (switched, 1 - s)
                    } else {
                        (cost[s], s)
                    };
                    next[s] = best + excess(k, s);
                    came[s] = from;
                }
                cost = next;
            }
            // The principal triple on a tie.
            let mut s = usize::from(cost[1] < cost[0]);
            for k in (0..frames.len()).rev() {
                if s == 1 {
                    other[k] |= 1 << index.joint as usize;
                }
                s = came[k][s];
            }
        }
        EulerTrack {
            ranges: hinge_ranges(humanoid).collect(),
            other,
        }
    }

    /// Whether joint `joint` takes the other (non-principal) triple in frame `frame`.
    pub fn takes_other(&self, frame: usize, joint: Joint) -> bool {
        self.other[frame] & (1 << joint as usize) != 0
    }

    /// Whether it was computed for `humanoid`'s hinge ranges.
    fn fits(&self, humanoid: &Humanoid) -> bool {
        self.ranges.iter().copied().eq(hinge_ranges(humanoid))
    }
}

/// Points sampled along a segment between two frames when looking for its least bend.
const SEGMENT_SAMPLES: usize = 8;

/// The bend between a rotation's two Euler triples: `2·(π/2 − |b|)`, `b` the principal
/// triple's middle angle.
fn euler_bend(q: Quat) -> f64 {
    2.0 * (std::f64::consts::FRAC_PI_2 - q.to_euler_xyz()[1].abs())
}

fn hinge_ranges(humanoid: &Humanoid) -> impl Iterator<Item = [f64; 2]> + '_ {
    humanoid.actuators().iter().map(|hinge| hinge.range)
}

/// A clip's [`EulerTrack`], computed on first use. Two clips compare equal whatever their
/// caches hold: the track follows from the frames.
#[derive(Clone, Debug, Default)]
struct EulerCache(std::sync::OnceLock<EulerTrack>);

impl PartialEq for EulerCache {
    fn eq(&self, _: &EulerCache) -> bool {
        true
    }
}

/// Squared distance between two triples of hinge angles, each difference wrapped into (−π, π].
fn euler_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| math::wrap_angle(x - y).powi(2))
        .sum()
}

/// DeepMimic (Y-up) quaternion → MuJoCo (Z-up): `(w, x, y, z)` → `(w, x, −z, y)`.
fn y_up_to_z_up(q: Quat) -> Quat {
    Quat::new(q.w, q.x, -q.z, q.y)
}

fn joint_width(joint: Joint) -> usize {
    match joint.kind() {
        JointKind::Spherical => 4,
        JointKind::Revolute => 1,
    }
}

/// What column `j` of a frame row holds, for error messages.
pub fn column_name(j: usize) -> String {
    const QUAT: [&str; 4] = ["w", "x", "y", "z"];
    match j {
        0 => "duration".into(),
        1..=3 => format!("root position {}", ["x", "y", "z"][j - 1]),
        4..=7 => format!("root rotation {}", QUAT[j - 4]),
        _ => {
            let mut column = 8;
            for joint in Joint::ALL {
                let width = joint_width(joint);
                if j < column + width {
                    return match joint.kind() {
                        JointKind::Spherical => {
                            format!("{} rotation {}", joint.name(), QUAT[j - column])
                        }
                        JointKind::Revolute => format!("{} angle", joint.name()),
                    };
                }
                column += width;
            }
            "beyond the frame".into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_cover_the_frame_exactly() {
        assert_eq!(column_name(8), "chest rotation w");
        assert_eq!(column_name(16), "right_hip rotation w");
        assert_eq!(column_name(20), "right_knee angle");
        assert_eq!(column_name(29), "right_elbow angle");
        assert_eq!(column_name(30), "left_hip rotation w");
        assert_eq!(column_name(43), "left_elbow angle");
        assert_eq!(column_name(44), "beyond the frame");
    }

    #[test]
    fn the_axis_remap_is_a_rotation_of_frames() {
        // A DeepMimic rotation about +Y (up) is a MuJoCo rotation about +Z (up).
        let about_up = Quat::from_axis_angle([0.0, 1.0, 0.0], 0.4);
        let remapped = y_up_to_z_up(about_up);
        let expected = Quat::from_axis_angle([0.0, 0.0, 1.0], 0.4);
        assert!((remapped.dot(expected) - 1.0).abs() < 1e-12);
        // About DeepMimic +Z is about MuJoCo −Y, the revolute hinge axis.
        let about_z = y_up_to_z_up(Quat::from_axis_angle([0.0, 0.0, 1.0], 0.4));
        assert!((about_z.dot(JointRotation::Revolute(0.4).quat()) - 1.0).abs() < 1e-12);
    }
}
