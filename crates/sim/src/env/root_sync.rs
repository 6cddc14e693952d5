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
//! heading and the pose stay the clip's.

use crate::clip::{Clip, LoopMode};

/// Where the reference's root is between cycles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum RootSync {
    /// On the clip's own path from the episode's start.
    #[default]
    None,
    /// Moved, horizontally, onto the character's root at the start of each new cycle.
    Cycle,
}

/// The horizontal shift of the reference's root from its clip's path, and the cycle it was
/// taken at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct CycleSync {
    cycle: i64,
    shift: [f64; 2],
}

impl CycleSync {
    /// Bytes of [`CycleSync::write`]'s record.
    pub const SNAPSHOT_BYTES: usize = 24;

    /// At an episode's start at motion time `time`: the reference is the clip's.
    pub fn begin(clip: &Clip, time: f64) -> CycleSync {
        CycleSync {
            cycle: cycle_of(clip, time),
            shift: [0.0; 2],
        }
    }

    /// Shifts the reference's `qpos` (the clip's at motion time `time`) by this episode's
    /// shift, first taking a new one that puts its root at `character_root` (x, y) if `time`
    /// is in a later cycle than the last shift's.
    pub fn apply(&mut self, clip: &Clip, time: f64, character_root: [f64; 2], qpos: &mut [f64]) {
        let cycle = cycle_of(clip, time);
        if cycle != self.cycle {
            self.cycle = cycle;
            self.shift = [character_root[0] - qpos[0], character_root[1] - qpos[1]];
        }
        qpos[0] += self.shift[0];
        qpos[1] += self.shift[1];
    }

    /// The shift (metres, x and y) added to the clip's root this cycle.
    pub fn shift(&self) -> [f64; 2] {
        self.shift
    }

    /// Appends the state ([`CycleSync::SNAPSHOT_BYTES`]).
    pub fn write(&self, out: &mut Vec<u8>) {
        out.extend(self.cycle.to_le_bytes());
        self.shift.iter().for_each(|v| out.extend(v.to_le_bytes()));
    }

    /// The state [`CycleSync::write`] wrote; an error for a shift that is not finite.
    pub fn read(bytes: &[u8; Self::SNAPSHOT_BYTES]) -> Result<CycleSync, String> {
        let word = |i: usize| -> [u8; 8] { bytes[8 * i..8 * i + 8].try_into().expect("8 bytes") };
        let shift = [f64::from_le_bytes(word(1)), f64::from_le_bytes(word(2))];
        if shift.iter().any(|v| !v.is_finite()) {
            return Err("the reference's cycle shift is not finite".into());
        }
        Ok(CycleSync {
            cycle: i64::from_le_bytes(word(0)),
            shift,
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
