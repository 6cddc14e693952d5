//! Steering: the reference keeps playing its clip, but its root path turns toward a commanded
//! heading at a bounded rate, and the policy sees the command.
//!
//! The commanded heading is a rotation of the clip's path about world z, relative to the
//! clip's own direction of travel ([`clip_direction`]: the way one cycle carries the root,
//! or the root's facing at the clip's start for a clip that does not travel). The reference's
//! rotation `turn` follows the command at most [`SteerConfig::turn_rate`] per second, one
//! policy step at a time; each step the reference root moves by the clip's own displacement
//! rotated by `turn`, so its path bends without a jump and its speed along the path is the
//! clip's. Poses, joint velocities and the clip's phase are the clip's: only the root is
//! rotated (and its world velocity with it). Commands are drawn at each reset and then every
//! [`SteerConfig::interval`] seconds, within ±[`SteerConfig::max_turn`] of the current one
//! ([`Commands::Random`], training), or set from outside ([`Commands::External`], an
//! evaluation's schedule). The policy observation gains [`STEER_OBS_DIM`] numbers: the
//! commanded direction of travel in the root's heading frame (cos, sin). Optionally a share of
//! the task reward goes to travelling the commanded way at the clip's speed
//! ([`Steering::heading_reward`], AMP's target-heading reward or, [`HeadingReward::Velocity`],
//! one that prices sideways travel too), and the discriminator's
//! samples of the clip turn as the reference does ([`SteerConfig::style_turning`]). With
//! [`SteerConfig::bank`] the reference leans into its turns as a runner does
//! ([`lean_into_turn`]), its rate of turn coming on and off smoothly.

use std::f64::consts::PI;

use rand::RngExt;

use crate::clip::Clip;
use crate::math::{Quat, Vec3, angle_off_deg, wrap_angle};

use super::{EnvError, EnvRng, features::Data};

/// Numbers steering adds to the policy observation, after the imitation's [`super::OBS_DIM`]:
/// cos and sin of the commanded direction of travel relative to the root's heading.
pub const STEER_OBS_DIM: usize = 2;

/// Where commands come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Commands {
    /// Drawn from the environment's generator at each reset and then every
    /// [`SteerConfig::interval`] seconds (training).
    #[default]
    Random,
    /// Only [`super::Env::set_command`] changes the command; a reset sets it to 0 (the clip's
    /// own direction). An evaluation's schedule.
    External,
}

/// How the reference turns and how commands are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteerConfig {
    /// The reference's largest rate of turn (rad/s).
    pub turn_rate: f64,
    /// A drawn command is within this angle of the current one (rad).
    pub max_turn: f64,
    /// Seconds between drawn commands: uniform in `[interval[0], interval[1]]`.
    pub interval: [f64; 2],
    /// Where commands come from.
    pub commands: Commands,
    /// Whether the discriminator's reference samples turn too: each sample's root yaw rate
    /// gains a rate drawn uniformly within ±`turn_rate`
    /// ([`super::ReferenceSampler::set_turning`]), so that turning as the steered reference
    /// turns is not, by itself, what tells the policy's motion from the clip's.
    pub style_turning: bool,
    /// The share of the task reward given to travelling the commanded way at the clip's speed
    /// ([`Steering::heading_reward`], AMP's target-heading reward), the imitation's terms
    /// keeping the rest; 0: the imitation reward alone, its turned reference the only pull.
    pub heading_reward_weight: f64,
    /// What [`Steering::heading_reward`] prices: the speed along the command (AMP's) or the
    /// whole velocity's distance from the clip's speed along it.
    pub heading_reward: HeadingReward,
    /// `k` of [`Steering::heading_reward`], per (m/s)² (`HEADING_REWARD_SCALE`, AMP's, by
    /// default). The miss is in m/s, so one scale prices an angle off by the clip's speed
    /// squared: the same angle off is a miss eight times smaller at a walk's 0.98 m/s than
    /// at a jog's 2.8.
    pub heading_reward_scale: f64,
    /// Whether each new command restarts the reference's path at the character's root
    /// (horizontally): how far the root has strayed ([`super::EnvConfig::max_root_distance`])
    /// then counts from the last command, and a character that turned late is not held to
    /// the lag it built up before.
    pub recenter: bool,
    /// Whether the reference leans into its turns: its whole pose tilted toward the inside
    /// by [`bank_angle`] (atan(v·ω/g) of the clip's speed and the path's rate of turn) about
    /// the floor below its root, its rate of turn changing gradually enough
    /// ([`BANK_LEAN_RATE`]) that the lean does too. Upright, a reference turning at 90°/s at
    /// a jog's 2.8 m/s asks for 0.45 g of sideways grip and none of the 24° lean that holds
    /// it. The discriminator's turning samples ([`SteerConfig::style_turning`]) lean alike.
    pub bank: bool,
}

