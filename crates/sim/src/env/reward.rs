//! DeepMimic's imitation (task) reward and the pose-error metric.
//!
//! ```text
//! r = w_p·exp(−k_p·E_pose) + w_v·exp(−k_v·E_vel) + w_e·exp(−k_e·E_ee) + w_c·exp(−k_c·E_com)
//!   + w_r·exp(−k_r·E_root) + w_h·exp(−k_h·E_heading) + w_l·exp(−k_l·E_lateral)
//! ```
//!
//! with the paper's weights (0.65, 0.1, 0.15, 0.1, 0, 0, 0) and scales (2, 0.1, 40, ·, 5, 10, 2),
//! and the error terms as DeepMimic's code (`cSceneImitate::CalcRewardImitate`) computes them:
//!
//! * `E_pose = Σ_j w_j·θ_j²`, θ_j the angle of `q̂_j⁻¹·q_j` for each joint's local rotation,
//!   the root's world rotation included as joint 0;
//! * `E_vel = Σ_j w_j·‖ω̂_j − ω_j‖²`: the root's world angular velocity, and for each joint its
//!   hinge rates (`qvel`, 3 for a spherical joint, 1 for a revolute one);
//! * `E_ee`: the mean over the four end effectors (ankles, wrists) of `‖p̂_e − p_e‖²`, each
//!   position relative to its own root in its own heading frame, except that the vertical
//!   component is the height above the floor (DeepMimic does the same);
//! * `E_com`: DeepMimic's code compares centre-of-mass **velocities**,
//!   `com_err = 0.1·‖v̂_c − v_c‖²` with `com_scale = 10`, i.e. `exp(−1·‖v̂_c − v_c‖²)`; that is
//!   the default here ([`ComTerm::Velocity`], `com_scale = 1`). The paper writes the COM
//!   position with scale 10: [`ComTerm::Position`] with `com_scale = 10`.
//! * `E_root = ‖p̂_r − p_r‖² + 0.1·θ_r² + 0.01·‖v̂_r − v_r‖² + 0.001·‖ω̂_r − ω_r‖²`: DeepMimic's
//!   root term (weight 0.2 in its humanoid arguments, absent from the paper): the root's world
//!   position, rotation angle, linear and angular velocity. It is the only term that asks the
//!   character to stay on the clip's path rather than only move like it; off by default.
//! * `E_heading = Δψ²`, Δψ the difference (wrapped to ±π) between the simulated and the
//!   reference root's heading, their yaw about world z: a reward for facing the way the clip
//!   faces without being pulled back onto its path. The root's rotation in `E_pose` holds
//!   the heading too, but at about a fifth of the pose term's weight a 15° turn costs under
//!   3 % of it; off by default.
//! * `E_lateral = d²`, d the root's horizontal distance from the clip's line of travel through
//!   the reference root: sideways of the clip's direction of travel over a cycle
//!   ([`crate::clip::Clip::cycle_offset`]; the reference root's heading for a clip that does
//!   not move). Being ahead or behind along the line costs nothing, and neither does the
//!   root's yaw swinging within a stride: a reward for staying on the clip's line, the one
//!   thing `stride eval`'s drift measures; off by default.
//!
//! `w_j` are the character file's `DiffWeight`s (root 1, chest 0.5, neck 0.3, hips 0.5, knees
//! 0.3, ankles 0.2, shoulders 0.3, elbows 0.2) normalised to sum to 1, as DeepMimic normalises
//! them ([`JointWeighting::DeepMimic`]); [`JointWeighting::Uniform`] uses `w_j = 1` (the
//! paper's plain sum).

use crate::humanoid::Humanoid;
use crate::joint::Joint;
use crate::math::{self, Vec3};

use super::features::{Data, Snapshot};

/// Which centre-of-mass quantity the fourth reward term compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum ComTerm {
    /// World COM velocity (DeepMimic's code).
    Velocity,
    /// World COM position (DeepMimic's paper).
    Position,
}

/// How the pose and velocity errors weight the joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum JointWeighting {
    /// DeepMimic's `DiffWeight`s, normalised to sum to 1.
    DeepMimic,
    /// Every joint (and the root) weighted 1: the paper's plain sums.
    Uniform,
}

