//! Moving the reference onto the character at each new cycle of its clip.
//!
//! Without it ([`RootSync::None`]) the reference follows its clip's path from the episode's
//! start, each cycle carried on by [`Clip::cycle_offset`]: a walk that wanders off its line is
//! pulled back toward it, but a flip that lands each cycle a little farther back than its clip
//! carries that drift from cycle to cycle until it meets the stray limit
//! ([`EnvConfig::max_root_distance`](super::EnvConfig::max_root_distance)) in training, and in
//! evaluation, where nothing cuts it short, offsets from the reference that training never
//! showed. With [`RootSync::Cycle`] the start of every new cycle of a looping clip moves the
//! reference's root horizontally onto the character's, as DeepMimic's `sync_char_root_pos`
//! (on by default there) does, so only the drift within one cycle counts; the height, the
//! heading and the pose stay the clip's. [`RootSync::CycleHeading`] also turns the cycle's
//! path about the vertical to the character's heading, as DeepMimic's `sync_char_root_rot`.

use crate::clip::{Clip, LoopMode};
use crate::math::{Quat, wrap_angle};

use super::features::HeadingAxis;

/// Where the reference's root is between cycles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum RootSync {
    /// On the clip's own path from the episode's start.
    #[default]
    None,
    /// Moved, horizontally, onto the character's root at the start of each new cycle.
    Cycle,
    /// Moved onto the character's root and turned to its heading at the start of each new
    /// cycle: the cycle's path, the root's rotation and its velocity turn about the vertical.
    CycleHeading,
}

/// How the reference's root is moved from its clip's path this cycle, and the cycle it was
/// taken at: the clip's root position `p` becomes `to + R(turn)·(p − from)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct CycleSync {
    mode: RootSync,
    /// The axis headings are read off, the environment's.
    axis: HeadingAxis,
    cycle: i64,
    /// `to − from`: the whole move when `turn` is 0.
    shift: [f64; 2],
    /// The clip's root (x, y) when the move was taken, about which the path turns.
    from: [f64; 2],
    /// Radians about the vertical (0 under [`RootSync::Cycle`]).
    turn: f64,
}

impl CycleSync {
    /// Bytes of [`CycleSync::write`]'s record under `mode`.
    pub fn snapshot_bytes(mode: RootSync) -> usize {
        match mode {
            RootSync::None => 0,
            RootSync::Cycle => 24,
            RootSync::CycleHeading => 48,
        }
    }

    /// At an episode's start at motion time `time`: the reference is the clip's. Headings
    /// are read off `axis`.
    pub fn begin(mode: RootSync, axis: HeadingAxis, clip: &Clip, time: f64) -> CycleSync {
        CycleSync {
            mode,
            axis,
            cycle: cycle_of(clip, time),
            shift: [0.0; 2],
            from: [0.0; 2],
            turn: 0.0,
        }
    }

    /// Moves the reference's `qpos` and its root's horizontal `linear_velocity` (the clip's
    /// at motion time `time`; world frame, `qvel[0..2]`) as this
    /// cycle's move says, first taking a new move that puts its root at the character's
    /// (`character`: its root position and rotation) if `time` is in a later cycle than the
    /// last move's; under [`RootSync::CycleHeading`] the move also turns it to the
    /// character's heading.
    pub fn apply(
        &mut self,
        clip: &Clip,
        time: f64,
        character: ([f64; 2], Quat),
        qpos: &mut [f64],
        linear_velocity: &mut [f64; 2],
    ) {
        let cycle = cycle_of(clip, time);
        if cycle != self.cycle {
            let (root, rot) = character;
            let clip_rot = Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
            self.cycle = cycle;
            self.from = [qpos[0], qpos[1]];
            self.shift = [root[0] - qpos[0], root[1] - qpos[1]];
            let axis = self.axis;
            self.turn = match self.mode {
                RootSync::CycleHeading => wrap_angle(axis.heading(rot) - axis.heading(clip_rot)),
                RootSync::None | RootSync::Cycle => 0.0,
            };
        }
        if self.turn == 0.0 {
            qpos[0] += self.shift[0];
            qpos[1] += self.shift[1];
            return;
        }
        let (sin, cos) = self.turn.sin_cos();
        let turn = |v: [f64; 2]| [cos * v[0] - sin * v[1], sin * v[0] + cos * v[1]];
        let away = turn([qpos[0] - self.from[0], qpos[1] - self.from[1]]);
        qpos[0] = self.from[0] + self.shift[0] + away[0];
        qpos[1] = self.from[1] + self.shift[1] + away[1];
        let rot = Quat::from_axis_angle([0.0, 0.0, 1.0], self.turn)
            * Quat::new(qpos[3], qpos[4], qpos[5], qpos[6]);
        qpos[3..7].copy_from_slice(&rot.to_array());
        // The free joint's linear velocity is in the world frame; its angular velocity is in
        // the root's own frame, which turned with it.
        *linear_velocity = turn(*linear_velocity);
    }

    /// Appends the state ([`CycleSync::snapshot_bytes`] of its mode).
    pub fn write(&self, out: &mut Vec<u8>) {
        out.extend(self.cycle.to_le_bytes());
        let mut words = self.shift.to_vec();
        if self.mode == RootSync::CycleHeading {
            words.extend([self.from[0], self.from[1], self.turn]);
        }
        words.iter().for_each(|v| out.extend(v.to_le_bytes()));
    }

    /// The state [`CycleSync::write`] wrote under `mode` (`bytes` as long as
    /// [`CycleSync::snapshot_bytes`] says), headings read off `axis`; an error for numbers
    /// that are not finite.
    pub fn read(mode: RootSync, axis: HeadingAxis, bytes: &[u8]) -> Result<CycleSync, String> {
        let word = |i: usize| -> [u8; 8] { bytes[8 * i..8 * i + 8].try_into().expect("8 bytes") };
        let number = |i: usize| f64::from_le_bytes(word(i));
        let (from, turn) = match mode {
            RootSync::CycleHeading => ([number(3), number(4)], number(5)),
            RootSync::None | RootSync::Cycle => ([0.0; 2], 0.0),
        };
        let shift = [number(1), number(2)];
        if shift
            .iter()
            .chain(&from)
            .chain([&turn])
            .any(|v| !v.is_finite())
        {
            return Err("the reference's cycle move is not finite".into());
        }
        Ok(CycleSync {
            mode,
            axis,
            cycle: i64::from_le_bytes(word(0)),
            shift,
            from,
            turn,
        })
    }
}

/// Which cycle of `clip` motion time `time` falls in: 0 for the first, and always 0 for a clip
/// that does not loop.
fn cycle_of(clip: &Clip, time: f64) -> i64 {
    let duration = clip.duration();
    if clip.loop_mode() == LoopMode::None || duration <= 0.0 {
        0
    } else {
        (time / duration).floor() as i64
    }
}