/// What the heading reward ([`SteerConfig::heading_reward_weight`]) prices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum HeadingReward {
    /// AMP's: the shortfall of the speed along the command, `exp(−k·max(0, v* − d·v)²)`. It
    /// is second order in the angle: 15° off at jog's 2.8 m/s falls short by 0.1 m/s and
    /// keeps 99.8 % of the reward.
    #[default]
    Speed,
    /// The velocity's distance from the clip's speed along the command,
    /// `exp(−k·|v − v*·d|²)`: travelling sideways costs as travelling slowly, so the same 15°
    /// (0.72 m/s sideways) keeps 87.5 %.
    Velocity,
}

/// Standard gravity (m/s²), which a banked turn's lean balances.
const GRAVITY: f64 = 9.81;

/// The fastest a banked reference's lean changes (rad/s, about 57°/s): its rate of turn
/// changes by at most this × g / v per second (v the clip's speed), reaching jog's 90°/s in
/// 0.45 s.
pub const BANK_LEAN_RATE: f64 = 1.0;

/// The lean (rad, positive to the left) that balances a turn at `yaw_rate` (rad/s, positive
/// to the left) at `speed` (m/s): atan(v·ω/g), where gravity and the sideways grip's
/// reaction sum to a force through the body's lean.
pub fn bank_angle(speed: f64, yaw_rate: f64) -> f64 {
    (speed * yaw_rate / GRAVITY).atan()
}

/// Leans the state in `data` into a turn at `yaw_rate` (rad/s) along `direction` (yaw of
/// travel, rad) at `speed` (m/s): the whole pose rotated by [`bank_angle`] about the line
/// along `direction` on the floor below the root, the root's world velocity with it (its
/// angular velocity, in its own frame, and the joints' are unchanged).
pub fn lean_into_turn(data: &mut Data, direction: f64, speed: f64, yaw_rate: f64) {
    let lean = bank_angle(speed, yaw_rate);
    if lean == 0.0 {
        return;
    }
    // A positive rotation about the direction of travel tips the top to the right.
    let tilt = Quat::from_axis_angle([direction.cos(), direction.sin(), 0.0], -lean);
    let qpos = data.qpos_mut();
    let above_floor = tilt.rotate([0.0, 0.0, qpos[2]]);
    qpos[0] += above_floor[0];
    qpos[1] += above_floor[1];
    qpos[2] = above_floor[2];
    let root = Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
    qpos[3..7].copy_from_slice(&(tilt * root).normalized().to_array());
    let qvel = data.qvel_mut();
    let v = tilt.rotate([qvel[0], qvel[1], qvel[2]]);
    qvel[..3].copy_from_slice(&v);
}

/// The default scale of [`Steering::heading_reward`]'s miss (AMP's, per (m/s)²).
pub const HEADING_REWARD_SCALE: f64 = 0.25;

impl Default for SteerConfig {
    fn default() -> Self {
        SteerConfig {
            turn_rate: 90f64.to_radians(),
            max_turn: 90f64.to_radians(),
            interval: [2.0, 6.0],
            commands: Commands::Random,
            style_turning: true,
            heading_reward_weight: 0.0,
            heading_reward: HeadingReward::Speed,
            heading_reward_scale: HEADING_REWARD_SCALE,
            recenter: false,
            bank: true,
        }
    }
}