/// Weights and scales of the imitation reward.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct RewardConfig {
    /// Weight of the joint-rotation term (0.65).
    pub pose_weight: f64,
    /// Weight of the joint-velocity term (0.1).
    pub velocity_weight: f64,
    /// Weight of the end-effector term (0.15).
    pub end_effector_weight: f64,
    /// Weight of the centre-of-mass term (0.1).
    pub com_weight: f64,
    /// Weight of DeepMimic's root term (0: the paper's four terms).
    pub root_weight: f64,
    /// Weight of the heading term (0: off).
    pub heading_weight: f64,
    /// Weight of the lateral term (0: off).
    pub lateral_weight: f64,
    /// Scale of the joint-rotation error (2).
    pub pose_scale: f64,
    /// Scale of the joint-velocity error (0.1).
    pub velocity_scale: f64,
    /// Scale of the end-effector error (40).
    pub end_effector_scale: f64,
    /// Scale of the centre-of-mass error (1 for velocities, DeepMimic's effective value).
    pub com_scale: f64,
    /// Scale of the root error (5, DeepMimic's).
    pub root_scale: f64,
    /// Scale of the heading error (10 per rad²: a 15° difference halves the term).
    pub heading_scale: f64,
    /// Scale of the lateral error (2 per m²: 0.6 m beside the line halves the term).
    pub lateral_scale: f64,
    /// What the centre-of-mass term compares.
    pub com_term: ComTerm,
    /// How joints are weighted in the pose and velocity errors.
    pub joint_weighting: JointWeighting,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            pose_weight: 0.65,
            velocity_weight: 0.1,
            end_effector_weight: 0.15,
            com_weight: 0.1,
            root_weight: 0.0,
            heading_weight: 0.0,
            lateral_weight: 0.0,
            pose_scale: 2.0,
            velocity_scale: 0.1,
            end_effector_scale: 40.0,
            com_scale: 1.0,
            root_scale: 5.0,
            heading_scale: 10.0,
            lateral_scale: 2.0,
            com_term: ComTerm::Velocity,
            joint_weighting: JointWeighting::DeepMimic,
        }
    }
}

impl RewardConfig {
    /// The first field that is not a finite number ≥ 0, by name.
    pub(crate) fn invalid_field(&self) -> Option<&'static str> {
        [
            ("pose_weight", self.pose_weight),
            ("velocity_weight", self.velocity_weight),
            ("end_effector_weight", self.end_effector_weight),
            ("com_weight", self.com_weight),
            ("root_weight", self.root_weight),
            ("heading_weight", self.heading_weight),
            ("lateral_weight", self.lateral_weight),
            ("pose_scale", self.pose_scale),
            ("velocity_scale", self.velocity_scale),
            ("end_effector_scale", self.end_effector_scale),
            ("com_scale", self.com_scale),
            ("root_scale", self.root_scale),
            ("heading_scale", self.heading_scale),
            ("lateral_scale", self.lateral_scale),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
        .map(|(name, _)| name)
    }
}

/// The terms of one step's imitation reward (each in [0, 1], before weighting) and their
/// weighted sum.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// `exp(−k_p·E_pose)`.
    pub pose: f64,
    /// `exp(−k_v·E_vel)`.
    pub velocity: f64,
    /// `exp(−k_e·E_ee)`.
    pub end_effector: f64,
    /// `exp(−k_c·E_com)`.
    pub com: f64,
    /// `exp(−k_r·E_root)`.
    pub root: f64,
    /// `exp(−k_h·E_heading)`.
    pub heading: f64,
    /// `exp(−k_l·E_lateral)`.
    pub lateral: f64,
    /// The weighted sum, the task reward.
    pub total: f64,
}

/// DeepMimic's `DiffWeight` of the root (joint 0 of the character file).
const ROOT_DIFF_WEIGHT: f64 = 1.0;

/// DeepMimic's `DiffWeight` of a joint (`characters/humanoid3d.txt`).
fn diff_weight(joint: Joint) -> f64 {
    match joint {
        Joint::Chest => 0.5,
        Joint::Neck => 0.3,
        Joint::RightHip | Joint::LeftHip => 0.5,
        Joint::RightKnee | Joint::LeftKnee => 0.3,
        Joint::RightAnkle | Joint::LeftAnkle => 0.2,
        Joint::RightShoulder | Joint::LeftShoulder => 0.3,
        Joint::RightElbow | Joint::LeftElbow => 0.2,
    }
}

/// The joint weights in use: `[root, Joint::ALL...]`.
pub(crate) fn joint_weights(weighting: JointWeighting) -> [f64; 13] {
    let mut w = [1.0; 13];
    if weighting == JointWeighting::DeepMimic {
        w[0] = ROOT_DIFF_WEIGHT;
        for joint in Joint::ALL {
            w[1 + joint as usize] = diff_weight(joint);
        }
        let total: f64 = w.iter().sum();
        for x in &mut w {
            *x /= total;
        }
    }
    w
}

/// An end effector's position for the reward: relative to the root in the heading frame, with
/// the height above the floor (z = 0) as the vertical component.
fn end_effector_for_reward(snap: &Snapshot, i: usize) -> Vec3 {
    let mut p = snap.end_effector_local(i);
    p[2] = snap.end_effectors[i][2];
    p
}

fn norm2(v: Vec3) -> f64 {
    v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
}