impl SteerConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |field: &'static str, message: String| Err(EnvError::Config { field, message });
        if !(self.turn_rate.is_finite() && self.turn_rate > 0.0) {
            return bad(
                "steer.turn_rate",
                format!("is {}, expected a positive rate", self.turn_rate),
            );
        }
        if !(self.max_turn.is_finite() && (0.0..=PI).contains(&self.max_turn)) {
            return bad(
                "steer.max_turn",
                format!("is {} rad, expected 0 to π (180°)", self.max_turn),
            );
        }
        let [lo, hi] = self.interval;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return bad(
                "steer.interval",
                format!("is [{lo}, {hi}] s, expected 0 < first ≤ second"),
            );
        }
        if !(0.0..=1.0).contains(&self.heading_reward_weight) {
            return bad(
                "steer.heading_reward_weight",
                format!("is {}, expected 0 to 1", self.heading_reward_weight),
            );
        }
        if !(self.heading_reward_scale.is_finite() && self.heading_reward_scale > 0.0) {
            return bad(
                "steer.heading_reward_scale",
                format!(
                    "is {}, expected a finite scale > 0",
                    self.heading_reward_scale
                ),
            );
        }
        Ok(())
    }
}

/// The direction (yaw, rad) in which `clip` travels: its root's displacement from the first
/// frame to the last, or for a clip that does not travel, the way its root faces at the start.
pub fn clip_direction(clip: &Clip) -> f64 {
    // A looping clip's cycle offset is this displacement; a clip that does not loop travels it
    // once.
    let frames = clip.frames();
    let (first, last) = (frames[0].root_pos, frames[frames.len() - 1].root_pos);
    let (dx, dy) = (last[0] - first[0], last[1] - first[1]);
    if dx.hypot(dy) > 1e-3 {
        dy.atan2(dx)
    } else {
        frames[0].root_rot.heading()
    }
}

/// Adds `yaw_rate` (rad/s about world z) to the root's angular velocity of the state in
/// `data`: what a path turning at that rate adds to the clip's (the rest of the difference,
/// the world velocity's direction, is invisible in the root's heading frame).
pub fn add_yaw_rate(data: &mut Data, yaw_rate: f64) {
    let q = data.qpos();
    let root = Quat::new(q[3], q[4], q[5], q[6]);
    // A free joint's angular velocity is in the root's frame.
    let extra: Vec3 = root.conjugate().rotate([0.0, 0.0, yaw_rate]);
    for (v, e) in data.qvel_mut()[3..6].iter_mut().zip(extra) {
        *v += e;
    }
}

/// One environment's steering state. Angles are rotations of the clip's path (rad, about z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steering {
    config: SteerConfig,
    /// The clip's direction of travel ([`clip_direction`]) of this episode's clip.
    clip_direction: f64,
    /// The commanded rotation.
    command: f64,
    /// The reference's rotation now.
    turn: f64,
    /// How fast `turn` changed over the last step (rad/s): the reference root's extra yaw rate.
    turn_velocity: f64,
    /// Added to the rotated clip root (x, y) so that the reference path stays continuous.
    shift: [f64; 2],
    /// The clip's own root (x, y) at the last reference update: where the path pivots.
    pivot: [f64; 2],
    /// The policy step at which the next command is drawn ([`Commands::Random`]).
    next_command_step: u64,
    /// A new command waits for [`Steering::apply`] to restart the path at the character
    /// ([`SteerConfig::recenter`]). Set and cleared within a step, or by
    /// [`super::Env::set_command`], so never pending in a snapshot.
    recenter_pending: bool,
}

impl Steering {
    /// Steering before its first episode ([`Steering::begin`] starts one).
    pub fn new(config: SteerConfig) -> Self {
        Steering {
            config,
            clip_direction: 0.0,
            command: 0.0,
            turn: 0.0,
            turn_velocity: 0.0,
            shift: [0.0; 2],
            pivot: [0.0; 2],
            next_command_step: 0,
            recenter_pending: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SteerConfig {
        &self.config
    }

    /// Starts an episode of a clip travelling along `clip_direction` whose root is at `root`
    /// (x, y): the reference is the clip itself, and a random command is drawn.
    pub fn begin(&mut self, clip_direction: f64, root: [f64; 2], rng: &mut EnvRng, dt: f64) {
        self.clip_direction = clip_direction;
        self.command = 0.0;
        self.turn = 0.0;
        self.turn_velocity = 0.0;
        self.shift = [0.0; 2];
        self.pivot = root;
        self.next_command_step = 0;
        self.draw_if_due(0, rng, dt);
        // The character starts on the reference: nothing to restart.
        self.recenter_pending = false;
    }

    /// Draws a new command when one is due at policy step `step` ([`Commands::Random`]).
    fn draw_if_due(&mut self, step: u64, rng: &mut EnvRng, dt: f64) {
        if self.config.commands != Commands::Random || step < self.next_command_step {
            return;
        }
        let max = self.config.max_turn;
        if max > 0.0 {
            self.set_command(self.command + rng.random_range(-max..=max));
        }
        let [lo, hi] = self.config.interval;
        let seconds = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        self.next_command_step = step + ((seconds / dt).round() as u64).max(1);
    }

    /// Sets the command (a rotation of the clip's path, rad); a changed one restarts the path
    /// at the character at the next [`Steering::apply`] when [`SteerConfig::recenter`] is set.
    pub fn set_command(&mut self, command: f64) {
        let command = wrap_angle(command);
        if command != self.command {
            self.recenter_pending = self.config.recenter;
        }
        self.command = command;
    }

    /// The commanded rotation of the clip's path (rad, in (−π, π]).
    pub fn command(&self) -> f64 {
        self.command
    }

    /// The reference path's rotation now (rad, in (−π, π]).
    pub fn turn(&self) -> f64 {
        self.turn
    }

    /// How fast the reference path turned over the last step (rad/s, positive to the left).
    pub fn turn_velocity(&self) -> f64 {
        self.turn_velocity
    }

    /// The commanded direction of travel in the world (yaw, rad).
    pub fn commanded_direction(&self) -> f64 {
        wrap_angle(self.clip_direction + self.command)
    }

    /// The reference's direction of travel in the world now (yaw, rad).
    pub fn reference_direction(&self) -> f64 {
        wrap_angle(self.clip_direction + self.turn)
    }

    /// After policy step `step` (counted from the reset) of `dt` seconds: a due command is
    /// drawn, and the reference turns toward the command by at most the turn rate (banked,
    /// [`SteerConfig::bank`], of a clip moving at `clip_speed` m/s: its rate of turn also
    /// changing by at most [`BANK_LEAN_RATE`] × g / `clip_speed` per second).
    pub fn advance(&mut self, step: u64, rng: &mut EnvRng, dt: f64, clip_speed: f64) {
        self.draw_if_due(step, rng, dt);
        let remaining = wrap_angle(self.command - self.turn);
        let limit = self.config.turn_rate * dt;
        let change = if self.config.bank && clip_speed > 0.0 {
            self.banked_change(remaining, dt, clip_speed)
        } else {
            remaining.clamp(-limit, limit)
        };
        if change != 0.0 {
            // Keep the path continuous: the rotated pivot stays where it was.
            let before = rotate_xy(self.pivot, self.turn);
            self.turn = wrap_angle(self.turn + change);
            let after = rotate_xy(self.pivot, self.turn);
            self.shift = [
                self.shift[0] + before[0] - after[0],
                self.shift[1] + before[1] - after[1],
            ];
        }
        self.turn_velocity = change / dt;
    }

    /// A banked turn's step (rad) toward a command `remaining` radians away: the rate of turn
    /// changes by at most [`BANK_LEAN_RATE`] × g / `clip_speed` per second, up to the turn rate,
    /// slowing in time to stop at the command and never passing it.
    fn banked_change(&self, remaining: f64, dt: f64, clip_speed: f64) -> f64 {
        let step_change = BANK_LEAN_RATE * GRAVITY / clip_speed * dt;
        // The fastest rate from which the turn, slowing by `step_change` a step, still stops at
        // the command: w·dt·(w/step_change + 1)/2 = remaining.
        let stoppable =
            step_change * ((0.25 + 2.0 * remaining.abs() / (step_change * dt)).sqrt() - 0.5);
        let wanted = remaining.signum() * stoppable.min(self.config.turn_rate);
        let rate =
            self.turn_velocity + (wanted - self.turn_velocity).clamp(-step_change, step_change);
        let change = rate * dt;
        // The step that would reach the command lands on it.
        if (remaining - change) * remaining <= 0.0 {
            remaining
        } else {
            change
        }
    }

    /// Turns the reference state in `data` (the clip's state, just written) onto the steered
    /// path: the root's position, rotation and world velocity rotated by `turn` about z, the
    /// root's yaw rate raised by the turn's; after a new command with
    /// [`SteerConfig::recenter`], the path is shifted to put the root at `character_root`
    /// (x, y); banked ([`SteerConfig::bank`]), the pose leans into the turn for a clip moving
    /// at `clip_speed` (m/s). The kinematics are left to the caller.
    pub fn apply(&mut self, data: &mut Data, character_root: [f64; 2], clip_speed: f64) {
        let qpos = data.qpos_mut();
        self.pivot = [qpos[0], qpos[1]];
        let [x, y] = rotate_xy(self.pivot, self.turn);
        if std::mem::take(&mut self.recenter_pending) {
            self.shift = [character_root[0] - x, character_root[1] - y];
        }
        qpos[0] = x + self.shift[0];
        qpos[1] = y + self.shift[1];
        let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], self.turn);
        let root = Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
        let turned = (yaw * root).normalized();
        qpos[3..7].copy_from_slice(&turned.to_array());
        let qvel = data.qvel_mut();
        let [vx, vy] = rotate_xy([qvel[0], qvel[1]], self.turn);
        qvel[0] = vx;
        qvel[1] = vy;
        if self.config.bank {
            let direction = self.reference_direction();
            lean_into_turn(data, direction, clip_speed, self.turn_velocity);
        }
        add_yaw_rate(data, self.turn_velocity);
    }