/// The imitation reward of the simulated state (`sim`, `sim_data`) against the reference
/// (`reference`, `ref_data`); `weights` from [`joint_weights`], `travel` the clip's horizontal
/// direction of travel over a cycle (any length; zero for a clip that does not move).
#[allow(clippy::too_many_arguments)]
pub(crate) fn imitation_reward(
    config: &RewardConfig,
    weights: &[f64; 13],
    travel: Vec3,
    humanoid: &Humanoid,
    sim: &Snapshot,
    sim_data: &Data,
    reference: &Snapshot,
    ref_data: &Data,
) -> RewardTerms {
    let root_angle = reference.root_rot.angle_to(sim.root_rot);
    let mut pose_err = weights[0] * root_angle * root_angle;
    let mut vel_err = weights[0] * norm2(math::sub(reference.root_angvel, sim.root_angvel));
    let (sim_qvel, ref_qvel) = (sim_data.qvel(), ref_data.qvel());
    for index in humanoid.joints() {
        let j = index.joint as usize;
        let angle = reference.joints[j].angle_to(sim.joints[j]);
        pose_err += weights[1 + j] * angle * angle;
        let rate_err: f64 = index
            .qvel
            .clone()
            .map(|k| (ref_qvel[k] - sim_qvel[k]).powi(2))
            .sum();
        vel_err += weights[1 + j] * rate_err;
    }
    let ee_err = (0..4)
        .map(|i| {
            norm2(math::sub(
                end_effector_for_reward(reference, i),
                end_effector_for_reward(sim, i),
            ))
        })
        .sum::<f64>()
        / 4.0;
    let com_err = match config.com_term {
        ComTerm::Velocity => norm2(math::sub(reference.com_vel, sim.com_vel)),
        ComTerm::Position => norm2(math::sub(reference.com_pos, sim.com_pos)),
    };
    let root_err = norm2(math::sub(reference.root_pos, sim.root_pos))
        + 0.1 * root_angle * root_angle
        + 0.01 * norm2(math::sub(reference.root_linvel, sim.root_linvel))
        + 0.001 * norm2(math::sub(reference.root_angvel, sim.root_angvel));
    let pose = (-config.pose_scale * pose_err).exp();
    let velocity = (-config.velocity_scale * vel_err).exp();
    let end_effector = (-config.end_effector_scale * ee_err).exp();
    let com = (-config.com_scale * com_err).exp();
    let root = (-config.root_scale * root_err).exp();
    let heading_err = heading_difference(reference.root_rot.heading(), sim.root_rot.heading());
    let heading = (-config.heading_scale * heading_err * heading_err).exp();
    let lateral_err = sideways_of_line(travel, reference, sim.root_pos).powi(2);
    let lateral = (-config.lateral_scale * lateral_err).exp();
    RewardTerms {
        pose,
        velocity,
        end_effector,
        com,
        root,
        heading,
        lateral,
        total: config.pose_weight * pose
            + config.velocity_weight * velocity
            + config.end_effector_weight * end_effector
            + config.com_weight * com
            + config.root_weight * root
            + config.heading_weight * heading
            + config.lateral_weight * lateral,
    }
}

/// How far `point` lies (metres, horizontally, signed: positive to the left) from the line
/// through the reference root along `travel`, or along the reference root's heading when
/// `travel` has no horizontal length.
fn sideways_of_line(travel: Vec3, reference: &Snapshot, point: Vec3) -> f64 {
    let origin = [reference.root_pos[0], reference.root_pos[1]];
    let point = [point[0], point[1]];
    math::left_of_line([travel[0], travel[1]], origin, point).unwrap_or_else(|| {
        let heading = reference.root_rot.heading();
        math::left_of_line([heading.cos(), heading.sin()], origin, point)
            .expect("a unit heading vector is a line")
    })
}

/// `a − b` for two headings (radians), wrapped into (−π, π].
fn heading_difference(a: f64, b: f64) -> f64 {
    math::wrap_angle(a - b)
}

/// DESIGN §6's pose error of one step: the RMS over the 12 joints (root excluded, unweighted)
/// of the angle between the simulated and the reference local joint rotation, in radians.
pub(crate) fn pose_error(sim: &Snapshot, reference: &Snapshot) -> f64 {
    let sum: f64 = sim
        .joints
        .iter()
        .zip(&reference.joints)
        .map(|(s, r)| r.angle_to(*s).powi(2))
        .sum();
    (sum / sim.joints.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deepmimic_weights_sum_to_one_with_the_root_heaviest() {
        let w = joint_weights(JointWeighting::DeepMimic);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((w[0] - 1.0 / 4.8).abs() < 1e-12);
        assert!(w.iter().all(|&x| x <= w[0]));
        assert_eq!(joint_weights(JointWeighting::Uniform), [1.0; 13]);
    }

    #[test]
    fn heading_differences_wrap_to_the_short_way_round() {
        use std::f64::consts::PI;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(heading_difference(0.3, 0.1), 0.2));
        assert!(close(heading_difference(0.1, 0.3), -0.2));
        // 170° against −170°: 20° apart, not 340°.
        let (a, b) = (170f64.to_radians(), (-170f64).to_radians());
        assert!(close(heading_difference(a, b), -20f64.to_radians()));
        assert!(close(heading_difference(b, a), 20f64.to_radians()));
        assert!(heading_difference(PI, -PI).abs() < 1e-12);
    }
}