    /// The angle (degrees, 0 to 180) between a horizontal velocity (world, m/s) and the
    /// commanded direction of travel: a training's per-step heading error. It sways with the
    /// stride and counts the seconds of each turn, so it reads above `stride eval --steer`'s
    /// figure (travel over half a second, from 1 s after each command change).
    pub fn heading_error_deg(&self, velocity: [f64; 2]) -> f64 {
        angle_off_deg(velocity, self.commanded_direction())
    }

    /// The target-heading reward: `d` the commanded direction of travel, `v` the root's
    /// horizontal velocity (world, m/s), `v*` the clip's speed, `k`
    /// [`SteerConfig::heading_reward_scale`].
    /// AMP's ([`HeadingReward::Speed`]), `exp(−k·max(0, v* − d·v)²)`, is 1 at the clip's speed
    /// or faster the commanded way and falls with the shortfall, whether from going slower or
    /// another way; [`HeadingReward::Velocity`], `exp(−k·|v − v*·d|²)`, is 1 only at the
    /// clip's speed exactly the commanded way.
    pub fn heading_reward(&self, root_velocity: [f64; 2], clip_speed: f64) -> f64 {
        let (s, c) = self.commanded_direction().sin_cos();
        let along = c * root_velocity[0] + s * root_velocity[1];
        let miss = match self.config.heading_reward {
            HeadingReward::Speed => (clip_speed - along).max(0.0).powi(2),
            HeadingReward::Velocity => {
                let sideways = c * root_velocity[1] - s * root_velocity[0];
                (clip_speed - along).powi(2) + sideways.powi(2)
            }
        };
        (-self.config.heading_reward_scale * miss).exp()
    }

    /// The task reward with [`SteerConfig::heading_reward_weight`] of it given to
    /// [`Steering::heading_reward`]: `(1 − w)·imitation + w·heading` (the imitation itself at
    /// `w = 0`; the environment skips the call then).
    pub fn mix_heading_reward(
        &self,
        imitation: f64,
        root_velocity: [f64; 2],
        clip_speed: f64,
    ) -> f64 {
        let w = self.config.heading_reward_weight;
        (1.0 - w) * imitation + w * self.heading_reward(root_velocity, clip_speed)
    }

    /// Appends the state for a checkpoint ([`Steering::read`] reads it back).
    pub fn write(&self, out: &mut Vec<u8>) {
        for v in [
            self.clip_direction,
            self.command,
            self.turn,
            self.turn_velocity,
            self.shift[0],
            self.shift[1],
            self.pivot[0],
            self.pivot[1],
        ] {
            out.extend(v.to_le_bytes());
        }
        out.extend(self.next_command_step.to_le_bytes());
    }

    /// Bytes [`Steering::write`] appends.
    pub const SNAPSHOT_BYTES: usize = 9 * 8;

    /// Reads a state [`Steering::write`] wrote, into a copy of `self` (its configuration kept).
    pub fn read(&self, bytes: &[u8; Self::SNAPSHOT_BYTES]) -> Result<Steering, String> {
        let f = |i: usize| f64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8"));
        let values = [f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)];
        if values.iter().any(|v| !v.is_finite()) {
            return Err("the steering state is not finite".into());
        }
        Ok(Steering {
            config: self.config,
            clip_direction: values[0],
            command: values[1],
            turn: values[2],
            turn_velocity: values[3],
            shift: [values[4], values[5]],
            pivot: [values[6], values[7]],
            next_command_step: u64::from_le_bytes(bytes[64..72].try_into().expect("8")),
            recenter_pending: false,
        })
    }

    /// Writes the observation's steering part ([`STEER_OBS_DIM`]): the commanded direction of
    /// travel relative to `root_heading` (the root's yaw), as cos and sin.
    pub fn write_obs(&self, root_heading: f64, out: &mut [f32]) {
        let relative = self.commanded_direction() - root_heading;
        out[0] = relative.cos() as f32;
        out[1] = relative.sin() as f32;
    }
}

/// `v` rotated by `angle` in the plane.
fn rotate_xy(v: [f64; 2], angle: f64) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_heading_reward_prices_the_shortfall_along_the_command() {
        let config = SteerConfig {
            commands: Commands::External,
            heading_reward_weight: 0.3,
            ..SteerConfig::default()
        };
        let mut steering = Steering::new(config);
        let mut rng = EnvRng::seed_from_u64(0);
        // The clip travels along +x; the command turns its path a quarter left: along +y.
        steering.begin(0.0, [0.0, 0.0], &mut rng, 1.0 / 30.0);
        steering.set_command(90f64.to_radians());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(steering.heading_reward([0.0, 3.0], 3.0), 1.0));
        assert!(
            close(steering.heading_reward([0.0, 4.0], 3.0), 1.0),
            "faster"
        );
        assert!(close(
            steering.heading_reward([0.0, 2.0], 3.0),
            (-0.25f64).exp()
        ));
        // Along the clip's own way: no progress along the command, the whole speed short.
        assert!(close(
            steering.heading_reward([3.0, 0.0], 3.0),
            (-0.25f64 * 9.0).exp()
        ));
        // 30 % of the task reward: 0.7 · 0.8 + 0.3 · 1.
        assert!(close(
            steering.mix_heading_reward(0.8, [0.0, 3.0], 3.0),
            0.86
        ));
        let imitation_only = Steering::new(SteerConfig::default());
        assert_eq!(imitation_only.mix_heading_reward(0.8, [0.0, 0.0], 3.0), 0.8);
    }

    #[test]
    fn the_heading_error_is_the_angle_from_the_command_to_the_velocity() {
        let config = SteerConfig {
            commands: Commands::External,
            ..SteerConfig::default()
        };
        let mut steering = Steering::new(config);
        let mut rng = EnvRng::seed_from_u64(0);
        // A clip travelling along +y, its path turned 60° left: commanded at 150° in the world.
        steering.begin(90f64.to_radians(), [0.0, 0.0], &mut rng, 1.0 / 30.0);
        steering.set_command(60f64.to_radians());
        let at = |degrees: f64| {
            let (s, c) = degrees.to_radians().sin_cos();
            steering.heading_error_deg([2.0 * c, 2.0 * s])
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(at(150.0), 0.0));
        assert!(close(at(120.0), 30.0), "{}", at(120.0));
        assert!(close(at(-150.0), 60.0), "across the wrap: {}", at(-150.0));
        assert!(close(at(-30.0), 180.0));
        // The clip's own way, before the turn: the whole command off.
        assert!(close(at(90.0), 60.0));
    }

    #[test]
    fn the_velocity_heading_reward_prices_sideways_travel_too() {
        let velocity = SteerConfig {
            commands: Commands::External,
            heading_reward_weight: 0.3,
            heading_reward: HeadingReward::Velocity,
            ..SteerConfig::default()
        };
        let mut rng = EnvRng::seed_from_u64(0);
        let mut steering = Steering::new(velocity);
        steering.begin(0.0, [0.0, 0.0], &mut rng, 1.0 / 30.0);
        steering.set_command(90f64.to_radians());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // The command is +y: the clip's speed along it is the whole reward.
        assert!(close(steering.heading_reward([0.0, 3.0], 3.0), 1.0));
        // Faster is a miss too, as slower is.
        assert!(close(
            steering.heading_reward([0.0, 4.0], 3.0),
            (-0.25f64).exp()
        ));
        assert!(close(
            steering.heading_reward([0.0, 2.0], 3.0),
            (-0.25f64).exp()
        ));
        // 20° off at the clip's speed: AMP's keeps nearly all of it, this one prices the
        // sideways 1.03 m/s and the 0.18 m/s short along the command.
        let off = 70f64.to_radians();
        let (sin, cos) = off.sin_cos();
        let v = [3.0 * cos, 3.0 * sin];
        let priced = steering.heading_reward(v, 3.0);
        let miss = (3.0 - 3.0 * sin).powi(2) + (3.0 * cos).powi(2);
        assert!(close(priced, (-0.25 * miss).exp()), "{priced}");
        let mut amp = Steering::new(SteerConfig {
            heading_reward: HeadingReward::Speed,
            ..velocity
        });
        amp.begin(0.0, [0.0, 0.0], &mut rng, 1.0 / 30.0);
        amp.set_command(90f64.to_radians());
        assert!(amp.heading_reward(v, 3.0) > 0.99);
        assert!(priced < 0.8, "{priced}");
        // Sideways to the left or to the right costs alike.
        let mirrored = steering.heading_reward([-v[0], v[1]], 3.0);
        assert!(close(mirrored, priced));
    }

    #[test]
    fn the_heading_reward_scale_sharpens_the_same_miss() {
        let mut rng = EnvRng::seed_from_u64(0);
        let at_scale = |scale: f64, rng: &mut EnvRng| {
            let mut steering = Steering::new(SteerConfig {
                commands: Commands::External,
                heading_reward_weight: 0.3,
                heading_reward: HeadingReward::Velocity,
                heading_reward_scale: scale,
                ..SteerConfig::default()
            });
            steering.begin(0.0, [0.0, 0.0], rng, 1.0 / 30.0);
            steering.set_command(90f64.to_radians());
            // A walk's 0.98 m/s, 25° off the command.
            let off = 65f64.to_radians();
            steering.heading_reward([0.98 * off.cos(), 0.98 * off.sin()], 0.98)
        };
        let miss = (2.0 * 0.98 * (12.5f64).to_radians().sin()).powi(2);
        let default = at_scale(HEADING_REWARD_SCALE, &mut rng);
        assert!((default - (-0.25 * miss).exp()).abs() < 1e-12, "{default}");
        assert!(
            default > 0.95,
            "AMP's scale barely prices a walk's 25°: {default}"
        );
        let sharper = at_scale(2.0, &mut rng);
        assert!((sharper - (-2.0 * miss).exp()).abs() < 1e-12, "{sharper}");
        assert!(sharper < 0.7, "{sharper}");
        let bad = SteerConfig {
            heading_reward_scale: 0.0,
            ..SteerConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_turn_reaches_the_command_at_the_turn_rate() {
        // Upright, the rate of turn starts and stops at once.
        let config = SteerConfig {
            commands: Commands::External,
            bank: false,
            ..SteerConfig::default()
        };
        let mut steering = Steering::new(config);
        let mut rng = EnvRng::seed_from_u64(0);
        let dt = 1.0 / 30.0;
        steering.begin(0.0, [0.0, 0.0], &mut rng, dt);
        steering.set_command(90f64.to_radians());
        // 90°/s: after half a second, 45°; after a second, 90° and no further.
        for step in 1..=15 {
            steering.advance(step, &mut rng, dt, 2.8);
        }
        assert!((steering.turn().to_degrees() - 45.0).abs() < 1e-9);
        for step in 16..=45 {
            steering.advance(step, &mut rng, dt, 2.8);
        }
        assert!((steering.turn().to_degrees() - 90.0).abs() < 1e-9);
        // The short way round: from 90° to −150° is 120° further on, through 180°.
        steering.set_command((-150f64).to_radians());
        for step in 46..=60 {
            steering.advance(step, &mut rng, dt, 2.8);
        }
        assert!((steering.turn().to_degrees() - 135.0).abs() < 1e-9);
    }

    #[test]
    fn random_commands_stay_within_the_largest_turn_and_come_at_the_interval() {
        let config = SteerConfig {
            max_turn: 30f64.to_radians(),
            interval: [2.0, 2.0],
            ..SteerConfig::default()
        };
        let dt = 1.0 / 30.0;
        let mut steering = Steering::new(config);
        let mut rng = EnvRng::seed_from_u64(7);
        steering.begin(0.0, [0.0, 0.0], &mut rng, dt);
        let mut changes = 0;
        let mut last = steering.command();
        assert!(last.abs() <= config.max_turn + 1e-12);
        for step in 1..=300 {
            steering.advance(step, &mut rng, dt, 2.8);
            if steering.command() != last {
                assert_eq!(
                    step % 60,
                    0,
                    "a command changed at step {step}, not every 2 s"
                );
                assert!(wrap_angle(steering.command() - last).abs() <= config.max_turn + 1e-12);
                last = steering.command();
                changes += 1;
            }
        }
        assert_eq!(changes, 5, "one command every 60 steps of 300");
    }

    #[test]
    fn a_bad_configuration_is_named() {
        for (config, field) in [
            (
                SteerConfig {
                    turn_rate: 0.0,
                    ..SteerConfig::default()
                },
                "steer.turn_rate",
            ),
            (
                SteerConfig {
                    max_turn: 4.0,
                    ..SteerConfig::default()
                },
                "steer.max_turn",
            ),
            (
                SteerConfig {
                    interval: [3.0, 2.0],
                    ..SteerConfig::default()
                },
                "steer.interval",
            ),
            (
                SteerConfig {
                    interval: [f64::NAN, 2.0],
                    ..SteerConfig::default()
                },
                "steer.interval",
            ),
        ] {
            match config.validate() {
                Err(EnvError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{config:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn the_observation_is_the_command_in_the_heading_frame() {
        let mut steering = Steering::new(SteerConfig {
            commands: Commands::External,
            ..SteerConfig::default()
        });
        let mut rng = EnvRng::seed_from_u64(0);
        steering.begin(0.5, [0.0, 0.0], &mut rng, 1.0 / 30.0);
        steering.set_command(0.25);
        let mut out = [0.0f32; STEER_OBS_DIM];
        // Root facing 0.75 rad: the command (0.5 + 0.25) is straight ahead.
        steering.write_obs(0.75, &mut out);
        assert!(
            (out[0] - 1.0).abs() < 1e-6 && out[1].abs() < 1e-6,
            "{out:?}"
        );
        // Facing 0.75 − π/2: the command is to the left.
        steering.write_obs(0.75 - PI / 2.0, &mut out);
        assert!(
            out[0].abs() < 1e-6 && (out[1] - 1.0).abs() < 1e-6,
            "{out:?}"
        );
    }
}
